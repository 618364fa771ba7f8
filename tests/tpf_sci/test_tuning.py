"""Tuning masses: reanalysis against a full FE re-solve, analytic derivatives, the optimizer."""

from __future__ import annotations

import numpy as np
import pytest

from blocks.performance import analyze
from blocks.sensitivity import directional_rms_gradient, rms_gradient
from models.structure import solve_modes
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.integrated import select_variant
from tpf_sci.structure.spacecraft import build_spacecraft
from tpf_sci.studies.tuning import TunedModalPlant, TuningError, candidate_truss_nodes, tune_masses

DESIGN = DesignVector(n_bays=4, element_radius=0.01016, frame_width=1.0, frame_height=1.0)
CONSTANTS = ConstantsVector(mesh_res=2, f_max_hz=15.0, modal_damping=0.01)
F_PROBE = np.linspace(0.3, 14.0, 60)


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    from tpf_sci.model.simulation import SimulationOptions, build_model

    return build_model(
        DESIGN,
        CONSTANTS,
        options=SimulationOptions(points_per_bandwidth=2.0),
        cache_dir=tmp_path_factory.mktemp("fe"),
    )


@pytest.fixture(scope="module")
def nodes(model):
    return candidate_truss_nodes(model, stations=(0.5, 1.0))


def test_candidates_are_truss_nodes_at_the_stations(model, nodes):
    sc = model.spacecraft
    x = {n: sc.model.coordinates[sc.model.node_index(n), 0] for n in nodes}
    assert set(nodes) <= set(sc.node_groups["truss"])
    assert sorted({round(v, 6) for v in x.values()}) == [-20.0, -10.0, 10.0, 20.0]
    assert len(nodes) == 16


