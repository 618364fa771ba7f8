"""Time-domain simulation of TPF variants: the steady tone at constant wheel speed against the
frequency response, white noise against Lyapunov, the speed profile, the command line.

A small spacecraft (4 bays, modes to 15 Hz) with heavy modal damping (0.2) reaches its steady
state in a few seconds; the invariants do not depend on the model size.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from blocks import frequency_response
from blocks.lyapunov import lyapunov_rms
from models.disturbances.assembly import WheelAssembly
from models.disturbances.errors import DisturbanceError
from models.disturbances.shaping import ShapingOptions
from models.disturbances.timehistory import SpeedProfile, harmonic_forces
from models.disturbances.tonal import assembly_tones
from models.disturbances.wheel import HarmonicTable, WheelModel
from tpf_sci.analysis.timedomain import parse_profile, simulate_variant, wheel_assembly
from tpf_sci.cli.main import main
from tpf_sci.design.vector import ConstantsVector, DesignVector, save_design
from tpf_sci.model.simulation import SimulationOptions, build_model

DESIGN = DesignVector(n_bays=4, element_radius=0.01016, frame_width=1.0, frame_height=1.0)
CONSTANTS = ConstantsVector(mesh_res=2, f_max_hz=15.0, modal_damping=0.2)
CHEAP_FILTER = ShapingOptions(order=4, allpass_sections=4)


@pytest.fixture(scope="module")
def model(cache):
    return build_model(
        DESIGN, CONSTANTS, cache_dir=cache, options=SimulationOptions(shaping=CHEAP_FILTER)
    )


def _fundamentals(model):
    """The model's wheels with only their first harmonic in each table (one tone frequency)."""
    a = wheel_assembly(model)
    w = a.wheel
    first = [
        HarmonicTable(t.name, t.h[:1], t.C[:1], t.unit)
        for t in (w.radial_force, w.axial_force, w.radial_torque)
    ]
    return dataclasses.replace(a, wheel=WheelModel("fundamentals", *first))


def test_steady_tone_equals_the_frequency_response(model):
    """Constant 120 rpm (a 2 Hz tone near the first flexible modes): the steady response of
    every output equals ``H(f0) a`` (complex) to 1e-6; the hold error is
    ``2 (2 pi f0 dt)^2 / 12 = 2.6e-7`` (two dynamic links: isolator, plant). A constant and a
    ramp are fitted with the tone: the rigid-body drift of a free structure started at rest."""
    _check_tone(model, "OL_ISO", 1e-4)


@pytest.mark.slow
def test_steady_tone_through_the_optical_control(model):
    """With the 100 Hz optical-control high-pass the hold error is ``4.2 (2 pi f0 dt)^2`` (the
    images of the sampled signal pass where the high-pass passes, 50 times more than at 2 Hz):
    1e-6 needs ``dt = 2.5e-5`` s."""
    _check_tone(model, "CL_ISO_OC", 2.5e-5)


def _check_tone(model, variant: str, dt: float) -> None:
    rpm, T = 120.0, 9.0
    f0 = rpm / 60.0
    wheels = _fundamentals(model)
    res = simulate_variant(model, variant, T, SpeedProfile.constant(rpm), dt=dt, assembly=wheels)
    h = res.history
    keep = h.t >= T - 2 / f0
    t = h.t[keep]
    M = np.column_stack(
        [np.cos(2 * np.pi * f0 * t), -np.sin(2 * np.pi * f0 * t), np.ones_like(t), t - t.mean()]
    )
    c = np.linalg.lstsq(M, h.outputs[keep], rcond=None)[0]
    got = c[0] + 1j * c[1]
    rwa = list(model.full.block("rwa").output_names)
    H = frequency_response(model.variant(variant), np.array([f0]), inputs=rwa).data[0]
    expected = H @ assembly_tones(wheels, rpm).phasor.sum(axis=0)
    err = np.abs(got / expected - 1)
    assert np.all(err < 1e-6)
    assert np.all(err > 1e-8)  # the hold error is there: the comparison can fail


