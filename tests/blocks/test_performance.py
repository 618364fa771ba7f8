"""Performance analysis: PSD integration against Lyapunov, mode contributions, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from _synthetic import SyntheticModalPlant, flexible_loop

from blocks import Diagram, FunctionSpectrum, GainBlock, Port, SourceBlock, WhiteSpectrum
from blocks.assembly import assemble
from blocks.errors import PerformanceError
from blocks.frequency import frequency_response
from blocks.lyapunov import lyapunov_rms
from blocks.performance import UnstableError, analyze
from blocks.plots import plot_cumulative_rms, plot_mode_contributions, plot_psd, plot_transfer
from blocks.spectra import SpectrumError

LEVELS = [1.0, 2.0, 1.0, 0.5, 0.5, 0.3]
WHITE = {"iso.u": WhiteSpectrum(LEVELS)}


@pytest.fixture(scope="module")
def loop30():
    return flexible_loop(n_modes=30, n_perf=4, zeta=1e-3)


@pytest.fixture(scope="module")
def result30(loop30):
    return analyze(loop30, input_spectra=WHITE, modal=True)


def test_psd_rms_matches_lyapunov_with_automatic_grid(loop30, result30):
    lyap = lyapunov_rms(loop30, input_spectra=WHITE)
    assert lyap.residual < 1e-8
    np.testing.assert_allclose(result30.rms, lyap.rms, rtol=1e-4)
    # the estimate also says the grid is adequate (its bound property is tested against an
    # exact integral in test_freqgrid; here both answers agree to ~1e-8, the reference's level)
    assert np.all(result30.rms_error < 1e-4 * result30.rms)


@pytest.mark.slow
def test_psd_rms_matches_lyapunov_300_modes():
    d = flexible_loop(n_modes=300, zeta=1e-3)
    res = analyze(d, input_spectra=WHITE, modal=False)
    lyap = lyapunov_rms(d, input_spectra=WHITE)
    np.testing.assert_allclose(res.rms, lyap.rms, rtol=1e-4)


def test_assemble_equals_interconnect(loop30):
    A, B, C, D = assemble(loop30)
    sys = loop30.to_statespace()
    for ours, theirs in zip((A, B, C, D), (sys.A, sys.B, sys.C, sys.D), strict=True):
        np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-9 * np.abs(theirs).max())


def test_psd_is_t_s_t_conjugate(loop30, result30):
    k = slice(100, 4000, 700)
    T = frequency_response(loop30, result30.f_hz[k], inputs=["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"])
    S = np.diag(LEVELS)
    expected = T.data @ S @ np.conj(np.swapaxes(T.data, 1, 2))
    np.testing.assert_allclose(result30.psd[k], expected, rtol=1e-12, atol=0)
    np.testing.assert_array_equal(
        result30.transfer("Fy", "OPD2"), result30.transfer_data.data[:, 2, 1]
    )


def test_cumulative_variance_ends_at_variance(result30):
    cum = result30.cumulative_variance()
    np.testing.assert_allclose(cum[-1], result30.variance, rtol=1e-12)
    assert np.all(np.diff(cum, axis=0) >= 0)
    np.testing.assert_allclose(result30.cumulative_rms()[-1], result30.rms, rtol=1e-12)


def test_mode_contributions_sum_to_total(result30):
    assert result30.mode_variance.shape == (4, 30)
    np.testing.assert_allclose(result30.nonmodal_variance, 0, atol=1e-10 * result30.variance.max())
    np.testing.assert_allclose(result30.mode_fraction().sum(axis=1), 1, rtol=1e-10)


def test_mode_contributions_match_explicit_modal_split():
    # open loop: H_k = OC(f) Cmat c_k g_k b_k^T ISO(f); sigma2_ik = int Re[(H_k S H^H)_ii] df
    d = flexible_loop(n_modes=12, n_perf=3, zeta=5e-3, acs=False)
    res = analyze(d, input_spectra=WHITE, modal=True)
    f = res.f_hz
    plant, cmat = d.block("plant"), d.block("cmat").matrix
    g, C, B = plant.modal_terms(f)
    iso, oc = d.block("iso").scalar_response(f), d.block("oc").scalar_response(f)
    S = np.diag(LEVELS)
    H = res.transfer_data.data
    expected = np.zeros((3, 12))
    for k in range(12):
        Hk = (oc * iso * g[:, k])[:, None, None] * np.outer(cmat @ C[:54, k], B[k, :6])[None]
        dens = np.einsum("fij,jl,fil->fi", Hk, S, np.conj(H)).real
        expected[:, k] = np.trapezoid(dens, f, axis=0)
    np.testing.assert_allclose(res.mode_variance, expected, rtol=1e-9, atol=1e-12 * expected.max())


def test_nonmodal_variance_is_the_path_bypassing_the_plant():
    d = flexible_loop(n_modes=20, n_perf=3, zeta=1e-2, noise_rms=1e-4)
    full = analyze(d, input_spectra=WHITE, modal=True)
    noise_only = analyze(d, full.f_hz, modal=False)
    # nonmodal = total - sum of modes: compare at the rounding level of the total
    err = np.abs(full.nonmodal_variance - noise_only.variance)
    assert np.all(err <= 1e-11 * full.variance)
    assert np.all(noise_only.variance > 1e3 * err)


def test_independent_sources_add():
    d = flexible_loop(n_modes=20, n_perf=3, noise_rms=1e-4)
    f = np.geomspace(0.01, 3000, 2000)
    kw = {"check_stability": False, "modal": False}
    both = analyze(d, f, WHITE, **kw).variance
    noise = analyze(d, f, **kw).variance
    dist = analyze(d.variant(["noise"]), f, WHITE, **kw).variance
    np.testing.assert_allclose(both, noise + dist, rtol=1e-12)


def test_cross_spectrum_enters_the_psd():
    d = flexible_loop(n_modes=10, n_perf=2, acs=False)
    f = np.geomspace(0.1, 100, 50)
    c = 0.3 + 0.4j
    M = np.diag(np.array(LEVELS, complex))
    M[0, 1], M[1, 0] = c, np.conj(c)
    spec = FunctionSpectrum(lambda ff: np.broadcast_to(M, (ff.size, 6, 6)).copy(), 6)
    res = analyze(d, f, {"iso.u": spec}, modal=False)
    T = res.transfer_data.data
    np.testing.assert_allclose(res.psd, T @ M @ np.conj(np.swapaxes(T, 1, 2)), rtol=1e-12)


# ----- bad input ------------------------------------------------------------------------------
def test_wrong_size_spectrum():
    d = flexible_loop(n_modes=5, n_perf=2)
    with pytest.raises(PerformanceError, match=r"iso\.u has size 3, expected 6"):
        analyze(d, input_spectra={"iso.u": WhiteSpectrum(1.0, size=3)})
    with pytest.raises(PerformanceError, match="not exported input ports"):
        analyze(d, input_spectra={"plant.u": WhiteSpectrum(1.0, size=6)})


@pytest.mark.parametrize(
    ("matrix", "match"),
    [
        (np.diag([1.0, 1, 1, 1, 1, 1]) + np.eye(6, k=1), "not Hermitian"),
        (np.diag([1.0, -1, 1, 1, 1, 1]), "negative"),
    ],
)
def test_bad_psd_values(matrix, match):
    d = flexible_loop(n_modes=5, n_perf=2)

    class Raw(FunctionSpectrum):  # a spectrum that skips its own checks
        def _evaluate(self, f):
            return np.broadcast_to(matrix, (f.size, 6, 6)).astype(complex)

    with pytest.raises(PerformanceError, match=match) as err:
        analyze(d, np.geomspace(1, 10, 20), input_spectra={"iso.u": Raw(None, 6)})
    assert "iso.u" in str(err.value)


def test_source_spectrum_of_wrong_shape_names_the_source():
    d = flexible_loop(n_modes=5, n_perf=2, noise_rms=1e-3)
    bad = FunctionSpectrum(lambda f: np.ones((f.size, 3, 3), complex), 2)
    d.replace(SourceBlock("noise", d.block("noise").outputs[0], bad))
    with pytest.raises(PerformanceError, match=r"spectrum of noise.*\(20, 3, 3\)"):
        analyze(d, np.geomspace(1, 10, 20))


def test_bad_grid_is_rejected():
    d = flexible_loop(n_modes=5, n_perf=2)
    with pytest.raises(PerformanceError, match="increasing"):
        analyze(d, np.array([1.0, 3.0, 2.0]), WHITE)
    with pytest.raises(PerformanceError, match="> 0"):
        analyze(d, np.array([0.0, 1.0, 2.0]), WHITE)


def test_no_stochastic_input():
    with pytest.raises(PerformanceError, match="no stochastic input"):
        analyze(flexible_loop(n_modes=5, n_perf=2))


def unstable_loop():
    d = flexible_loop(n_modes=10, n_perf=2)
    d.replace(GainBlock("act", -np.eye(3), d.block("act").inputs, d.block("act").outputs))
    return d


def test_unstable_loop_is_refused_listing_poles():
    with pytest.raises(UnstableError, match=r"unstable closed loop.*unstable pole\(s\)") as err:
        analyze(unstable_loop(), input_spectra=WHITE)
    assert "j" in str(err.value).split("(rad/s):")[1]
    with pytest.raises(UnstableError, match="unstable or marginal"):
        lyapunov_rms(unstable_loop(), input_spectra=WHITE)


def test_rigid_body_double_pole_is_marginal_not_unstable():
    # a free mode (0 Hz) the output does not see: RMS is finite, Lyapunov is refused
    x, y = Port("x", ("a", "b")), Port("y", ("p",))
    B = np.array([[1.0, 0.5], [0.3, 1.0], [1.0, -0.2]])
    C = np.array([[0.0, 1.0, 0.7]])
    d = Diagram("free")
    d.add(SyntheticModalPlant("plant", np.array([0.0, 2.0, 5.0]), 0.01, B, C, [x], [y]))
    d.export_input("plant.x", prefix="")
    d.export_output("plant.y", prefix="")
    white = {"plant.x": WhiteSpectrum([1.0, 2.0])}
    res = analyze(d, input_spectra=white, modal=True)
    assert res.marginal_poles.size == 2
    np.testing.assert_allclose(res.mode_variance[0, 0], 0, atol=1e-12 * res.variance[0])
    with pytest.raises(UnstableError, match="marginal"):
        lyapunov_rms(d, input_spectra=white)


def test_lyapunov_rejects_non_white_inputs():
    d = flexible_loop(n_modes=5, n_perf=2)
    with pytest.raises(PerformanceError, match="full-band WhiteSpectrum"):
        lyapunov_rms(d, input_spectra={"iso.u": WhiteSpectrum(1.0, size=6, band=(0, 10))})


def test_plots_draw(result30):
    ax = plot_psd(result30, ["OPD0", "OPD1"], scale=1e9, unit="nm")
    assert len(ax.lines) == 2
    assert len(plot_cumulative_rms(result30).lines) == 4
    assert len(plot_transfer(result30, "Fx", "OPD0").lines) == 1
    assert len(plot_mode_contributions(result30, "OPD0", top=5).patches) == 5


@pytest.mark.parametrize("spectrum_class", ["white", "function"])
def test_auto_psd_is_the_diagonal_and_checks_it(spectrum_class):
    f = np.array([0.5, 1.0, 20.0])
    M = np.array([[2.0, 1j], [-1j, 3.0]])
    spec = (
        WhiteSpectrum(M)
        if spectrum_class == "white"
        else FunctionSpectrum(lambda ff: np.broadcast_to(M, (ff.size, 2, 2)).copy(), 2)
    )
    np.testing.assert_array_equal(spec.auto_psd(f), np.einsum("fii->fi", spec(f)).real)
    assert spec.auto_psd(f).dtype == float
    negative = FunctionSpectrum(lambda ff: np.broadcast_to(-M, (ff.size, 2, 2)).copy(), 2)
    with pytest.raises(SpectrumError, match="auto-spectra must be real and >= 0"):
        negative.auto_psd(f)
    nan = FunctionSpectrum(lambda ff: np.full((ff.size, 2, 2), np.nan, complex), 2)
    with pytest.raises(SpectrumError, match="non-finite"):
        nan.auto_psd(f)