def test_zero_masses_reproduce_the_nominal_plant(model, nodes):
    plant = model.full.block("plant")
    tuned = TunedModalPlant(plant, nodes)
    ref = plant.response(F_PROBE)
    np.testing.assert_allclose(tuned.response(F_PROBE), ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(
        tuned.natural_frequencies_hz, plant.natural_frequencies_hz, rtol=1e-12
    )


def test_reanalysis_matches_a_full_fe_resolve(model, nodes):
    """Ritz bound: reduced-basis frequencies lie above the exact ones; the error is a small
    fraction of the shift it models (measured for 16 kg: <= 1.2e-4 for shifts up to 2.2%)."""
    masses = np.zeros(len(nodes))
    masses[[0, 5, 9]] = [5.0, 3.0, 8.0]
    tuned = TunedModalPlant(model.full.block("plant"), nodes, masses)
    sc = build_spacecraft(DESIGN, CONSTANTS, model.options.structure)
    for k in (0, 5, 9):
        sc.model.add_mass(nodes[k], float(masses[k]))
    exact = solve_modes(sc.model, 12.0)
    n = exact.n_modes
    reduced = tuned.natural_frequencies_hz[exact.n_rigid : n]
    full = exact.frequencies_hz[exact.n_rigid : n]
    rel = (reduced - full) / full
    assert np.all(rel > -1e-10), "Rayleigh-Ritz: reduced-basis eigenvalues are upper bounds"
    assert np.max(rel) < 1e-3
    shift = (model.full.block("plant").natural_frequencies_hz[exact.n_rigid : n] - full) / full
    assert np.max(rel) < 0.02 * np.max(shift), "reanalysis error << the effect of the masses"


def test_analytic_mass_derivative_matches_differences(model, nodes):
    plant = model.full.block("plant")
    masses = np.linspace(0.5, 4.0, len(nodes))
    tuned = TunedModalPlant(plant, nodes, masses)
    for k in (0, 7, 15):
        h = 1e-4
        up, down = masses.copy(), masses.copy()
        up[k] += h
        down[k] -= h
        fd = (
            TunedModalPlant(plant, nodes, up).response(F_PROBE)
            - TunedModalPlant(plant, nodes, down).response(F_PROBE)
        ) / (2 * h)
        d = tuned.response_derivative(F_PROBE, f"mass_{k}")
        assert np.abs(d - fd).max() < 1e-5 * np.abs(fd).max()


def test_rms_gradient_through_the_diagram(model, nodes):
    tuned = TunedModalPlant(model.full.block("plant"), nodes[:2], [2.0, 1.0])
    full = model.full.copy()
    full.replace(tuned)
    diagram = select_variant(full, "OL")  # the loops are the engine's, tested in blocks
    g = rms_gradient(diagram, ["plant.mass_0", "plant.mass_1"], model.grid)
    for k in (0, 1):
        rms = []
        for step in (1e-3, -1e-3):
            d = diagram.copy()
            values = {"mass_0": 2.0, "mass_1": 1.0}
            values[f"mass_{k}"] += step
            d.replace(tuned.with_parameters(**values))
            rms.append(analyze(d, model.grid, modal=False).rms)
        fd = (rms[0] - rms[1]) / 2e-3
        np.testing.assert_allclose(g.d_rms[:, k], fd, rtol=1e-4, atol=1e-6 * np.abs(fd).max())


@pytest.fixture(scope="module")
def closed_loop(model, nodes):
    """The tuned plant (masses at 4 candidates, 4 at zero) in the closed loops of the tuning."""
    masses = np.zeros(8)
    masses[[0, 3, 5, 6]] = [2.0, 0.5, 3.0, 1.0]
    tuned = TunedModalPlant(model.full.block("plant"), nodes[:8], masses)
    full = model.full.copy()
    full.replace(tuned)
    return tuned, select_variant(full, "CL_ISO_ACS_SN_OC")


def test_contracted_mass_gradient_matches_the_full_derivative_path(model, closed_loop):
    """The modal contraction (TunedModalPlant.contracted_response_derivative, used by
    rms_gradient) against the full dH = response_derivative path composed in
    directional_rms_gradient: the same derivative by two computations, equal to rounding for
    every mass and output (a wrong sign or index in any term would show at O(1))."""
    tuned, diagram = closed_loop
    params = [f"plant.mass_{k}" for k in range(8)]
    g = rms_gradient(diagram, params, model.grid)
    directions = [
        {"plant": lambda f, p=p: tuned.response_derivative(f, p.split(".")[1])} for p in params
    ]
    _, rms, dvar, _ = directional_rms_gradient(diagram, model.grid, directions)
    np.testing.assert_allclose(g.rms, rms, rtol=1e-13)
    scale = np.abs(dvar).max(axis=1, keepdims=True)
    assert np.all(scale > 0)
    assert np.max(np.abs(g.d_variance - dvar) / scale) < 1e-12


def test_contracted_mass_gradient_matches_central_differences(model, closed_loop):
    """d rms / d mass against central differences of the RMS on the same grid: relative
    error below 1e-7 of each output's largest derivative (step 1e-3 kg; measured 3e-9)."""
    tuned, diagram = closed_loop
    ks = (0, 3, 5)
    g = rms_gradient(diagram, [f"plant.mass_{k}" for k in ks], model.grid)
    fd = np.empty_like(g.d_rms)
    for c, k in enumerate(ks):
        rms = []
        for step in (1e-3, -1e-3):
            masses = tuned.masses
            masses[k] += step
            d = diagram.copy()
            d.replace(TunedModalPlant(tuned.nominal, tuned.nodes, masses))
            rms.append(analyze(d, model.grid, modal=False).rms)
        fd[:, c] = (rms[0] - rms[1]) / 2e-3
    scale = np.abs(fd).max(axis=1, keepdims=True)
    assert np.max(np.abs(g.d_rms - fd) / scale) < 1e-7


def test_tuning_improves_the_objective_within_the_budget(model, nodes):
    chosen = [nodes[0], nodes[-1]]
    res = tune_masses(model, chosen, total_mass=10.0, variant="OL", max_iterations=2)
    assert np.all(res.masses >= 0) and res.masses.sum() <= 10.0 + 1e-9
    assert res.objective_tuned <= res.objective_nominal + 1e-12
    assert res.improvement >= 0
    reqs = {o: 1.0 for o in ("OPD12", "OPD13", "OPD14")}
    recomputed = sum(res.rms_tuned[o] / res.rms_nominal[o] for o in reqs)
    assert np.isclose(recomputed, res.objective_tuned, rtol=1e-12)
    assert set(res.design()) <= set(chosen)


def test_invalid_tuning_input_is_named(model, nodes):
    plant = model.full.block("plant")
    with pytest.raises(TuningError, match="distinct"):
        TunedModalPlant(plant, [nodes[0], nodes[0]])
    with pytest.raises(TuningError, match="masses"):
        TunedModalPlant(plant, nodes[:2], [1.0, -1.0])
    with pytest.raises(TuningError, match="total_mass"):
        tune_masses(model, nodes[:2], 0.0)
    with pytest.raises(TuningError, match="unknown output"):
        tune_masses(model, nodes[:2], 1.0, weights={"OPD99": 1.0})
    with pytest.raises(TuningError, match="stations"):
        candidate_truss_nodes(model, stations=(1.5,))
