"""Tailoring and tuning: point masses at candidate truss nodes that minimise a weighted RMS.

Reanalysis (reduced basis): the nominal mass-normalised modes ``Phi`` are the basis. A point
mass ``m_j`` (translations only, isotropic) at node ``j`` adds ``m_j G_j``, ``G_j = Phi_j^T Phi_j``
(``Phi_j`` the 3 translation rows of node j), to the reduced mass matrix ``I``; the reduced
stiffness stays ``Omega^2``. The small problem ``Omega^2 v = lambda (I + sum m_j G_j) v`` gives the
tuned modes ``Phi v``: exact for masses whose effect lies in the span of the retained modes, and
its error against a full FE re-solve is measured in the tests. Rigid-body modes keep zero
frequency (the null space of ``Omega^2`` does not move); modal damping ``zeta`` is kept per mode.

`TunedModalPlant` is that plant as a block whose parameters are the masses ``mass_<k>``; its
analytic response derivative (eigenvalue derivative ``d lambda_i = -lambda_i v_i^T G v_i``, the
modal expansion of the eigenvector derivative, and the derivative of the rigid-body projector)
makes `blocks.sensitivity.rms_gradient` exact on the fixed grid. That gradient never forms the
derivative per mass: `TunedModalPlant.contracted_response_derivative` contracts it with the
adjoint in modal coordinates (one product over the grid shared by all masses). `tune_masses`
minimises ``J(m) = sum_o w_o rms_o(m) / rms_o(0)`` subject to ``0 <= m_k`` and
``sum m_k <= total`` with SLSQP. Held fixed (documented choices): the frequency grid, the ACS
gains (the first flexible frequency barely moves) and the Cmatrix (optics do not depend on the
added masses).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize

from blocks import Block, BlockError
from blocks.performance import analyze
from blocks.sensitivity import rms_gradient
from blocks.spectra import check_frequencies
from models.structure.modal import modal_transfer, modal_transfer_derivative
from tpf_sci.model.integrated import select_variant
from tpf_sci.vocabulary import OUTPUTS

__all__ = [
    "TunedModalPlant",
    "TuningError",
    "TuningResult",
    "candidate_truss_nodes",
    "reanalysed_frequencies_hz",
    "tune_masses",
]

#: Relative gap below which two flexible eigenvalues count as repeated (derivative undefined).
REPEATED_TOL = 1e-9


class TuningError(ValueError):
    """Invalid tuning input (nodes, masses, weights, bounds); the message names it."""


class TunedModalPlant(Block):
    """A modal plant with point masses at candidate nodes, by reduced-basis reanalysis.

    Parameters
    ----------
    plant : Block
        The nominal modal plant (``models.structure.plant.ModalPlant``): its ``modes``
        (full-DOF shapes) and the modal protocol (``modal_terms``, ``natural_frequencies_hz``,
        ``damping_ratios``).
    nodes : sequence of int
        Candidate node ids; parameter ``mass_<k>`` is the mass at ``nodes[k]``, kg.
    masses : sequence of float, optional
        Initial masses (default 0).
    """

    def __init__(self, plant: Any, nodes: Sequence[int], masses: Sequence[float] | None = None):
        nodes = [int(n) for n in nodes]
        if not nodes or len(set(nodes)) != len(nodes):
            raise TuningError(f"candidate nodes must be distinct and non-empty, got {nodes}")
        masses = np.zeros(len(nodes)) if masses is None else np.asarray(masses, dtype=float)
        if masses.shape != (len(nodes),) or not np.all(np.isfinite(masses)) or np.any(masses < 0):
            raise TuningError(f"masses must be {len(nodes)} finite values >= 0, got {masses}")
        super().__init__(
            plant.name,
            plant.inputs,
            plant.outputs,
            {f"mass_{k}": float(m) for k, m in enumerate(masses)},
        )
        self.nominal = plant
        self.nodes = tuple(nodes)
        self.rows = [plant.modes.at(n)[:3] for n in nodes]
        self.G = [r.T @ r for r in self.rows]
        self.omega0 = 2 * np.pi * np.asarray(plant.natural_frequencies_hz, dtype=float)
        self.zeta = np.asarray(plant.damping_ratios, dtype=float)
        _, self.C0, self.B0 = plant.modal_terms(np.array([1.0]))
        self.rigid = self.omega0 == 0.0
        self._solve(masses)

    def _solve(self, masses: np.ndarray) -> None:
        n = self.rigid.size
        M = np.eye(n) + sum((m * G for m, G in zip(masses, self.G, strict=True)), np.zeros((n, n)))
        K = np.diag(self.omega0**2)
        R, F = np.flatnonzero(self.rigid), np.flatnonzero(~self.rigid)
        V = np.zeros((n, n))
        lam = np.zeros(n)
        # rigid subspace: span of the rigid coordinates, M-normalised
        e, U = scipy.linalg.eigh(M[np.ix_(R, R)])
        V[np.ix_(R, R)] = (U / np.sqrt(e)) @ U.T
        # flexible modes: M-orthogonal complement of the rigid subspace
        P = np.eye(n) - V[:, R] @ V[:, R].T @ M
        Kf, Mf = P.T @ K @ P, P.T @ M @ P
        basis = P[:, F]
        w, Z = scipy.linalg.eigh(basis.T @ Kf @ basis, basis.T @ Mf @ basis)
        V[:, F] = basis @ Z
        lam[F] = w
        self.M, self.V, self.lam = M, V, lam
        self._weights: np.ndarray | None = None
        self.omega = np.sqrt(np.maximum(lam, 0.0))
        self.C_modes = self.C0 @ V
        self.B_modes = V.T @ self.B0

    @property
    def masses(self) -> np.ndarray:
        """Masses at the candidate nodes, kg."""
        return np.array([self._parameters[f"mass_{k}"] for k in range(len(self.nodes))])

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Tuned modal frequencies, Hz (rigid-body modes exactly 0)."""
        return self.omega / (2 * np.pi)

    @property
    def damping_ratios(self) -> np.ndarray:
        """Modal damping ratios (those of the nominal modes, in order)."""
        return self.zeta

    @property
    def feedthrough(self) -> bool:
        return False

    def _rebuild(self, params: dict[str, float]) -> Block:
        masses = [params[f"mass_{k}"] for k in range(len(self.nodes))]
        return TunedModalPlant(self.nominal, self.nodes, masses)

    def _g(self, f: np.ndarray) -> np.ndarray:
        return modal_transfer(self.omega, self.zeta, f)

    def modal_terms(self, f_hz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(g, C_modes, B_modes)`` of the modal protocol (`blocks.performance`)."""
        return self._g(check_frequencies(f_hz)), self.C_modes, self.B_modes

    def _response(self, f: np.ndarray) -> np.ndarray:
        return np.einsum("ik,fk,kj->fij", self.C_modes, self._g(f), self.B_modes, optimize=True)

    def _mass_index(self, parameter: str) -> int:
        if parameter not in self._parameters:
            raise BlockError(f"block {self.name!r} has no parameter {parameter!r}")
        return int(parameter.split("_")[1])

    def _eigenvector_weights(self) -> np.ndarray:
        """``K`` ``(n, n_flex)`` with ``dV = V (W[:, F] * K)`` for ``W = V^T dM V``.

        Modal expansion of the eigenvector derivative (stiffness fixed, mass changed by
        ``dM``): ``lambda_k / (lambda_m - lambda_k)`` between flexible modes, ``-1/2`` on the
        diagonal (M-normalisation kept), ``-1`` from the rigid modes.
        """
        if self._weights is not None:
            return self._weights
        lam, F = self.lam, np.flatnonzero(~self.rigid)
        gap = lam[F][:, None] - lam[F][None, :]
        np.fill_diagonal(gap, 1.0)
        if np.any(np.abs(gap) < REPEATED_TOL * np.abs(lam[F][None, :])):
            raise TuningError("repeated flexible modes: the mass derivative is not defined")
        K = np.full((lam.size, F.size), -1.0)
        K[F] = lam[F][None, :] / gap
        K[F, np.arange(F.size)] = -0.5
        self._weights = K
        return K

    def response_derivative(self, f_hz: np.ndarray, parameter: str) -> np.ndarray:
        """Analytic derivative of the response with respect to ``mass_<k>``, per kg."""
        G = self.G[self._mass_index(parameter)]
        f = check_frequencies(f_hz)
        V, lam = self.V, self.lam
        R, F = np.flatnonzero(self.rigid), np.flatnonzero(~self.rigid)
        W = V.T @ G @ V
        dV = V @ (W[:, F] * self._eigenvector_weights())
        dlam = -lam[F] * np.diag(W)[F]
        C0, B0 = self.C0, self.B0
        g = self._g(f)
        gF = g[:, F]
        # zeta fixed, w_k = sqrt(lambda_k): d omega = d lambda / (2 omega)
        dg = modal_transfer_derivative(
            gF, self.omega[F], self.zeta[F], f, dlam, dlam / (2 * self.omega[F])
        )
        CV, VB = self.C_modes[:, F], self.B_modes[F]
        dH = (
            np.einsum("ik,fk,kj->fij", C0 @ dV, gF, VB, optimize=True)
            + np.einsum("ik,fk,kj->fij", CV, gF, dV.T @ B0, optimize=True)
            + np.einsum("ik,fk,kj->fij", CV, dg, VB, optimize=True)
        )
        if R.size:
            Minv = scipy.linalg.inv(self.M[np.ix_(R, R)])
            dP = -Minv @ G[np.ix_(R, R)] @ Minv
            rigid = C0[:, R] @ dP @ B0[R]
            dH += rigid[None] * (-1.0 / (2 * np.pi * f) ** 2)[:, None, None]
        return dH

    def contracted_response_derivative(
        self, f_hz: np.ndarray, parameters: Sequence[str], left: np.ndarray, right: np.ndarray
    ) -> np.ndarray:
        """``Re sum_f sum_pq left[f, i, p] dH_pq(f) right[f, q, i]`` for masses, without ``dH``.

        The eigenvector terms of ``dH`` (``C0 dV g V^T B0 + C0 V g dV^T B0``, ``dV = V coef``)
        contract to ``sum_mk coef_mk Z_mk`` with ``Z_mk = sum_pq (C_pm B_kq + B_mq C_pk) E_pqk``
        (``C``, ``B`` the real modal output and input matrices) and
        ``E_pqk = Re sum_f left_p right_q g_k``: one real matrix product over the grid of size
        ``(n_out n_in) x n_freq x n_modes`` per row ``i``, shared by every mass. A mass then
        costs ``O(3 n_modes^2)``: ``coef = W[:, F] * K`` with the rank-3
        ``W = (Phi_j V)^T (Phi_j V)``. The eigenvalue term needs ``sum_f a_k (dg_k / d lambda_k)
        b_k`` per mode (``a = left C``, ``b = B right``), the rigid-body projector term one
        ``(n_rigid, n_rigid)`` matrix per row. See `blocks.Block.contracted_response_derivative`.
        """
        idx = [self._mass_index(p) for p in parameters]
        f = check_frequencies(f_hz)
        R, F = np.flatnonzero(self.rigid), np.flatnonzero(~self.rigid)
        C, B = self.C_modes, self.B_modes
        CF, BF = C[:, F], B[F]
        gF = self._g(f)[:, F]
        w = 2 * np.pi * f
        dg_dlam = -(gF**2) * (1.0 + 1j * w[:, None] * self.zeta[F] / self.omega[F])
        g_stack = np.concatenate([gF.real, gF.imag])
        n_rows, n_out, n_in = left.shape[1], left.shape[2], right.shape[1]
        a = _real_product(left.reshape(-1, n_out), CF).reshape(f.size, n_rows, F.size)
        b = np.swapaxes(BF @ right, 1, 2)
        K = self._eigenvector_weights()
        P = np.stack([self.rows[j] @ self.V for j in idx])  # (n_par, 3, n)
        dlam = -self.lam[F] * np.sum(P[:, :, F] ** 2, axis=1)
        P = P.reshape(3 * len(idx), -1)
        out = np.empty((n_rows, len(idx)))
        for i in range(n_rows):
            x = (left[:, i, :, None] * right[:, None, :, i]).reshape(f.size, n_out * n_in)
            E = (np.concatenate([x.real, -x.imag]).T @ g_stack).reshape(n_out, n_in, F.size)
            Z = C.T @ np.einsum("pqk,kq->pk", E, BF) + B @ np.einsum("pqk,pk->qk", E, CF)
            eig = np.sum((P @ (K * Z)) * P[:, F], axis=1).reshape(len(idx), 3).sum(axis=1)
            h = np.sum(a[:, i] * dg_dlam * b[:, i], axis=0).real
            out[i] = eig + dlam @ h
        if R.size:
            out += self._contracted_rigid(idx, f, left, right)
        return out

    def _contracted_rigid(
        self, idx: Sequence[int], f: np.ndarray, left: np.ndarray, right: np.ndarray
    ) -> np.ndarray:
        """Rigid-body projector term of the contraction, ``(n_rows, n_par)``: the response
        ``-C0_R M_RR^-1 B0_R / w^2`` changes by ``dM_RR^-1 = -M_RR^-1 G_RR M_RR^-1``."""
        R = np.flatnonzero(self.rigid)
        lr = left @ self.C0[:, R]
        rr = np.swapaxes(self.B0[R] @ right, 1, 2)
        Zr = np.einsum("f,fim,fin->imn", -1.0 / (2 * np.pi * f) ** 2, lr, rr).real
        Minv = scipy.linalg.inv(self.M[np.ix_(R, R)])
        dP = np.stack([-Minv @ self.G[j][np.ix_(R, R)] @ Minv for j in idx])
        return np.einsum("jmn,imn->ij", dP, Zr)

    def _realization(self) -> tuple[np.ndarray, ...]:
        n = self.omega.size
        A = np.block(
            [
                [np.zeros((n, n)), np.eye(n)],
                [-np.diag(self.lam), -np.diag(2 * self.zeta * self.omega)],
            ]
        )
        B = np.vstack([np.zeros((n, self.n_inputs)), self.B_modes])
        C = np.hstack([self.C_modes, np.zeros((self.n_outputs, n))])
        return A, B, C, np.zeros((self.n_outputs, self.n_inputs))


def _real_product(X: np.ndarray, A: np.ndarray) -> np.ndarray:
    """``X @ A`` for complex ``X`` and real ``A`` in real arithmetic (half the work)."""
    return np.ascontiguousarray(X.real) @ A + 1j * (np.ascontiguousarray(X.imag) @ A)


def _check_start(x0: Sequence[float], n: int) -> np.ndarray:
    x = np.asarray(x0, dtype=float)
    if x.shape != (n,) or not np.all(np.isfinite(x)) or np.any(x < 0):
        raise TuningError(f"x0 must be {n} finite masses >= 0, got {x0!r}")
    return x


def reanalysed_frequencies_hz(plant: Any, nodes: Sequence[int], masses: Sequence[float]):
    """Modal frequencies (Hz) with point masses, by the reduced-basis reanalysis."""
    return TunedModalPlant(plant, nodes, masses).natural_frequencies_hz


def candidate_truss_nodes(model: Any, stations: Sequence[float] = (0.25, 0.5, 0.75, 1.0)):
    """Truss nodes at fractions of the half baseline, both sides (default: 4 stations x 2 x 4).

    A station ``s`` selects the frame nearest ``x = +- s * baseline / 2`` (its 4 corners).
    """
    sc = model.spacecraft
    ids = np.array(sc.node_groups["truss"])
    x = sc.model.coordinates[[sc.model.node_index(i) for i in ids], 0]
    half = model.constants.baseline / 2
    chosen: list[int] = []
    for s in stations:
        if not 0.0 <= s <= 1.0:
            raise TuningError(f"stations must lie in [0, 1], got {s}")
        for side in (1.0,) if s == 0 else (-1.0, 1.0):
            target = side * s * half
            frame_x = x[np.argmin(np.abs(x - target))]
            chosen += [int(i) for i in ids[np.isclose(x, frame_x, atol=1e-9)] if i not in chosen]
    return chosen


@dataclass(frozen=True)
class TuningResult:
    """Tuned masses and the improvement they give.

    Attributes
    ----------
    nodes : tuple of int
        Candidate nodes.
    masses : ndarray
        Tuned mass at each candidate node, kg.
    objective_nominal, objective_tuned : float
        Weighted objective ``sum w_o rms_o / rms_o(0)`` before and after.
    rms_nominal, rms_tuned : dict of str to float
        RMS per output, SI.
    frequencies_nominal_hz, frequencies_tuned_hz : ndarray
        Modal frequencies before and after.
    success : bool
    message : str
    n_evaluations : int
    """

    nodes: tuple[int, ...]
    masses: np.ndarray
    objective_nominal: float
    objective_tuned: float
    rms_nominal: dict[str, float]
    rms_tuned: dict[str, float]
    frequencies_nominal_hz: np.ndarray
    frequencies_tuned_hz: np.ndarray
    success: bool
    message: str
    n_evaluations: int

    @property
    def improvement(self) -> float:
        """Relative reduction of the objective (0.2 = 20% lower)."""
        return 1.0 - self.objective_tuned / self.objective_nominal

    def design(self) -> dict[int, float]:
        """The tuned design: node id -> mass, kg (masses above 1 g)."""
        return {n: float(m) for n, m in zip(self.nodes, self.masses, strict=True) if m > 1e-3}


def tune_masses(
    model: Any,
    nodes: Sequence[int],
    total_mass: float,
    *,
    variant: str = "CL_ISO_ACS_SN_OC",
    weights: Mapping[str, float] | None = None,
    max_iterations: int = 50,
    x0: Sequence[float] | None = None,
) -> TuningResult:
    """Masses at ``nodes`` (sum <= ``total_mass``) minimising the weighted RMS, by SLSQP.

    Parameters
    ----------
    model : TPFModel
        Nominal model (`tpf_sci.model.simulation.build_model`); its grid is held fixed.
    nodes : sequence of int
        Candidate node ids (e.g. `candidate_truss_nodes`).
    total_mass : float
        Upper bound of the sum of the tuning masses, kg.
    variant : str
        Model variant analysed.
    weights : mapping of output to float, optional
        ``w_o`` (>= 0); default 1 for the three OPD outputs, 0 for the others.
    max_iterations : int
        SLSQP iteration limit.
    x0 : sequence of float, optional
        Starting masses, kg (default 0: the nominal design). The best feasible point evaluated
        is returned, so the result is never worse than the start.
    """
    if not (isinstance(total_mass, int | float) and np.isfinite(total_mass) and total_mass > 0):
        raise TuningError(f"total_mass must be finite and > 0 kg, got {total_mass!r}")
    weights = dict(weights or {o: 1.0 for o in OUTPUTS if o.startswith("OPD")})
    for o, w in weights.items():
        if o not in OUTPUTS:
            raise TuningError(f"unknown output {o!r} in weights; outputs are {OUTPUTS}")
        if not (np.isfinite(w) and w >= 0):
            raise TuningError(f"weight of {o} must be finite and >= 0, got {w}")
    names = [o for o in OUTPUTS if weights.get(o, 0.0) > 0]
    if not names:
        raise TuningError("at least one weight must be > 0")
    tuned = TunedModalPlant(model.full.block("plant"), nodes)
    full = model.full.copy()
    full.replace(tuned)
    diagram = select_variant(full, variant)
    params = [f"plant.mass_{k}" for k in range(len(tuned.nodes))]
    base = analyze(diagram, model.grid, modal=False)
    rms0 = dict(zip(base.output_names, map(float, base.rms), strict=True))
    w = np.array([weights[o] / rms0[o] for o in names])
    count = [0]
    best = {"J": math.inf, "m": np.zeros(len(tuned.nodes))}

    def diagram_at(m: np.ndarray):
        d = diagram.copy()
        d.replace(tuned.with_parameters(**{f"mass_{k}": float(v) for k, v in enumerate(m)}))
        return d

    def objective(m: np.ndarray) -> tuple[float, np.ndarray]:
        count[0] += 1
        m = np.maximum(m, 0.0)
        g = rms_gradient(diagram_at(m), params, model.grid, outputs=names)
        J = float(w @ g.rms)
        if J < best["J"] and m.sum() <= total_mass * (1 + 1e-12):
            best.update(J=J, m=m.copy())
        return J, w @ g.d_rms

    res = scipy.optimize.minimize(
        objective,
        np.zeros(len(tuned.nodes)) if x0 is None else _check_start(x0, len(tuned.nodes)),
        jac=True,
        method="SLSQP",
        bounds=[(0.0, total_mass)] * len(tuned.nodes),
        constraints=[
            {
                "type": "ineq",
                "fun": lambda m: total_mass - m.sum(),
                "jac": lambda m: -np.ones_like(m),
            }
        ],
        options={"maxiter": max_iterations},
    )
    masses = best["m"]
    final = diagram_at(masses)
    perf = analyze(final, model.grid, modal=False)
    rms1 = dict(zip(perf.output_names, map(float, perf.rms), strict=True))
    return TuningResult(
        nodes=tuned.nodes,
        masses=masses,
        objective_nominal=float(sum(weights[o] for o in names)),
        objective_tuned=float(sum(w[i] * rms1[o] for i, o in enumerate(names))),
        rms_nominal=rms0,
        rms_tuned=rms1,
        frequencies_nominal_hz=np.asarray(tuned.nominal.natural_frequencies_hz),
        frequencies_tuned_hz=final.block("plant").natural_frequencies_hz,
        success=bool(res.success),
        message=str(res.message),
        n_evaluations=count[0],
    )
