"""Where things are: the geometric contract shared by the structure and the optics.

Frame (DESIGN.md): origin at the truss centre, x along the baseline, z toward the star (light
arrives travelling along -z), y completes a right-handed frame. The truss cross-section is centred
on the x axis at every frame station (z from -h/2 to +h/2, y from -w/2 to +w/2).

Critical points (thesis Fig. 4-10), named as in the 54 Cmatrix columns:
``combiner``, ``primary1..4``, ``secondary1..4``; plus ``rwa`` (disturbance input) and
``bus`` (attitude sensor). Apertures are numbered 1..4 from -x to +x.
"""

from __future__ import annotations

import numpy as np

from tpf_sci.design.vector import ConstantsVector, DesignVector

__all__ = [
    "CRITICAL_NODES",
    "aperture_x",
    "critical_points",
    "frame_x",
    "truss_half_height",
]

#: Order of the 9 critical nodes in the 54 optical-sensitivity columns (thesis eq. 4.55).
CRITICAL_NODES = (
    "combiner",
    "primary1",
    "secondary1",
    "primary2",
    "secondary2",
    "primary3",
    "secondary3",
    "primary4",
    "secondary4",
)


def aperture_x(constants: ConstantsVector) -> np.ndarray:
    """x of the aperture centres, m: equally spaced on the baseline (-20, -6.67, 6.67, 20)."""
    half = constants.baseline / 2.0
    return np.linspace(-half, half, constants.n_apertures)


def frame_x(design: DesignVector, constants: ConstantsVector) -> np.ndarray:
    """x of the ``n_bays + 1`` truss frame stations, m."""
    half = constants.baseline / 2.0
    return np.linspace(-half, half, design.n_bays + 1)


def truss_half_height(design: DesignVector, constants: ConstantsVector, x: float) -> float:
    """Half the truss height at station x (linear between frames), m."""
    return 0.5 * float(np.interp(x, frame_x(design, constants), design.frame_height))


def critical_points(design: DesignVector, constants: ConstantsVector) -> dict[str, np.ndarray]:
    """Global positions (m) of the critical points.

    Primary vertices sit ``constants.primary_standoff`` above the truss top at their aperture;
    secondary vertices ``design.ps_separation`` above the primary vertex. The centre body
    (thesis Fig. 3-4) stacks the RWA at the truss bottom, the bus at mid-height and the combiner
    at the truss top, on the centre frame (x = 0, y = 0).
    """
    h_centre = truss_half_height(design, constants, 0.0)
    points = {
        "rwa": np.array([0.0, 0.0, -h_centre]),
        "bus": np.array([0.0, 0.0, 0.0]),
        "combiner": np.array([0.0, 0.0, h_centre]),
    }
    for i, x in enumerate(aperture_x(constants), start=1):
        z_vertex = truss_half_height(design, constants, x) + constants.primary_standoff
        points[f"primary{i}"] = np.array([x, 0.0, z_vertex])
        points[f"secondary{i}"] = np.array([x, 0.0, z_vertex + design.ps_separation])
    return points
