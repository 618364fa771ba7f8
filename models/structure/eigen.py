"""Normal modes below a cutoff frequency by shift-invert Lanczos (or dense, for small models).

The constrained problem ``T^T K T q = w^2 T^T M T q`` is solved with ``scipy.sparse.linalg.eigsh``
in shift-invert mode around a slightly negative shift (``SIGMA_DEFAULT``: never 0, which is
singular for a free structure), factorising ``K - sigma M`` once and asking for more modes until
the highest one found lies above ``f_max_hz``, up to ``WINDOW_MODES`` per run; beyond that the
spectrum is sliced with further shifts (see ``_sparse``). Small models use dense LAPACK. Modes
are mass-normalised; shapes are returned in the full DOF (dependent RBE2 DOF recovered,
constrained DOF zero).

Rigid-body modes: eigenvalues are rounded to near zero of either sign; frequencies use the
sign-preserving square root ``sign(l) sqrt(|l|)``. A mode with ``|f| < rigid_tol_hz`` counts as
rigid and its frequency is set to exactly 0; the count must equal ``n_rigid``.

Eigenvalue accuracy: after shift-invert the eigenvalues are the Rayleigh quotients
``v^T K v`` of the mass-normalised vectors (``sigma + 1/mu`` loses digits far from the shift).
On the TPF model (stiffened mirrors, 558 modes) two window sizes agreed to 4e-8 in frequency
this way, 3e-6 with ARPACK's own values. Dense models with a positive definite M use LAPACK's
``K v = l M v`` directly.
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

__all__ = ["RIGID_TOL_HZ", "SIGMA_DEFAULT", "Modes", "solve_modes"]

#: Seed of the Lanczos start vector: the same model gives bit-identical modes run to run.
START_SEED = 0

#: Shift of the shift-invert solve, rad^2/s^2: -(2 pi 0.1 Hz)^2.
SIGMA_DEFAULT = -((2 * np.pi * 0.1) ** 2)
#: Modes with |f| below this are rigid-body modes, Hz.
RIGID_TOL_HZ = 1e-2
#: Most eigenpairs asked of one shift-invert Lanczos run (larger counts are slower than moving
#: the shift: the TPF model, 558 modes in one run, took 156 s).
WINDOW_MODES = 150
#: Reduced size up to which the dense solver is used by ``solver="auto"``.
DENSE_MAX_DOF = 600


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


def _zero_dof_check(model: FEModel, Kr, Mr, retained: np.ndarray) -> None:
    empty = (np.abs(Kr.diagonal()) == 0) & (np.abs(Mr.diagonal()) == 0)
    if np.any(empty):
        full = retained[np.flatnonzero(empty)[0]]
        nid = model.node_ids[full // 6]
        raise FEError(
            f"DOF {full % 6 + 1} of node {nid} has neither stiffness nor mass "
            "(mechanism / unconnected node): constrain it or connect it"
        )


def _dense(Kr, Mr, sigma: float, lam_max: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """All eigenpairs with eigenvalue <= lam_max by LAPACK.

    With a positive definite M, ``K v = l M v`` directly (accurate at every frequency).
    Otherwise (massless DOF) ``M v = mu (K - sigma M) v`` and ``l = sigma + 1/mu``, whose relative
    error grows as eps l / |sigma|, so the caller replaces it by the Rayleigh quotient.
    Returns the eigenpairs and whether the eigenvalues are final.
    """
    Kd, Md = Kr.toarray(), Mr.toarray()
    try:
        np.linalg.cholesky(Md)
    except np.linalg.LinAlgError:
        pass
    else:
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


def _sparse(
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


def _count_rigid(freq: np.ndarray, n_rigid: int, rigid_tol_hz: float) -> None:
    found = int(np.sum(np.abs(freq) < rigid_tol_hz))
    if found > n_rigid:
        raise FEError(
            f"{found} modes below {rigid_tol_hz} Hz but n_rigid={n_rigid}: "
            "mechanism / unconnected part (or pass the right n_rigid)"
        )
    if found < n_rigid:
        raise FEError(
            f"only {found} modes below {rigid_tol_hz} Hz but n_rigid={n_rigid}: "
            "missing constraint / over-constrained model (with SPCs pass n_rigid=0)"
        )
    if np.any(freq <= -rigid_tol_hz):
        raise FEError(f"negative eigenvalue {freq.min():.3g} Hz: indefinite stiffness matrix")


def solve_modes(
    model: FEModel,
    f_max_hz: float,
    n_rigid: int = 6,
    beam_mass: str = "consistent",
    shell_mass: str = "consistent",
    sigma: float = SIGMA_DEFAULT,
    rigid_tol_hz: float = RIGID_TOL_HZ,
    solver: str = "auto",
    window_modes: int = WINDOW_MODES,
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
    solver : {"auto", "dense", "sparse"}
        "auto" uses dense LAPACK up to DENSE_MAX_DOF reduced DOF, shift-invert Lanczos above.
    window_modes : int
        Largest number of eigenpairs per Lanczos run (sparse solver); more modes are found by
        spectrum slicing with further shifts.

    Raises
    ------
    FEError
        Wrong rigid-body count (naming the likely cause), singular model, bad parameter.
    """
    if not (np.isfinite(f_max_hz) and f_max_hz > 0):
        raise FEError(f"f_max_hz must be positive, got {f_max_hz!r}")
    if not sigma < 0:
        raise FEError(f"sigma must be negative (0 is singular for free bodies), got {sigma!r}")
    if solver not in ("auto", "dense", "sparse"):
        raise FEError(f"solver must be 'auto', 'dense' or 'sparse', got {solver!r}")
    if not isinstance(window_modes, int) or window_modes < 2:
        raise FEError(f"window_modes must be an integer >= 2, got {window_modes!r}")
    if not isinstance(n_rigid, int) or n_rigid < 0:
        raise FEError(f"n_rigid must be a non-negative integer, got {n_rigid!r}")
    K, M = assemble(model, beam_mass=beam_mass, shell_mass=shell_mass)
    Kr, Mr, T, retained = reduce(model, K, M)
    if Kr.shape[0] == 0:
        raise FEError("the model has no free DOF")
    _zero_dof_check(model, Kr, Mr, retained)
    lam_max = (2 * np.pi * f_max_hz) ** 2
    dense = solver == "dense" or (solver == "auto" and Kr.shape[0] <= DENSE_MAX_DOF)
    exact = False
    if dense:
        lam, v, exact = _dense(Kr, Mr, sigma, lam_max)
    else:
        lam, v = _sparse(Kr, Mr, sigma, lam_max, k0=n_rigid + 24, window=window_modes)
    v = v / np.sqrt(np.einsum("ij,ij->j", v, Mr @ v))
    if not exact:
        lam = np.einsum("ij,ij->j", v, Kr @ v)  # Rayleigh quotients, see module docstring
    order = np.argsort(lam)
    lam, v = lam[order], v[:, order]
    omega = np.sign(lam) * np.sqrt(np.abs(lam))
    freq = omega / (2 * np.pi)
    _count_rigid(freq, n_rigid, rigid_tol_hz)
    freq[:n_rigid] = 0.0
    omega[:n_rigid] = 0.0
    shapes = sp.csr_matrix(T) @ v
    return Modes(freq, omega, shapes, model.node_ids, n_rigid)
