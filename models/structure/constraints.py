"""Constraint elimination: u_full = T u_reduced for rigid links (RBE2) and SPCs.

A dependent node d of a rigid element follows its independent node i as a rigid body,
``u_d = u_i + theta_i x (x_d - x_i)`` and ``theta_d = theta_i``. Chains (the independent node of
one rigid element dependent in another) are resolved to the root independent node, which gives
the same rigid-body map. The reduced DOF are, in full-vector order, every DOF of the
non-dependent nodes that is not fixed by an SPC; fixed DOF are zero.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from models.structure.errors import FEError
from models.structure.model import FEModel

__all__ = ["constraint_transform", "rigid_body_modes", "skew"]


def skew(d: np.ndarray) -> np.ndarray:
    """Cross-product matrices: skew(d) @ w == cross(d, w); d (..., 3) -> (..., 3, 3)."""
    d = np.asarray(d, dtype=float)
    S = np.zeros((*d.shape[:-1], 3, 3))
    S[..., 0, 1], S[..., 0, 2] = -d[..., 2], d[..., 1]
    S[..., 1, 0], S[..., 1, 2] = d[..., 2], -d[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -d[..., 1], d[..., 0]
    return S


def rigid_body_modes(coordinates: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
    """Full-DOF rigid-body motions (6 n, 6): unit x, y, z translations, rotations about reference.

    Column 3 + k is the small rotation about the global axis k through ``reference`` (default the
    origin): u = theta x (x_node - reference), theta_node = theta.
    """
    x = np.asarray(coordinates, dtype=float)
    ref = np.zeros(3) if reference is None else np.asarray(reference, dtype=float)
    n = x.shape[0]
    R = np.zeros((n, 6, 6))
    R[:, :3, :3] = np.eye(3)
    R[:, 3:, 3:] = np.eye(3)
    R[:, :3, 3:] = -skew(x - ref)
    return R.reshape(6 * n, 6)


def _roots(model: FEModel) -> dict[int, int]:
    """Dependent node id -> root independent node id (FEError on a cycle)."""
    parent = model.dependent_of()
    roots = {}
    for d in parent:
        seen, node = [d], parent[d]
        while node in parent:
            if node in seen:
                raise FEError(f"rigid elements form a closed loop through nodes {seen}")
            seen.append(node)
            node = parent[node]
        roots[d] = node
    return roots


def constraint_transform(model: FEModel) -> tuple[sp.csr_matrix, np.ndarray]:
    """Sparse T (6 n_nodes, n_reduced) and the full-vector indices of the reduced DOF."""
    roots = _roots(model)
    n = len(model.node_ids)
    for nid, dofs in model.spcs.items():
        if nid in roots:
            raise FEError(
                f"SPC on DOF {sorted(d + 1 for d in dofs)} of node {nid}, which is dependent in a "
                "rigid element; constrain its independent node instead"
            )
    free = np.ones(6 * n, dtype=bool)
    for nid, dofs in model.spcs.items():
        free[6 * model.node_index(nid) + np.array(sorted(dofs))] = False
    for d in roots:
        free[6 * model.node_index(d) : 6 * model.node_index(d) + 6] = False
    retained = np.flatnonzero(free)
    column = np.full(6 * n, -1)
    column[retained] = np.arange(retained.size)
    rows, cols, vals = [retained], [np.arange(retained.size)], [np.ones(retained.size)]
    xyz = model.coordinates
    for d, r in roots.items():
        i_d, i_r = model.node_index(d), model.node_index(r)
        block = np.eye(6)
        block[:3, 3:] = -skew(xyz[i_d] - xyz[i_r])
        rr, cc = np.nonzero(block)
        keep = column[6 * i_r + cc] >= 0
        rows.append(6 * i_d + rr[keep])
        cols.append(column[6 * i_r + cc[keep]])
        vals.append(block[rr[keep], cc[keep]])
    T = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(6 * n, retained.size),
    ).tocsr()
    return T, retained
