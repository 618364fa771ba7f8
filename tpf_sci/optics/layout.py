"""Optical layout of the four TPF SCI apertures (thesis 4.1, Figs. 4-2, 4-3, 4-9).

Global frame (DESIGN.md): x along the baseline, z toward the star, origin at the truss centre.
Per aperture k at x_k (apertures 1..4 from -x to +x), with s = +1 for x_k < 0 (light turns toward
+x) and s = -1 otherwise:

1. ``primary{k}``: concave conic, vertex at the ``primary{k}`` critical point, axis +z.
2. ``secondary{k}``: convex conic ``ps_separation`` above, facing down; sends the collimated beam
   (magnification M = -f1/f2) down through the primary's central hole.
3. ``fold{k}``: flat at the primary vertex, turning -z into s*x. Beams run along the baseline at
   the height of their primary vertex.
4. Inner apertures only (k = 2, 3), at the opposite inner aperture x = -x_k, the return optic
   sending the beam back toward the centre (``return_fold``):
   ``"roof"`` (default): two flats ``roof{k}a``/``roof{k}b`` forming a 90 degree roof with its
   ridge along y, lifting the returning beam by ``roof_height``; ``"flat"``: one flat
   ``return{k}`` at normal incidence, as in the thesis.
5. ``combiner{k}``: flat at x = 0 turning the beam to +z.
6. ``image{k}``: the common image plane at x = y = 0, ``image_distance`` above the highest
   combiner fold of the outer apertures; local axes e1 = +x, e2 = +y, e3 = +z (propagation).

All nominal pathlengths are equal: after the fold, 20 m along the baseline (outer: |x_1|; inner:
2 |x_k| + |x_k| with the 1/3 spacing), then the roof lift h and the image leg (image_distance - h).
This holds when all primaries sit at one height. On a tapered truss the inner primaries sit dz
higher (their truss is taller), so their external and image legs are each dz shorter: the nominal
paths differ by 2 dz (no delay line is modelled; a static OPD does not enter the linear
sensitivities), and because the secondary-to-image distances differ by dz, a rigid rotation of
the spacecraft shears the inner beams by M dz theta relative to the outer ones.

Why the roof by default: a flat at normal incidence gives the inner trains one reflection more
than the outer ones, so their image is mirrored in the x-z plane. A rigid rotation of the whole
spacecraft about y (star fixed) tilts the input of every telescope by theta; the outer and inner
exit beams then tilt by +-M theta and DWTy12, DWTy13 and the matching DBSx are of order 2 M theta
(no choice of the common output direction removes it: with the single flat, the trains of apertures
2 and 4, which share the combiner orientation, always differ in sign). The roof (two reflections,
ridge along y) makes all four fold trains the same linear map on directions, so rigid rotations
give zero DWT and DBS, as an interferometer designer would require.

Critical-node mapping (Fig. 4-10): primary and fold -> ``primary{k}``; secondary ->
``secondary{k}``; combiner fold and image plane -> ``combiner``. The inner return optic sits
physically at the other inner aperture: ``extra_fold_node="physical"`` (default) maps it to
``primary{opposite}`` and moves it rigidly about that node; ``"own"`` maps it to ``primary{k}`` and
moves it about its own vertex, the thesis's reading (CODE-V perturbs each mirror about its vertex),
which does not keep rigid-body invariance.

Beams of different apertures share lines in space (e.g. at x = 0 and at the inner apertures). Each
train is traced on its own, so its first-order sensitivities depend only on its own surfaces; a
real layout would offset them by a few tens of cm in y, which changes only lever arms of rotations
(terms of order offset x angle that cancel in every rigid-body motion).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.optics import Beam, ConicMirror, FlatMirror, ImagePlane, Surface, frame_from_normal
from tpf_sci.design.layout import aperture_x, critical_points
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector

__all__ = ["LayoutOptions", "OpticalTrain", "optical_trains"]

_X, _Z = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class LayoutOptions:
    """Open modeling choices of the optical layout (module docstring).

    Attributes
    ----------
    return_fold : {"roof", "flat"}
        Inner-aperture return optic (default ``"roof"``: parity-matched trains).
    extra_fold_node : {"physical", "own"}
        Node of the inner return optic (default ``"physical"``: the opposite inner primary).
    roof_height : float
        Lift of the returning beam by the roof, m (0.3; must exceed the beam diameter, about
        primary_diameter / M = 0.2 m, and stay below ``image_distance``).
    fold_diameter : float or None
        Clear diameter of every flat, m; None (default) for twice the collimated beam diameter,
        2 primary_diameter / M (0.41 m nominal), so that design trades keep the beam on the flats.
    reference_height : float
        Height of the input reference plane (where OPL is zero) above the highest secondary, m (1).
    chief_ray : {"stop", "fixed"}
        Chief-ray definition passed to `models.optics.Beam` (default ``"stop"``).
    """

    return_fold: str = "roof"
    extra_fold_node: str = "physical"
    roof_height: float = 0.3
    fold_diameter: float | None = None
    reference_height: float = 1.0
    chief_ray: str = "stop"

    def __post_init__(self) -> None:
        if self.return_fold not in ("roof", "flat"):
            raise DesignError(f"return_fold must be 'roof' or 'flat', got {self.return_fold!r}")
        if self.extra_fold_node not in ("physical", "own"):
            raise DesignError(
                f"extra_fold_node must be 'physical' or 'own', got {self.extra_fold_node!r}"
            )
        if self.chief_ray not in ("stop", "fixed"):
            raise DesignError(f"chief_ray must be 'stop' or 'fixed', got {self.chief_ray!r}")
        for name in ("roof_height", "fold_diameter", "reference_height"):
            if name == "fold_diameter" and self.fold_diameter is None:
                continue
            if not getattr(self, name) > 0:
                raise DesignError(f"{name} must be > 0, got {getattr(self, name)}")


@dataclass(frozen=True, eq=False)
class OpticalTrain:
    """One aperture's surfaces in trace order, with their node mapping.

    Attributes
    ----------
    aperture : int
        1..4.
    surfaces : tuple of Surface
    nodes : tuple of str
        Critical node (`tpf_sci.design.layout.CRITICAL_NODES`) each surface is mapped to.
    pivots : tuple of ndarray
        Point each surface is moved about, m.
    beam : Beam
    """

    aperture: int
    surfaces: tuple[Surface, ...]
    nodes: tuple[str, ...]
    pivots: tuple[np.ndarray, ...]
    beam: Beam


def _flat(
    name: str, position: np.ndarray, d_in: np.ndarray, d_out: np.ndarray, radius: float
) -> FlatMirror:
    """A flat turning ``d_in`` into ``d_out`` (normal along d_out - d_in)."""
    normal = d_out - d_in
    hint = np.array([0.0, 1.0, 0.0]) if abs(normal[1]) < 0.5 else _X
    return FlatMirror(name, position, frame_from_normal(normal, np.cross(hint, normal)), radius)


def optical_trains(
    design: DesignVector, constants: ConstantsVector, options: LayoutOptions | None = None
) -> tuple[OpticalTrain, ...]:
    """The four aperture trains for a design (module docstring gives the geometry)."""
    opt = options or LayoutOptions()
    if opt.return_fold == "roof" and opt.roof_height >= constants.image_distance:
        raise DesignError(
            f"roof_height ({opt.roof_height}) must be below image_distance "
            f"({constants.image_distance})"
        )
    points = critical_points(design, constants)
    xs = aperture_x(constants)
    outer_z = max(points["primary1"][2], points["primary4"][2])
    z_image = outer_z + constants.image_distance
    z_ref = max(points[f"secondary{k}"][2] for k in range(1, 5)) + opt.reference_height
    beam = Beam(
        direction=(0.0, 0.0, -1.0),
        reference_point=(0.0, 0.0, z_ref),
        pupil_radius=design.primary_diameter / 2.0,
        stop=0,
        chief_ray=opt.chief_ray,
    )
    return tuple(_train(k, xs, points, design, opt, z_image, beam) for k in range(1, len(xs) + 1))


def _train(
    k: int,
    xs: np.ndarray,
    points: dict[str, np.ndarray],
    design: DesignVector,
    opt: LayoutOptions,
    z_image: float,
    beam: Beam,
) -> OpticalTrain:
    vertex = points[f"primary{k}"]
    s = 1.0 if xs[k - 1] < 0 else -1.0
    if opt.fold_diameter is None:
        r_fold = design.primary_diameter * abs(design.secondary_roc) / design.primary_roc
    else:
        r_fold = opt.fold_diameter / 2.0
    flip = np.diag([1.0, -1.0, -1.0])
    surfaces: list[Surface] = [
        ConicMirror(
            f"primary{k}",
            vertex,
            np.eye(3),
            design.primary_diameter / 2.0,
            roc=design.primary_roc,
            conic=design.primary_conic,
        ),
        ConicMirror(
            f"secondary{k}",
            points[f"secondary{k}"],
            flip,
            design.secondary_diameter / 2.0,
            roc=design.secondary_roc,
            conic=design.secondary_conic,
        ),
        _flat(f"fold{k}", vertex, -_Z, s * _X, r_fold),
    ]
    nodes = [f"primary{k}", f"secondary{k}", f"primary{k}"]
    pivots = [vertex, points[f"secondary{k}"], vertex]
    height = vertex[2]
    inner = k not in (1, len(xs))
    if inner:
        opposite = len(xs) + 1 - k
        where = np.array([xs[opposite - 1], 0.0, height])
        if opt.return_fold == "flat":
            extra = [_flat(f"return{k}", where, s * _X, -s * _X, r_fold)]
        else:
            lifted = where + opt.roof_height * _Z
            extra = [
                _flat(f"roof{k}a", where, s * _X, _Z, r_fold),
                _flat(f"roof{k}b", lifted, _Z, -s * _X, r_fold),
            ]
            height = lifted[2]
        surfaces += extra
        for surf in extra:
            if opt.extra_fold_node == "physical":
                nodes.append(f"primary{opposite}")
                pivots.append(points[f"primary{opposite}"])
            else:
                nodes.append(f"primary{k}")
                pivots.append(surf.position)
        s = -s
    combiner = points["combiner"]
    surfaces += [
        _flat(f"combiner{k}", np.array([0.0, 0.0, height]), s * _X, _Z, r_fold),
        ImagePlane(f"image{k}", np.array([0.0, 0.0, z_image]), np.eye(3)),
    ]
    nodes += ["combiner", "combiner"]
    pivots += [combiner, combiner]
    return OpticalTrain(k, tuple(surfaces), tuple(nodes), tuple(pivots), beam)
