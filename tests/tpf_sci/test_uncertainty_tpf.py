"""TPF uncertainty: parameter wiring, analytic gradients, Monte Carlo report, command line.

A small spacecraft (4 bays, mirror mesh 2, modes to 15 Hz, 1% damping, coarse grid) keeps each
evaluation to a second or two; the invariants tested do not depend on the model size.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from blocks.performance import analyze
from blocks.stability import UnstableError
from blocks.uncertainty import LogNormal, Normal, UncertaintyError, Uniform
from tpf_sci.cli.run_uncertainty import parse_params
from tpf_sci.cli.study import add_uncertainty_parser
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector, save_design
from tpf_sci.model.integrated import OUTPUTS
from tpf_sci.studies.uncertainty import ReanalysisData, TPFUncertaintyModel
from tpf_sci.studies.uncertainty_report import run_uncertainty
from tpf_sci.vocabulary import requirements

DESIGN = DesignVector(n_bays=4, element_radius=0.01016, frame_width=1.0, frame_height=1.0)
CONSTANTS = ConstantsVector(mesh_res=2, f_max_hz=15.0, modal_damping=0.01)
PPB = 2.0


@pytest.fixture(scope="module")
def model(cache):
    from tpf_sci.model.simulation import SimulationOptions, build_model

    return build_model(
        DESIGN, CONSTANTS, options=SimulationOptions(points_per_bandwidth=PPB), cache_dir=cache
    )


@pytest.fixture(scope="module")
def func():
    """Each sample on its own grid (as `run_simulation`); the shared grid is tested apart."""
    return TPFUncertaintyModel(shared_grid=False)


@pytest.fixture(scope="module")
def reference(model, func):
    """RMS of the nominal model as `run_simulation` computes it."""
    return analyze(model.variant(func.variant), model.grid).rms


def test_nominal_parameters_reproduce_the_simulation(model, func, reference):
    values = func({"modal_damping": CONSTANTS.modal_damping, "sensor_noise": 1.0}, model)
    np.testing.assert_allclose([values[o] for o in OUTPUTS], reference, rtol=1e-12)


@pytest.mark.parametrize("zeta", [0.7e-2, 1.3e-2])
def test_shared_grid_agrees_with_the_own_grid_within_its_error(model, func, zeta):
    """On the lattice (a quarter octave of damping finer at most) and on the sample's own grid
    the RMS differ by less than the own grid's error estimate (every-other-point grid)."""
    params = {"modal_damping": zeta}
    on_lattice = TPFUncertaintyModel()
    shared = on_lattice(params, model)
    diagram, grid = func.evaluate(params, model)
    own = analyze(diagram, grid, modal=False)
    lattice_grid = on_lattice.evaluate(params, model)[1]
    assert lattice_grid.f_hz[0] == grid.f_hz[0] and lattice_grid.f_hz[-1] == grid.f_hz[-1]
    diff = np.abs(np.array([shared[o] for o in OUTPUTS]) - own.rms)
    assert np.all(diff <= own.rms_error_grid)
    assert np.any(diff > 0), "a different grid"


def test_sensor_noise_variance_and_gradient(model, func, reference):
    """Independent sources: rms^2(L) = A + L^2 B, so two more levels pin the third value and the
    analytic d rms / d L = L B / rms."""
    r = {lv: func({"sensor_noise": lv}, model) for lv in (0.5, 2.0)}
    r[1.0] = dict(zip(OUTPUTS, reference, strict=True))
    grad = func.gradient({"sensor_noise": 1.0}, model)
    for o in OUTPUTS:
        b = (r[1.0][o] ** 2 - r[0.5][o] ** 2) / (1.0 - 0.25)
        a = r[1.0][o] ** 2 - b
        assert b > 0
        assert math.isclose(r[2.0][o] ** 2, a + 4.0 * b, rel_tol=1e-9)
        assert math.isclose(grad[o]["sensor_noise"], b / r[1.0][o], rel_tol=1e-9)


def test_damping_gradient_matches_fixed_grid_differences(model, func):
    grad = func.gradient({"modal_damping": CONSTANTS.modal_damping}, model)
    diagram = model.variant(func.variant)

    def rms(zeta):
        d = diagram.copy()
        d.replace(d.block("plant").with_parameters(zeta=zeta))
        return analyze(d, model.grid, modal=False).rms

    z, h = CONSTANTS.modal_damping, 1e-3 * CONSTANTS.modal_damping
    fd_zeta = (rms(z + h) - rms(z - h)) / (2 * h)
    for i, o in enumerate(OUTPUTS):
        assert math.isclose(grad[o]["modal_damping"], fd_zeta[i], rel_tol=1e-4)
        assert grad[o]["modal_damping"] < 0, "more damping, less RMS"


