"""A modal model between named input and output DOF, from NASTRAN modes (or any ``Modes``).

With mass-normalised shapes, forces F at the input DOF and displacements y at the outputs,
``q'' + 2 zeta w q' + w^2 q = Phi_in^T F`` and ``y = Phi_out q`` (models.structure.modal). A DOF
is named ``(grid, dof)`` with dof an index 0..5, a NASTRAN component string (``"2"``, ``"123"``)
or a NASTRAN name ``T1 T2 T3 R1 R2 R3``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from models.structure.eigen import Modes
from models.structure.modal import dof_labels, expand_points, mode_rows
from models.structure.nastran.errors import NastranError
from models.structure.nastran.f06 import read_f06

__all__ = ["NASTRAN_DOF_NAMES", "ModalModel", "modal_model", "read_f06_modal_model"]

NASTRAN_DOF_NAMES = ("T1", "T2", "T3", "R1", "R2", "R3")

Point = tuple[int, int | str]


def _point(point: Point) -> tuple[int, int | str]:
    try:
        nid, dof = point
    except (TypeError, ValueError):
        raise NastranError(f"a DOF must be (grid, dof), got {point!r}") from None
    if isinstance(dof, str) and dof.upper() in NASTRAN_DOF_NAMES:
        return int(nid), NASTRAN_DOF_NAMES.index(dof.upper())
    return int(nid), dof


@dataclass(frozen=True)
class ModalModel:
    """Modes restricted to named inputs and outputs.

    Attributes
    ----------
    modes : Modes
        The full mass-normalised modes.
    inputs, outputs : tuple of (grid, dof 0..5)
        Expanded DOF, in order.
    input_labels, output_labels : tuple of str
        ``"<grid>.<x|y|z|rx|ry|rz>"``.
    phi_in, phi_out : ndarray (n_in, n_modes), (n_out, n_modes)
        Mode-shape rows at the inputs and outputs.
    """

    modes: Modes
    inputs: tuple[tuple[int, int], ...]
    outputs: tuple[tuple[int, int], ...]
    input_labels: tuple[str, ...]
    output_labels: tuple[str, ...]
    phi_in: np.ndarray
    phi_out: np.ndarray

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies, Hz."""
        return self.modes.frequencies_hz

    def static_compliance(self, n_modes: int | None = None) -> np.ndarray:
        """Truncated modal flexibility sum_k phi_out_k phi_in_k^T / w_k^2, (n_out, n_in).

        Over the flexible modes among the first ``n_modes`` (default all); rigid-body modes
        are excluded. It is a lower bound of the static compliance on the diagonal (each mode
        adds a non-negative term) and equals it only with every mode of the model.
        """
        n = self.modes.n_modes if n_modes is None else n_modes
        k = slice(self.modes.n_rigid, n)
        w2 = self.modes.omega[k] ** 2
        return (self.phi_out[:, k] / w2) @ self.phi_in[:, k].T


def modal_model(modes: Modes, inputs: Sequence[Point], outputs: Sequence[Point]) -> ModalModel:
    """The modal model of ``modes`` between the named ``inputs`` and ``outputs``."""
    ins = [_point(p) for p in inputs]
    outs = [_point(p) for p in outputs]
    if not ins or not outs:
        raise NastranError("name at least one input and one output DOF")
    return ModalModel(
        modes,
        tuple(expand_points(ins)),
        tuple(expand_points(outs)),
        dof_labels(ins),
        dof_labels(outs),
        mode_rows(modes, ins),
        mode_rows(modes, outs),
    )


def read_f06_modal_model(
    path: str | Path,
    inputs: Sequence[Point],
    outputs: Sequence[Point],
    n_rigid: int | None = None,
) -> ModalModel:
    """Read a normal-modes .f06 and build the modal model between the named DOF."""
    return modal_model(read_f06(path).modes(n_rigid), inputs, outputs)
