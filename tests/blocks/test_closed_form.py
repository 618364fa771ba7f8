"""Closed-form modal band integrals and the closed-form analysis of an open-loop modal chain,
against dense adaptive quadrature (1e-10) on a synthetic modal plant with rigid-body modes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from blocks import (
    Block,
    Diagram,
    FunctionSpectrum,
    GainBlock,
    LineSpectrum,
    Port,
    PowerBand,
    SourceBlock,
    TabulatedSpectrum,
    WhiteSpectrum,
    analyze,
    closed_form_analysis,
)
from blocks.block import ChannelFilter
from blocks.errors import PerformanceError
from blocks.modal_integrals import ModalPoles, band_integrals, modal_band_variance
from blocks.spectra import SpectrumError, clipped_bands, power_band_psd

TWO_PI = 2 * np.pi
LOADS = Port("u", ("u0", "u1", "u2", "u3"), "N")
MOTION = Port("q", tuple(f"q{k}" for k in range(5)), "m")
PERF = Port("y", ("y0", "y1", "y2"), "m")


def _g(omega: np.ndarray, zeta: np.ndarray, f: np.ndarray) -> np.ndarray:
    """The oracle: ``1 / (w_k^2 - w^2 + 2 j zeta_k w_k w)``, (n_f, n_modes)."""
    w = TWO_PI * np.asarray(f, float)[:, None]
    return 1.0 / (omega**2 - w**2 + 2j * zeta * omega * w)


class Modal(Block):
    """``C diag(g) B`` with the oracle's g (a test-local modal block)."""

    def __init__(self, freqs_hz, zeta, C, B, static=0.0):
        super().__init__("plant", [LOADS], [MOTION])
        self.f, self.z, self.C, self.B, self.static = freqs_hz, zeta, C, B, static

    natural_frequencies_hz = property(lambda self: self.f)
    damping_ratios = property(lambda self: self.z)

    def modal_terms(self, f_hz):
        return _g(TWO_PI * self.f, self.z, f_hz) + self.static, self.C, self.B

    def _response(self, f):
        g, C, B = self.modal_terms(f)
        return np.einsum("ik,fk,kj->fij", C, g, B)

    @property
    def feedthrough(self):
        return False


@pytest.fixture(scope="module")
def modes():
    """2 rigid + 12 flexible modes 0.5-60 Hz (two nearly coincident), damping 0.1-5 %."""
    rng = np.random.default_rng(3)
    f = np.r_[0.0, 0.0, np.sort(np.r_[rng.uniform(0.5, 60, 10), 17.0, 17.02])]
    zeta = np.r_[0.0, 0.0, rng.uniform(0.001, 0.05, f.size - 2)]
    return f, zeta


def _spectrum_bands(size: int, seed: int) -> list[PowerBand]:
    """Two overlapping f^4 bands (one from 0 Hz), a white band and an f^2 band."""
    rng = np.random.default_rng(seed)
    out = []
    for lo, hi, p in [(0.0, 40.0, 4), (12.0, 90.0, 4), (2.0, 70.0, 0), (5.0, 30.0, 2)]:
        A = rng.standard_normal((size, size)) + 1j * rng.standard_normal((size, size))
        out.append(PowerBand(lo, hi, p, A @ A.conj().T / 60.0**p))
    return out


def _quadrature(H, bands, f_lo, f_hi, breaks):
    """``int diag(H S H^H) df`` per output by adaptive quadrature, H(f) -> (n_out, n_in)."""

    def integrand(f, i):
        S = sum(b.level * f**b.power for b in bands if b.lo_hz <= f <= b.hi_hz)
        h = H(f)[i]
        return float(np.real(h @ np.asarray(S) @ h.conj())) if np.ndim(S) else 0.0

    points = sorted({x for x in breaks if f_lo < x < f_hi})
    return np.array(
        [
            quad(
                integrand, f_lo, f_hi, args=(i,), points=points, limit=4000, epsabs=0, epsrel=1e-13
            )[0]
            for i in range(H(1.0).shape[0])
        ]
    )


