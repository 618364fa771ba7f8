"""The integrated diagram and its variants, on a small synthetic plant."""

import dataclasses

import control as ct
import numpy as np
import pytest

from blocks import GainBlock, SourceBlock, StateSpaceBlock, WhiteSpectrum
from models.dof import LOAD_LABELS
from models.filters import Isolator, OpticalControl, sensor_noise
from tpf_sci.design.layout import CRITICAL_NODES
from tpf_sci.model.integrated import (
    COMPONENTS,
    MODEL_NAMES,
    OUTPUTS,
    IntegratedOptions,
    VariantError,
    attitude_controller,
    build_integrated,
    components_of,
    force_port,
    node_port,
    performance_port,
    select_variant,
    variant_name,
    with_disturbance_input,
)
from tpf_sci.wiring import BLOCKS


def _synthetic_plant(n_modes=8, seed=0):
    rng = np.random.default_rng(seed)
    w = 2 * np.pi * np.r_[0.0, 0.0, np.geomspace(1.0, 50.0, n_modes - 2)]
    phi_in = rng.normal(size=(n_modes, 6))
    outs = [*CRITICAL_NODES, "bus"]
    phi_out = rng.normal(size=(6 * len(outs), n_modes))
    A = np.block(
        [[np.zeros((n_modes, n_modes)), np.eye(n_modes)], [-np.diag(w**2), -np.diag(2e-3 * w)]]
    )
    B = np.vstack([np.zeros((n_modes, 6)), phi_in])
    C = np.hstack([phi_out, np.zeros_like(phi_out)])
    D = np.zeros((C.shape[0], 6))
    return StateSpaceBlock("plant", (A, B, C, D), [force_port("rwa")], [node_port(n) for n in outs])


def _full(options=None, specs=BLOCKS):
    rwa = SourceBlock(
        "rwa",
        force_port("w"),
        WhiteSpectrum(1.0, 6),
        ct.ss(-np.eye(6), np.eye(6), np.eye(6), np.zeros((6, 6))),
    )
    cmatrix = np.random.default_rng(1).normal(size=(15, 54))
    blocks = {
        "rwa": rwa,
        "plant": _synthetic_plant(),
        "cmatrix": GainBlock(
            "cmatrix", cmatrix, [node_port(n) for n in CRITICAL_NODES], [performance_port("y")]
        ),
        "iso": Isolator("iso", force_port("u"), force_port("y"), 10, 0.4),
        "acs": attitude_controller([1e5, 2e5, 3e5], 0.01),
        "sn": sensor_noise("sn", performance_port("noise"), np.full(15, 1e-9), 100),
        "oc": OpticalControl("oc", performance_port("u"), performance_port("y"), 100),
    }
    return build_integrated(blocks, specs, options or IntegratedOptions())


def test_names_round_trip_and_components():
    for name in MODEL_NAMES:
        assert variant_name(components_of(name)) == name
    assert components_of("OL") == frozenset()
    assert components_of("CL_ISO_ACS_SN_OC") == frozenset(COMPONENTS)
    assert variant_name({"sn"}) == "CL_SN"
    with pytest.raises(VariantError, match="unknown model variant 'CL_FOO'"):
        components_of("CL_FOO")
    with pytest.raises(VariantError, match="did you mean 'CL_ACS_OC'"):
        components_of("CL_OC_ACS")


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_every_table_variant_builds_and_realizes(name):
    variant = select_variant(_full(), name)
    variant.validate()
    enabled = components_of(name)
    for comp in COMPONENTS:
        assert (comp in variant.block_names) == (comp in enabled), comp
    assert variant.output_names == list(OUTPUTS)
    sys = variant.to_statespace()
    assert sys.noutputs == 15
    assert ("rwa:w:0" in sys.input_labels) and (("sn:w:0" in sys.input_labels) == ("sn" in enabled))


def test_optical_control_bypass_equals_cmatrix_times_plant():
    ol = select_variant(_full(), "OL").to_statespace()
    plant = _synthetic_plant().statespace()
    f = 2 * np.pi * np.array([0.7, 3.0, 20.0])
    H = ct.frequency_response(ol[:, :6], f).frdata
    C = np.random.default_rng(1).normal(size=(15, 54))
    P = ct.frequency_response(plant, f).frdata[:54]
    src = 1 / (1 + 1j * f)  # the white source's shaping filter 1/(s+1)
    expected = np.einsum("ij,jkf->ikf", C, P) * src
    np.testing.assert_allclose(H, expected, rtol=0, atol=1e-10 * np.max(np.abs(expected)))


def _path(diagram, start):
    """Block names from ``start`` along the first connection out of each block to the plant."""
    out = [start]
    while out[-1] != "plant":
        out.append(next(c.dst_block for c in diagram.connections if c.src_block == out[-1]))
    return out


def test_the_acs_torques_join_the_wheel_path_before_or_after_the_isolator():
    through, after = _full(), _full(IntegratedOptions(acs_through_isolator=False))
    assert _path(through, "rwa") == ["rwa", "acs_sum", "iso", "plant"]
    assert _path(after, "rwa") == ["rwa", "iso", "acs_sum", "plant"]
    f = 2 * np.pi * np.array([0.3, 5.0, 40.0])
    h = [
        ct.frequency_response(select_variant(d, "OL_ISO").to_statespace(), f)
        for d in (through, after)
    ]
    np.testing.assert_allclose(h[0].frdata, h[1].frdata, rtol=1e-9, atol=0)


def test_a_filter_on_an_unknown_path_is_named():
    bad = (*BLOCKS[:3], dataclasses.replace(BLOCKS[3], at="nowhere"), *BLOCKS[4:])
    with pytest.raises(ValueError, match="filter 'iso': path 'nowhere'"):
        _full(specs=bad)


def test_the_disturbance_input_replaces_the_declared_source():
    full = _full()
    driven = with_disturbance_input(full)
    assert "rwa" not in driven.block_names
    assert driven.input_names == list(LOAD_LABELS)
    with pytest.raises(ValueError, match="has no source 'odl'"):
        with_disturbance_input(full, "odl")
