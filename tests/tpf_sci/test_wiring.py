"""The declarative block description: what the variants, FE cache key and trades read."""

import dataclasses

import pytest

from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.variants import COMPONENTS, components_of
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
