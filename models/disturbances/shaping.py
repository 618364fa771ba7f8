"""Rational shaping filter of the RWA broadband spectrum, for state-space and time-domain use.

The filter is driven by unit white noise (one-sided PSD 1 per Hz on every input, so its output PSD
is ``H H^H``; Lyapunov intensity 1/2, see `blocks.spectra`). The broadband PSD of one harmonic is
``K f^4`` on the band ``[h R_lo / 60, h R_hi / 60]`` (`broadband`); each harmonic is an independent
process, so each is realised with its own noise input as

    y_i = sqrt(K_i) / (2 pi)^2  s^2  L_q(s; f_hi)  H_q(s; f_lo)  w_i,

with ``L_q`` and ``H_q`` Butterworth low- and high-pass filters of order ``q`` (``H_q`` only when
``R_lo > 0``) at the band edges: the PSD is exact in shape, ``K f^4``, away from the edges, is half
the level at each edge (as `broadband` defines it there) and rolls off as ``f^(4 - 2q)`` above the
band. This is a closed-form approximation, not a numerical fit; the order ``q`` is the user's
choice (``q >= 3`` so the filter is strictly proper). All zeros are at ``s = 0``; the filter is
stable and minimum phase in the wide sense. Harmonics of one table add: ``y = sum_i y_i``.

The radial quadrature pair: ``Fx = A1(s) y``, ``Fy = A2(s) y`` with two all-pass chains of
``allpass_sections`` first-order sections each, whose phase difference is fitted to -90 deg
(``Fy`` lags ``Fx``: right-handed spin) over the band where the radial power lies; ``|A| = 1`` so
auto-spectra are untouched and ``S_FxFy = 1j exp(1j e(f)) S_FxFx`` with phase error ``e``. The
pair makes the 2x1 radial factor non-minimum-phase, which changes no spectrum. Radial torque uses
the same pair. Each wheel has its own noises; outputs are mapped to the body frame at the RWA node
by the mount transforms.

`ShapingFilter.reference_rms_error` reports the honest accuracy: the relative error in output RMS
on a reference modal plant.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from models.disturbances.assembly import WheelAssembly, WheelMount
from models.disturbances.broadband import SpeedRange, table_psd
from models.disturbances.errors import DisturbanceError
from models.disturbances.reference_plant import ReferencePlant
from models.disturbances.variance import response_variance
from models.disturbances.wheel import CHANNELS, HarmonicTable

if TYPE_CHECKING:
    import control

__all__ = [
    "DEFAULT_REFERENCE",
    "HarmonicFilters",
    "QuadraturePair",
    "ShapingFilter",
    "ShapingOptions",
    "fit_quadrature_pair",
    "fit_shaping_filter",
    "reference_rms_error",
]

_SS = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

ROLLOFF_ORDER = 3
"""Order of the Butterworth roll-off after an elliptic edge (the chain ``s^2 L`` is then
strictly proper: an even-order elliptic low-pass has a constant stop-band floor)."""

EDGES = ("butterworth", "elliptic")
"""Kinds of upper band edge (`ShapingOptions.edge`)."""

DEFAULT_REFERENCE = ReferencePlant()
"""Default reference plant of the fit report (`ReferencePlant` defaults: 8 modes, zeta 0.01)."""


@dataclass(frozen=True)
class ShapingOptions:
    """Choices of the shaping filter.

    Attributes
    ----------
    order : int
        Butterworth order ``q`` of each band edge of each harmonic (>= 3); default 6 (output RMS on
        the reference plant within 8%; raw signal variance +36% from the tail above the band).
        States per wheel: ``q`` per harmonic (``2q`` if ``R_lo > 0``) plus ``4 allpass_sections``.
    allpass_sections : int
        First-order sections in each all-pass chain of the quadrature pair; default 5.
    band_limit_hz : float
        Upper limit of the spectrum to realise, Hz (default inf: none). A model whose exact PSD
        stops at ``f_max`` (the thesis's band limit) needs the filter to stop there too: each
        harmonic's upper edge becomes ``min(h R_hi / 60, band_limit_hz * (1 + band_limit_margin))``
        and harmonics with equal bands share one chain (one noise input: their PSDs add).
    edge : {"butterworth", "elliptic"}
        Upper band edges: Butterworth of order ``order`` (default: maximally flat, but soft:
        the PSD 10 % above an edge of order 12 is still 10 % of the level below, and the step
        at the fundamental's edge is 200:1), or elliptic of (even) order ``order``: steep
        (pass-band edge to stop band within a few %), at the price of a pass-band ripple.
        Lower edges (``R_lo > 0``) are Butterworth.
    ripple_db, attenuation_db : float
        Elliptic pass-band ripple (peak to peak, dB of amplitude; default 0.05, i.e. +/-0.6 %
        in PSD) and stop-band attenuation (dB; default 60).
    rolloff_factor : float
        Corner of the Butterworth roll-off after an elliptic edge, a multiple of the edge
        (default 3).
    quadrature_low_hz : float or None
        Lower end of the band where the radial pair is fitted to quadrature, Hz; default None:
        2 % of the top of the radial band (the phase error grows fast below the fitted band, so
        a structure with modes there, excited by the weak low-frequency tail, needs it lower).
    band_limit_margin : float
        Relative shift of the band-limit edge above ``band_limit_hz`` (default 0). A Butterworth
        edge passes half the level at its corner; a structure without modes above the limit
        sees the spectrum below it at full level when the edge moves up a little.
    """

    order: int = 6
    allpass_sections: int = 5
    edge: str = "butterworth"
    ripple_db: float = 0.05
    attenuation_db: float = 60.0
    rolloff_factor: float = 3.0
    band_limit_hz: float = np.inf
    band_limit_margin: float = 0.0
    quadrature_low_hz: float | None = None

    def __post_init__(self) -> None:
        for name, least in (("order", 3), ("allpass_sections", 1)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < least:
                raise DisturbanceError(
                    f"ShapingOptions.{name} must be an integer >= {least}, got {v!r}"
                )
        if self.edge not in EDGES or (self.edge == "elliptic" and self.order % 2):
            raise DisturbanceError(
                f"ShapingOptions.edge must be one of {EDGES} (elliptic: even order), got "
                f"{self.edge!r} with order {self.order}"
            )
        if not (self.ripple_db > 0 and self.attenuation_db > 0 and self.rolloff_factor > 1):
            raise DisturbanceError(
                "ShapingOptions needs ripple_db > 0, attenuation_db > 0, rolloff_factor > 1"
            )
        if not self.band_limit_hz > 0.0 or not 0.0 <= self.band_limit_margin < 1.0:
            raise DisturbanceError(
                "ShapingOptions needs band_limit_hz > 0 and 0 <= band_limit_margin < 1, got "
                f"{self.band_limit_hz!r}, {self.band_limit_margin!r}"
            )

    @property
    def band_edge_hz(self) -> float:
        """Corner of the band-limit edge, Hz (inf without a band limit)."""
        return self.band_limit_hz * (1.0 + self.band_limit_margin)


@dataclass(frozen=True)
class HarmonicFilters:
    """Butterworth-band realization of the broadband PSD of one harmonic table (one axis).

    Attributes
    ----------
    table : HarmonicTable
        The harmonics.
    speeds : SpeedRange
        Speed distribution.
    order : int
        Order of each band edge (Butterworth, or elliptic upper edges).
    elliptic : (ripple_db, attenuation_db, rolloff) or None
        Upper edges by an elliptic low-pass (see `ShapingOptions.edge`) of pass-band ripple
        ``ripple_db`` and stop-band attenuation ``attenuation_db``, its transition centred on
        the edge, followed by a `ROLLOFF_ORDER` Butterworth at ``rolloff`` times the edge;
        default None: Butterworth edges.
    edge_hz : float
        Band-limit edge, Hz (default inf: none): upper edges are capped there and harmonics
        with equal bands merged (see `ShapingOptions.band_limit_hz`).
    """

    table: HarmonicTable
    speeds: SpeedRange
    order: int
    edge_hz: float = np.inf
    elliptic: tuple[float, float, float] | None = None

    def _bands(self) -> list[tuple[float, float, float]]:
        """``(level K, f_lo, f_hi)`` per chain, PSD ``K f^4`` on the band (sorted by band)."""
        levels: dict[tuple[float, float], float] = {}
        for h, C in zip(self.table.h, self.table.C, strict=True):
            lo = h * self.speeds.lo_rpm / 60.0
            hi = min(h * self.speeds.hi_rpm / 60.0, self.edge_hz)
            if lo >= hi:
                continue
            K = 60.0**5 * C**2 / (2.0 * h**5 * self.speeds.width_rpm)
            levels[(lo, hi)] = levels.get((lo, hi), 0.0) + K
        return [(K, lo, hi) for (lo, hi), K in sorted(levels.items())]

    def psd(self, f_hz: np.ndarray) -> np.ndarray:
        """PSD of the realization, one axis, shape of ``f_hz`` (``|chain response|^2`` summed)."""
        f = np.asarray(f_hz, dtype=float)
        s = 2j * np.pi * f
        total = np.zeros_like(f)
        for K, lo, hi in self._bands():
            sections, gain = self._chain(K, lo, hi)
            total += np.abs(gain * _sections_response(sections, s)) ** 2
        return total

    def realization(self) -> _SS:
        """(A, B, C, D) from one unit white noise per chain to the summed scalar signal."""
        parts = [self._harmonic(K, lo, hi) for K, lo, hi in self._bands()]
        A = scipy.linalg.block_diag(*[p[0] for p in parts])
        B = scipy.linalg.block_diag(*[p[1] for p in parts])
        C = np.hstack([p[2] for p in parts])
        D = np.hstack([p[3] for p in parts])
        return A, B, C, D

    def _harmonic(self, K: float, lo: float, hi: float) -> _SS:
        sections, gain = self._chain(K, lo, hi)
        sys: _SS = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.eye(1))
        for section in sections:
            sys = _series(sys, _section(*section))
        return sys[0], sys[1], gain * sys[2], gain * sys[3]

    def _chain(self, K: float, lo: float, hi: float) -> tuple[list[tuple], float]:
        """Sections and gain of one chain ``sqrt(K) / (2 pi)^2 s^2 L(s) H(s)``."""
        sections = []
        if lo > 0.0:
            sections += _butterworth(self.order, 2.0 * np.pi * lo, highpass=True)
        w = 2.0 * np.pi * hi
        if self.elliptic is None:
            low = _butterworth(self.order, w, highpass=False)
        else:
            ripple, attenuation, rolloff = self.elliptic
            sections += _elliptic(self.order, ripple, attenuation, w)
            w = rolloff * w
            low = _butterworth(ROLLOFF_ORDER, w, highpass=False)
        # s^2 L(s) = (s^2 / w^2) L(s): the first low-pass section w^2/den becomes s^2/den
        low[0] = (low[0][0], low[0][1], (1.0, 0.0, 0.0))
        return sections + low, np.sqrt(K) * w**2 / (2.0 * np.pi) ** 2


@dataclass(frozen=True)
class QuadraturePair:
    """Two all-pass chains ``A_j(s) = prod (p - s) / (p + s)`` with ~90 deg phase difference.

    Attributes
    ----------
    poles_lead, poles_lag : ndarray
        Section corners (rad/s) of the leading (Fx) and lagging (Fy) chain.
    max_phase_error_deg : float
        Largest deviation of the phase difference from -90 deg over the fitted band, deg.
    band_hz : tuple of float
        Band over which the pair was fitted, Hz.
    """

    poles_lead: np.ndarray
    poles_lag: np.ndarray
    max_phase_error_deg: float
    band_hz: tuple[float, float]

    def phase_difference(self, f_hz: np.ndarray) -> np.ndarray:
        """``arg A_lag - arg A_lead`` at ``f_hz``, rad (target -pi/2)."""
        return _allpass_phase(f_hz, self.poles_lag) - _allpass_phase(f_hz, self.poles_lead)

    def realizations(self) -> tuple[_SS, _SS]:
        """(A, B, C, D) of the lead and lag chains (SISO)."""
        return _allpass_ss(self.poles_lead), _allpass_ss(self.poles_lag)

    def responses(self, f_hz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Complex responses of the lead and lag chains at ``s = 2j pi f``, each (n_f,)."""
        s = 2j * np.pi * np.asarray(f_hz, dtype=float)[:, None]
        return tuple(np.prod((p - s) / (p + s), axis=1) for p in (self.poles_lead, self.poles_lag))


def fit_quadrature_pair(weight_fn, band_hz: tuple[float, float], sections: int) -> QuadraturePair:
    """Fit two all-pass chains whose phase difference is -90 deg over ``band_hz``.

    Parameters
    ----------
    weight_fn : callable
        ``weight_fn(f_hz) -> (n_f,)`` non-negative weight (e.g. the radial PSD): the phase error
        is minimised in the weighted least-squares sense.
    band_hz : (float, float)
        Band of the fit, Hz (> 0).
    sections : int
        First-order sections per chain.
    """
    lo, hi = band_hz
    if not 0.0 < lo < hi:
        raise DisturbanceError(f"quadrature band must satisfy 0 < lo < hi, got {band_hz}")
    f = np.geomspace(lo, hi, 400)
    wt = np.sqrt(np.maximum(np.asarray(weight_fn(f), dtype=float), 0.0))
    wt = wt / wt.max() + 1e-3
    corners = np.log(2.0 * np.pi * np.geomspace(lo, hi, 2 * sections))

    def residual(x: np.ndarray) -> np.ndarray:
        lag, lead = np.exp(x[0::2]), np.exp(x[1::2])
        return wt * (_allpass_phase(f, lag) - _allpass_phase(f, lead) + np.pi / 2.0)

    from scipy.optimize import least_squares

    sol = least_squares(residual, corners, method="lm", max_nfev=2000 * sections)
    lag, lead = np.sort(np.exp(sol.x[0::2])), np.sort(np.exp(sol.x[1::2]))
    err = _allpass_phase(f, lag) - _allpass_phase(f, lead) + np.pi / 2.0
    return QuadraturePair(lead, lag, float(np.degrees(np.max(np.abs(err)))), (lo, hi))


@dataclass(frozen=True)
class ShapingFilter:
    """Shaping filter of a wheel assembly and its fit report.

    Attributes
    ----------
    statespace : control.StateSpace
        Unit-white-noise inputs (one-sided PSD 1 per Hz) to the six RWA channels (body frame).
    fits : dict of str to HarmonicFilters
        Per-axis realizations of ``radial_force``, ``axial_force``, ``radial_torque``.
    pair : QuadraturePair
        All-pass pair of the radial channels.
    options : ShapingOptions
        Options used.
    reference_rms_error : ndarray
        Relative error of each reference-plant output RMS, ``rms_fit / rms_exact - 1``.
    reference_plant : ReferencePlant
        The reference plant of that error.
    """

    statespace: control.StateSpace
    fits: dict[str, HarmonicFilters]
    pair: QuadraturePair
    options: ShapingOptions
    reference_rms_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
    reference_plant: ReferencePlant | None = None

    @property
    def n_states(self) -> int:
        """Number of states."""
        return self.statespace.nstates

    def response(self, f_hz: np.ndarray) -> np.ndarray:
        """Frequency response ``H(2j pi f)``, shape (n_f, 6, n_noise)."""
        A, B, C, D = (
            np.asarray(m)
            for m in (self.statespace.A, self.statespace.B, self.statespace.C, self.statespace.D)
        )
        return _ss_response(A, B, C, D, np.asarray(f_hz, dtype=float))

    def psd(self, f_hz: np.ndarray) -> np.ndarray:
        """Fitted one-sided PSD matrix ``H H^H``, shape (n_f, 6, 6)."""
        H = self.response(f_hz)
        return H @ np.conj(np.transpose(H, (0, 2, 1)))

    def analytic_psd(self, f_hz: np.ndarray, mounts: Sequence[WheelMount]) -> np.ndarray:
        """The filter's one-sided PSD matrix from its factors, shape (n_f, 6, 6), per Hz.

        Equal to `psd` (``H H^H`` of the realization) but O(harmonics) per frequency: per
        wheel, the radial pair is ``P(f) a a^H`` with ``a`` the two all-pass responses.
        ``mounts`` are the assembly's (the realization's) wheel mounts.
        """
        f = np.asarray(f_hz, dtype=float)
        lead, lag = self.pair.responses(f)
        total = np.zeros((f.size, 6, 6), dtype=complex)
        for m in mounts:
            a = np.stack([lead, lag] if m.spin_sense == 1 else [lag, lead], axis=1)
            pair = a[:, :, None] * np.conj(a[:, None, :])
            S = np.zeros((f.size, 6, 6), dtype=complex)
            S[:, 0:2, 0:2] = self.fits["radial_force"].psd(f)[:, None, None] * pair
            S[:, 2, 2] = self.fits["axial_force"].psd(f)
            S[:, 3:5, 3:5] = self.fits["radial_torque"].psd(f)[:, None, None] * pair
            total += m.transform @ S @ m.transform.T
        return total

    def covariance(self) -> np.ndarray:
        """Output covariance of the filter by Lyapunov (noise intensity 1/2), shape (6, 6)."""
        return _lyapunov_output(self.statespace, np.eye(self.statespace.C.shape[0]))


def fit_shaping_filter(
    assembly: WheelAssembly,
    options: ShapingOptions = ShapingOptions(),
    reference: ReferencePlant | None = DEFAULT_REFERENCE,
) -> ShapingFilter:
    """Fit the shaping filter of ``assembly`` and report its error on ``reference``.

    Parameters
    ----------
    assembly : WheelAssembly
        Wheels, mounts and speed range.
    options : ShapingOptions
        Butterworth order and all-pass sections.
    reference : ReferencePlant or None
        Plant on which the relative RMS error is reported (None: skip).
    """
    wheel, speeds = assembly.wheel, assembly.speeds
    fits = {}
    for name in ("radial_force", "axial_force", "radial_torque"):
        table = getattr(wheel, name)
        fits[name] = HarmonicFilters(
            table, speeds, options.order, options.band_edge_hz, _elliptic_design(options)
        )
    top = max(_band(wheel.radial_force, speeds)[1], _band(wheel.radial_torque, speeds)[1])
    top = min(top, options.band_edge_hz)
    low = 0.02 * top if options.quadrature_low_hz is None else options.quadrature_low_hz
    radial_band = (max(speeds.lo_rpm * 1.0 / 60.0, low), top)
    pair = fit_quadrature_pair(
        lambda f: (
            _normalised(table_psd(wheel.radial_force, f, speeds))
            + _normalised(table_psd(wheel.radial_torque, f, speeds))
        ),
        radial_band,
        options.allpass_sections,
    )
    blocks = [_wheel_filter(fits, pair, m.spin_sense, m.transform) for m in assembly.mounts]
    A = scipy.linalg.block_diag(*[b[0] for b in blocks])
    B = scipy.linalg.block_diag(*[b[1] for b in blocks])
    C = np.hstack([b[2] for b in blocks])
    D = np.hstack([b[3] for b in blocks])
    import control

    sys = control.ss(
        A, B, C, D, outputs=list(CHANNELS), inputs=[f"w{k}" for k in range(B.shape[1])]
    )
    shaping = ShapingFilter(sys, fits, pair, options)
    if reference is None:
        return shaping
    return ShapingFilter(
        sys, fits, pair, options, reference_rms_error(shaping, assembly, reference), reference
    )


def reference_rms_error(
    shaping: ShapingFilter, assembly: WheelAssembly, plant: ReferencePlant
) -> np.ndarray:
    """``rms_fit / rms_exact - 1`` per output of ``plant``.

    The exact RMS integrates the tabulated PSD between its band edges (Gauss-Legendre); the fitted
    RMS is the Lyapunov solution of plant x filter, so it includes the fit's out-of-band tail.
    """
    edges = assembly.band_edges()
    exact = response_variance(
        plant, assembly.psd, edges, 1.05 * float(edges.max()), 1.0, rel_step=plant.damping / 2.0
    )
    import control

    series = control.series(shaping.statespace, plant.statespace())
    fitted = np.diag(_lyapunov_output(series, np.eye(plant.n_outputs)))
    return np.sqrt(fitted / exact) - 1.0


# ----- helpers ---------------------------------------------------------------------------------
def _wheel_filter(
    fits: dict[str, HarmonicFilters], pair: QuadraturePair, spin: int, transform: np.ndarray
) -> _SS:
    """One wheel: 3 banks -> (Fx, Fy) pair, Fz, (Tx, Ty) pair; mapped by ``transform``."""
    lead, lag = pair.realizations()
    first, second = (lead, lag) if spin == 1 else (lag, lead)
    parts = [
        _fanout(fits["radial_force"].realization(), first, second),
        fits["axial_force"].realization(),
        _fanout(fits["radial_torque"].realization(), first, second),
    ]
    A = scipy.linalg.block_diag(*[p[0] for p in parts])
    B = scipy.linalg.block_diag(*[p[1] for p in parts])
    C_wheel = scipy.linalg.block_diag(*[p[2] for p in parts])
    D_wheel = scipy.linalg.block_diag(*[p[3] for p in parts])
    # rows so far: Fx, Fy, Fz, Tx, Ty; Tz has no harmonic term
    C_wheel = np.vstack([C_wheel, np.zeros((1, C_wheel.shape[1]))])
    D_wheel = np.vstack([D_wheel, np.zeros((1, D_wheel.shape[1]))])
    return A, B, transform @ C_wheel, transform @ D_wheel


def _fanout(source: _SS, first: _SS, second: _SS) -> _SS:
    """``[first(s); second(s)] source(s)``: one scalar signal through two SISO filters."""
    a = _series(source, first)
    b = _series(source, second)
    n0 = source[0].shape[0]
    # share the source states: stack the two chains' own states after them
    A = scipy.linalg.block_diag(a[0], b[0][n0:, n0:])
    A[a[0].shape[0] :, :n0] = b[0][n0:, :n0]
    B = np.vstack([a[1], b[1][n0:]])
    C = np.zeros((2, A.shape[0]))
    C[0, : a[0].shape[0]] = a[2][0]
    C[1, :n0] = b[2][0, :n0]
    C[1, a[0].shape[0] :] = b[2][0, n0:]
    D = np.vstack([a[3], b[3]])
    return A, B, C, D


def _series(first: _SS, second: _SS) -> _SS:
    """``second(s) first(s)`` (first feeds second)."""
    A1, B1, C1, D1 = first
    A2, B2, C2, D2 = second
    A = np.block([[A1, np.zeros((A1.shape[0], A2.shape[0]))], [B2 @ C1, A2]])
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return A, B, C, D2 @ D1


def _biquad_a(w: float, zeta: float) -> np.ndarray:
    """State matrix with characteristic polynomial ``s^2 + 2 zeta w s + w^2`` (well scaled)."""
    return np.array([[0.0, w], [-w, -2.0 * zeta * w]])


def _allpass_ss(poles: np.ndarray) -> _SS:
    sys: _SS = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.eye(1))
    for p in poles:
        section = (
            np.array([[-p]]),
            np.array([[np.sqrt(2.0 * p)]]),
            np.array([[np.sqrt(2.0 * p)]]),
            -np.eye(1),
        )
        sys = _series(sys, section)
    return sys


def _allpass_phase(f_hz: np.ndarray, poles: np.ndarray) -> np.ndarray:
    w = 2.0 * np.pi * np.asarray(f_hz, dtype=float)[:, None]
    return -2.0 * np.sum(np.arctan(w / poles[None, :]), axis=1)


def _butterworth(order: int, w: float, highpass: bool) -> list[tuple]:
    """Sections ``(w, zeta, numerator)`` of a Butterworth filter at ``w`` rad/s (unit gain).

    ``zeta`` is None for the first-order section of an odd order; numerators are
    ``(n2, n1, n0)`` over ``s^2 + 2 zeta w s + w^2`` or ``(n1, n0)`` over ``s + w``.
    """
    sections = []
    for k in range(order // 2):
        zeta = np.sin(np.pi * (2 * k + 1) / (2 * order))
        sections.append((w, zeta, (1.0, 0.0, 0.0) if highpass else (0.0, 0.0, w**2)))
    if order % 2:
        sections.append((w, None, (1.0, 0.0) if highpass else (0.0, w)))
    return sections


def _elliptic(order: int, ripple_db: float, attenuation_db: float, w: float) -> list[tuple]:
    """Sections ``(w, zeta, numerator)`` of an even-order elliptic low-pass centred on ``w``.

    The transition band ``[w_p, w_s]`` (pass-band edge to the first frequency at the stop-band
    level) has its geometric centre at ``w`` rad/s; the gain is scaled so that ``|L|^2``
    ripples symmetrically (in dB) about 1 over the pass band.
    """
    from scipy.signal import ellip

    z, p, k = ellip(order, ripple_db, attenuation_db, 1.0, analog=True, output="zpk")
    x = np.geomspace(1.0, 4.0, 40001)
    mag2 = np.abs(k * _zpk_response(z, p, 1j * x)) ** 2
    stop = x[np.argmax(mag2 <= 10.0 ** (-attenuation_db / 10.0) * (1.0 + 1e-6))]
    scale = w / np.sqrt(stop)
    poles = sorted((q for q in p if q.imag > 0), key=lambda q: q.imag)
    zeros = sorted((q for q in z if q.imag > 0), key=lambda q: q.imag)
    # unit DC gain per section; the prototype's DC level 10^(-ripple/20) is the bottom of the
    # ripple: 10^(-ripple/40) centres it
    level = 10.0 ** (-ripple_db / 40.0)
    sections = []
    for pole, zero in zip(poles, zeros, strict=True):
        wn, wz = abs(pole) * scale, abs(zero) * scale
        sections.append((wn, -pole.real / abs(pole), (wn**2 / wz**2, 0.0, wn**2)))
    first = sections[0]
    sections[0] = (first[0], first[1], tuple(level * c for c in first[2]))
    return sections


def _zpk_response(z: np.ndarray, p: np.ndarray, s: np.ndarray) -> np.ndarray:
    return np.prod(s[:, None] - z[None], axis=1) / np.prod(s[:, None] - p[None], axis=1)


def _sections_response(sections: list[tuple], s: np.ndarray) -> np.ndarray:
    """Product of the sections' responses (see `_butterworth`) at complex ``s``."""
    out = np.ones_like(s)
    for w, zeta, num in sections:
        if zeta is None:
            out = out * (num[0] * s + num[1]) / (s + w)
        else:
            out = out * (num[0] * s**2 + num[1] * s + num[2]) / (s**2 + 2 * zeta * w * s + w**2)
    return out


def _section(w: float, zeta: float | None, num: tuple[float, ...]) -> _SS:
    """Well-scaled realization of one section (see `_butterworth`)."""
    if zeta is None:
        n1, n0 = num
        r = np.sqrt(w)
        return np.array([[-w]]), np.array([[r]]), np.array([[(n0 - n1 * w) / r]]), np.array([[n1]])
    n2, n1, n0 = num
    C = np.array([[(n0 - n2 * w**2) / w, n1 - n2 * 2.0 * zeta * w]])
    return _biquad_a(w, zeta), np.array([[0.0], [1.0]]), C, np.array([[n2]])


def _elliptic_design(options: ShapingOptions) -> tuple[float, float, float] | None:
    if options.edge != "elliptic":
        return None
    return (options.ripple_db, options.attenuation_db, options.rolloff_factor)


def _band(table: HarmonicTable, speeds: SpeedRange) -> tuple[float, float]:
    return (table.h_array.min() * speeds.lo_rpm / 60.0, table.h_array.max() * speeds.hi_rpm / 60.0)


def _normalised(p: np.ndarray) -> np.ndarray:
    return p / max(float(p.max()), 1e-300)


def _ss_response(A, B, C, D, f: np.ndarray) -> np.ndarray:
    lam, V = np.linalg.eig(A)
    Bm = np.linalg.solve(V, B)
    Cm = C @ V
    s = 2j * np.pi * f[:, None]
    return np.einsum("ok,fk,kj->foj", Cm, 1.0 / (s - lam[None, :]), Bm) + D[None]


def _lyapunov_output(sys: control.StateSpace, select: np.ndarray) -> np.ndarray:
    A, B, C = (np.asarray(m) for m in (sys.A, sys.B, sys.C))
    X = scipy.linalg.solve_continuous_lyapunov(A, -0.5 * B @ B.T)
    Cs = select @ C
    return Cs @ X @ Cs.T