# ----- the integrals ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("f_lo", "f_hi", "power"),
    [(0.0, 80.0, 4), (0.3, 80.0, 0), (3.0, 45.0, 1), (10.0, 30.0, 3), (0.2, 70.0, 2)],
)
def test_band_integrals_match_quadrature_with_rigid_modes(modes, f_lo, f_hi, power):
    """Every pair (rigid-rigid, rigid-flexible, flexible-flexible), exponents 0-4."""
    f, zeta = modes
    J = band_integrals(TWO_PI * f, zeta, f_lo, f_hi, power)
    breaks = [*f, f_lo, f_hi]
    for k, n in [(0, 1), (0, 5), (5, 0), (3, 3), (8, 9), (12, 13), (13, 2)]:

        def part(x, fn, k=k, n=n):
            g = _g(TWO_PI * f, zeta, np.array([x]))[0]
            return fn(x**power * g[k] * np.conj(g[n]))

        pts = sorted({x for x in breaks if f_lo < x < f_hi})
        tol = 1e-13 * abs(J[k, n])  # an absolute floor: the imaginary part of J_kk is 0
        ref = [
            quad(part, f_lo, f_hi, args=(fn,), points=pts, limit=4000, epsabs=tol, epsrel=1e-13)[0]
            for fn in (np.real, np.imag)
        ]
        np.testing.assert_allclose(
            [J[k, n].real, J[k, n].imag], ref, rtol=1e-10, atol=1e-10 * abs(J[k, n])
        )


def test_integrals_are_hermitian_and_additive_over_bands(modes):
    f, zeta = modes
    J = band_integrals(TWO_PI * f, zeta, 1.0, 50.0, 4)
    np.testing.assert_allclose(J, J.conj().T, rtol=1e-12, atol=1e-12 * np.abs(J).max())
    split = band_integrals(TWO_PI * f, zeta, 1.0, 20.0, 4) + band_integrals(
        TWO_PI * f, zeta, 20.0, 50.0, 4
    )
    np.testing.assert_allclose(split, J, rtol=1e-10, atol=1e-12 * np.abs(J).max())


def test_fast_variance_equals_the_full_matrix_sum(modes):
    """`ModalPoles.variance` (O(n) per band) equals ``sum C C G J`` with the full J, and the
    per-mode contributions sum to it."""
    f, zeta = modes
    rng = np.random.default_rng(5)
    C, B = rng.standard_normal((3, f.size)), rng.standard_normal((f.size, 4))
    bands = [(b.lo_hz + 0.1, b.hi_hz, b.power, b.level) for b in _spectrum_bands(4, 1)]
    poles = ModalPoles.of(TWO_PI * f, zeta)
    fast = poles.variance(C, B, bands)
    full = sum(
        np.einsum("ik,kn,in->i", C, (B @ S @ B.T) * poles.integrals(lo, hi, p), C).real
        for lo, hi, p, S in bands
    )
    np.testing.assert_allclose(fast, full, rtol=1e-12)
    per_mode = sum(
        (C * (C @ ((B @ S @ B.T) * poles.integrals(lo, hi, p)).T)).real for lo, hi, p, S in bands
    )  # the DOCS definition from the full J
    modes = poles.mode_variance(C, B, bands)
    np.testing.assert_allclose(modes, per_mode, rtol=1e-10, atol=1e-12 * np.abs(per_mode).max())
    np.testing.assert_allclose(modes.sum(axis=1), fast, rtol=1e-12)
    lo, hi, p, S = bands[0]
    one = modal_band_variance(TWO_PI * f, zeta, C, B, S, lo, hi, p)
    np.testing.assert_allclose(one, poles.variance(C, B, bands[:1]), rtol=1e-14)


@pytest.mark.parametrize(
    ("omega", "zeta", "band", "power", "needle"),
    [
        ([-1.0, 1.0], [0.01, 0.01], (0, 1), 0, "omega >= 0"),
        ([1.0, 2.0], [0.0, 0.01], (0, 1), 0, "zeta"),
        ([1.0], [0.01], (2, 1), 0, "band"),
        ([1.0], [0.01], (0, 1), 5, "power"),
        ([0.0, 1.0], [0.0, 0.01], (0, 1), 2, "rigid-body modes"),
    ],
)
def test_bad_input_is_named(omega, zeta, band, power, needle):
    with pytest.raises(PerformanceError, match=needle):
        band_integrals(np.array(omega), np.array(zeta), *band, power)