def test_white_noise_rms_within_three_standard_errors_of_lyapunov(model):
    """Stochastic run of OL (RWA filter on white noise, rigid-body modes cancelled by the
    filter's zeros): RMS of each output over the record against Lyapunov, standard errors
    from batch means."""
    res = simulate_variant(model, "OL", 120.0, dt=1.0 / 300.0, seed=3)
    y = res.history.outputs[res.history.t >= 5.0]
    batches = (y[: y.shape[0] // 30 * 30] ** 2).reshape(30, -1, y.shape[1]).mean(axis=1)
    ms = batches.mean(axis=0)
    se = batches.std(axis=0, ddof=1) / np.sqrt(30) / (2 * np.sqrt(ms))
    lyap = lyapunov_rms(model.variant("OL"), marginal="drop", realization="assemble").rms
    assert np.all(np.abs(np.sqrt(ms) - lyap) < 3 * se)
    assert np.all(se < 0.05 * lyap)  # a 15 % error would be seen


def test_speed_profile_and_forces():
    p = SpeedProfile.ramp(3000.0, 0.0, 600.0)
    t = np.array([0.0, 300.0, 600.0, 700.0])
    assert np.allclose(p.speed(t), [3000.0, 1500.0, 0.0, 0.0])
    # revolutions: 50 rev/s falling linearly to 0 over 600 s
    assert np.allclose(p.revolutions(t), [0.0, 50 * 300 - 0.5 * 50 / 600 * 300**2, 15000, 15000])
    wheels = WheelAssembly()
    tt = np.linspace(0.0, 0.5, 2001)
    F = harmonic_forces(wheels, SpeedProfile.constant(600.0), tt)
    tones = assembly_tones(wheels, 600.0)  # the tones at 600 rpm, not scaled from 1 rpm
    expected = np.real(np.exp(2j * np.pi * np.outer(tt, tones.frequency_hz)) @ tones.phasor)
    assert np.max(np.abs(F - expected)) < 1e-10 * np.max(np.abs(expected))
    faded = harmonic_forces(wheels, SpeedProfile.constant(600.0), tt, fade_in_s=0.25)
    assert np.all(faded[0] == 0) and np.array_equal(faded[tt >= 0.25], F[tt >= 0.25])
    assert np.all(np.abs(faded[tt < 0.25]) <= np.abs(F[tt < 0.25]))
    with pytest.raises(DisturbanceError, match="t_s must increase"):
        SpeedProfile((0.0, 0.0), (1.0, 2.0))
    with pytest.raises(DisturbanceError, match="rpm must be finite"):
        SpeedProfile.constant(-1.0)
    with pytest.raises(ValueError, match="use stochastic, constant:RPM"):
        parse_profile("linear:3")
    assert parse_profile("stochastic") is None
    assert parse_profile("ramp:3000:0:600").rpm == (3000.0, 0.0)


def test_simulate_command_writes_histories(tmp_path, cache, capsys):
    design = tmp_path / "small.toml"
    save_design(design, DESIGN, CONSTANTS)
    out = tmp_path / "run"
    args = ["--design", str(design), "--cache", str(cache), "--quiet", "--record-every", "1"]
    code = main(["simulate", "OL", *args, "--profile", "ramp:600:0:0.2", "--out", str(out)])
    assert code == 0
    data = np.load(out / "history.npz")
    assert data["outputs"].shape[1] == 15 and data["t"][-1] == pytest.approx(0.2, abs=1e-3)
    assert data["speed_rpm"][0] == 600.0 and (out / "history.csv").exists()
    assert (out / "history.png").stat().st_size > 0
    assert main(["simulate", "OL", "--profile", "fast", "--out", str(out)]) == 2
    assert "--profile 'fast'" in capsys.readouterr().err


def test_reduced_variant_reports_its_error(model):
    """Balanced truncation of a variant (filter, plant, isolator, optical control): the full
    RMS is the Lyapunov RMS and the worst relative error shrinks with the order (not output by
    output: balanced truncation balances all outputs together)."""
    from blocks.reduction import balanced_reduction

    d = model.variant("CL_ISO_OC")
    small, large = balanced_reduction(d, 40), balanced_reduction(d, 80)
    lyap = lyapunov_rms(d, marginal="drop", realization="assemble").rms
    assert np.allclose(large.rms_full, lyap, rtol=1e-8)
    assert large.system.nstates == 80 and large.system.noutputs == 15
    worst = [np.max(r.rms_error / r.rms_full) for r in (small, large)]
    assert worst[1] < worst[0] and worst[1] < 0.05
