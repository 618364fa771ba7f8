"""The explorer's core, evaluated from the modal plant's terms: the integrated model without the
optical control and the sensor noise (disturbance ``rwa``, summing junction ``acs_sum``,
isolator ``iso``, plant, Cmatrix, attitude control ``acs``), its closed-loop stability, and the
split of an output's variance over the critical nodes and axes.

Per frequency, with ``P_c`` (15 x 6) and ``P_t`` (3 x 6) the plant's responses from its six
RWA-node inputs to the Cmatrix outputs and to the bus rotations the ACS reads, ``K`` (3 x 3)
the attitude controller, ``[D | E]`` the summing junction (disturbance, torque), ``h`` the
isolator's scalar filter (1 when it is bypassed, ``K = 0`` without the ACS) and ``S`` the
disturbance PSD (6 x 6), the isolator's output is ``v = W d`` and::

    W = h (I - h E K P_t)^-1 D,    S_c = diag(P_c W S W^H P_c^H)

the auto-PSD of the Cmatrix outputs, as `blocks.performance.analyze` composes it. ``P_c`` and
``P_t`` are ``sum_k r_k g_k(f)``: real residues ``r_k`` (the Cmatrix-folded output rows of mode
``k`` times its input row, fixed per structure) and the modal terms
``g_k = 1 / (w_k^2 - w^2 + 2 i zeta w_k w)``, summed a chunk of frequencies at a time with the
modes far from the chunk by their series (`models.structure.modal_sum.modal_sum`, exact to
rounding). Only they depend on the modal damping and the structure; the isolator changes ``h``
only.

Stability: the loop closes through the isolator, the plant and the ACS, all stable by
themselves except for the plant's rigid-body modes (poles at 0). The closed loop's poles in the
right half-plane are the zeros there of the return difference ``F(s) = det(I - h K P_t E)``
(3 x 3), counted by the Nyquist criterion along the imaginary axis indented to the right of
``s = 0`` (`unstable_poles`): ``Z = m / 2 - (arg F(j inf) - arg F(j 0+)) / pi`` with ``m`` the
order of the pole of ``F`` at 0 (read from the slope of ``|F|`` at the lowest frequency),
``arg F(j 0+)`` the phase of ``c (j w)^-m`` (``c`` real) and ``F(j inf) = 1``. The phase is
followed on the analysis grid, extended three decades below it, and refined by bisection where
it turns by more than `MAX_PHASE_STEP` between points. Tested against the eigenvalues of the
assembled closed loop (`blocks.stability`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from blocks.diagram import Diagram
from blocks.performance import analyze, diag_quadratic, trapezoid_weights
from blocks.spectra import FunctionSpectrum, Spectrum
from blocks.stability import UnstableError
from models.structure.modal_sum import modal_sum
from tpf_sci.design.vector import DesignError
from tpf_sci.model.integrated import OUTPUTS, components_of, select_variant

__all__ = [
    "CORE_BLOCKS",
    "CORE_DRIVERS",
    "EVALUATORS",
    "MAX_PHASE_STEP",
    "CoreParts",
    "LoopForm",
    "core_parts",
    "group_rows",
    "solve_3x3",
    "unchecked_psd",
    "unstable_poles",
    "variant_psd",
    "variant_rms",
    "wiring_problem",
]

#: How a study point's RMS is computed: from the plant's modal terms (`variant_psd`), or by the
#: engine (`blocks.performance.analyze`, any diagram).
EVALUATORS = ("core", "engine")
#: Largest phase turn of the return difference between neighbouring points, rad.
MAX_PHASE_STEP = np.pi / 4
#: Bisection rounds of the phase refinement, and extra points below the grid.
REFINE_ROUNDS, LOW_DECADES, LOW_POINTS = 12, 3.0, 60


@dataclass(frozen=True)
class CoreParts:
    """The core's open-loop parts on one grid for one structure (module notes).

    Attributes
    ----------
    f_hz : (nf,) grid, Hz
    omega, zeta : (n_modes,) the plant's natural frequencies (rad/s) and damping ratios
    B : (n_modes, 6) the plant's input mode shapes (``Phi_in^T``)
    Ct : (3, n_modes) the bus-rotation rows the ACS reads
    Pc : (nf, 15, 6) plant to Cmatrix outputs, m or rad per N or N m
    Pt : (nf, 3, 6) plant to the ACS's angles, rad per N or N m
    K : (nf, 3, 3) or None, the ACS's response (None: no ACS in the core)
    D, E : (6, 6), (6, 3) the summing junction's disturbance and torque columns
    S : (nf, 6, 6) the disturbance PSD, one-sided per Hz
    acs : the ACS block (for the stability check's refinement), or None
    """

    f_hz: np.ndarray
    omega: np.ndarray
    zeta: np.ndarray
    B: np.ndarray
    Ct: np.ndarray
    Pc: np.ndarray
    Pt: np.ndarray
    K: np.ndarray | None
    D: np.ndarray
    E: np.ndarray
    S: np.ndarray
    acs: object

    def transfer(self, h: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """``W`` ``(nf, 6, 6)``, the isolator's output per unit disturbance, and the return
        difference ``F = det(I - h K P_t E)`` ``(nf,)`` (``h`` None: the isolator bypassed;
        without the ACS ``W = h D``, ``F = 1``). The loop is closed on the three torques:
        ``W = h (D + h E X)``, ``(I - h K P_t E) X = K P_t D``."""
        hh = np.ones(self.f_hz.size) if h is None else h
        if self.K is None:
            return hh[:, None, None] * self.D[None], np.ones(self.f_hz.size, dtype=complex)
        KP = self.K @ self.Pt
        A = -hh[:, None, None] * (KP @ self.E)
        A[:, [0, 1, 2], [0, 1, 2]] += 1.0
        X, F = solve_3x3(A, KP @ self.D)
        W = hh[:, None, None] * (self.D[None] + hh[:, None, None] * (self.E[None] @ X))
        return W, F

    def output_psd(self, W: np.ndarray) -> np.ndarray:
        """``S_c`` ``(nf, 15)`` for the transfer ``W`` (`transfer`)."""
        return diag_quadratic(self.Pc @ W, self.S)

    def return_difference_at(self, f_hz: np.ndarray, iso) -> np.ndarray:
        """``F`` at any frequencies (the modal sum evaluated there), ``iso`` None: bypassed."""
        R = (self.Ct[:, None, :] * self.B.T[None]).reshape(-1, self.omega.size)
        Pt = modal_sum(self.omega, self.zeta, R, f_hz).reshape(f_hz.size, 3, 6)
        h = np.ones(f_hz.size) if iso is None else iso.scalar_response(f_hz)
        L = h[:, None, None] * (self.acs.response(f_hz) @ (Pt @ self.E))
        return np.linalg.det(np.eye(3)[None] - L)


def solve_3x3(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``X = A^-1 B`` and ``det A`` for a stack of 3 x 3 matrices ``A`` ``(n, 3, 3)`` and
    right-hand sides ``B`` ``(n, 3, k)``, by the adjugate (cofactors): a few vectorised products
    instead of one LAPACK call per matrix (6 ms against 13 ms by `numpy.linalg.solve` and `det`
    for 10^4 matrices and k = 6, one thread; the attitude loop's ``I - h K P_t E`` is well
    conditioned wherever the closed loop is stable, and a singular one gives an infinite or NaN
    ``X`` with ``det A = 0``)."""
    a = [[A[:, i, j] for j in range(3)] for i in range(3)]
    adj = np.empty_like(A)
    for i in range(3):
        for j in range(3):
            r0, r1 = [r for r in range(3) if r != j]
            c0, c1 = [c for c in range(3) if c != i]
            sign = 1.0 if (i + j) % 2 == 0 else -1.0
            adj[:, i, j] = sign * (a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0])
    det = a[0][0] * adj[:, 0, 0] + a[0][1] * adj[:, 1, 0] + a[0][2] * adj[:, 2, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        return (adj @ B) / det[:, None, None], det


#: Largest condition number of the loop's eigenvector matrices for the `LoopForm`.
LOOP_FORM_MAX_COND = 1e6


@dataclass(frozen=True)
class LoopForm:
    """The core's PSD as a quadratic form in the isolator's loop factors (the scalar-filter
    form of `blocks.sweep`): with ``N = K P_t E = V diag(lambda) V^-1`` (3 x 3) per frequency
    and ``e_i = h / (1 - h lambda_i)``::

        W = h (D + (E V) diag(e) b),   b = V^-1 K P_t D,   P_c W = h (A + a diag(e) b),

    ``A = P_c D``, ``a = P_c E V``, so each output's PSD is ``|h|^2 (alpha + 2 Re sum_i e_i
    beta_i + Re sum_ij e_i conj(e_j) gamma_ij)``, coefficients formed once per structure and
    grid; a new isolator then costs a few products of size ``nf * 15 * 9``.

    Attributes
    ----------
    lam : (nf, 3) eigenvalues of ``N``
    alpha : (nf, 15) ``Re diag(A S A^H)``
    beta : (nf, 15, 3) ``a_oi (b_i S A_o^H)``
    gamma : (nf, 15, 6) ``a_oi conj(a_oj) (b_i S b_j^H)`` on the pairs ``i <= j`` (`PAIRS`),
        off-diagonal pairs doubled
    EV, b : (nf, 6, 3), (nf, 3, 6) for `transfer`
    D : (6, 6)
    """

    lam: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    EV: np.ndarray
    b: np.ndarray
    D: np.ndarray

    @classmethod
    def of(cls, parts: CoreParts) -> LoopForm | None:
        """The form of ``parts`` (with the ACS), or None when ``V`` is ill-conditioned."""
        KP = parts.K @ parts.Pt
        lam, V = np.linalg.eig(KP @ parts.E)
        if not np.all(np.isfinite(lam)):
            return None
        V_inv = np.linalg.inv(V)
        cond = np.abs(V).sum(axis=1).max(axis=1) * np.abs(V_inv).sum(axis=1).max(axis=1)
        if cond.max() > LOOP_FORM_MAX_COND:  # 1-norm condition numbers
            return None
        b = V_inv @ (KP @ parts.D)
        A = parts.Pc @ parts.D
        a = parts.Pc @ (parts.E @ V)
        bS = b @ parts.S
        beta = a * np.swapaxes(bS @ np.conj(np.swapaxes(A, 1, 2)), 1, 2)
        G = bS @ np.conj(np.swapaxes(b, 1, 2))
        i, j = PAIRS
        weight = G[:, i, j] * np.where(i == j, 1.0, 2.0)
        gamma = a[:, :, i] * np.conj(a[:, :, j]) * weight[:, None]
        return cls(lam, diag_quadratic(A, parts.S), beta, gamma, parts.E @ V, b, parts.D)

    def factors(self, h: np.ndarray) -> np.ndarray:
        """``e`` ``(nf, 3)`` for the isolator's response ``h``."""
        return h[:, None] / (1.0 - h[:, None] * self.lam)

    def output_psd(self, h: np.ndarray, e: np.ndarray) -> np.ndarray:
        """``S_c`` ``(nf, 15)``."""
        i, j = PAIRS
        cross = np.einsum("foi,fi->fo", self.beta, e).real
        quad = np.einsum("fop,fp->fo", self.gamma, e[:, i] * np.conj(e[:, j])).real
        return np.abs(h)[:, None] ** 2 * (self.alpha + 2 * cross + quad)

    def return_difference(self, h: np.ndarray) -> np.ndarray:
        """``F = det(I - h N) = prod_i (1 - h lambda_i)`` ``(nf,)``."""
        return np.prod(1.0 - h[:, None] * self.lam, axis=1)

    def transfer(self, h: np.ndarray, e: np.ndarray) -> np.ndarray:
        """``W`` ``(nf, 6, 6)`` (`CoreParts.transfer`)."""
        return h[:, None, None] * (self.D[None] + (self.EV * e[:, None, :]) @ self.b)


#: Index pairs ``i <= j`` of the three loop factors.
PAIRS = np.triu_indices(3)


#: The blocks of the integrated diagram the core composes (no added source or filter).
CORE_BLOCKS = ("rwa", "acs_sum", "iso", "plant", "cmatrix", "acs", "sn", "sn_sum", "oc")
#: Which blocks drive each input of the core's junctions (the integrated model's wiring).
CORE_DRIVERS = {
    "plant": ("iso",) * 6,
    "iso": ("acs_sum",) * 6,
    "acs_sum": ("rwa",) * 6 + ("acs",) * 3,
    "sn_sum": ("cmatrix",) * 15 + ("sn",) * 15,
    "oc": ("sn_sum",) * 15,
}


def wiring_problem(full: Diagram) -> str | None:
    """Why the core cannot evaluate the integrated diagram ``full`` (None: it can): blocks
    other than `CORE_BLOCKS` (an added source or filter), or junctions wired otherwise than
    `CORE_DRIVERS` (e.g. the ACS torques joining after the isolator)."""
    names = {b.name for b in full.blocks}
    if names != set(CORE_BLOCKS):
        return (
            f"blocks other than the integrated model's: {sorted(names - set(CORE_BLOCKS))}, "
            f"missing {sorted(set(CORE_BLOCKS) - names)}"
        )
    for block, expected in CORE_DRIVERS.items():
        got = tuple(d[0] if d else None for d in full.input_drivers(block))
        if got != expected:
            return f"{block!r} must be driven by {list(expected)}, got {list(got)}"
    return None


def variant_rms(
    full: Diagram,
    grid,
    variant: str,
    *,
    evaluator: str = "core",
    check_stability: bool = False,
) -> np.ndarray:
    """RMS of a variant's 15 outputs on ``grid`` (a `blocks.freqgrid.FrequencyGrid`), SI, in
    `tpf_sci.model.integrated.OUTPUTS` order: by the core (`variant_psd`) where it applies
    (``evaluator="core"`` and no `wiring_problem`), else by the engine
    (`blocks.performance.analyze` of the variant). ``check_stability``: an unstable closed loop
    raises `blocks.stability.UnstableError`, from the core's Nyquist count, or from the
    engine's eigenvalues where that count is undecided or the engine evaluates.
    """
    if evaluator not in EVALUATORS:
        raise DesignError(f"evaluator must be one of {EVALUATORS}, got {evaluator!r}")
    if evaluator == "core" and wiring_problem(full) is None:
        psd, unstable = variant_psd(full, grid.f_hz, variant, stability=check_stability)
        if unstable:
            raise UnstableError(
                f"{variant}: unstable closed loop, RMS is undefined; {unstable} pole(s) in the "
                "right half-plane (Nyquist count of the attitude loop)"
            )
        if unstable is not None or not check_stability:
            return np.sqrt(trapezoid_weights(grid.f_hz) @ psd)
    perf = analyze(
        select_variant(full, variant), grid, modal=False, check_stability=check_stability
    )
    if tuple(perf.output_names) != tuple(OUTPUTS):
        raise DesignError(f"variant {variant} outputs {perf.output_names}, not {OUTPUTS}")
    return np.asarray(perf.rms, float)


def _drivers(diagram: Diagram, block: str, source: str) -> np.ndarray:
    """Output indices of ``source`` driving each input of ``block`` (an error otherwise)."""
    drivers = diagram.input_drivers(block)
    if any(d is None or d[0] != source for d in drivers):
        raise DesignError(
            f"integrated-model core: {block!r} must be driven by {source!r} only, got {drivers}"
        )
    return np.array([d[1] for d in drivers])


def core_parts(full: Diagram, f_hz: np.ndarray, disturbance: np.ndarray, acs: bool) -> CoreParts:
    """The `CoreParts` of the integrated diagram ``full`` (every block enabled) on ``f_hz``.

    Parameters
    ----------
    full : Diagram
        The integrated diagram at the explorer's values (`tpf_sci.model.integrated`).
    f_hz : (nf,) grid, Hz
    disturbance : (nf, 6, 6) the PSD of ``rwa`` on ``f_hz``
    acs : bool
        Whether the core closes the attitude loop.

    Raises
    ------
    DesignError
        A diagram the core cannot evaluate (`wiring_problem`).
    """
    problem = wiring_problem(full)
    if problem is not None:
        raise DesignError(f"integrated-model core: {problem}")
    plant, total = full.block("plant"), full.block("acs_sum")
    if list(_drivers(full, "plant", "iso")) != list(range(6)):
        raise DesignError("integrated-model core: the plant's inputs must be iso's outputs 0-5")
    if list(_drivers(full, "iso", "acs_sum")) != list(range(6)):
        raise DesignError("integrated-model core: iso's inputs must be acs_sum's outputs 0-5")
    C = np.asarray(plant.phi_out)
    Cc = np.asarray(full.block("cmatrix").matrix) @ C[_drivers(full, "cmatrix", "plant")]
    Ct = C[_drivers(full, "acs", "plant")]
    B = np.asarray(plant.phi_in).T
    rows = np.vstack([Cc, Ct])
    R = (rows[:, None, :] * B.T[None]).reshape(-1, B.shape[0])
    omega, zeta = np.asarray(plant.omega, float), np.asarray(plant.zeta, float)
    P = modal_sum(omega, zeta, R, f_hz).reshape(f_hz.size, rows.shape[0], 6)
    M = np.asarray(total.matrix, float)
    acs_block = full.block("acs")
    return CoreParts(
        f_hz,
        omega,
        zeta,
        B,
        Ct,
        P[:, : Cc.shape[0]],
        P[:, Cc.shape[0] :],
        acs_block.response(f_hz) if acs else None,
        M[:, :6],
        M[:, 6:],
        disturbance,
        acs_block if acs else None,
    )


def unchecked_psd(spectrum: Spectrum, f_hz: np.ndarray) -> np.ndarray:
    """A spectrum's PSD on ``f_hz``; a library `FunctionSpectrum` is evaluated without its
    positive-semidefinite check of every matrix (the integrated model's spectra are checked
    where they are built: the wheel PSDs inside, the sensor noise is diagonal and >= 0)."""
    return spectrum.func(f_hz) if isinstance(spectrum, FunctionSpectrum) else spectrum(f_hz)


def variant_psd(
    full: Diagram, f_hz: np.ndarray, variant: str, *, stability: bool = False
) -> tuple[np.ndarray, int | None]:
    """Auto-PSD ``(nf, 15)`` of a Table 7.3 variant's Cmatrix outputs on ``f_hz``, one-sided
    per Hz, SI units squared: the core (`core_parts`, with the ACS when the variant has it)
    through the isolator when it has it, plus the sensor noise, times the optical control's
    ``|h|^2`` (as `tpf_sci.studies.explore.Explorer` composes it; `blocks.performance.analyze`
    of the variant on the same grid to rounding); and, with ``stability``, the closed loop's
    right-half-plane poles (`unstable_poles`: 0 without a loop, None when undecided; None
    without ``stability``). An unstable loop gives numbers, as ``analyze(...,
    check_stability=False)``.

    Parameters
    ----------
    full : Diagram
        The integrated diagram, every block enabled (`tpf_sci.model.integrated`).
    f_hz : (nf,) grid, Hz
    variant : a Table 7.3 name
    stability : count the closed loop's unstable poles

    Raises
    ------
    DesignError
        An unknown variant, or a diagram wired otherwise than the integrated model's core.
    """
    enabled = components_of(variant)
    disturbance = unchecked_psd(full.block("rwa").spectrum, f_hz)
    parts = core_parts(full, f_hz, disturbance, "acs" in enabled)
    iso = full.block("iso") if "iso" in enabled else None
    W, F = parts.transfer(None if iso is None else iso.scalar_response(f_hz))
    psd = parts.output_psd(W)
    if "sn" in enabled:
        psd = psd + full.block("sn").spectrum.auto_psd(f_hz)
    if "oc" in enabled:
        psd = psd * (np.abs(full.block("oc").scalar_response(f_hz)) ** 2)[:, None]
    return psd, unstable_poles(parts, iso, F) if stability else None


def group_rows(
    full: Diagram, output: int, keys: Sequence[str]
) -> tuple[list[tuple[str, str]], np.ndarray]:
    """Cmatrix row ``output`` split over the critical nodes and the axes of its inputs: the
    groups ``(by, name)`` (``by`` in ``keys``: ``"node"``, ``"axis"``) and their residues
    ``(n_groups * 6, n_modes)`` (each group's folded output row times the plant's input rows),
    in the order of the groups."""
    plant, cmatrix = full.block("plant"), full.block("cmatrix")
    C = np.asarray(plant.phi_out)[_drivers(full, "cmatrix", "plant")]
    row = np.asarray(cmatrix.matrix)[output]
    part = {"node": 1, "axis": 2}
    groups, folded = [], []
    for by in keys:
        names = [n.split(":")[part[by]] for n in cmatrix.input_names]
        for name in dict.fromkeys(names):
            sel = np.array([n == name for n in names])
            groups.append((by, name))
            folded.append(row[sel] @ C[sel])
    rows = np.array(folded)
    B = np.asarray(plant.phi_in).T
    return groups, (rows[:, None, :] * B.T[None]).reshape(-1, B.shape[0])


def unstable_poles(parts: CoreParts, iso, F_grid: np.ndarray) -> int | None:
    """Closed-loop poles of the core in the open right half-plane (module notes).

    Parameters
    ----------
    parts : CoreParts
    iso : ChannelFilter or None
        The isolator block (None: bypassed).
    F_grid : (nf,) complex
        The return difference on ``parts.f_hz`` (`CoreParts.transfer`, `LoopForm`).

    Returns
    -------
    int or None
        The count (0 without the ACS), or None when it cannot be resolved: the return
        difference vanishes or overflows, its phase stays unresolved after `REFINE_ROUNDS`
        bisections, or its pole order at 0 or its limit 1 is not clear at the grid's ends.
    """
    if parts.K is None:
        return 0
    f = parts.f_hz
    low = np.geomspace(f[0] * 10.0**-LOW_DECADES, f[0], LOW_POINTS, endpoint=False)
    freqs = np.concatenate([low, f])
    F = np.concatenate([parts.return_difference_at(low, iso), F_grid])
    for rounds in range(REFINE_ROUNDS + 1):
        if not np.all(np.isfinite(F)) or not np.all(F != 0):
            return None  # a closed-loop pole on the axis (or overflow): no count
        step = np.abs(np.angle(F[1:] / F[:-1]))
        coarse = np.flatnonzero(step > MAX_PHASE_STEP)
        if not coarse.size:
            break
        if rounds == REFINE_ROUNDS:
            return None
        mid = np.sqrt(freqs[coarse] * freqs[coarse + 1])
        freqs = np.insert(freqs, coarse + 1, mid)
        F = np.insert(F, coarse + 1, parts.return_difference_at(mid, iso))
    slope = np.log(np.abs(F[1] / F[0])) / np.log(freqs[1] / freqs[0])
    m = round(-slope)
    if abs(slope + m) > 0.1 or abs(F[-1] - 1) > 0.1:
        return None
    phase = np.concatenate([[np.angle(F[0])], np.angle(F[1:] / F[:-1])]).cumsum()
    start = -m * np.pi / 2 + np.pi * np.round((phase[0] + m * np.pi / 2) / np.pi)
    end = 2 * np.pi * np.round(phase[-1] / (2 * np.pi))
    return round(float(m / 2 - (end - start) / np.pi))