# ----- the spectra -----------------------------------------------------------------------------
def test_power_bands_of_the_library_spectra():
    white = WhiteSpectrum([1.0, 2.0], band=(0.5, 9.0))
    (b,) = white.power_bands
    assert (b.lo_hz, b.hi_hz, b.power) == (0.5, 9.0, 0)
    np.testing.assert_array_equal(b.level, np.diag([1.0, 2.0]))
    f = np.array([0.7, 3.0, 8.0])
    np.testing.assert_allclose(power_band_psd(white.power_bands, f, 2), white(f), rtol=1e-15)
    (s,) = white.scaled(3.0).power_bands
    np.testing.assert_allclose(s.level, 3 * b.level)
    assert LineSpectrum([2.0], np.ones((1, 1, 1))).power_bands == ()
    assert TabulatedSpectrum(f, np.ones((3, 1))).power_bands is None
    assert clipped_bands(white.power_bands, 1.0, 20.0)[0].lo_hz == 1.0
    assert clipped_bands(white.power_bands, 10.0, 20.0) == []


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        ((2.0, 1.0, 0, np.eye(1)), "lo_hz < hi_hz"),
        ((0.0, 1.0, -1, np.eye(1)), "power"),
        ((0.0, 1.0, 0, -np.eye(1)), "positive semidefinite"),
        ((0.0, 1.0, 0, np.ones(2)), "square"),
    ],
)
def test_bad_power_band_is_named(args, needle):
    with pytest.raises(SpectrumError, match=needle):
        PowerBand(*args)


def test_function_spectrum_rejects_bands_of_another_size():
    with pytest.raises(SpectrumError, match="2x2"):
        FunctionSpectrum(lambda f: f, 2, power_bands=[PowerBand(0.0, 1.0, 0, np.eye(3))])


# ----- the diagram -----------------------------------------------------------------------------
def _chain(modes, bands, static=0.0, bypass=False, feedback=False, dynamic=False) -> Diagram:
    """source (4) -> mix gain -> modal plant -> Cmatrix gain (3 outputs); optionally a direct
    path source -> outputs, a gain feedback plant -> plant input, or a lag after the Cmatrix."""
    f, zeta = modes
    rng = np.random.default_rng(7)
    C_m, B_m = rng.standard_normal((5, f.size)), rng.standard_normal((f.size, 4))
    src = Port("w", LOADS.labels, "N")
    spectrum = FunctionSpectrum(
        lambda x: power_band_psd(bands, x, 4),
        4,
        sorted({e for b in bands for e in (b.lo_hz, b.hi_hz) if e > 0}),
        power_bands=bands,
    )
    d = Diagram("chain")
    d.add(SourceBlock("src", src, spectrum))
    d.add(GainBlock("mix", rng.standard_normal((4, 4)), [src], [LOADS]))
    d.add(Modal(f, zeta, C_m, B_m, static))
    d.add(GainBlock("cmat", rng.standard_normal((3, 5)), [MOTION], [PERF]))
    d.connect("src.w", "mix.w")
    d.connect("plant.q", "cmat.q")
    out = "cmat.y"
    if feedback:
        back = LOADS.renamed("b")
        d.add(GainBlock("path", 1e-3 * np.ones((4, 5)), [MOTION], [back]))
        d.add(GainBlock("sum", np.hstack([np.eye(4), np.eye(4)]), [LOADS, back], [LOADS]))
        d.connect("plant.q", "path.q")
        d.connect("path.b", "sum.b")
        d.connect("mix.u", "sum.u")
        d.connect("sum.u", "plant.u")
    else:
        d.connect("mix.u", "plant.u")
    if bypass:
        direct = PERF.renamed("d")
        d.add(GainBlock("path", np.ones((3, 4)), [src], [direct]))
        d.add(GainBlock("out", np.hstack([np.eye(3), np.eye(3)]), [PERF, direct], [PERF]))
        d.connect("src.w", "path.w")
        d.connect("path.d", "out.d")
        d.connect("cmat.y", "out.y")
        out = "out.y"
    if dynamic:
        d.add(ChannelFilter_("lag", PERF))
        d.connect("cmat.y", "lag.y")
        out = "lag.y"
    d.export_output(out, prefix="")
    return d


class ChannelFilter_(ChannelFilter):
    """A first-order lag per channel (a dynamic block)."""

    def __init__(self, name, port):
        super().__init__(name, port, port, {"corner_hz": 5.0})

    def coefficients(self):
        w = TWO_PI * self._parameters["corner_hz"]
        return np.array([w]), np.array([1.0, w])


def _chain_quadrature(d: Diagram, bands, f_lo, f_hi, breaks):
    return _quadrature(lambda x: analyze_free_response(d, x), bands, f_lo, f_hi, breaks)


def analyze_free_response(d: Diagram, x: float) -> np.ndarray:
    """Source -> outputs response at one frequency, straight from the blocks' matrices."""
    mix, cmat, plant = d.block("mix").matrix, d.block("cmat").matrix, d.block("plant")
    g, C, B = plant.modal_terms(np.array([x]))
    return cmat @ C @ np.diag(g[0]) @ B @ mix


