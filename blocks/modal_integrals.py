"""Closed-form output variance of second-order modes under band-limited power-law spectra.

For ``y = C diag(g(f)) B u`` with ``g_k = 1 / (w_k^2 - w^2 + 2 j zeta_k w_k w)``, ``w = 2 pi f``,
and a one-sided input PSD ``S(f) = f^p S0`` on ``[f_lo, f_hi]`` (``p = 0``: white; ``p = 4``:
the reaction-wheel broadband shape ``K f^4`` of each wheel harmonic's band), the output variance
is exactly::

    var_i = sum_kn C_ik C_in G_kn J_kn,   G = B S0 B^T,   J_kn = int f^p g_k conj(g_n) df

``J_kn`` is integrated by partial fractions, with no grid. A flexible mode is
``g_k(f) = sum_s r_ks / (f - z_ks)`` with poles ``z_k+- = (+-w_dk + j zeta_k w_k) / (2 pi)``
(upper half plane, ``w_dk = w_k sqrt(1 - zeta_k^2)``) and residues ``r_k+- = -+1 / (4 pi w_dk)``;
``conj(g_n)`` has the conjugate poles. ``f^p g_k conj(g_n)`` is rational with four simple poles
(never coincident: the two sets lie in opposite half planes) and, for ``p = 4``, the constant
``1 / (2 pi)^4`` at infinity, so::

    J_kn = a_kn + conj(a_nk) + [p = 4] (f_hi - f_lo) / (2 pi)^4,
    a_kn = sum_s r_ks z_ks^p L(z_ks) conj(g_n)(z_ks),   L(z) = log(f_hi - z) - log(f_lo - z)

(principal logarithm: the segment ``[f_lo - z, f_hi - z]`` never crosses the cut because ``z``
is off the real axis). A rigid-body mode (``w_k = 0``) is ``g = A / f^2`` with
``A = -1 / (4 pi^2)``: ``J`` between two rigid modes is ``A^2 int f^(p-4) df`` and between a rigid
mode and a flexible mode ``n`` it is ``A sum_t r_nt int f^(p-2) / (f - conj(z_nt)) df``, both in
closed form (finite when ``f_lo > 0`` or ``p`` is large enough).

The band enters only through ``L`` and the polynomial terms, so `ModalPoles` computes the
band-independent sums ``conj(g_n)(z_ks)`` once and each band then costs O(n_modes) per output
and input pair (`ModalPoles.variance`), or O(n_modes^2) for the full matrix ``J``
(`ModalPoles.integrals`, per-mode contributions).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from blocks.errors import PerformanceError

__all__ = ["MAX_POWER", "ModalPoles", "band_integrals", "modal_band_variance"]

MAX_POWER = 4
"""Largest exponent ``p`` of ``f^p`` handled (``f^p |g|^2`` must stay bounded at infinity)."""

_A = -1.0 / (4 * np.pi**2)  # a rigid mode is g = _A / f^2


def _check_band(f_lo: float, f_hi: float, power: int) -> None:
    if not (0 <= f_lo < f_hi < np.inf):
        raise PerformanceError(f"band must satisfy 0 <= f_lo < f_hi < inf, got {f_lo}, {f_hi}")
    if not isinstance(power, int | np.integer) or not 0 <= power <= MAX_POWER:
        raise PerformanceError(f"power must be an integer 0-{MAX_POWER}, got {power!r}")


@dataclass(frozen=True, eq=False)
class ModalPoles:
    """Poles and residues of second-order modes and their band-independent cross sums.

    Build with `ModalPoles.of`.

    Attributes
    ----------
    omega, zeta : (n,) natural frequencies (rad/s, 0 for a rigid-body mode) and damping ratios
    rigid : (n,) bool, ``omega == 0``
    poles, residues : (n_flex, 2) poles ``z`` (Hz, upper half plane) and real residues ``r`` of
        each flexible mode, ``g = sum_s r_s / (f - z_s)``
    cross : (n_flex, 2, n_flex) ``conj(g_n)(z_ks) = sum_t r_nt / (z_ks - conj(z_nt))``, 1/Hz^2
    """

    omega: np.ndarray
    zeta: np.ndarray
    rigid: np.ndarray
    poles: np.ndarray
    residues: np.ndarray
    cross: np.ndarray

    @classmethod
    def of(cls, omega: np.ndarray, zeta: np.ndarray) -> ModalPoles:
        """The poles of modes ``omega`` (rad/s, ``0`` or ``> 0``) with damping ``zeta``.

        Raises
        ------
        PerformanceError
            Shapes differ, a negative or non-finite frequency, or a flexible mode with damping
            outside ``(0, 1)`` (undamped: infinite variance at resonance).
        """
        omega, zeta = np.asarray(omega, float), np.asarray(zeta, float)
        if omega.shape != zeta.shape or omega.ndim != 1:
            raise PerformanceError(
                f"omega {omega.shape} and zeta {zeta.shape} must be equal 1-D shapes"
            )
        if not np.all(np.isfinite(omega) & (omega >= 0)):
            raise PerformanceError("closed-form integrals need finite omega >= 0 for every mode")
        rigid = omega == 0
        z = zeta[~rigid]
        if not np.all((z > 0) & (z < 1)):
            raise PerformanceError(
                "closed-form integrals need 0 < zeta < 1 for every flexible mode (omega > 0), "
                f"got zeta {z.min(initial=np.inf)}..{z.max(initial=-np.inf)}"
            )
        w = omega[~rigid]
        wd = w * np.sqrt(1.0 - z**2)
        poles = np.stack([wd + 1j * z * w, -wd + 1j * z * w], axis=1) / (2 * np.pi)
        res = np.stack([-1.0 / (4 * np.pi * wd), 1.0 / (4 * np.pi * wd)], axis=1)
        # conj(g_n)(x) = A / ((x - conj(z_n+)) (x - conj(z_n-))): its two residues summed
        x = poles[:, :, None]
        cross = _A / ((x - np.conj(poles[:, 0])) * (x - np.conj(poles[:, 1])))
        return cls(omega, zeta, rigid, poles, res, cross)

    @functools.cached_property
    def _weights(self) -> list[np.ndarray]:
        """``r_ks z_ks^p`` for p = 0 to `MAX_POWER` (repeated products: no complex pow)."""
        out = [self.residues.astype(complex)]
        for _ in range(MAX_POWER):
            out.append(out[-1] * self.poles)
        return out

    @functools.cached_property
    def _cross_parts(self) -> tuple[np.ndarray, np.ndarray]:
        """Real and imaginary parts of ``cross`` as contiguous ``(2 n_flex, n_flex)`` arrays."""
        E = self.cross.reshape(-1, self.cross.shape[2])
        return np.ascontiguousarray(E.real), np.ascontiguousarray(E.imag)

    @property
    def n_modes(self) -> int:
        """Number of modes, rigid and flexible."""
        return self.omega.size

    def transfer(self, f_hz: np.ndarray) -> np.ndarray:
        """``g`` from the poles and residues, ``(n_f, n_modes)`` complex, 1/(rad/s)^2: an
        independent evaluation to check a block's modal terms against."""
        f = np.asarray(f_hz, float)[:, None]
        g = np.empty((f.size, self.n_modes), dtype=complex)
        g[:, self.rigid] = _A / f**2
        g[:, ~self.rigid] = sum(self.residues[:, s] / (f - self.poles[:, s]) for s in (0, 1))
        return g

    # ----- per band ------------------------------------------------------------------------------
    def _flex_terms(self, f_lo: float, f_hi: float, power: int) -> tuple[np.ndarray, float]:
        """``w_ks = r_ks z_ks^p L(z_ks)`` (n_flex, 2) and the constant of ``J`` (p = 4)."""
        z = self.poles
        L = np.log(f_hi - z) - np.log(f_lo - z)
        const = (f_hi - f_lo) / (2 * np.pi) ** 4 if power == 4 else 0.0
        return self._weights[power] * L, const

    def _rigid_terms(self, f_lo: float, f_hi: float, power: int) -> tuple[complex, np.ndarray]:
        """``J`` between two rigid modes (scalar) and ``J_rn / A`` for each flexible n."""
        if self.rigid.any() and f_lo == 0 and power < 4:
            raise PerformanceError(
                f"rigid-body modes under a spectrum f^{power} down to 0 Hz have infinite "
                "variance; start the band above 0 Hz"
            )
        if not self.rigid.any():
            return 0.0, np.zeros(self.poles.shape[0], dtype=complex)
        if power == 4:
            k = f_hi - f_lo
        elif power == 3:
            k = np.log(f_hi / f_lo)
        else:
            k = (f_hi ** (power - 3) - f_lo ** (power - 3)) / (power - 3)
        w = np.conj(self.poles)  # conj(g_n) = sum_t r_nt / (f - w_nt)
        L = np.log(f_hi - w) - np.log(f_lo - w)
        r = self.residues
        if power >= 2:  # f^m conj(g_n), m = p - 2 >= 0: polynomial part only for m = 2
            h = np.sum(r * w ** (power - 2) * L, axis=1) + (_A * (f_hi - f_lo) if power == 4 else 0)
        else:
            log = L - np.log(f_hi / f_lo)
            h = np.sum(r * log / w, axis=1)  # m = -1
            if power == 0:  # m = -2
                h = np.sum(r * (log / w**2 - (1 / f_lo - 1 / f_hi) / w), axis=1)
        return _A**2 * k, _A * h

    def integrals(self, f_lo: float, f_hi: float, power: int) -> np.ndarray:
        """``J_kn = int_{f_lo}^{f_hi} f^power g_k(f) conj(g_n(f)) df``, ``(n, n)`` Hermitian,
        s^4 Hz^(p+1).

        Raises
        ------
        PerformanceError
            A bad band or exponent, or a divergent integral (rigid modes, ``f_lo = 0``, p < 4).
        """
        _check_band(f_lo, f_hi, power)
        w, const = self._flex_terms(f_lo, f_hi, power)
        a = np.einsum("ks,ksn->kn", w, self.cross)
        flex = np.flatnonzero(~self.rigid)
        rig = np.flatnonzero(self.rigid)
        J = np.empty((self.n_modes, self.n_modes), dtype=complex)
        J[np.ix_(flex, flex)] = a + a.conj().T + const
        rr, rf = self._rigid_terms(f_lo, f_hi, power)
        J[np.ix_(rig, rig)] = rr
        J[np.ix_(rig, flex)] = rf[None, :]
        J[np.ix_(flex, rig)] = np.conj(rf)[:, None]
        return J

    def variance(
        self, C: np.ndarray, B: np.ndarray, bands: Sequence[tuple[float, float, int, np.ndarray]]
    ) -> np.ndarray:
        """Exact variance of each output of ``C diag(g) B`` under a sum of power-law bands.

        Parameters
        ----------
        C : (n_out, n) real output shapes (output units per modal coordinate)
        B : (n, n_in) real input shapes
        bands : ``(f_lo, f_hi, p, S0)`` each: the input PSD ``f^p S0`` on ``[f_lo, f_hi]`` Hz,
            ``S0`` (n_in, n_in) Hermitian, input units^2 / Hz^(p+1); bands add

        Returns
        -------
        (n_out,) variances, output units^2.

        Notes
        -----
        With ``P_ika = C_ik B_ka`` and ``F_s = cross_s P`` (computed once), a band costs
        O(n n_out n_in^2): ``sum_kn C_ik C_in G_kn a_kn = sum_ksc w_ks (P S0)_kic F_ksic``.
        """
        C, B = np.asarray(C, float), np.asarray(B, float)
        if C.shape[1] != self.n_modes or B.shape[0] != self.n_modes:
            raise PerformanceError(f"C {C.shape} and B {B.shape} do not fit {self.n_modes} modes")
        flex, rig = ~self.rigid, self.rigid
        P = np.einsum("ik,ka->kia", C[:, flex], B[flex])  # (n_flex, n_out, n_in)
        E_re, E_im = self._cross_parts
        P2 = P.reshape(P.shape[0], -1)
        F = (E_re @ P2 + 1j * (E_im @ P2)).reshape(*self.cross.shape[:2], *P.shape[1:])
        # (n_flex, 2, n_out, n_in), two real products
        x_flex, x_rig = C[:, flex] @ B[flex], C[:, rig] @ B[rig]  # (n_out, n_in)
        var = np.zeros(C.shape[0])
        for f_lo, f_hi, power, S0 in bands:
            _check_band(f_lo, f_hi, power)
            S0 = np.asarray(S0, complex)
            w, const = self._flex_terms(f_lo, f_hi, power)
            PS = (P.reshape(-1, P.shape[2]) @ S0).reshape(P.shape)  # sum_a P_kia S0_ac
            a_sum = np.einsum("ks,kic,ksic->i", w, PS, F)
            rr, rf = self._rigid_terms(f_lo, f_hi, power)
            quad = np.einsum("ia,ac,ic->i", x_flex, S0, x_flex) * const
            quad += np.einsum("ia,ac,ic->i", x_rig, S0, x_rig) * rr
            rf_sum = np.einsum("ia,ac,ic->i", x_rig, S0, np.einsum("n,nic->ic", rf, P))
            var += (2 * a_sum + quad + 2 * rf_sum).real
        return var

    def mode_variance(
        self, C: np.ndarray, B: np.ndarray, bands: Sequence[tuple[float, float, int, np.ndarray]]
    ) -> np.ndarray:
        """Per-mode contributions ``Re sum_n C_ik C_in G_kn J_kn``, ``(n_out, n)`` (the DOCS
        definition: they sum over k to `variance`), same arguments.

        Notes
        -----
        A band enters the flexible pairs only through the diagonal scaling ``w_ks``, so
        ``sum_b G_b o a_b = sum_s cross_s o (V_s B^T)`` with ``V_s = sum_b diag(w_bs) B S_b``:
        two ``n x n`` products for all the bands together, then O(n n_in^2) per band.
        """
        C, B = np.asarray(C, float), np.asarray(B, float)
        F, R = ~self.rigid, self.rigid
        CF, BF, CR, BR = C[:, F], B[F], C[:, R], B[R]
        x_flex, x_rig = CF @ BF, CR @ BR  # (n_out, n_in)
        m = B.shape[1]
        V = np.zeros((2, BF.shape[0], m), dtype=complex)
        S_const, S_rr = np.zeros((m, m), complex), np.zeros((m, m), complex)
        rf_rigid = np.zeros((m, C.shape[0]), complex)  # sum_b S_b Y_b^T
        rf_flex = np.zeros((BF.shape[0], C.shape[0]), complex)  # sum_b conj(rf_b) B S_b x_rig^T
        for f_lo, f_hi, power, S0 in bands:
            _check_band(f_lo, f_hi, power)
            S0 = np.asarray(S0, complex)
            w, const = self._flex_terms(f_lo, f_hi, power)
            BS = BF @ S0
            V += w.T[:, :, None] * BS[None]
            rr, rf = self._rigid_terms(f_lo, f_hi, power)
            S_const += const * S0
            S_rr += rr * S0
            rf_rigid += S0 @ ((CF * rf) @ BF).T
            rf_flex += np.conj(rf)[:, None] * (BS @ x_rig.T)
        X = sum(self.cross[:, s, :] * (V[s] @ BF.T) for s in (0, 1))  # sum_b G_b o a_b
        out = np.zeros(C.shape)
        out[:, F] = CF * ((X.real + X.real.T) @ CF.T).T
        out[:, F] += CF * ((BF @ S_const @ x_flex.T).real + rf_flex.real).T
        out[:, R] = CR * ((BR @ S_rr @ x_rig.T).real + (BR @ rf_rigid).real).T
        return out


def band_integrals(
    omega: np.ndarray, zeta: np.ndarray, f_lo: float, f_hi: float, power: int
) -> np.ndarray:
    """``J_kn = int_{f_lo}^{f_hi} f^power g_k(f) conj(g_n(f)) df`` (`ModalPoles.integrals`)."""
    return ModalPoles.of(omega, zeta).integrals(f_lo, f_hi, power)


def modal_band_variance(
    omega: np.ndarray,
    zeta: np.ndarray,
    C: np.ndarray,
    B: np.ndarray,
    S0: np.ndarray,
    f_lo: float,
    f_hi: float,
    power: int = 0,
) -> np.ndarray:
    """Exact variance of each output of ``C diag(g) B`` under ``S(f) = f^power S0`` on one band
    (`ModalPoles.variance`), output units^2."""
    return ModalPoles.of(omega, zeta).variance(C, B, [(f_lo, f_hi, power, S0)])
