"""Sources' shaping filters in the frequency domain (`blocks.shaping`) and Lyapunov RMS with
rigid-body (marginal) poles (`blocks.lyapunov.stable_covariance`)."""

import control as ct
import numpy as np
import pytest
import scipy.linalg

from blocks import Diagram, FunctionSpectrum, Port, SourceBlock, StateSpaceBlock, analyze
from blocks.freqgrid import frequency_grid
from blocks.lyapunov import lyapunov_rms, stable_covariance
from blocks.shaping import StateSpaceSpectrum, shaping_spectrum, with_shaping_spectra
from blocks.stability import UnstableError

F = Port("f", ("F",), "N")
X = Port("x", ("x", "q"), "m")
W0 = 2 * np.pi * 3.0  # filter corner, rad/s
W1, Z1 = 2 * np.pi * 5.0, 0.02  # flexible mode


def _filter(zeros_at_origin: bool) -> ct.StateSpace:
    """``s^2 / ((s^2 + w s + w^2)(s + w))`` (PSD ~ f^4 at low frequency) or ``w^3 / ...``."""
    num = [1.0, 0.0, 0.0] if zeros_at_origin else [W0**3]
    return ct.ss(ct.tf(num, np.polymul([1.0, W0, W0**2], [1.0, W0])))


def _source(zeros_at_origin: bool) -> SourceBlock:
    """A source whose 'exact' spectrum is a brick wall (not the filter's PSD)."""
    brick = FunctionSpectrum(
        lambda f: (f < 3.0)[:, None, None] * (f**4 / 81.0)[:, None, None], 1, (3.0,), (0.0, 3.0)
    )
    return SourceBlock("src", F, brick, _filter(zeros_at_origin))


def _plant() -> StateSpaceBlock:
    """A free mass (rigid mode x) and a flexible mode q, both driven by F."""
    A = np.zeros((4, 4))
    A[0, 1] = 1.0
    A[2:, 2:] = [[0.0, 1.0], [-(W1**2), -2 * Z1 * W1]]
    B = np.array([[0.0], [1.0], [0.0], [1.0]])
    C = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    return StateSpaceBlock("plant", (A, B, C, np.zeros((2, 1))), [F], [X])


def _diagram(zeros_at_origin: bool = True) -> Diagram:
    d = Diagram("rigid")
    d.add(_source(zeros_at_origin))
    d.add(_plant())
    d.connect("src.f", "plant.f")
    d.export_output("plant.x", prefix="")
    d.validate()
    return d


def test_state_space_spectrum_is_squared_magnitude():
    sys = ct.ss(ct.tf([2.0], [1.0, 3.0]))
    f = np.array([0.01, 0.1, 1.0, 10.0])
    S = StateSpaceSpectrum(sys)(f)
    assert np.allclose(S[:, 0, 0], 4.0 / (9.0 + (2 * np.pi * f) ** 2), rtol=1e-12)


def test_with_shaping_spectra_swaps_the_spectrum_only():
    d = _diagram()
    fitted = with_shaping_spectra(d)
    src = fitted.block("src")
    f = np.array([0.5, 2.0, 7.0])
    H = _filter(True)(2j * np.pi * f)
    assert np.allclose(src.spectrum(f)[:, 0, 0], np.abs(H) ** 2, rtol=1e-10)
    assert np.allclose(shaping_spectrum(d.block("src"))(f), src.spectrum(f))
    assert d.block("src").spectrum(np.array([7.0]))[0, 0, 0] == 0  # the original is kept
    assert fitted.block("plant") is d.block("plant")
    assert np.array_equal(fitted.to_statespace().A, d.to_statespace().A)


def test_rigid_mode_cancelled_by_filter_zeros_is_dropped():
    """x = F / s^2 with F = s^2 / den w: x = w / den, a stable process although the plant has a
    double pole at 0. Expected: Lyapunov on the hand-cancelled system and the frequency domain
    on the filter's PSD."""
    d = _diagram()
    with pytest.raises(UnstableError, match="marginal"):
        lyapunov_rms(d)
    got = lyapunov_rms(d, marginal="drop")
    cancelled = ct.ss(ct.tf([1.0], np.polymul([1.0, W0, W0**2], [1.0, W0])))
    A, B, C = (np.asarray(m) for m in (cancelled.A, cancelled.B, cancelled.C))
    X = scipy.linalg.solve_continuous_lyapunov(A, -0.5 * B @ B.T)
    assert got.rms[0] == pytest.approx(np.sqrt((C @ X @ C.T)[0, 0]), rel=1e-8)
    fitted = with_shaping_spectra(d)
    grid = frequency_grid(fitted, f_min=1e-4, f_max=1e5, points_per_bandwidth=16, grading=None)
    fd = analyze(fitted, grid)
    assert np.allclose(got.rms, fd.rms, rtol=1e-4)
    assert not np.allclose(analyze(d).rms, fd.rms, rtol=0.05)  # the exact PSD differs


def test_rigid_mode_reached_by_noise_and_seen_raises():
    with pytest.raises(UnstableError, match="infinite RMS"):
        lyapunov_rms(_diagram(zeros_at_origin=False), marginal="drop")


def test_rigid_mode_unseen_by_outputs_is_dropped():
    """Noise drives the rigid mode (a random walk) but only the flexible mode is observed:
    states (xf, x, v, q, p), F = xf = w / (s + 1)."""
    A = np.zeros((5, 5))
    A[0, 0] = -1.0
    A[1, 2] = 1.0
    A[2, 0] = 1.0
    A[3, 4] = 1.0
    A[4] = [1.0, 0.0, 0.0, -(W1**2), -2 * Z1 * W1]
    B = np.array([[1.0], [0], [0], [0], [0]])
    C = np.array([[0.0, 0, 0, 1.0, 0]])
    with pytest.raises(UnstableError):
        stable_covariance(A, B, C, np.eye(1) / 2)
    cov, res = stable_covariance(A, B, C, np.eye(1) / 2, drop=True)
    keep = [0, 3, 4]
    X = scipy.linalg.solve_continuous_lyapunov(A[np.ix_(keep, keep)], -0.5 * B[keep] @ B[keep].T)
    assert cov[0, 0] == pytest.approx((C[:, keep] @ X @ C[:, keep].T)[0, 0], rel=1e-8)
    assert res < 1e-12


def test_filter_poles_shape_the_grid_only_with_the_filter_psd():
    """The engine integrates a source's ``spectrum``: a filter it does not use must not change
    the grid (the exact-PSD default gives the numbers of a model without filters)."""
    d = _diagram()
    plain = d.copy()
    src = d.block("src")
    plain.replace(SourceBlock("src", F, src.spectrum))
    assert np.array_equal(frequency_grid(d).f_hz, frequency_grid(plain).f_hz)
    fitted = with_shaping_spectra(d)
    assert not np.array_equal(frequency_grid(fitted).f_hz, frequency_grid(plain).f_hz)


def test_shaping_factory_is_called_on_first_use_only():
    calls = []

    def make():
        calls.append(1)
        return _filter(True)

    src = SourceBlock("src", F, _source(True).spectrum, make)
    assert src.has_statespace and not calls
    frequency_grid(_with_source(src))
    assert not calls
    assert src.shaping.nstates == 3 and src.shaping is src.shaping
    assert len(calls) == 1


def _with_source(src: SourceBlock) -> Diagram:
    d = _diagram()
    d.replace(src)
    return d
