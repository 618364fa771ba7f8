"""Chapter-7 figures of the integrated model and the `report` that writes every figure.

Figures: 7-2 (OPD13 / RWA Ty with and without ACS), 7-3 (RWA PSD), 7-4 (output PSD and
cumulative RMS with and without ACS), Table 7.4 as bars against the requirements, modal variance
contributions; and the structure (3-2, 3-5, 7-1) and optics (4-9) figures of their modules.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from blocks.atomic import write_atomic
from blocks.plots import plot_cumulative_rms, plot_mode_contributions, plot_psd
from tpf_sci.model.simulation import SimulationResult, TPFModel
from tpf_sci.thesis import TABLE_7_4, TABLE_7_4_OUTPUTS
from tpf_sci.vocabulary import metric, report_requirements, report_scale, report_unit

__all__ = [
    "fig_cumulative_acs",
    "fig_mode_contributions",
    "fig_rwa_psd",
    "fig_table_bars",
    "fig_transfer_acs",
    "write_figures",
]


def fig_transfer_acs(result: SimulationResult, output: str = "OPD13", signal: str = "Ty") -> Figure:
    """Fig. 7-2: transfer function from the RWA disturbance to an output, OL vs CL_ACS."""
    fig, (mag, phase) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for name in ("OL", "CL_ACS"):
        perf = result.results[name].performance
        H = perf.transfer(f"rwa:y:{signal}", output)
        mag.loglog(perf.f_hz, np.abs(H), label=name)
        phase.semilogx(perf.f_hz, np.degrees(np.angle(H)), label=name)
    mag.set_ylabel(f"|{output} / {signal}| [SI]")
    phase.set_ylabel("phase [deg]")
    phase.set_xlabel("frequency [Hz]")
    mag.set_title(f"Fig. 7-2: {output} over RWA {signal}, without and with ACS")
    mag.legend()
    mag.grid(True, which="both", alpha=0.3)
    phase.grid(True, which="both", alpha=0.3)
    return fig


def fig_rwa_psd(model: TPFModel) -> Figure:
    """Figs. 5-4 and 7-3: one-sided PSD of each RWA channel (body frame)."""
    rwa = model.full.block("rwa")
    f = model.grid.f_hz
    S = rwa.spectrum(f)
    fig, (forces, torques) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    labels = rwa.outputs[0].labels
    for k, label in enumerate(labels):
        ax = forces if k < 3 else torques
        ax.semilogy(f, np.maximum(S[:, k, k].real, 1e-30), label=label, lw=0.8)
    forces.set_ylabel("PSD [N^2/Hz]")
    torques.set_ylabel("PSD [(N m)^2/Hz]")
    torques.set_xlabel("frequency [Hz]")
    forces.set_title("Figs. 5-4, 7-3: RWA disturbance PSD (3 wheels, 0-3000 rpm)")
    for ax in (forces, torques):
        ax.set_ylim(bottom=1e-12 * ax.get_ylim()[1])
        ax.legend(ncol=3)
        ax.grid(True, alpha=0.3)
    forces.set_xlim(0, model.constants.f_max_hz * 1.05)
    return fig


def fig_cumulative_acs(result: SimulationResult, output: str = "OPD13") -> Figure:
    """Fig. 7-4: PSD and cumulative RMS of an output, OL vs CL_ACS."""
    unit, scale = report_unit(output), report_scale(output)
    fig, (psd_ax, cum_ax) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    for name in ("OL", "CL_ACS"):
        perf = result.results[name].performance
        plot_psd(perf, [output], scale=scale, unit=unit, ax=psd_ax)
        plot_cumulative_rms(perf, [output], scale=scale, unit=unit, ax=cum_ax)
        psd_ax.lines[-1].set_label(name)
        cum_ax.lines[-1].set_label(name)
    psd_ax.set_title(f"Fig. 7-4: {output} PSD and cumulative RMS, without and with ACS")
    f_hz = result.results["OL"].performance.f_hz
    cum_ax.set_xlim(max(float(f_hz[0]), 1e-3), result.model.constants.f_max_hz)
    psd_ax.legend()
    cum_ax.legend()
    return fig


def fig_table_bars(result: SimulationResult) -> Figure:
    """Table 7.4 as bars (log scale): OPD12, DWTx12, DBSx12 per variant, ours beside the
    thesis's (`tpf_sci.thesis.TABLE_7_4`), with the requirements."""
    req = report_requirements(result.model.constants)
    shown = TABLE_7_4_OUTPUTS
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.5), sharey=False)
    names = list(result.results)
    x = np.arange(len(names))
    for k, (ax, output) in enumerate(zip(axes, shown, strict=True)):
        values = [result.results[n].rms[output] * report_scale(output) for n in names]
        theirs = [TABLE_7_4[n][k] if n in TABLE_7_4 else np.nan for n in names]
        ax.bar(x - 0.2, values, width=0.4, color="tab:blue", label="tpf-sci")
        ax.bar(x + 0.2, theirs, width=0.4, color="tab:gray", label="thesis")
        ax.axhline(req[metric(output)], color="tab:red", ls="--", label="requirement")
        ax.set_yscale("log")
        ax.set_xticks(range(len(names)), names, rotation=75, fontsize=7)
        ax.set_title(f"{output} [{report_unit(output)}]")
        ax.legend(fontsize=7)
    fig.suptitle("Table 7.4: RMS per integrated model, ours beside the thesis's, vs requirement")
    fig.tight_layout()
    return fig


def fig_mode_contributions(
    result: SimulationResult, variant: str = "CL_ISO_ACS_SN_OC", output: str = "OPD13"
) -> Figure:
    """Variance contribution of the most important modes to one output of one variant."""
    unit, scale = report_unit(output), report_scale(output)
    ax = plot_mode_contributions(
        result.results[variant].performance, output, top=20, scale=scale, unit=unit
    )
    ax.set_title(f"Modal variance contributions to {output}, {variant}")
    ax.figure.tight_layout()
    return ax.figure


def write_figures(
    result: SimulationResult, out: str | Path, progress: Callable[[str], None] | None = None
) -> list[Path]:
    """Write every report figure as PNG into ``out``; returns the paths."""
    from tpf_sci.optics.plots import plot_ray_trace
    from tpf_sci.structure.plots import plot_mode_views, plot_model

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = result.model
    spacecraft = model.spacecraft
    makers: dict[str, Callable[[], Figure]] = {
        "fig3_2_fe_model": lambda: plot_model(spacecraft),
        "fig4_9_ray_trace": lambda: plot_ray_trace(model.design, model.constants),
        "fig7_1_mode7": lambda: plot_mode_views(spacecraft, model.solution.modes, 6),
        "fig7_3_rwa_psd": lambda: fig_rwa_psd(model),
    }
    if {"OL", "CL_ACS"} <= set(result.results):
        makers["fig7_2_transfer_acs"] = lambda: fig_transfer_acs(result)
        makers["fig7_4_cumulative_acs"] = lambda: fig_cumulative_acs(result)
    makers["table7_4_bars"] = lambda: fig_table_bars(result)
    last = list(result.results)[-1]
    makers["mode_contributions"] = lambda: fig_mode_contributions(result, last)
    paths = []
    for name, make in makers.items():
        if progress:
            progress(f"figure {name}")
        fig = make()
        path = out / f"{name}.png"
        write_atomic(path, lambda fh, fig=fig: fig.savefig(fh, format="png", dpi=110))
        plt.close(fig)
        paths.append(path)
    return paths
