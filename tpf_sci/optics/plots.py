"""Ray-trace plot of the four TPF SCI apertures (thesis Fig. 4-9), side view in the x-z plane."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from models.optics import ConicMirror, ImagePlane, Rays, Surface, trace
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.optics.layout import LayoutOptions, OpticalTrain, optical_trains

__all__ = ["plot_ray_trace"]

_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def plot_ray_trace(
    design: DesignVector,
    constants: ConstantsVector,
    options: LayoutOptions | None = None,
    *,
    n_rays: int = 5,
    zoom_aperture: int | None = 1,
) -> Figure:
    """Trace a fan of rays (in the x-z plane) through every aperture and draw it.

    Parameters
    ----------
    design, constants : DesignVector, ConstantsVector
    options : LayoutOptions, optional
    n_rays : int
        Rays across the primary diameter (at 90% of its radius at the edges).
    zoom_aperture : int or None
        Also draw a close-up of this aperture's telescope (thesis Fig. 4-2); None for one panel.

    Returns
    -------
    matplotlib.figure.Figure
        Axes in metres, global frame (x along the baseline, z toward the star).
    """
    trains = optical_trains(design, constants, options)
    panels = 1 if zoom_aperture is None else 2
    fig = Figure(figsize=(12, 4.5 * panels))
    axes = [fig.add_subplot(panels, 1, i + 1) for i in range(panels)]
    for train, colour in zip(trains, _COLOURS, strict=True):
        for ax in axes:
            _draw_train(ax, train, colour, n_rays)
    axes[0].set_title("TPF SCI ray trace, all four apertures (x-z side view)")
    if zoom_aperture is not None:
        t = trains[zoom_aperture - 1]
        x0 = t.surfaces[0].position[0]
        z0 = t.surfaces[0].position[2]
        axes[1].set_xlim(x0 - 3.0, x0 + 3.0)
        axes[1].set_ylim(z0 - 0.5, t.surfaces[1].position[2] + 0.5)
        axes[1].set_title(f"Aperture {zoom_aperture}: primary, secondary and fold")
    for ax in axes:
        ax.set_xlabel("x (m)")
        ax.set_ylabel("z (m)")
    # the full view is 45 m long and 5 m high: a true-scale aspect would flatten it
    if zoom_aperture is not None:
        axes[1].set_aspect("equal", adjustable="box")
    axes[0].legend(loc="upper right", fontsize="small")
    fig.tight_layout()
    return fig


def _draw_train(ax: Axes, train: OpticalTrain, colour: str, n_rays: int) -> None:
    r = 0.9 * train.beam.pupil_radius
    offsets = np.zeros((n_rays, 3))
    offsets[:, 0] = np.linspace(-r, r, n_rays)
    stop = train.surfaces[train.beam.stop].position
    d = train.beam.direction
    origin = stop - ((stop - train.beam.reference_point) @ d) * d
    rays = Rays(origin + offsets, np.tile(d, (n_rays, 1)))
    result = trace(train.surfaces, rays)
    path = np.concatenate([rays.points[None], result.points], axis=0)
    for i in range(n_rays):
        ax.plot(
            path[:, i, 0],
            path[:, i, 2],
            color=colour,
            lw=0.6,
            label=f"aperture {train.aperture}" if i == 0 else None,
        )
    for surf in train.surfaces:
        xz = _profile(surf)
        ax.plot(xz[:, 0], xz[:, 1], color="k", lw=1.2)


def _profile(surf: Surface) -> np.ndarray:
    """Cross-section of a surface in the plane through its vertex spanned by x and z."""
    half = surf.aperture_radius if np.isfinite(surf.aperture_radius) else 0.3
    u = np.linspace(-half, half, 41)
    local_x = surf.rotation[:, 0]
    # use the local axis lying closest to the x-z plane for the section
    axis = 0 if abs(local_x[1]) < 0.5 else 1
    sag = np.zeros_like(u)
    if isinstance(surf, ConicMirror):
        c, k1 = surf.curvature, 1.0 + surf.conic
        sag = c * u**2 / (1.0 + np.sqrt(1.0 - k1 * c**2 * u**2))
    local = np.zeros((len(u), 3))
    local[:, axis] = u
    local[:, 2] = sag
    pts = local @ np.asarray(surf.rotation).T + surf.position
    if isinstance(surf, ImagePlane):
        pts = pts[[0, -1]]
    return pts[:, [0, 2]]