def test_wheel_speed_range_rebuilds_the_disturbance(model, func, reference):
    nominal = func({"wheel_speed_max_rpm": CONSTANTS.wheel_speed_max_rpm}, model)
    np.testing.assert_allclose([nominal[o] for o in OUTPUTS], reference, rtol=1e-3)
    slower = func({"wheel_speed_max_rpm": 1500.0}, model)
    assert any(not math.isclose(slower[o], nominal[o], rel_tol=1e-3) for o in OUTPUTS)
    with pytest.raises(UncertaintyError, match="wheel_speed_max_rpm must be > 0"):
        func({"wheel_speed_max_rpm": -5.0}, model)


def test_monte_carlo_report_and_resume(model, tmp_path):
    dists = {"modal_damping": LogNormal(0.01, 0.2), "sensor_noise": Uniform(0.5, 1.5)}
    report = run_uncertainty(dists, 4, model=model, seed=3, store_dir=tmp_path, chunk_size=2)
    mc = report.monte_carlo
    one = TPFUncertaintyModel()({k: float(v[2]) for k, v in mc.samples.items()}, model)
    assert math.isclose(mc.outputs["OPD13"][2], one["OPD13"], rel_tol=1e-12)
    reqs = requirements(CONSTANTS)
    for o in OUTPUTS:
        p = report.probability[o]
        assert p.successes == int(np.sum(mc.outputs[o] <= reqs[o])) and p.low <= p.high
    assert report.probability["all"].successes <= min(
        report.probability[o].successes for o in OUTPUTS
    )
    fo = report.first_order
    assert set(fo.gradient["OPD12"]) == set(dists)
    mean_shift = abs(fo.mean["OPD12"] / float(mc.mean()["OPD12"]) - 1)
    assert mean_shift < 0.2, "a few samples agree with the linearization to first order"
    data = report.to_json()
    assert data["n_samples"] == 4 and set(data["outputs"]) == set(OUTPUTS)
    assert "P(meet)" in report.text()
    again = run_uncertainty(
        dists, 4, model=model, seed=3, store_dir=tmp_path, chunk_size=2, with_first_order=False
    )
    np.testing.assert_array_equal(again.monte_carlo.outputs["OPD12"], mc.outputs["OPD12"])


def test_invalid_parameters_are_named(model):
    with pytest.raises(UncertaintyError, match="unknown uncertain parameter 'gain'"):
        run_uncertainty({"gain": Normal(1, 0.1)}, 4, model=model)
    with pytest.raises(UncertaintyError, match="no effect on variant OL"):
        run_uncertainty({"sensor_noise": Uniform(0.5, 1.5)}, 4, model=model, variant="OL")
    with pytest.raises(UncertaintyError, match="given twice"):
        parse_params(["sensor_noise=uniform:0,1", "sensor_noise=uniform:0,2"], CONSTANTS)
    with pytest.raises(UncertaintyError, match="NAME=KIND"):
        parse_params(["sensor_noise"], CONSTANTS)
    defaults = parse_params([], CONSTANTS)
    assert defaults["modal_damping"] == LogNormal(CONSTANTS.modal_damping, 0.3)


def test_command_line(model, cache, tmp_path, capsys):
    design_file = tmp_path / "small.toml"
    save_design(design_file, DESIGN, CONSTANTS)
    parser = argparse.ArgumentParser(prog="tpf-sci")
    add_uncertainty_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        [
            "uncertainty",
            "--design",
            str(design_file),
            "--cache",
            str(cache),
            "--samples",
            "2",
            "--param",
            "sensor_noise=uniform:0.5,1.5",
            "--no-first-order",
            "--json",
            "--points-per-bandwidth",
            str(PPB),
            "--no-progress",
            "--chunk-size",
            "1",
        ]
    )
    args.warnings = [
        "isolator_damping = 2 is outside the plausible range"
    ]  # as tpf_sci.cli.main sets
    args.func(args)
    data = json.loads(capsys.readouterr().out)
    assert data["warnings"] == args.warnings
    assert data["n_samples"] == 2 and data["outputs"]["OPD12"]["fo_mean"] is None
    low, high = data["outputs"]["OPD12"]["p_meet_ci"]
    assert 0.0 <= low <= high <= 1.0


def test_truss_modulus_by_reduced_basis_at_nominal(model, func, reference):
    shared = ReanalysisData.build(model)
    nominal = func({"truss_modulus": DESIGN.truss_modulus}, shared)
    np.testing.assert_allclose([nominal[o] for o in OUTPUTS], reference, rtol=1e-5)


def test_truss_modulus_beyond_the_basis_is_refused(model, func):
    shared = ReanalysisData.build(model, margin=0.05)
    with pytest.raises(UncertaintyError, match="margin >= 0.118"):
        func({"truss_modulus": 0.8 * DESIGN.truss_modulus}, shared)


