"""Figures of the trades (thesis Figs. 7-5 to 7-10, 7-13, 8-1, 8-2). Each returns the Figure."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt

from tpf_sci.studies.trades.block_trades import ContourPath, IsoGrid, SweepResult
from tpf_sci.vocabulary import report_scale, report_unit

__all__ = ["plot_block_sweep", "plot_isoperformance", "plot_modulus_study", "plot_taper"]


def _scale(name: str) -> tuple[float, str]:
    return report_scale(name), report_unit(name)


def plot_block_sweep(sweep: SweepResult, outputs: Sequence[str] = ("OPD12", "OPD13", "OPD14")):
    """RMS of some outputs versus the swept field (Figs. 7-5 to 7-8)."""
    fig, ax = plt.subplots(figsize=(6, 4))
    for name in outputs:
        k = sweep.output_names.index(name)
        s, unit = _scale(name)
        ax.plot(sweep.values, sweep.rms[:, k] * s, label=f"{name} [{unit}]")
    ax.set_xlabel(sweep.field.replace("_", " "))
    ax.set_ylabel("RMS")
    ax.set_title(f"{sweep.variant}: RMS vs {sweep.field}")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return fig


def plot_isoperformance(
    iso: IsoGrid, output: str, requirement: float, path: ContourPath | None = None, levels: int = 10
):
    """Isoperformance contours of one output with the requirement labelled (Figs. 7-9, 7-10);
    a followed contour path is drawn as markers."""
    s, unit = _scale(output)
    z = iso.of(output) * s
    fig, ax = plt.subplots(figsize=(6, 4.5))
    cs = ax.contour(iso.corners, iso.bandwidths, z.T, levels=levels, cmap="viridis")
    ax.clabel(cs, fmt="%.3g")
    req = requirement * s
    if z.min() < req < z.max():
        rc = ax.contour(iso.corners, iso.bandwidths, z.T, levels=[req], colors="r", linewidths=2)
        ax.clabel(rc, fmt=f"requirement {req:.3g} {unit}")
    if path is not None:
        ax.plot(path.points[:, 0], path.points[:, 1], "k.", label="contour following")
        ax.legend()
    ax.set_xlabel("isolator corner [Hz]")
    ax.set_ylabel("optical control bandwidth [Hz]")
    ax.set_title(f"{output} RMS [{unit}], {iso.variant}")
    return fig


def plot_modulus_study(
    scales, rms: dict, first_hz=None, output: int = 1, label: str = "OPD13", crossings=()
):
    """OPD versus truss-modulus scale, exact and on the grids present (Figs. 8-1, 8-2), and the
    exact (else fine-grid) RWA curve alone with the band-edge ``crossings`` (`edge_crossings`)
    marked."""
    fig, axes = plt.subplots(1, 3, figsize=(16, 4))
    styles = (
        ("coarse", ":", "coarse grid"),
        ("half", "--", "half grid"),
        ("fine", "-", "fine grid"),
        ("exact", "-", "exact (closed form)"),
    )
    for ax, dist in zip(axes[:2], ("rwa", "white"), strict=True):
        for key, style, name in styles:
            if key in rms[dist]:
                scale = 1e9 if dist == "rwa" else 1
                ax.plot(scales, rms[dist][key][:, output] * scale, style, label=name)
        ax.set_xlabel("truss modulus / nominal")
        ax.set_ylabel(f"{label} RMS [{'nm' if dist == 'rwa' else 'm per unit white'}]")
        ax.set_title("RWA disturbance" if dist == "rwa" else "white noise")
        ax.grid(True, alpha=0.3)
        ax.legend()
    ax = axes[2]
    key = "exact" if "exact" in rms["rwa"] else "fine"
    names = {k: name for k, _, name in styles}
    ax.plot(scales, rms["rwa"][key][:, output] * 1e9, "-", label=names[key])
    for c in crossings:
        ax.axvline(c.scale, color="C3", alpha=0.5, lw=0.8)
        ax.annotate(
            f"{c.mode_hz:.1f} Hz / {c.edge_hz:.0f} Hz",
            (c.scale, 1.0),
            rotation=90,
            xycoords=("data", "axes fraction"),
            va="top",
            fontsize=7,
        )
    ax.set_xlabel("truss modulus / nominal")
    ax.set_ylabel(f"{label} RMS [nm]")
    ax.set_title(
        f"RWA, {'exact' if key == 'exact' else 'converged grid'}; lines: modes crossing band edges"
    )
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def plot_taper(sweep, output: str = "OPD13", variant: str | None = None):
    """First flexible mode and one optical metric versus taper (Fig. 7-13)."""
    variant = variant or next(iter(sweep.rms))
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(sweep.values * 100, sweep.first_flexible_hz, "o-", label="first flexible mode")
    ax.set_xlabel("taper [%]")
    ax.set_ylabel("first flexible mode [Hz]")
    ax2 = ax.twinx()
    s, unit = _scale(output)
    k = sweep.output_names.index(output)
    ax2.plot(sweep.values * 100, sweep.rms[variant][:, k] * s, "s--", color="C1", label=output)
    ax2.set_ylabel(f"{output} RMS [{unit}] ({variant})")
    ax.grid(True, alpha=0.3)
    fig.legend(loc="upper right")
    return fig
