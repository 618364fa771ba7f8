"""The declarative block description: what the variants, FE cache key and trades read."""

import dataclasses

import numpy as np
import pytest

from blocks import Diagram, GainBlock, Port, SumBlock
from blocks.performance import analyze_variants
from models.dof import LOAD_LABELS
from tpf_sci.design.layout import CRITICAL_NODES
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.integrated import force_port, performance_port, select_variant
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import build_model
from tpf_sci.model.variants import COMPONENTS, MODEL_NAMES, components_of
from tpf_sci.structure.fe_cache import NON_STRUCTURAL_FIELDS
from tpf_sci.studies.trades.block_trades import FIELD_BLOCKS
from tpf_sci.studies.uncertainty import _ANALYTIC
from tpf_sci.wiring import BLOCKS, BlockSpec, optional_blocks, readers, source_names

FIELDS = {f.name for v in (DesignVector, ConstantsVector) for f in dataclasses.fields(v)}


def test_every_declared_field_exists_and_structural_ones_are_read():
    for b in BLOCKS:
        assert set(b.reads) <= FIELDS, b.name
        assert set(b.structural) <= set(b.reads), b.name
        assert set(b.trades) <= set(b.reads), b.name


def test_the_fe_cache_key_leaves_out_exactly_the_control_disturbance_and_optics_fields():
    """The set the FE cache key was written with by hand before the description (so the cache
    entries stay valid): a field in it that changed the FE model would reuse wrong modes."""
    assert NON_STRUCTURAL_FIELDS == {
        "isolator_corner_hz",
        "isolator_damping",
        "oc_bandwidth_hz",
        "acs_bandwidth_factor",
        "modal_damping",
        "wheel_speed_min_rpm",
        "wheel_speed_max_rpm",
        "image_distance",
        "sensor_noise_opd",
        "sensor_noise_dwt",
        "sensor_noise_dbs",
        "requirement_opd",
        "requirement_dwt",
        "requirement_dbs",
    }
    assert {"wheel_mass", "f_max_hz", "truss_modulus"}.isdisjoint(NON_STRUCTURAL_FIELDS)


def test_variants_and_block_trades_follow_the_description():
    assert COMPONENTS == ("iso", "acs", "sn", "oc") == tuple(optional_blocks().values())
    assert components_of("CL_ISO_SN") == {"iso", "sn"}
    assert FIELD_BLOCKS == {"isolator_corner_hz": "iso", "oc_bandwidth_hz": "oc"}


def test_a_declaration_with_a_bad_role_or_attachment_is_named():
    with pytest.raises(ValueError, match="kind must be one of"):
        BlockSpec("x", "mixer")
    with pytest.raises(ValueError, match="a source block needs 'at'"):
        BlockSpec("x", "source")
    with pytest.raises(ValueError, match="a plant block needs 'at'"):
        BlockSpec("x", "plant", at="rwa")


def test_the_uncertain_and_rebuilt_blocks_come_from_the_description():
    assert [b.name for b in readers("wheel_speed_max_rpm")] == ["rwa"]
    assert source_names() == ("rwa",)
    assert _ANALYTIC == {"modal_damping": "plant.zeta", "sensor_noise": "sn.level"}


def _hand_wired(model) -> Diagram:
    """The diagram of thesis Fig. 1-7 wired by hand, as `build_integrated` did before the
    description (ACS torques through the isolator): the reference of the declarative wiring."""
    b = model.full.block
    d = Diagram("CL_ISO_ACS_SN_OC")
    torque = Port("torque", ("Tx", "Ty", "Tz"), "N*m")
    gain = np.hstack([np.eye(6), np.vstack([np.zeros((3, 3)), np.eye(3)])])
    for name in ("rwa", "iso", "plant", "cmatrix", "sn", "oc", "acs"):
        d.add(b(name))
    d.add(GainBlock("acs_sum", gain, [force_port("dist"), torque], [force_port("u")]))
    signals = [performance_port("c"), performance_port("noise")]
    d.add(SumBlock("sn_sum", signals, performance_port("y")))
    out = b("rwa").outputs[0]
    d.connect(f"rwa.{out.name}", "acs_sum.dist", dict(zip(out.labels, LOAD_LABELS, strict=True)))
    d.connect("acs_sum.u", "iso.u")
    d.connect("iso.y", "plant.rwa")
    for node in CRITICAL_NODES:
        d.connect(f"plant.{node}", f"cmatrix.{node}")
    d.connect("cmatrix.y", "sn_sum.c")
    d.connect("sn.noise", "sn_sum.noise")
    d.connect("sn_sum.y", "oc.u")
    d.connect("plant.bus", "acs.theta", {"rx": "rx", "ry": "ry", "rz": "rz"})
    d.connect("acs.torque", "acs_sum.torque")
    d.export_output("oc.y", prefix="")
    d.validate()
    return d


def test_the_declared_diagram_equals_the_hand_wired_one(tmp_path):
    """Every RMS of the twelve variants of the small model, declarative wiring vs by hand."""
    model = build_model(*small_model(), cache_dir=tmp_path)
    by_hand = _hand_wired(model)
    pairs = {
        f"{v}{tag}": select_variant(full, v)
        for v in MODEL_NAMES
        for tag, full in (("", model.full), ("_hand", by_hand))
    }
    perf = analyze_variants(pairs, model.grid, check_stability=False)
    for v in MODEL_NAMES:
        np.testing.assert_allclose(perf[v].rms, perf[f"{v}_hand"].rms, rtol=1e-12, atol=0)
        assert perf[v].output_names == perf[f"{v}_hand"].output_names
