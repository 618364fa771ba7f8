"""Time-domain simulation (`blocks.timesim`): exactness for piecewise-linear inputs against
python-control, the first-order-hold error against its formula, white noise against Lyapunov."""

import control as ct
import numpy as np
import pytest
from _synthetic import flexible_loop, modal_plant

from blocks import (
    Diagram,
    GainBlock,
    Port,
    SourceBlock,
    StateSpaceBlock,
    WhiteSpectrum,
    frequency_response,
)
from blocks.lyapunov import assemble, lyapunov_rms
from blocks.timesim import SimulationError, discretize

U1, Y1, Z1 = Port("u", ("u",), "N"), Port("y", ("y",), "m"), Port("z", ("z",), "m")


def _lag(name: str, a: float, inp: Port, out: Port) -> StateSpaceBlock:
    return StateSpaceBlock(name, ([[-a]], [[a]], [[1.0]], [[0.0]]), [inp], [out])


def _cascade() -> Diagram:
    d = Diagram("cascade")
    d.add(_lag("b", 5.0, U1, Y1))
    d.add(_lag("c", 5.0, Port("u", ("y",), "m"), Z1))
    d.connect("b.y", "c.u")
    d.export_input("b.u", prefix="")
    d.export_output("c.z", prefix="")
    return d


def _steady_phasor(t, y, f0):
    """Least-squares phasor at ``f0`` over whole periods (with a constant and a ramp)."""
    M = np.column_stack(
        [np.cos(2 * np.pi * f0 * t), -np.sin(2 * np.pi * f0 * t), np.ones_like(t), t - t.mean()]
    )
    c = np.linalg.lstsq(M, y, rcond=None)[0]
    return c[0] + 1j * c[1]


@pytest.fixture(scope="module")
def loop():
    """Modal plant with a PD attitude loop, isolator and high-pass: feedback and feedthrough."""
    return flexible_loop(n_modes=12, zeta=0.05, acs=True, acs_bandwidth_hz=0.5)


def _forced(diagram, dt, knots):
    A, B, C, D = assemble(diagram)
    t = np.arange(knots.shape[0]) * dt
    return np.asarray(ct.forced_response(ct.ss(A, B, C, D), t, knots.T).outputs).T


def _knotted(dt, knots):
    return lambda tt: knots[np.rint(tt / dt).astype(int)]


def test_piecewise_linear_inputs_are_exact_on_an_open_chain():
    """A first-order hold is exact for inputs linear between samples, as python-control's
    `forced_response` is: modal plant and a static gain (no hold inside) agree to rounding."""
    plant = modal_plant(12, n_phys=5, zeta=0.05, f_range=(1.0, 40.0))
    d = Diagram("chain")
    d.add(plant)
    d.add(GainBlock("cmat", np.ones((2, 5)), [plant.outputs[0]], [Port("p", ("a", "b"), "m")]))
    d.connect("plant.y", "cmat.y")
    d.export_input("plant.u", prefix="")
    d.export_input("plant.tau")
    d.export_output("cmat.p", prefix="")
    dt, n = 1e-3, 400
    knots = np.random.default_rng(1).standard_normal((n + 1, 9))
    got = discretize(d, dt).run(n, _knotted(dt, knots)).outputs
    ref = _forced(d, dt, knots)
    assert np.max(np.abs(got - ref)) < 1e-10 * np.max(np.abs(ref))


def test_closed_loop_converges_at_second_order(loop):
    """Inside a loop the holds approximate the internal signals: the error against
    `forced_response` (exact internally) falls 4x when dt halves."""
    T, f0 = 0.4, 2.0
    errors = []
    for dt in (2e-3, 1e-3):
        t = np.arange(round(T / dt) + 1) * dt
        knots = np.outer(np.sin(2 * np.pi * f0 * t), np.arange(1.0, 7.0))
        got = discretize(loop, dt).run(t.size - 1, _knotted(dt, knots)).outputs
        ref = _forced(loop, dt, knots)
        errors.append(np.max(np.abs(got - ref)) / np.max(np.abs(ref)))
    assert 3.5 < errors[0] / errors[1] < 4.5
    assert errors[1] < 1e-3


