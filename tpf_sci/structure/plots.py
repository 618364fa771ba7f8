"""Figures of the structural model: the FE model (thesis Fig. 3-2), a mirror mesh (Fig. 3-5) and
a mode shape (Fig. 7-1).

Every function draws on a `matplotlib.figure.Figure` it creates (never pyplot), so it works with
any backend including Agg; pass ``ax`` to draw into an existing axes instead. Lengths in m.
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from tpf_sci.structure.mirrors import MirrorMesh
from tpf_sci.structure.mode_shapes import describe_mode
from tpf_sci.structure.spacecraft import Spacecraft

__all__ = ["plot_mirror_mesh", "plot_mode_shape", "plot_mode_views", "plot_model"]

#: The three 2D views of `plot_mode_views`: (title, horizontal axis, vertical axis); 0 1 2 = x y z.
VIEWS = (("side (x-z)", 0, 2), ("top (x-y)", 0, 1), ("end (y-z)", 1, 2))

_BEAM_COLOR = "0.25"
_SHELL_COLOR = "tab:blue"
_RIGID_COLOR = "tab:red"


def plot_model(spacecraft: Spacecraft, ax: Axes | None = None) -> Figure:
    """3D view of the FE model: beams, mirror shells and rigid elements (dashed)."""
    ax = ax or _new_axes3d()
    _draw(ax, spacecraft, spacecraft.model.coordinates, _BEAM_COLOR, _SHELL_COLOR, rigid=True)
    _finish3d(ax, spacecraft.model.coordinates, "TPF SCI finite-element model")
    return ax.figure


def plot_mirror_mesh(mesh: MirrorMesh, ax: Axes | None = None, title: str = "") -> Figure:
    """Mirror mesh in its local x-y plane: quads (white), trias (grey), nodes and the vertex."""
    if ax is None:
        ax = Figure(figsize=(5, 5)).add_subplot()
    ax.add_collection(PolyCollection(mesh.xy[mesh.quads], facecolor="none", edgecolor="k", lw=0.8))
    ax.add_collection(PolyCollection(mesh.xy[mesh.trias], facecolor="0.85", edgecolor="k", lw=0.8))
    ax.plot(mesh.xy[:, 0], mesh.xy[:, 1], "o", ms=2.5, color="tab:blue")
    ax.plot(*mesh.xy[0], "s", color="tab:red", ms=5, label="vertex (critical node)")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize="small")
    ax.set_title(title or f"Mirror mesh: {len(mesh.quads)} quads, {len(mesh.trias)} trias")
    return ax.figure


def plot_mode_shape(
    spacecraft: Spacecraft,
    modes: object,
    k: int,
    scale: float | None = None,
    ax: Axes | None = None,
) -> Figure:
    """Undeformed (grey) and deformed model for mode ``k`` (0-based).

    ``scale`` multiplies the mass-normalised translations; default: the largest displacement
    drawn is 5% of the model's largest extent.
    """
    ax = ax or _new_axes3d()
    xyz = spacecraft.model.coordinates
    index = {int(n): i for i, n in enumerate(modes.node_ids)}
    rows = np.array([index[n] for n in spacecraft.model.node_ids])
    u = np.asarray(modes.shapes)[:, k].reshape(-1, 6)[rows, :3]
    peak = float(np.max(np.linalg.norm(u, axis=1)))
    if scale is None:
        scale = 0.05 * float(np.max(np.ptp(xyz, axis=0))) / peak if peak > 0 else 0.0
    _draw(ax, spacecraft, xyz, "0.8", "0.85", rigid=False)
    _draw(ax, spacecraft, xyz + scale * u, "tab:orange", _SHELL_COLOR, rigid=False)
    f = float(np.asarray(modes.frequencies_hz)[k])
    title = f"Mode {k + 1}: {f:.4g} Hz\n{describe_mode(spacecraft, modes, k)}"
    _finish3d(ax, xyz, title)
    return ax.figure


def plot_mode_views(spacecraft: Spacecraft, modes: object, k: int) -> Figure:
    """Mode ``k`` (0-based) in three 2D views (side, top, end; `VIEWS`): undeformed beams in
    grey, deformed in orange, the largest displacement drawn at 10 % of the baseline.

    A 40 m by 1 m truss drawn in 3D to scale is a line; the 2D views use unequal axis scales so
    that the cross-section and the deformation are visible (read lengths off the axes, in m).
    """
    xyz = spacecraft.model.coordinates
    index = {int(n): i for i, n in enumerate(modes.node_ids)}
    rows = np.array([index[n] for n in spacecraft.model.node_ids])
    u = np.asarray(modes.shapes)[:, k].reshape(-1, 6)[rows, :3]
    peak = float(np.max(np.linalg.norm(u, axis=1)))
    scale = 0.1 * float(np.max(np.ptp(xyz, axis=0))) / peak if peak > 0 else 0.0
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=(3, 1))
    axes = [fig.add_subplot(grid[0, :]), fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])]
    for ax, (title, h, v) in zip(axes, VIEWS, strict=True):
        _draw2d(ax, spacecraft, xyz, h, v, "0.75", 0.5)
        _draw2d(ax, spacecraft, xyz + scale * u, h, v, "tab:orange", 0.8)
        ax.autoscale()
        ax.set_title(title, fontsize=10)
        ax.set_xlabel(f"{'xyz'[h]} (m)")
        ax.set_ylabel(f"{'xyz'[v]} (m)")
        ax.locator_params(nbins=6)
    f = float(np.asarray(modes.frequencies_hz)[k])
    fig.suptitle(
        f"Mode {k + 1}: {f:.4g} Hz, {describe_mode(spacecraft, modes, k)} "
        "(grey: undeformed; orange: deformed, exaggerated)"
    )
    return fig


def _draw2d(ax: Axes, spacecraft: Spacecraft, xyz: np.ndarray, h: int, v: int, color, width):
    model = spacecraft.model
    index = {n: i for i, n in enumerate(model.node_ids)}
    beams = [[xyz[index[b.n1]][[h, v]], xyz[index[b.n2]][[h, v]]] for b in model.beams]
    ax.add_collection(LineCollection(beams, colors=color, linewidths=width))
    shells = [xyz[[index[n] for n in s.nodes]][:, [h, v]] for s in model.shells]
    if shells:
        ax.add_collection(PolyCollection(shells, facecolors=color, edgecolors="none", alpha=0.4))


def _new_axes3d() -> Axes:
    return Figure(figsize=(10, 5)).add_subplot(projection="3d")


def _draw(ax, spacecraft: Spacecraft, xyz: np.ndarray, beam_c, shell_c, rigid: bool) -> None:
    model = spacecraft.model
    index = {n: i for i, n in enumerate(model.node_ids)}
    beams = np.array([[xyz[index[b.n1]], xyz[index[b.n2]]] for b in model.beams])
    if len(beams):
        ax.add_collection(Line3DCollection(beams, colors=beam_c, linewidths=0.6))
    shells = [xyz[[index[n] for n in s.nodes]] for s in model.shells]
    if shells:
        ax.add_collection(
            Poly3DCollection(shells, facecolors=shell_c, edgecolors="k", linewidths=0.1, alpha=0.6)
        )
    if rigid:
        links = [
            [xyz[index[r.independent]], xyz[index[d]]] for r in model.rigids for d in r.dependents
        ]
        if links:
            ax.add_collection(
                Line3DCollection(links, colors=_RIGID_COLOR, linewidths=0.8, linestyles="dashed")
            )


def _finish3d(ax, xyz: np.ndarray, title: str) -> None:
    lo, hi = xyz.min(axis=0), xyz.max(axis=0)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(np.maximum(hi - lo, 1e-3 * np.max(hi - lo)))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title)
