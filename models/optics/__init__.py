"""Coordinate-free sequential ray tracer and linear optical sensitivities (thesis ch. 4).

Frames: every surface has a pose (vertex position, rotation whose columns are its local axes) in
one global frame; rays are points plus unit directions in that frame. Rigid-body perturbations are
6 DOF (x, y, z, rx, ry, rz) about a chosen pivot, small right-handed rotations about global axes.
"""

from models.optics.sensitivity import (
    Beam,
    Sensitivities,
    beam_metrics,
    bs_deriv,
    input_rays,
    optical_sensitivities,
    pl_deriv,
    wt_deriv,
)
from models.optics.surfaces import (
    ConicMirror,
    FlatMirror,
    ImagePlane,
    Surface,
    frame_from_normal,
    perturb,
    rotation_from_vector,
)
from models.optics.trace import (
    ApertureMissError,
    NoIntersectionError,
    OpticsError,
    Rays,
    SurfaceBehindError,
    TraceResult,
    trace,
)

__all__ = [
    "ApertureMissError",
    "Beam",
    "ConicMirror",
    "FlatMirror",
    "ImagePlane",
    "NoIntersectionError",
    "OpticsError",
    "Rays",
    "Sensitivities",
    "Surface",
    "SurfaceBehindError",
    "TraceResult",
    "beam_metrics",
    "bs_deriv",
    "frame_from_normal",
    "input_rays",
    "optical_sensitivities",
    "perturb",
    "pl_deriv",
    "rotation_from_vector",
    "trace",
    "wt_deriv",
]
