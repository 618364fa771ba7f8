"""Plots of the wheel disturbance: channel PSDs (thesis Figs. 5-4, 7-3) and the speed map.

Every function returns a `matplotlib.figure.Figure` and draws nothing on screen by itself.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from models.disturbances.assembly import WheelAssembly
from models.disturbances.errors import DisturbanceError
from models.disturbances.speedmap import SpeedMap
from models.disturbances.wheel import CHANNELS

__all__ = ["plot_channel_psd", "plot_rwa_psds", "plot_speed_map"]

_UNITS = {"F": "N$^2$/Hz", "T": "(N m)$^2$/Hz"}


def _frequency_grid(assembly: WheelAssembly, f_max_hz: float, n: int) -> np.ndarray:
    edges = assembly.band_edges()
    grid = np.linspace(f_max_hz / n, f_max_hz, n)
    near = np.concatenate([edges * (1 - 1e-9), edges * (1 + 1e-9)])
    return np.unique(np.concatenate([grid, near[(near > 0) & (near <= f_max_hz)]]))


def _channel_index(channel: str) -> int:
    if channel not in CHANNELS:
        raise DisturbanceError(f"channel must be one of {CHANNELS}, got {channel!r}")
    return CHANNELS.index(channel)


def plot_channel_psd(
    assembly: WheelAssembly | None = None,
    channel: str = "Fx",
    f_max_hz: float = 278.0,
    n_points: int = 2000,
    log: bool = True,
) -> Figure:
    """One-sided PSD of one body-frame RWA channel (Fig. 5-4: ``Fx``; Fig. 7-3: ``Ty``).

    Parameters
    ----------
    assembly : WheelAssembly, optional
        Default: three orthogonal E-wheels, 0-3000 rpm.
    channel : str
        One of Fx, Fy, Fz, Tx, Ty, Tz.
    f_max_hz : float
        Upper plotted frequency, Hz (thesis: 278).
    n_points : int
        Grid points (band edges are added).
    log : bool
        Logarithmic PSD axis.
    """
    assembly = WheelAssembly() if assembly is None else assembly
    k = _channel_index(channel)
    f = _frequency_grid(assembly, f_max_hz, n_points)
    S = assembly.psd(f)[:, k, k].real
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.plot(f, S, lw=0.8)
    if log:
        ax.set_yscale("log")
        ax.set_ylim(max(S.max() * 1e-8, S[S > 0].min()), S.max() * 3)
    ax.set_xlim(0.0, f_max_hz)
    ax.set_xlabel("Frequency (Hz)")
    ax.set_ylabel(f"PSD {channel} ({_UNITS[channel[0]]})")
    lo, hi = assembly.speeds.lo_rpm, assembly.speeds.hi_rpm
    ax.set_title(f"RWA disturbance {channel}, {assembly.n_wheels} wheels, {lo:g}-{hi:g} rpm")
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def plot_rwa_psds(
    assembly: WheelAssembly | None = None, f_max_hz: float = 278.0, n_points: int = 2000
) -> Figure:
    """PSD of each of the six body-frame RWA channels (2 x 3 panels, log scale)."""
    assembly = WheelAssembly() if assembly is None else assembly
    f = _frequency_grid(assembly, f_max_hz, n_points)
    S = assembly.psd(f)
    fig, axes = plt.subplots(2, 3, figsize=(11.0, 6.0), sharex=True)
    for k, (ax, name) in enumerate(zip(axes.ravel(), CHANNELS, strict=True)):
        p = S[:, k, k].real
        ax.plot(f, p, lw=0.7)
        if np.any(p > 0):
            ax.set_yscale("log")
            ax.set_ylim(max(p.max() * 1e-8, p[p > 0].min()), p.max() * 3)
        ax.set_title(name)
        ax.set_ylabel(_UNITS[name[0]])
        ax.grid(True, which="both", alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("Frequency (Hz)")
        ax.set_xlim(0.0, f_max_hz)
    fig.tight_layout()
    return fig


def plot_speed_map(
    smap: SpeedMap,
    output: int = 0,
    output_name: str | None = None,
    scale: float = 1.0,
    unit: str = "",
) -> Figure:
    """Speed map of one output: RMS versus wheel speed (top) and the tone waterfall (bottom).

    Parameters
    ----------
    smap : SpeedMap
        From `models.disturbances.speedmap.speed_map`.
    output : int
        Output index.
    output_name, unit : str
        Labels.
    scale : float
        Factor applied to the RMS (e.g. 1e9 for nm).
    """
    n_out = smap.tone_variance.shape[2]
    if not 0 <= output < n_out:
        raise DisturbanceError(f"output must be in [0, {n_out}), got {output}")
    name = output_name or f"output {output}"
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.0, 7.0), sharex=True)
    top.plot(smap.speeds_rpm, scale * smap.rms[:, output], lw=0.9)
    top.set_ylabel(f"RMS {name} {unit}".strip())
    top.set_yscale("log")
    top.grid(True, which="both", alpha=0.3)
    contrib = smap.tone_variance[:, :, output]
    R = np.broadcast_to(smap.speeds_rpm[:, None], contrib.shape)
    keep = contrib > 0
    if np.any(keep):
        c = np.log10(contrib[keep] * scale**2)
        sc = bottom.scatter(
            R[keep],
            smap.tone_frequency_hz[keep],
            c=c,
            s=2,
            cmap="viridis",
            vmin=c.max() - 8,
            vmax=c.max(),
        )
        fig.colorbar(sc, ax=bottom, label=f"log10 variance per tone {unit}^2".strip())
    bottom.set_xlabel("Wheel speed (rpm)")
    bottom.set_ylabel("Tone frequency (Hz)")
    fig.tight_layout()
    return fig