@pytest.mark.parametrize("band", [(0.0, 100.0), (0.4, 55.0)])
def test_chain_variance_matches_quadrature(modes, band):
    """A source of f^4, f^2 and white bands (some overlapping, one from 0 Hz) through gains,
    a modal plant with rigid-body modes and a Cmatrix: 1e-10 against adaptive quadrature."""
    bands = _spectrum_bands(4, 2)
    if band[0] == 0.0:  # rigid modes under white noise from 0 Hz diverge: f^4 bands only
        bands = [b for b in bands if b.power == 4]
    d = _chain(modes, bands)
    res = closed_form_analysis(d, band, modes=True)
    edges = [e for b in bands for e in (b.lo_hz, b.hi_hz)] + list(modes[0])
    ref = _chain_quadrature(d, bands, *band, edges)
    np.testing.assert_allclose(res.variance, ref, rtol=1e-10, atol=0)
    np.testing.assert_allclose(res.rms, np.sqrt(ref), rtol=1e-10)
    np.testing.assert_allclose(res.mode_variance.sum(axis=1), res.variance, rtol=1e-12)
    assert res.output_names == ("y0", "y1", "y2") and res.band_hz == band


def test_chain_agrees_with_the_grid_engine_as_the_grid_is_refined(modes):
    """The trapezoid engine converges to the closed form (error ~ h^2)."""
    bands = [b for b in _spectrum_bands(4, 2) if b.power == 4]
    d = _chain(modes, bands)
    band = (0.5, 80.0)
    exact = closed_form_analysis(d, band).variance
    edges = [e for b in bands for e in (b.lo_hz, b.hi_hz) if band[0] < e < band[1]]
    err = []
    for n in (4000, 16000):
        f = np.unique(np.r_[np.geomspace(*band, n), edges, np.nextafter(edges, 0)])
        err.append(np.max(np.abs(analyze(d, f, check_stability=False).variance / exact - 1)))
    assert err[1] < err[0] / 8 and err[1] < 1e-4


def test_exported_white_input_and_lines_are_exact(modes):
    """A white exported input (``input_spectra``) and a line source: the lines add exactly as
    in the grid engine, the white part matches quadrature."""
    f = modes[0]
    d = _chain(modes, [PowerBand(1.0, 2.0, 0, np.eye(4))])
    u = d.variant(disable=["src"], name="u")
    u.export_input("mix.w", prefix="")
    white = WhiteSpectrum(2.0, 4, band=(0.3, 40.0))
    res = closed_form_analysis(u, (0.3, 40.0), {"mix.w": white})
    breaks = list(f)
    ref = _quadrature(lambda x: analyze_free_response(u, x), white.power_bands, 0.3, 40.0, breaks)
    np.testing.assert_allclose(res.variance, ref, rtol=1e-10)
    lines = LineSpectrum([3.0, 17.01], np.stack([np.eye(4), 2 * np.eye(4)]))
    tone = d.variant(name="tone")
    tone.replace(SourceBlock("src", Port("w", LOADS.labels, "N"), lines))
    exact = closed_form_analysis(tone, (0.3, 40.0))
    grid = analyze(tone, np.geomspace(0.3, 40.0, 50), check_stability=False)
    np.testing.assert_allclose(exact.variance, grid.variance, rtol=1e-12)
    np.testing.assert_array_equal(exact.line_variance, exact.variance)


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"static": 1e-6}, "not the second-order modes"),
        ({"bypass": True}, "other than through 'plant'"),
        ({"feedback": True}, "not a constant real gain"),
        ({"dynamic": True}, "block 'lag' .* is dynamic"),
    ],
)
def test_what_is_not_an_open_loop_modal_chain_is_refused(modes, kwargs, needle):
    d = _chain(modes, [PowerBand(1.0, 20.0, 4, np.eye(4) * 1e-6)], **kwargs)
    with pytest.raises(PerformanceError, match=needle):
        closed_form_analysis(d, (0.5, 30.0))


def test_bad_band_and_spectra_are_named(modes):
    d = _chain(modes, [PowerBand(0.0, 20.0, 0, np.eye(4))])
    with pytest.raises(PerformanceError, match="rigid-body modes under a spectrum f\\^0"):
        closed_form_analysis(d, (0.0, 30.0))
    with pytest.raises(PerformanceError, match="band must satisfy"):
        closed_form_analysis(d, (3.0, 1.0))
    tab = d.variant(name="tab")
    f = np.geomspace(0.1, 10, 5)
    tab.replace(
        SourceBlock("src", Port("w", LOADS.labels, "N"), TabulatedSpectrum(f, np.ones((5, 4))))
    )
    with pytest.raises(PerformanceError, match="spectrum of src .*TabulatedSpectrum.*power_bands"):
        closed_form_analysis(tab, (0.5, 30.0))
