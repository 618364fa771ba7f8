"""The TPF SCI optical sensitivity matrix (Cmatrix, thesis 4.6, eqs. 4.38-4.55).

Rows (15): ``OPD12 OPD13 OPD14 DWTx12 DWTy12 DWTx13 DWTy13 DWTx14 DWTy14 DBSx12 DBSy12 DBSx13
DBSy13 DBSx14 DBSy14``; columns (54): the 6 DOF (x, y, z, rx, ry, rz) of each critical node in
`tpf_sci.design.layout.CRITICAL_NODES` order, named like ``combiner.x`` or ``primary1.ry``. Node
motions are in the inertial frame with the star fixed (light along -z); rotations are small
right-handed rotations about the global axes. Units: OPD m/m and m/rad, DWT rad/m and rad/rad, DBS
m/m and m/rad.

Per aperture k the sensitivities of every surface (models.optics) are summed into the columns of
the node it is attached to (eq. 4.38); then OPD1k = PL1 - PLk, DWT1k = WT1 - WTk, DBS1k = BS1 - BSk,
with WT and BS in the common image plane's axes e1 = +x, e2 = +y (WTx, WTy: right-handed rotations
of the exit beam about them).

Physical invariants (tested): a rigid translation of all nodes gives zero; a rigid rotation theta
about y gives OPD1k = (x_1 - x_k) theta, the geometric delay (the aperture at x moves by
dz = -theta x, lengthening its external path by theta x), and zero DWT and DBS with the default
(roof) layout and a uniform truss. Known first-order exceptions, all tested: the thesis's single
flat return fold (``return_fold="flat"``) gives DWTy1k = -2 M theta and DBSx1k = -2 (PS + M SI)
theta for k = 2, 3; the inertially fixed chief ray (``chief_ray="fixed"``) gives DBSy1k =
-(x_1 - x_k) theta / M for a rotation about z; a tapered truss gives DBS1k = -M dz_k theta
(`tpf_sci.optics.layout`); ``extra_fold_node="own"`` breaks rigid-body invariance altogether.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from models.dof import MOTION_LABELS
from models.optics import optical_sensitivities
from models.optics.sensitivity import METRICS
from tpf_sci.cache import write_npz_atomic
from tpf_sci.design.layout import CRITICAL_NODES
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.optics.layout import LayoutOptions, OpticalTrain, optical_trains
from tpf_sci.vocabulary import OUTPUTS

__all__ = ["COLUMN_NAMES", "Cmatrix", "aperture_sensitivities", "compute_cmatrix"]

COLUMN_NAMES = tuple(f"{node}.{dof}" for node in CRITICAL_NODES for dof in MOTION_LABELS)


@dataclass(frozen=True, eq=False)
class Cmatrix:
    """Optical sensitivity matrix with named rows and columns.

    Attributes
    ----------
    matrix : ndarray (15, 54)
        SI units (module docstring).
    rows : tuple of str
        `OUTPUTS`.
    columns : tuple of str
        `COLUMN_NAMES`.
    """

    matrix: np.ndarray
    rows: tuple[str, ...] = OUTPUTS
    columns: tuple[str, ...] = COLUMN_NAMES

    def __post_init__(self) -> None:
        m = np.asarray(self.matrix, dtype=float)
        if m.shape != (len(self.rows), len(self.columns)):
            raise DesignError(
                f"Cmatrix.matrix must have shape ({len(self.rows)}, {len(self.columns)}), "
                f"got {m.shape}"
            )
        if not np.all(np.isfinite(m)):
            raise DesignError("Cmatrix.matrix holds non-finite values")
        m.setflags(write=False)
        object.__setattr__(self, "matrix", m)
        object.__setattr__(self, "rows", tuple(self.rows))
        object.__setattr__(self, "columns", tuple(self.columns))

    def entry(self, row: str, column: str) -> float:
        """One coefficient by names, e.g. ``entry("OPD12", "primary1.x")``."""
        for name, names in ((row, self.rows), (column, self.columns)):
            if name not in names:
                raise KeyError(f"unknown Cmatrix name {name!r}")
        return float(self.matrix[self.rows.index(row), self.columns.index(column)])

    def save(self, path: str | os.PathLike) -> None:
        """Write to ``.npz`` atomically (temporary file in the same folder, then os.replace)."""
        arrays = {
            "matrix": self.matrix,
            "rows": np.array(self.rows),
            "columns": np.array(self.columns),
        }
        write_npz_atomic(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Cmatrix:
        """Read a file written by `save` (no pickle)."""
        try:
            with np.load(path, allow_pickle=False) as data:
                return cls(
                    data["matrix"],
                    tuple(str(r) for r in data["rows"]),
                    tuple(str(c) for c in data["columns"]),
                )
        except (OSError, KeyError, ValueError) as exc:
            raise DesignError(f"{path}: not a Cmatrix file: {exc}") from exc


def aperture_sensitivities(
    train: OpticalTrain, *, tilt: str = "lsq", method: str = "complex", step: float | None = None
) -> dict[str, np.ndarray]:
    """Node-summed sensitivities of one aperture (eq. 4.38): metric -> (54,) row."""
    sens = optical_sensitivities(
        train.surfaces, train.pivots, train.beam, tilt=tilt, method=method, step=step
    )
    out = {m: np.zeros(len(COLUMN_NAMES)) for m in METRICS}
    for j, node in enumerate(train.nodes):
        cols = slice(6 * CRITICAL_NODES.index(node), 6 * CRITICAL_NODES.index(node) + 6)
        for m in METRICS:
            out[m][cols] += sens[m][j]
    return out


def compute_cmatrix(
    design: DesignVector,
    constants: ConstantsVector,
    *,
    tilt: str = "lsq",
    chief_ray: str = "stop",
    return_fold: str = "roof",
    extra_fold_node: str = "physical",
    method: str = "complex",
    step: float | None = None,
    layout: LayoutOptions | None = None,
) -> Cmatrix:
    """Build the 15 x 54 Cmatrix for a design.

    Parameters
    ----------
    design, constants : DesignVector, ConstantsVector
    tilt : {"lsq", "chief"}
        Wavefront-tilt definition: least-squares plane fit of the exit pathlength over the beam
        (default) or the chief-ray direction.
    chief_ray : {"stop", "fixed"}
        Chief ray through the moving stop (primary) vertex (default; rigid translations give
        exactly zero) or fixed in inertial space (thesis chapter 4).
    return_fold, extra_fold_node : str
        Layout choices, see `tpf_sci.optics.layout` (defaults ``"roof"``, ``"physical"``).
    method, step
        Differentiation (`models.optics.optical_sensitivities`).
    layout : LayoutOptions, optional
        Full layout options; when given, it overrides ``chief_ray``, ``return_fold`` and
        ``extra_fold_node``.
    """
    opt = layout or LayoutOptions(
        return_fold=return_fold, extra_fold_node=extra_fold_node, chief_ray=chief_ray
    )
    trains = optical_trains(design, constants, opt)
    per = [aperture_sensitivities(t, tilt=tilt, method=method, step=step) for t in trains]
    rows = {}
    for k in (2, 3, 4):
        rows[f"OPD1{k}"] = per[0]["PL"] - per[k - 1]["PL"]
        for m in ("WTx", "WTy", "BSx", "BSy"):
            rows[f"D{m}1{k}"] = per[0][m] - per[k - 1][m]
    return Cmatrix(np.array([rows[r] for r in OUTPUTS]))