def test_truss_modulus_reduced_basis_against_full_regeneration(model, func):
    """With a basis of modes to f_max only, a mode entering the 15 Hz band at -10% made the
    two differ by 3.5%; the basis margin (modes to 1.15 f_max) covers it. At nominal the basis
    comes from its own FE solve to 1.15 f_max, which agrees with the model's solve to ~6e-9 in
    frequency; with 1 % damping that moves RMS by 5e-7 to 2e-6 (measured), hence 1e-5 there
    (it was 1e-6 when the basis reused the model's own solve)."""
    shared = ReanalysisData.build(model)
    for scale, tol in ((1.0, 1e-5), (1.1, 1e-3), (0.9, 1e-3)):
        params = {"truss_modulus": scale * DESIGN.truss_modulus}
        reduced, full = func(params, shared), func(params, model)
        for o in OUTPUTS:
            assert math.isclose(reduced[o], full[o], rel_tol=tol), (scale, o)
    stiffer = func({"truss_modulus": 1.2 * DESIGN.truss_modulus}, shared)
    assert any(not math.isclose(stiffer[o], reduced[o], rel_tol=1e-3) for o in OUTPUTS)


def test_monte_carlo_is_identical_twice_and_on_two_workers(model):
    """Damping and truss modulus (reduced basis, shared lattice): the same numbers serially,
    again, and split over two worker processes (the shared data broadcast once)."""
    from blocks.execution import ProcessBackend, SerialBackend

    dists = {
        "modal_damping": LogNormal(0.01, 0.2),
        "truss_modulus": Uniform(0.9 * DESIGN.truss_modulus, 1.1 * DESIGN.truss_modulus),
    }
    kwargs = {"model": model, "seed": 5, "chunk_size": 2, "with_first_order": False}
    runs = [run_uncertainty(dists, 4, backend=SerialBackend(), **kwargs) for _ in range(2)]
    with ProcessBackend(2) as backend:
        runs.append(run_uncertainty(dists, 4, backend=backend, **kwargs))
    first = runs[0].monte_carlo
    assert len(set(np.round(first.samples["truss_modulus"], 3))) == 4
    for other in runs[1:]:
        for o in OUTPUTS:
            np.testing.assert_array_equal(other.monte_carlo.outputs[o], first.outputs[o])


def test_sampled_noise_level_reads_the_nominal_table(model):
    """On the shared grid a sampled sensor-noise level reads level^2 times the nominal noise's
    lattice table: the RMS equal those with the sampled block's own spectrum on that grid."""
    import copy

    from tpf_sci.studies.lattice import ScaledSpectrum

    params = {"modal_damping": 1.3e-2, "sensor_noise": 1.7}
    diagram, grid = TPFUncertaintyModel().evaluate(params, model)
    sn = diagram.block("sn")
    assert isinstance(sn.spectrum, ScaledSpectrum) and sn.spectrum.factor == pytest.approx(2.89)
    own = copy.copy(sn)
    own.spectrum = model.full.block("sn").with_parameters(level=1.7).spectrum
    direct = diagram.copy()
    direct.replace(own)
    np.testing.assert_allclose(
        analyze(diagram, grid, modal=False).rms, analyze(direct, grid, modal=False).rms, rtol=1e-12
    )
    with pytest.raises(DesignError, match="scale factor must be >= 0"):
        ScaledSpectrum(sn.spectrum, -1.0)


@pytest.mark.parametrize("check_stability", [False, True])
def test_core_evaluator_equals_the_engine(model, check_stability):
    """The default evaluator (the plant's modal terms) gives the engine's RMS to rounding, with
    the reduced truss modulus, the damping and the noise sampled, with and without the
    stability check (the Nyquist count against the eigenvalues)."""
    shared = ReanalysisData.build(model)
    params = {"truss_modulus": 1.07 * DESIGN.truss_modulus, "modal_damping": 0.8e-2}
    params["sensor_noise"] = 1.3
    core = TPFUncertaintyModel(check_stability=check_stability)(params, shared)
    engine = TPFUncertaintyModel(check_stability=check_stability, evaluator="engine")
    np.testing.assert_allclose(
        [core[o] for o in OUTPUTS], [engine(params, shared)[o] for o in OUTPUTS], rtol=1e-12
    )


def test_an_unstable_sample_raises_by_either_evaluator(cache):
    """A sharp isolator near the ACS bandwidth: the Nyquist count and the eigenvalues agree."""
    from tpf_sci.model.simulation import SimulationOptions, build_model

    sharp = DESIGN.replace(isolator_corner_hz=0.05, isolator_damping=0.01)
    options = SimulationOptions(points_per_bandwidth=PPB)
    unstable = build_model(sharp, CONSTANTS, options=options, cache_dir=cache)
    for evaluator, said in (("core", "6 pole.*Nyquist count"), ("engine", "6 unstable pole")):
        with pytest.raises(UnstableError, match=said):
            TPFUncertaintyModel(evaluator=evaluator)({"modal_damping": 0.012}, unstable)
    with pytest.raises(UncertaintyError, match="evaluator must be one of"):
        TPFUncertaintyModel(evaluator="fast")
