"""Normal modes below a cutoff frequency by shift-invert Lanczos (or dense, for small models).

The constrained problem ``T^T K T q = w^2 T^T M T q`` is solved by shift-invert Lanczos with
spectrum slicing and Sturm counts (``solver="sparse"``, see ``_lanczos``): ``K - s M`` is
factorised with a symmetric ordering and diagonal pivots (``scipy.sparse.linalg.splu``,
``MMD_AT_PLUS_A``), so the number of negative pivots is the number of eigenvalues below ``s``.
Windows of about ``WINDOW_MODES`` eigenvalues go up the spectrum from a slightly negative shift
(``SIGMA_DEFAULT``: never 0, which is singular for a free structure), one Lanczos run (fully
reorthogonalised, seeded start: bit-identical modes run to run) at one factorised shift per
window; each window ends in a gap of its spectrum where the Sturm count must equal the number
of modes found, so no mode below ``f_max_hz`` is missed. ``solver="arpack"`` is the former
solver (``scipy.sparse.linalg.eigsh``, kept as a cross-check); small models use dense LAPACK.
Modes are mass-normalised; shapes are returned in the full DOF (dependent RBE2 DOF recovered,
constrained DOF zero).

Rigid-body modes: eigenvalues are rounded to near zero of either sign; frequencies use the
sign-preserving square root ``sign(l) sqrt(|l|)``. A mode with ``|f| < rigid_tol_hz`` counts as
rigid and its frequency is set to exactly 0; the count must equal ``n_rigid``.

Eigenvalue accuracy: after shift-invert the modes are the Rayleigh-Ritz pairs of the problem
projected on the vectors found (``sigma + 1/mu`` loses digits far from the shift): Rayleigh
quotient eigenvalues and shapes M-orthonormal to rounding (2e-7 across windows without it).
On the TPF model (558 modes to 278 Hz) the Lanczos and ARPACK frequencies agree to 2e-8 (the
rounding of ``v^T K v`` at the first flexible modes, about 1e-9 above 10 Hz). Dense models with
a well-conditioned M (cond <= ``MASS_COND_MAX``) use LAPACK's ``K v = l M v`` directly.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from models.structure.assembly import assemble, reduce
from models.structure.errors import FEError
from models.structure.model import FEModel

__all__ = ["RIGID_TOL_HZ", "SIGMA_DEFAULT", "DegenerateSpectrumError", "Modes", "solve_modes"]

#: Seed of the Lanczos start vector: the same model gives bit-identical modes run to run.
START_SEED = 0

#: Shift of the shift-invert solve, rad^2/s^2: -(2 pi 0.1 Hz)^2.
SIGMA_DEFAULT = -((2 * np.pi * 0.1) ** 2)
#: Modes with |f| below this are rigid-body modes, Hz.
RIGID_TOL_HZ = 1e-2
#: Eigenvalues per spectrum-slicing window of the Lanczos solver (``solver="sparse"``).
WINDOW_MODES = 60
#: Most eigenpairs asked of one ARPACK run (``solver="arpack"``; larger counts are slower than
#: moving the shift: the TPF model, 558 modes in one run, took 156 s).
ARPACK_WINDOW_MODES = 150
#: A Ritz pair has converged when its residual estimate is below this fraction of |theta|.
LANCZOS_TOL = 1e-12
#: Lanczos steps between convergence checks.
CHECK_STEPS = 10
#: Largest Lanczos basis of one window, in windows (the TPF model needs about 4).
CAPACITY_WINDOWS = 8
#: Position of the next shift above a window's upper end, in windows (at the last density).
SHIFT_FRACTION = 0.5
#: Times a window's shift is moved back towards its lower end before giving up.
RETREATS = 3
#: Relative size of a new Lanczos vector below which the Krylov space is invariant.
_BREAKDOWN = 1e-10
#: Largest condition number of M for which the dense solver uses ``K v = l M v`` directly
#: (else the shift-invert form, whose Rayleigh quotients do not depend on it).
MASS_COND_MAX = 1e8
#: Mass (diagonal of M) relative to the largest below which a failed solve names the DOF as
#: near-massless.
NEGLIGIBLE_MASS = 1e-12
#: Rounding scale of the stiffness (`_stiffness_scale_hz`), in rigid-body thresholds, above which
#: a failed solve is blamed on it (nominal TPF model: 2.2; a truss modulus of 1e20 Pa: 48, and
#: two of the six rigid-body modes lost).
ROUNDING_LIMIT = 10.0
#: Reduced size up to which the dense solver is used by ``solver="auto"``.
DENSE_MAX_DOF = 600


class DegenerateSpectrumError(FEError):
    """A spectrum that the band or double precision cannot hold; raised at once, before or
    instead of a long or misleading solve.

    Attributes
    ----------
    kind : str
        ``"band"``: the cutoff lies among the rigid-body modes; ``"collapsed"``: more modes near
        zero than rigid-body modes (stiffness near zero for the mass, or a mechanism);
        ``"stiffness_scale"``: the rounding of the stiffness lies above the cutoff (stiffness
        many orders too large for the mass); ``"mass_range"``: masses spread beyond what the
        solver resolves.
    numbers : dict of str to float
        The quantities behind the message (frequencies in Hz, counts, ratios), for a caller to
        restate in its own terms.
    """

    def __init__(self, message: str, kind: str, **numbers: float) -> None:
        super().__init__(message)
        self.kind = kind
        self.numbers = numbers


@dataclass(frozen=True)
class Modes:
    """Normal modes of an FEModel.

    Attributes
    ----------
    frequencies_hz : ndarray (n_modes,)
        Natural frequencies, Hz, ascending; the first ``n_rigid`` are exactly 0.
    omega : ndarray (n_modes,)
        Circular frequencies 2 pi f, rad/s.
    shapes : ndarray (6 n_nodes, n_modes)
        Mass-normalised mode shapes (phi^T M phi = I) over the full DOF vector.
    node_ids : tuple of int
        Node order of the full DOF vector (DOF d of node index i at row 6 i + d).
    n_rigid : int
        Number of rigid-body modes (the leading columns).
    """

    frequencies_hz: np.ndarray
    omega: np.ndarray
    shapes: np.ndarray
    node_ids: tuple[int, ...]
    n_rigid: int
    _rows: dict[int, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("frequencies_hz", "omega", "shapes"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "_rows", {nid: 6 * i for i, nid in enumerate(self.node_ids)})

    @property
    def n_modes(self) -> int:
        """Number of modes."""
        return self.frequencies_hz.size

    def row(self, nid: int, dof: int) -> int:
        """Row of DOF ``dof`` (0..5) of node ``nid`` in ``shapes``."""
        if nid not in self._rows:
            raise FEError(f"node {nid!r} is not in these modes")
        if dof not in range(6):
            raise FEError(f"DOF must be 0..5, got {dof!r}")
        return self._rows[nid] + dof

    def at(self, nid: int) -> np.ndarray:
        """Mode shape rows (x, y, z, rx, ry, rz) of node ``nid``, shape (6, n_modes)."""
        r = self.row(nid, 0)
        return self.shapes[r : r + 6]


@dataclass(frozen=True)
class _Factor:
    """Factorisation of ``K - shift M`` and its count of negative pivots (eigenvalues below)."""

    shift: float
    lu: spla.SuperLU
    count: int


def _zero_dof_check(model: FEModel, Kr, Mr, retained: np.ndarray) -> None:
    empty = (np.abs(Kr.diagonal()) == 0) & (np.abs(Mr.diagonal()) == 0)
    if np.any(empty):
        full = retained[np.flatnonzero(empty)[0]]
        nid = model.node_ids[full // 6]
        raise FEError(
            f"DOF {full % 6 + 1} of node {nid} has neither stiffness nor mass "
            "(mechanism / unconnected node): constrain it or connect it"
        )


def _well_conditioned(Md: np.ndarray) -> bool:
    """Whether M is positive definite with condition number at most ``MASS_COND_MAX``.

    LAPACK's ``K v = l M v`` reduces by the Cholesky factor of M, which spreads the rounding of
    its smallest eigenvalues (near-massless DOF, e.g. a near-zero density with consistent mass)
    over every eigenvalue: with cond(M) = 1e16 the first mode of a cantilever comes out
    negative.
    """
    mu = np.linalg.eigvalsh(Md)
    return bool(mu[0] > 0 and mu[-1] <= MASS_COND_MAX * mu[0])


def _dense(Kr, Mr, sigma: float, lam_max: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """All eigenpairs with eigenvalue <= lam_max by LAPACK.

    With a well-conditioned M (see ``_well_conditioned``), ``K v = l M v`` directly (accurate
    at every frequency). Otherwise (massless or near-massless DOF) ``M v = mu (K - sigma M) v``
    and ``l = sigma + 1/mu``, whose relative error grows as eps l / |sigma|, so the caller
    replaces it by the Rayleigh quotient.
    Returns the eigenpairs and whether the eigenvalues are final.
    """
    Kd, Md = Kr.toarray(), Mr.toarray()
    if _well_conditioned(Md):
        lam, v = sla.eigh(Kd, Md)
        keep = lam <= lam_max
        return lam[keep], v[:, keep], True
    try:
        mu, v = sla.eigh(Md, Kd - sigma * Md)
    except np.linalg.LinAlgError as exc:
        raise FEError(
            "K - sigma M is singular: a mechanism without mass (mechanism / unconnected part)"
        ) from exc
    keep = np.flatnonzero(mu > 1.0 / (lam_max - sigma))[::-1]
    return sigma + 1.0 / mu[keep], v[:, keep], False


def _next_k(k: int, lam_k: float, lam_max: float) -> int:
    """Modes to ask for next: the count extrapolated linearly in frequency (+25%), between 1.5k
    and 4k (mode counts of beam structures grow about as f^0.5 to f^1)."""
    ratio = np.sqrt(lam_max / lam_k) if lam_k > 0 else np.inf
    return int(np.clip(np.ceil(1.25 * k * ratio), np.ceil(1.5 * k), 4 * k))


def _nearest(Kr, Mr, shift: float, k: int, factors: dict) -> tuple[np.ndarray, np.ndarray]:
    """The k eigenpairs nearest ``shift`` (ascending); K - shift M is factorised once per shift
    (kept in ``factors``)."""
    n = Kr.shape[0]
    if shift not in factors:
        try:
            factors.clear()
            factors[shift] = spla.splu((Kr - shift * Mr).tocsc())
        except RuntimeError as exc:
            raise FEError(
                f"K - ({shift:.6g}) M is singular: a mechanism without mass "
                "(mechanism / unconnected part)"
            ) from exc
    lu = factors[shift]
    opinv = spla.LinearOperator((n, n), matvec=lu.solve, dtype=float)
    # a seeded random start (ARPACK's default is unseeded): reproducible solves, and no
    # symmetry class left out as a structured start vector such as all ones could
    v0 = np.random.default_rng(START_SEED).standard_normal(n)
    lam, v = spla.eigsh(Kr, k=k, M=Mr, sigma=shift, which="LM", OPinv=opinv, v0=v0)
    order = np.argsort(lam)
    return lam[order], v[:, order]


def _boundary(lam: np.ndarray, shift: float, low: float) -> float:
    """Upper end (> low) of the range a window of eigenvalues nearest ``shift`` resolves.

    Every eigenvalue closer to the shift than the farthest one found was found. If the farthest
    lies below the shift, the window resolves up to just under ``shift + distance`` (nothing
    lies between its top eigenvalue and there). Otherwise the top eigenvalue may have an unfound
    twin at the same distance, so the boundary is put in the widest relative gap of the window's
    top quarter above ``low``, where two windows classify eigenvalues the same way.
    """
    reach = max(shift - lam[0], lam[-1] - shift)
    if lam[-1] - shift < reach:
        return shift + reach * (1 - 1e-6)
    above = np.concatenate([[low], lam[lam > low]]) if np.isfinite(low) else lam
    top = above[min(3 * lam.size // 4, above.size - 2) :]
    gaps = np.diff(top) / np.maximum(np.abs(top[1:]), np.finfo(float).tiny)
    i = int(np.argmax(gaps))
    return 0.5 * (top[i] + top[i + 1])


def _arpack(
    Kr, Mr, sigma: float, lam_max: float, k0: int, window: int
) -> tuple[np.ndarray, np.ndarray]:
    """All eigenpairs up to lam_max by shift-invert Lanczos.

    From the shift ``sigma``, k grows until the highest eigenvalue found exceeds lam_max or k
    reaches ``window``. Beyond that, windows of ``window`` eigenpairs around shifts placed up the
    spectrum (spectrum slicing) continue: each window must reach below the previous boundary
    (else its shift is moved back) and contributes the eigenvalues between the previous
    boundary and its own (see ``_boundary``).
    """
    n = Kr.shape[0]
    k = min(k0, window, n - 1)
    factors: dict = {}
    while True:
        lam, v = _nearest(Kr, Mr, sigma, k, factors)
        if lam[-1] > lam_max or k == n - 1:
            keep = lam <= lam_max
            return lam[keep], v[:, keep]
        if k >= min(window, n - 1):
            break
        k = min(n - 1, window, _next_k(k, lam[-1], lam_max))
    values, vectors, low, shift = [], [], -np.inf, sigma
    while True:
        cut = _boundary(lam, shift, low)
        keep = (lam > low) & (lam <= min(cut, lam_max))
        values.append(lam[keep])
        vectors.append(v[:, keep])
        if cut >= lam_max:
            return np.concatenate(values), np.hstack(vectors)
        low = cut
        upper = lam[lam.size // 2 :]
        density = (upper.size - 1) / max(upper[-1] - upper[0], 1e-12 * abs(upper[-1]))
        shift = cut + 0.35 * k / density
        while True:
            lam, v = _nearest(Kr, Mr, shift, k, factors)
            if lam[0] <= low:
                break
            shift = low + 0.5 * (shift - low)


def _factor(Kr, Mr, shift: float) -> _Factor:
    """Factorise ``K - shift M`` with a symmetric ordering and diagonal pivots (``P A P^T = L U``,
    ``U = D L^T``), so the count of negative pivots is the number of eigenvalues below ``shift``
    (Sylvester's law of inertia)."""
    try:
        lu = spla.splu(
            (Kr - shift * Mr).tocsc(),
            permc_spec="MMD_AT_PLUS_A",
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
    except RuntimeError as exc:
        raise FEError(
            f"K - ({shift:.6g}) M is singular: a mechanism without mass "
            "(mechanism / unconnected part)"
        ) from exc
    if not np.array_equal(lu.perm_r, lu.perm_c):
        raise FEError(f"K - ({shift:.6g}) M has a zero pivot: its inertia is unknown")
    return _Factor(shift, lu, int(np.count_nonzero(lu.U.diagonal() < 0)))


class _Lanczos:
    """Shift-invert Lanczos at one factorised shift ``s``: an M-orthonormal basis of the Krylov
    space of ``(K - s M)^-1 M``, fully reorthogonalised (classical Gram-Schmidt twice), grown on
    demand up to ``capacity`` vectors. Ritz values ``theta`` give eigenvalues ``s + 1/theta``."""

    def __init__(self, Mr, factor: _Factor, capacity: int) -> None:
        n = Mr.shape[0]
        self.M, self.factor, self.capacity = Mr, factor, min(capacity, n)
        self.V = np.zeros((n, self.capacity + 1), order="F")
        self.alpha = np.zeros(self.capacity)
        self.beta = np.zeros(self.capacity)
        self.j = 0
        self.exhausted = False
        # a seeded start (reproducible), through the operator so massless DOF carry none of it
        self._rng = np.random.default_rng(START_SEED)
        self._Mq = self._new_vector(0)

    @property
    def full(self) -> bool:
        """Whether the basis has reached its capacity."""
        return self.j == self.capacity

    def _orthogonalise(
        self, w: np.ndarray, k: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """w minus its M-projection on the first k basis vectors (twice), M w, the coefficients
        and the M-norm of w before."""
        V, Mw = self.V[:, :k], self.M @ w
        size = np.sqrt(max(w @ Mw, 0.0))
        h = np.zeros(k)
        for _ in range(2):
            c = V.T @ Mw
            w = w - V @ c
            Mw = self.M @ w
            h += c
        return w, Mw, h, size

    def _new_vector(self, k: int) -> np.ndarray:
        """Store a random M-unit vector orthogonal to the first k basis vectors as vector k;
        returns M times it."""
        w = self.factor.lu.solve(self.M @ self._rng.standard_normal(self.M.shape[0]))
        w, Mw, _, size = self._orthogonalise(w, k)
        norm = np.sqrt(max(w @ Mw, 0.0))
        if norm <= _BREAKDOWN * size:  # the basis spans every mode with mass: the run is done
            self.exhausted, self.capacity = True, k
            return np.zeros_like(Mw)
        self.V[:, k] = w / norm
        return Mw / norm

    def extend(self, steps: int) -> None:
        """Add up to ``steps`` Lanczos vectors (fewer at capacity)."""
        for _ in range(min(steps, self.capacity - self.j)):
            j = self.j
            w, Mw, h, size = self._orthogonalise(self.factor.lu.solve(self._Mq), j + 1)
            self.alpha[j] = h[j]
            self.beta[j] = np.sqrt(max(w @ Mw, 0.0))
            self.j = j + 1
            if self.beta[j] > _BREAKDOWN * size:
                self.V[:, j + 1] = w / self.beta[j]
                self._Mq = Mw / self.beta[j]
            elif self.j < self.M.shape[0]:  # invariant subspace: continue from a new vector
                self.beta[j] = 0.0
                self._Mq = self._new_vector(j + 1)

    def ritz(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ritz eigenvalues ``s + 1/theta`` (rad^2/s^2), their vectors in the basis and whether
        each has converged (residual below ``LANCZOS_TOL |theta|``)."""
        j = self.j
        if not (np.all(np.isfinite(self.alpha[:j])) and np.all(np.isfinite(self.beta[:j]))):
            # LAPACK's tridiagonal solvers may never return on NaN input
            raise FEError(
                f"the Lanczos run at {self.factor.shift:.6g} rad^2/s^2 overflowed after {j} "
                "steps (stiffness or masses beyond double precision)"
            )
        theta, S = sla.eigh_tridiagonal(self.alpha[:j], self.beta[: j - 1])
        converged = np.abs(self.beta[j - 1] * S[-1]) <= LANCZOS_TOL * np.abs(theta)
        with np.errstate(divide="ignore"):
            lam = self.factor.shift + 1.0 / theta
        return lam, S, converged

    def vectors(self, S: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """Ritz vectors of the basis coefficients S (columns) with eigenvalues ``lam``,
        purified: one more application of the operator, divided by its Ritz value ``theta``,
        sets their massless DOF from the massive ones (a basis vector grown from rounding, as
        after an invariant subspace of few massive DOF, otherwise carries strain energy there
        that raises its Rayleigh quotient: 5e-5 in f on a 720-DOF massless cantilever)."""
        theta = 1.0 / (lam - self.factor.shift)
        return self.factor.lu.solve(self.M @ (self.V[:, : self.j] @ S)) / theta


def _resolved(lam: np.ndarray, converged: np.ndarray, low: float, shift: float) -> np.ndarray:
    """Converged Ritz values above ``low`` and below every unconverged one above ``shift``; none
    at all while an unconverged Ritz value lies in (low, shift]."""
    loose = lam[~converged]
    if np.any((loose > low) & (loose <= shift)):
        return np.zeros(lam.size, dtype=bool)
    ceiling = np.min(loose[loose > shift], initial=np.inf)
    return converged & (lam > low) & (lam < ceiling)


def _cut(lam: np.ndarray, shift: float, lam_max: float) -> float:
    """Upper end of a window of resolved eigenvalues ``lam``: ``lam_max`` if they reach past it,
    else the middle of the widest relative gap among the top quarter of those above ``shift``."""
    if lam.max() > lam_max:
        return lam_max
    top = np.sort(lam[lam > shift])
    top = top[min(3 * top.size // 4, top.size - 2) :]
    gaps = np.diff(top) / np.abs(top[1:])
    i = int(np.argmax(gaps))
    return 0.5 * (top[i] + top[i + 1])


def _window(run: _Lanczos, low: float, lam_max: float, target: int) -> float | None:
    """Grow ``run`` until ``target`` eigenvalues above ``low`` (or all up to lam_max) are
    resolved, at least two above the shift; returns the window's upper end (see ``_cut``), or
    None if the run reaches its capacity first."""
    shift = run.factor.shift
    while not run.full:
        run.extend(CHECK_STEPS)
        lam, _, converged = run.ritz()
        ok = _resolved(lam, converged, low, shift)
        if run.exhausted:
            return lam_max
        above = np.count_nonzero(ok & (lam > shift))
        if above >= 2 and (np.count_nonzero(ok) >= target or lam[ok].max() > lam_max):
            return _cut(lam[ok], shift, lam_max)
    return None


def _collect(run: _Lanczos, low: _Factor, high: _Factor) -> tuple[np.ndarray, np.ndarray] | None:
    """The eigenpairs in (low, high] from ``run``, grown until their number equals the count of
    eigenvalues there from the inertias of the two factorisations (no mode missed); None if
    the run reaches its capacity first."""
    expected = high.count - low.count
    while True:
        lam, S, converged = run.ritz()
        keep = converged & (lam > low.shift) & (lam <= high.shift)
        found = int(np.count_nonzero(keep))
        if found == expected:
            return lam[keep], run.vectors(S[:, keep], lam[keep])
        if found > expected:
            raise FEError(
                f"Lanczos found {found} modes between {_hz(low.shift):.6g} and "
                f"{_hz(high.shift):.6g} Hz, where the Sturm count gives {expected}"
            )
        if run.full:
            return None
        run.extend(CHECK_STEPS)


def _slice(
    Kr, Mr, low: _Factor, shift: _Factor, lam_max: float, window: int
) -> tuple[np.ndarray, np.ndarray, _Factor] | None:
    """One window: the eigenpairs from ``low`` up to a gap (or lam_max) by a Lanczos run at
    ``shift``, and the factorisation at the gap; None if the run could not resolve them."""
    run = _Lanczos(Mr, shift, capacity=CAPACITY_WINDOWS * window + CHECK_STEPS)
    cut = _window(run, low.shift, lam_max, window)
    if cut is None:
        return None
    high = shift if cut == shift.shift else _factor(Kr, Mr, cut)
    pairs = _collect(run, low, high)
    return None if pairs is None else (*pairs, high)


def _hz(lam: float) -> float:
    """Signed frequency of an eigenvalue, Hz."""
    return float(np.sign(lam) * np.sqrt(abs(lam)) / (2 * np.pi))


def _lanczos(Kr, Mr, sigma: float, lam_max: float, window: int) -> tuple[np.ndarray, np.ndarray]:
    """All eigenpairs in (sigma, lam_max] by shift-invert Lanczos with spectrum slicing.

    Windows of about ``window`` eigenvalues follow each other up the spectrum. Each is one
    Lanczos run at its own factorised shift, resolving the eigenvalues on both sides of it; its
    upper end is a gap among them, where ``K - l M`` is factorised for the Sturm count that the
    window's eigenvalues must match. That factorisation is the lower end of the next window,
    whose shift lies ``SHIFT_FRACTION`` of a window above it (at the density of the window
    before). A run that cannot resolve its window (a denser spectrum than expected) is repeated
    with the shift moved halfway back, at last onto the lower end.
    """
    low = _factor(Kr, Mr, sigma)
    if low.count:
        raise FEError(
            f"{low.count} eigenvalues below sigma={sigma:.6g}: indefinite stiffness matrix"
        )
    shift, values, vectors = low, [], []
    while True:
        result = _slice(Kr, Mr, low, shift, lam_max, window)
        for retreat in range(1, RETREATS + 1):
            if result is not None or shift is low:
                break
            back = 0.5 * (low.shift + shift.shift)
            shift = low if retreat == RETREATS else _factor(Kr, Mr, back)
            result = _slice(Kr, Mr, low, shift, lam_max, window)
        if result is None:
            raise FEError(
                f"Lanczos could not resolve the modes above {_hz(low.shift):.6g} Hz (as many as "
                f"the Sturm count) in {CAPACITY_WINDOWS * window + CHECK_STEPS} steps a window "
                "(raise window_modes)"
            )
        lam, v, high = result
        values.append(lam)
        vectors.append(v)
        if high.shift >= lam_max:
            return np.concatenate(values), np.hstack(vectors)
        density = lam.size / (high.shift - low.shift)
        low = high
        shift = _factor(Kr, Mr, min(high.shift + SHIFT_FRACTION * window / density, lam_max))


def _rayleigh_ritz(Kr, Mr, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenpairs of the problem projected on the columns of v (ascending): Rayleigh-quotient
    eigenvalues and vectors M-orthonormal to rounding, also across shift windows."""
    A, B = v.T @ (Kr @ v), v.T @ (Mr @ v)
    lam, y = sla.eigh(0.5 * (A + A.T), 0.5 * (B + B.T))
    return lam, v @ y


def _count_rigid(freq: np.ndarray, n_rigid: int, rigid_tol_hz: float) -> None:
    found = int(np.sum(np.abs(freq) < rigid_tol_hz))
    if found > n_rigid:
        raise _collapsed(found, n_rigid, rigid_tol_hz)
    if found < n_rigid:
        raise _too_few(found, n_rigid, rigid_tol_hz)
    if np.any(freq <= -rigid_tol_hz):
        raise FEError(f"negative eigenvalue {freq.min():.3g} Hz: indefinite stiffness matrix")


def _too_few(found: int, n_rigid: int, rigid_tol_hz: float) -> FEError:
    return FEError(
        f"only {found} modes below {rigid_tol_hz} Hz but n_rigid={n_rigid}: "
        "missing constraint / over-constrained model (with SPCs pass n_rigid=0)"
    )


def _collapsed(found: int, n_rigid: int, rigid_tol_hz: float) -> DegenerateSpectrumError:
    return DegenerateSpectrumError(
        f"{found} modes below {rigid_tol_hz} Hz but n_rigid={n_rigid}: mechanism / unconnected "
        "part, or a stiffness near zero for the mass (or pass the right n_rigid)",
        "collapsed",
        found=found,
        n_rigid=n_rigid,
        rigid_tol_hz=rigid_tol_hz,
    )


def _sturm_rigid(Kr, Mr, n_rigid: int, rigid_tol_hz: float) -> None:
    """Count the eigenvalues below the rigid-body threshold (one factorisation) and stop at once
    if they outnumber the rigid-body modes: a structure whose modes collapse towards zero would
    otherwise have the Lanczos solver resolve nearly every DOF; fewer are a missing
    constraint, or rigid-body modes lost in the rounding of the stiffness (see `_diagnosed`)."""
    found = _factor(Kr, Mr, (2 * np.pi * rigid_tol_hz) ** 2).count
    if found > n_rigid:
        raise _collapsed(found, n_rigid, rigid_tol_hz)
    if found < n_rigid:
        raise _too_few(found, n_rigid, rigid_tol_hz)


def _stiffness_scale_hz(Kr, Mr) -> float:
    """Frequency of the rounding of the stiffness, Hz: ``sqrt(eps max K_ii / M_ii) / 2 pi`` over
    the DOF with a mass above ``NEGLIGIBLE_MASS`` of the largest (0.02 Hz on the nominal TPF
    model). Eigenvalues below it are noise. Near-massless DOF are left out: they are their own
    diagnosis (`_negligible_mass`), and their ratio says nothing about the stiffness."""
    k, m = Kr.diagonal(), Mr.diagonal()
    heavy = m > NEGLIGIBLE_MASS * m.max(initial=0.0)
    ratio = np.abs(k[heavy]) / m[heavy]
    return float(np.sqrt(np.finfo(float).eps * ratio.max(initial=0.0)) / (2 * np.pi))


def _diagnosed(
    exc: FEError, model: FEModel, Kr, Mr, retained, f_max_hz: float, rigid_tol_hz: float
) -> FEError:
    """The error to raise for a failed solve: a `DegenerateSpectrumError` naming the scale at
    fault (the stiffness's rounding above ``ROUNDING_LIMIT`` rigid-body thresholds or the band,
    masses beyond the solver's range), else ``exc``."""
    scale_hz = _stiffness_scale_hz(Kr, Mr)
    if scale_hz > min(f_max_hz, ROUNDING_LIMIT * rigid_tol_hz):
        return DegenerateSpectrumError(
            f"the stiffness is so large for the mass that its rounding alone is {scale_hz:.3g} "
            "Hz: the rigid-body modes cannot be resolved (stiffness many orders too large, or "
            f"masses many orders too small; the solver reported: {exc})",
            "stiffness_scale",
            scale_hz=scale_hz,
            f_max_hz=f_max_hz,
            rigid_tol_hz=rigid_tol_hz,
        )
    note = _negligible_mass(model, Mr, retained)
    if not note:
        return exc
    d = Mr.diagonal()
    return DegenerateSpectrumError(
        f"{exc}; {note}",
        "mass_range",
        mass_ratio=float(d.max() / d[d > 0].min()),
        n_light=int(np.count_nonzero((d > 0) & (d < NEGLIGIBLE_MASS * d.max()))),
    )


def _eigenpairs(
    Kr, Mr, solver: str, sigma: float, lam_max: float, n_rigid: int, window_modes: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """Mass-normalised eigenpairs up to lam_max (ascending) by ``solver``."""
    exact = False
    if solver == "dense":
        lam, v, exact = _dense(Kr, Mr, sigma, lam_max)
    elif solver == "sparse":
        lam, v = _lanczos(Kr, Mr, sigma, lam_max, window_modes or WINDOW_MODES)
    else:
        window = window_modes or ARPACK_WINDOW_MODES
        lam, v = _arpack(Kr, Mr, sigma, lam_max, k0=n_rigid + 24, window=window)
    if not exact:
        return _rayleigh_ritz(Kr, Mr, v)
    v = v / np.sqrt(np.einsum("ij,ij->j", v, Mr @ v))
    order = np.argsort(lam)
    return lam[order], v[:, order]


def _negligible_mass(model: FEModel, Mr, retained: np.ndarray) -> str:
    """What to tell the user when a solve fails and some DOF carry a mass that is not zero but
    below ``NEGLIGIBLE_MASS`` of the largest (a near-zero density): "" if none do."""
    d = Mr.diagonal()
    small = np.flatnonzero((d > 0) & (d < NEGLIGIBLE_MASS * d.max()))
    if small.size == 0:
        return ""
    full, heavy = retained[small[0]], retained[int(np.argmax(d))]
    return (
        f"{small.size} DOF have a mass below {NEGLIGIBLE_MASS:g} of the largest (first: DOF "
        f"{full % 6 + 1} of node {model.node_ids[full // 6]}), which the eigen solver cannot "
        "resolve: a near-zero density, or a mass far heavier than the rest (the largest is on "
        f"DOF {heavy % 6 + 1} of node {model.node_ids[heavy // 6]})? Make light elements "
        "massless (density 0, blank RHO) or give every part its real mass"
    )


def solve_modes(
    model: FEModel,
    f_max_hz: float,
    n_rigid: int = 6,
    beam_mass: str = "consistent",
    shell_mass: str = "consistent",
    sigma: float = SIGMA_DEFAULT,
    rigid_tol_hz: float = RIGID_TOL_HZ,
    solver: str = "auto",
    window_modes: int | None = None,
) -> Modes:
    """Normal modes of ``model`` with frequency up to ``f_max_hz``.

    Parameters
    ----------
    model : FEModel
    f_max_hz : float
        Cutoff frequency, Hz; every mode at or below it is returned.
    n_rigid : int
        Expected number of rigid-body modes (6 free-free, 0 with enough SPCs).
    beam_mass, shell_mass : {"consistent", "lumped"}
        Mass options, see ``assemble``.
    sigma : float
        Shift, rad^2/s^2; must be negative.
    rigid_tol_hz : float
        Rigid-body threshold, Hz.
    solver : {"auto", "dense", "sparse", "arpack"}
        "auto" uses dense LAPACK ("dense") up to DENSE_MAX_DOF reduced DOF, above it the
        Sturm-checked shift-invert Lanczos ("sparse"); "arpack" is the former solver
        (``scipy.sparse.linalg.eigsh``), kept as a cross-check.
    window_modes : int, optional
        Eigenvalues per spectrum-slicing window ("sparse", default WINDOW_MODES), or most
        eigenpairs per ARPACK run ("arpack", default ARPACK_WINDOW_MODES).

    Raises
    ------
    DegenerateSpectrumError
        At once, before a long or misleading solve: ``f_max_hz`` at or below ``rigid_tol_hz``,
        more modes below ``rigid_tol_hz`` than ``n_rigid`` (a Sturm count), the stiffness's
        rounding above ``f_max_hz``, masses beyond the solver's range (see its ``kind``).
    FEError
        Wrong rigid-body count (naming the likely cause), singular model, bad parameter.
    """
    if not (np.isfinite(f_max_hz) and f_max_hz > 0):
        raise FEError(f"f_max_hz must be positive, got {f_max_hz!r}")
    if not sigma < 0:
        raise FEError(f"sigma must be negative (0 is singular for free bodies), got {sigma!r}")
    if solver not in ("auto", "dense", "sparse", "arpack"):
        raise FEError(f"solver must be 'auto', 'dense', 'sparse' or 'arpack', got {solver!r}")
    if window_modes is not None and (not isinstance(window_modes, int) or window_modes < 2):
        raise FEError(f"window_modes must be an integer >= 2, got {window_modes!r}")
    if not isinstance(n_rigid, int) or n_rigid < 0:
        raise FEError(f"n_rigid must be a non-negative integer, got {n_rigid!r}")
    if n_rigid and f_max_hz <= rigid_tol_hz:
        raise DegenerateSpectrumError(
            f"f_max_hz = {f_max_hz:g} is at or below rigid_tol_hz = {rigid_tol_hz:g}: the band "
            "holds nothing but rigid-body modes",
            "band",
            f_max_hz=f_max_hz,
            rigid_tol_hz=rigid_tol_hz,
        )
    K, M = assemble(model, beam_mass=beam_mass, shell_mass=shell_mass)
    Kr, Mr, T, retained = reduce(model, K, M)
    if Kr.shape[0] == 0:
        raise FEError("the model has no free DOF")
    _zero_dof_check(model, Kr, Mr, retained)
    lam_max = (2 * np.pi * f_max_hz) ** 2
    if solver == "auto":
        solver = "dense" if Kr.shape[0] <= DENSE_MAX_DOF else "sparse"
    try:
        if solver != "dense":
            _sturm_rigid(Kr, Mr, n_rigid, rigid_tol_hz)
        lam, v = _eigenpairs(Kr, Mr, solver, sigma, lam_max, n_rigid, window_modes)
        omega = np.sign(lam) * np.sqrt(np.abs(lam))
        freq = omega / (2 * np.pi)
        _count_rigid(freq, n_rigid, rigid_tol_hz)
    except DegenerateSpectrumError:
        raise
    except FEError as exc:
        error = _diagnosed(exc, model, Kr, Mr, retained, f_max_hz, rigid_tol_hz)
        if error is exc:
            raise
        raise error from exc
    freq[:n_rigid] = 0.0
    omega[:n_rigid] = 0.0
    shapes = sp.csr_matrix(T) @ v
    return Modes(freq, omega, shapes, model.node_ids, n_rigid)