def test_tone_error_is_the_hold_error():
    """Steady tone through two lags: relative error 2 (w dt)^2 / 12 (one hold per link)."""
    d, f0 = _cascade(), 3.0
    H = frequency_response(d, np.array([f0])).data[0, 0, 0]
    for dt in (2e-3, 1e-3):
        h = discretize(d, dt).run(round(4.0 / dt), lambda t: np.cos(2 * np.pi * f0 * t)[:, None])
        keep = h.t >= h.t[-1] - 2 / f0
        err = abs(_steady_phasor(h.t[keep], h.outputs[keep, 0], f0) / H - 1)
        expected = 2 * (2 * np.pi * f0 * dt) ** 2 / 12
        assert err == pytest.approx(expected, rel=0.05)


def test_white_noise_rms_within_three_standard_errors_of_lyapunov():
    """A shaping filter on white noise driving a two-mode plant: the record's RMS against the
    Lyapunov RMS (batch means give the standard error); a noise of twice the intensity would
    be seen."""
    w0 = 2 * np.pi * 2.0
    filt = ct.ss(ct.tf([w0**2], [1.0, 1.4 * w0, w0**2]))
    d = Diagram("noisy")
    d.add(SourceBlock("src", U1, WhiteSpectrum(1.0, 1), filt))
    A = [
        [0, 1, 0, 0],
        [-((2 * np.pi) ** 2), -0.2 * 2 * np.pi, 0, 0],
        [0, 0, 0, 1],
        [0, 0, -((6 * np.pi) ** 2), -0.2 * 6 * np.pi],
    ]
    d.add(StateSpaceBlock("plant", (A, [[0], [1], [0], [1]], [[1, 0, 1, 0]], [[0]]), [U1], [Y1]))
    d.connect("src.u", "plant.u")
    d.export_output("plant.y", prefix="")
    dt, n = 2e-3, 100_000
    h = discretize(d, dt).run(n, rng=np.random.default_rng(7))
    y2 = h.outputs[1:, 0] ** 2
    batches = y2.reshape(40, -1).mean(axis=1)
    ms, se_ms = batches.mean(), batches.std(ddof=1) / np.sqrt(batches.size)
    lyap = lyapunov_rms(d).rms[0]
    se = se_ms / (2 * np.sqrt(ms))
    assert abs(np.sqrt(ms) - lyap) < 3 * se
    assert abs(np.sqrt(ms) * np.sqrt(2) - lyap) > 3 * se  # the test sees an intensity error


def test_modal_block_equals_its_realization(loop):
    """The per-mode discretisation of the modal protocol equals the block's own realization
    discretised as a whole (the same tone response, sample by sample)."""
    dense = loop.copy()
    plant = loop.block("plant")
    dense.replace(StateSpaceBlock("plant", plant.realization(), plant.inputs, plant.outputs))
    f0 = 2.0
    e = lambda t: np.outer(np.cos(2 * np.pi * f0 * t), np.arange(1.0, 7.0))  # noqa: E731
    a = discretize(loop, 1e-3).run(500, e).outputs
    b = discretize(dense, 1e-3).run(500, e).outputs
    assert np.max(np.abs(a - b)) < 1e-9 * np.max(np.abs(b))


def test_bad_input():
    d = _cascade()
    with pytest.raises(SimulationError, match="dt must be"):
        discretize(d, 0.0)
    with pytest.raises(SimulationError, match="not sources"):
        discretize(d, 1e-3, driven=["b"])
    sim = discretize(d, 1e-3)
    with pytest.raises(SimulationError, match="exogenous signals needed"):
        sim.run(10)
    with pytest.raises(SimulationError, match=r"shape \(1, 1\), got \(1, 2\)"):
        sim.run(10, lambda t: np.zeros((t.size, 2)))
    with pytest.raises(SimulationError, match="n_steps"):
        sim.run(0, lambda t: np.zeros((t.size, 1)))
    quiet = Diagram("quiet")
    quiet.add(SourceBlock("s", U1, WhiteSpectrum(1.0, 1)))
    quiet.add(_lag("b", 1.0, U1, Y1))
    quiet.connect("s.u", "b.u")
    quiet.export_output("b.y", prefix="")
    with pytest.raises(SimulationError, match="no shaping filter"):
        discretize(quiet, 1e-3)
    assert discretize(quiet, 1e-3, driven=["s"]).exogenous_names == ("s:u:u",)
