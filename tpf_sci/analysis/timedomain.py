"""Time-domain simulation of a TPF variant: stochastic (the RWA filter on white noise) or
deterministic (the wheels' harmonic forces along a speed profile).

`simulate_variant` discretises the variant with `blocks.timesim.discretize` (the modal plant per
mode, the isolator, optical control, ACS and filters in state space, first-order holds between
them) and runs it:

- ``profile=None``: stochastic. The RWA source is its shaping filter (`SimulationOptions.shaping`)
  driven by unit white noise, the sensor noise likewise; the RMS over a long record estimates the
  Lyapunov RMS (`blocks.lyapunov.lyapunov_rms`).
- a `models.disturbances.timehistory.SpeedProfile`: deterministic. The RWA loads are the three
  wheels' harmonic forces along the profile (a run-down passes each harmonic through the
  structural modes, which a stationary PSD cannot show); the sensor noise is off.

The step ``dt`` sets the accuracy: about ``(2 pi f dt)^2 / 12`` relative per dynamic link at
frequency ``f`` (see `blocks.timesim`). ``tpf-sci simulate`` runs it
(`tpf_sci.cli.run_simulate`).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from blocks.timesim import TimeHistory, discretize
from models.disturbances.assembly import WheelAssembly
from models.disturbances.broadband import SpeedRange
from models.disturbances.timehistory import SpeedProfile, harmonic_forces
from tpf_sci.model.simulation import TPFModel

__all__ = [
    "DEFAULT_STEPS_PER_CYCLE",
    "VariantHistory",
    "parse_profile",
    "simulate_variant",
    "top_frequency",
    "wheel_assembly",
]

DEFAULT_STEPS_PER_CYCLE = 20.0
"""Default steps per cycle of the highest frequency present (``dt = 1 / (20 f_top)``: about
0.8 % per link there, far less at the structural modes below)."""


@dataclass(frozen=True)
class VariantHistory:
    """Histories of the 15 outputs of one variant.

    Attributes
    ----------
    variant : model name
    history : outputs versus time (SI), `blocks.timesim.TimeHistory`
    speed_rpm : (n,) wheel speed at the recorded times (NaN for a stochastic run)
    dt : simulation step, s
    """

    variant: str
    history: TimeHistory
    speed_rpm: np.ndarray
    dt: float


def wheel_assembly(model: TPFModel) -> WheelAssembly:
    """The model's wheel assembly (three E-wheels over the constants' speed range)."""
    c = model.constants
    return WheelAssembly(
        speeds=SpeedRange(c.wheel_speed_min_rpm, c.wheel_speed_max_rpm),
        wheel_mass_kg=c.wheel_mass,
    )


def simulate_variant(
    model: TPFModel,
    variant: str,
    duration_s: float,
    profile: SpeedProfile | None = None,
    dt: float | None = None,
    seed: int = 0,
    record_every: int = 1,
    progress=None,
    assembly: WheelAssembly | None = None,
    fade_in_s: float = 0.0,
) -> VariantHistory:
    """Simulate ``variant`` of ``model`` for ``duration_s`` seconds from rest.

    Parameters
    ----------
    model : TPFModel
    variant : str
        Model name (Table 7.3 or any canonical combination).
    duration_s : float
        Simulated time, s.
    profile : SpeedProfile, optional
        Wheel speed for a deterministic run; None: stochastic run (white noise, ``seed``).
    dt : float, optional
        Step, s; default `DEFAULT_STEPS_PER_CYCLE` steps per cycle of the highest frequency
        (``f_max_hz``, or the highest harmonic of the profile's top speed).
    seed : int
        Seed of the white noise (stochastic run).
    record_every : int
        Keep every ``record_every``-th step.
    progress : callable, optional
        ``progress(steps_done)`` after each batch of steps.
    assembly : WheelAssembly, optional
        Wheels of the deterministic run; default `wheel_assembly`.
    fade_in_s : float
        Raise the wheel loads from 0 over this time (`harmonic_forces`), s.
    """
    if not (np.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be > 0 s, got {duration_s!r}")
    assembly = wheel_assembly(model) if assembly is None else assembly
    if dt is None:
        dt = 1.0 / (DEFAULT_STEPS_PER_CYCLE * top_frequency(model, assembly, profile))
    diagram = model.variant(variant)
    driven = ["rwa"] if profile is not None else []
    sim = discretize(diagram, dt, driven=driven)
    n_steps = max(1, round(duration_s / dt))
    if profile is None:
        history = sim.run(
            n_steps, rng=np.random.default_rng(seed), record_every=record_every, progress=progress
        )
        return VariantHistory(variant, history, np.full(history.t.size, np.nan), dt)
    history = sim.run(
        n_steps,
        lambda t: harmonic_forces(assembly, profile, t, fade_in_s=fade_in_s),
        record_every=record_every,
        progress=progress,
    )
    return VariantHistory(variant, history, profile.speed(history.t), dt)


def top_frequency(model: TPFModel, assembly: WheelAssembly, profile: SpeedProfile | None) -> float:
    top = model.constants.f_max_hz
    if profile is not None:
        h_max = max(
            float(np.max(getattr(assembly.wheel, k).h_array))
            for k in ("radial_force", "axial_force", "radial_torque")
        )
        top = max(top, h_max * max(profile.rpm) / 60.0)
    return top


# ----- command line ------------------------------------------------------------------------------


def parse_profile(text: str) -> SpeedProfile | None:
    """``stochastic``, ``constant:RPM`` or ``ramp:START:STOP:SECONDS`` (a run-down when
    START > STOP).

    Raises
    ------
    ValueError
        Naming the text when it is none of these.
    """
    parts = text.split(":")
    try:
        if parts == ["stochastic"]:
            return None
        if parts[0] == "constant" and len(parts) == 2:
            return SpeedProfile.constant(float(parts[1]))
        if parts[0] == "ramp" and len(parts) == 4:
            return SpeedProfile.ramp(float(parts[1]), float(parts[2]), float(parts[3]))
    except ValueError as exc:
        raise ValueError(f"--profile {text!r}: {exc}") from None
    raise ValueError(f"--profile {text!r}: use stochastic, constant:RPM or ramp:START:STOP:SECONDS")


def write_history(result: VariantHistory, out: Path) -> list[Path]:
    """``history.npz`` (t, speed, outputs, names), ``history.csv`` and ``history.png``."""
    h = result.history
    npz, table, fig = out / "history.npz", out / "history.csv", out / "history.png"
    np.savez(
        npz,
        t=h.t,
        speed_rpm=result.speed_rpm,
        outputs=h.outputs,
        output_names=np.array(h.output_names),
        dt=result.dt,
    )
    with open(table, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "speed_rpm", *h.output_names])
        for row in zip(h.t, result.speed_rpm, h.outputs, strict=True):
            w.writerow([f"{row[0]:.9g}", f"{row[1]:.6g}", *(f"{v:.6e}" for v in row[2])])
    _figure(result, fig)
    return [npz, table, fig]


def _figure(result: VariantHistory, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = result.history
    groups = (("OPD", 1e9, "nm"), ("DWT", 1e9, "nrad"), ("DBS", 1e6, "um"))
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    for ax, (prefix, scale, unit) in zip(axes, groups, strict=False):
        for i, name in enumerate(h.output_names):
            if name.startswith(prefix):
                ax.plot(h.t, h.outputs[:, i] * scale, lw=0.5, label=name)
        ax.set_ylabel(f"{prefix} ({unit})")
        ax.legend(fontsize=6, ncol=3, loc="upper right")
    axes[3].plot(h.t, result.speed_rpm)
    axes[3].set_ylabel("wheel speed (rpm)")
    axes[3].set_xlabel("time (s)")
    fig.suptitle(f"{result.variant}: time histories (dt = {result.dt:.3g} s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
