"""Geometry of the TPF SCI truss (thesis section 3.1, Tables 3.1-3.2, Fig. 3-3).

The truss is a row of ``n_bays`` box bays along x between the ``n_bays + 1`` frame stations of
`tpf_sci.design.layout.frame_x`. Each frame is a rectangle centred on the x axis, ``frame_width[j]``
in y and ``frame_height[j]`` in z, with corners numbered (looking along +x)::

    3 (-y,+z) ---- 2 (+y,+z)
    |                      |
    0 (-y,-z) ---- 1 (+y,-z)

Members (circular rods; "CBAR" in the thesis):

* longerons: corner c of frame j to corner c of frame j+1 (4 per bay, unique to the bay);
* side diagonals: one on each of the 4 side faces of every bay (unique to the bay);
* battens: the 4 frame edges (shared by the two bays of the frame);
* frame diagonal: corner 0 to corner 2 in every frame plane (shared).

That is the thesis's "8 unique + 5 shared elements per bay". The side-diagonal pattern of the
bays with x > 0 is the mirror image of that of the bays with x < 0 (so the truss is symmetric about
the central y-z plane, as the thesis's generator guarantees); the pattern within a half is the
named choice `DIAGONAL_PATTERNS`.

Member radius: a bay's longerons and side diagonals take ``element_radius`` of that bay; a frame's
battens and frame diagonal (shared) take the mean radius of the bays adjoining the frame (an end
frame takes its single bay's radius). Units: m.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from tpf_sci.design.layout import frame_x
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector

__all__ = ["DIAGONAL_PATTERNS", "MEMBER_KINDS", "TrussGeometry", "build_truss_geometry"]

#: Member kinds, in the order of `TrussGeometry.kind` codes.
MEMBER_KINDS = ("longeron", "side_diagonal", "batten", "frame_diagonal")

#: Side-diagonal pattern within the x < 0 half, as (corner at frame j, corner at frame j+1) per
#: side face (bottom, +y side, top, -y side). "parallel": diagonals on opposite faces are parallel
#: (no torsion-extension coupling of a bay); "helical": every face diagonal turns the same way
#: about +x (each bay couples torsion and extension; the two mirrored halves cancel globally).
DIAGONAL_PATTERNS: dict[str, tuple[tuple[int, int], ...]] = {
    "parallel": ((0, 1), (1, 2), (3, 2), (0, 3)),
    "helical": ((0, 1), (1, 2), (2, 3), (3, 0)),
}

_BATTENS = ((0, 1), (1, 2), (2, 3), (3, 0))
_FRAME_DIAGONAL = (0, 2)


@dataclass(frozen=True)
class TrussGeometry:
    """Nodes and members of the truss.

    Attributes
    ----------
    nodes : ndarray, shape (4 * (n_bays + 1), 3)
        Node coordinates, m; node ``4 * j + c`` is corner c of frame j.
    members : ndarray of int, shape (n_members, 2)
        Node indices (rows of `nodes`) of each member's two ends.
    kind : ndarray of int, shape (n_members,)
        Index into `MEMBER_KINDS`.
    radius : ndarray, shape (n_members,)
        Rod radius of each member, m.
    bay : ndarray of int, shape (n_members,)
        Bay index of a bay member; frame index of a frame member (battens, frame diagonal).
    """

    nodes: np.ndarray
    members: np.ndarray
    kind: np.ndarray
    radius: np.ndarray
    bay: np.ndarray

    @property
    def n_frames(self) -> int:
        """Number of frame stations."""
        return self.nodes.shape[0] // 4

    def node_index(self, frame: int, corner: int) -> int:
        """Row of `nodes` of corner ``corner`` (0-3) of frame ``frame``."""
        return 4 * frame + corner

    def lengths(self) -> np.ndarray:
        """Member lengths, m."""
        ends = self.nodes[self.members]
        return np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)

    def member_masses(self, density: float) -> np.ndarray:
        """Member masses (length x pi r^2 x density), kg."""
        return self.lengths() * np.pi * self.radius**2 * density


def build_truss_geometry(
    design: DesignVector,
    constants: ConstantsVector,
    diagonal_pattern: Literal["parallel", "helical"] = "parallel",
) -> TrussGeometry:
    """Generate the truss nodes and members for a design.

    Parameters
    ----------
    design, constants : DesignVector, ConstantsVector
        Use ``n_bays``, ``frame_width``, ``frame_height``, ``element_radius``, ``baseline``.
    diagonal_pattern : {"parallel", "helical"}
        Side-diagonal pattern of the x < 0 half (see `DIAGONAL_PATTERNS`); default "parallel".

    Returns
    -------
    TrussGeometry
    """
    if diagonal_pattern not in DIAGONAL_PATTERNS:
        raise DesignError(
            f"diagonal_pattern must be one of {sorted(DIAGONAL_PATTERNS)}, got {diagonal_pattern!r}"
        )
    nodes = _frame_nodes(design, constants)
    n_bays = design.n_bays
    members: list[tuple[int, int]] = []
    kind: list[int] = []
    radius: list[float] = []
    bay: list[int] = []

    def add(a: int, b: int, k: str, r: float, index: int) -> None:
        members.append((a, b))
        kind.append(MEMBER_KINDS.index(k))
        radius.append(r)
        bay.append(index)

    r_bay = design.element_radius
    for j in range(n_bays + 1):
        adjoining = [r_bay[i] for i in (j - 1, j) if 0 <= i < n_bays]
        r_frame = float(np.mean(adjoining))
        for a, b in _BATTENS:
            add(4 * j + a, 4 * j + b, "batten", r_frame, j)
        add(4 * j + _FRAME_DIAGONAL[0], 4 * j + _FRAME_DIAGONAL[1], "frame_diagonal", r_frame, j)
    for j in range(n_bays):
        for c in range(4):
            add(4 * j + c, 4 * (j + 1) + c, "longeron", r_bay[j], j)
        mirrored = j >= n_bays // 2
        for a, b in DIAGONAL_PATTERNS[diagonal_pattern]:
            start, end = (b, a) if mirrored else (a, b)
            add(4 * j + start, 4 * (j + 1) + end, "side_diagonal", r_bay[j], j)
    return TrussGeometry(
        nodes=nodes,
        members=np.array(members, dtype=int),
        kind=np.array(kind, dtype=int),
        radius=np.array(radius, dtype=float),
        bay=np.array(bay, dtype=int),
    )


def _frame_nodes(design: DesignVector, constants: ConstantsVector) -> np.ndarray:
    x = frame_x(design, constants)
    x = 0.5 * (x - x[::-1])  # exactly antisymmetric stations, so the mirror symmetry is exact
    half_w = 0.5 * np.asarray(design.frame_width)
    half_h = 0.5 * np.asarray(design.frame_height)
    signs = np.array([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)])
    nodes = np.empty((x.size, 4, 3))
    nodes[:, :, 0] = x[:, None]
    nodes[:, :, 1] = signs[None, :, 0] * half_w[:, None]
    nodes[:, :, 2] = signs[None, :, 1] * half_h[:, None]
    return nodes.reshape(-1, 3)
