"""The declarative description of the integrated model's blocks: each declared once.

For every block of the diagram (thesis Fig. 1-7): the design and constants fields it reads, which
of them change the finite-element model (structural), its variant token if it is optional, and
the block parameters a design field sets (its block trades; a field may set parameters of two
blocks: the sensor-noise corner follows the optical-control bandwidth). The variant names
(`tpf_sci.model.variants`), the FE cache key (`tpf_sci.structure.fe_cache.NON_STRUCTURAL_FIELDS`)
and the block trades and elasticities (`tpf_sci.studies.trades.block_trades.FIELD_BLOCKS`,
`field_parameters`) read it; added sources and filters declare the same in `tpf_sci.model.sources`.
Standard library only (the command line reads the variant tokens before it loads numpy).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

__all__ = [
    "BLOCKS",
    "REQUIREMENT_FIELDS",
    "BlockSpec",
    "block_fields",
    "non_structural_fields",
    "optional_blocks",
]


@dataclass(frozen=True)
class BlockSpec:
    """One block of the integrated model.

    Attributes
    ----------
    name : str
        Block name in the diagram.
    reads : tuple of str
        Design and constants fields the block is built from.
    structural : tuple of str
        Those of ``reads`` that also change the FE model (they stay in the FE cache key).
    token : str or None
        Variant token of an optional block (``ISO`` ...), None for a block every variant has.
    trades : mapping of str to tuple of str
        Design field -> the block's parameters it sets (its block trades).
    tied : bool
        The trades follow a field of another block only while the model ties them
        (`tpf_sci.model.integrated.IntegratedOptions.sensor_noise_corner_hz` None).
    """

    name: str
    reads: tuple[str, ...] = ()
    structural: tuple[str, ...] = ()
    token: str | None = None
    trades: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    tied: bool = False


#: The blocks of the integrated TPF model, optional ones in variant-name order.
BLOCKS = (
    BlockSpec(
        "rwa",
        ("wheel_speed_min_rpm", "wheel_speed_max_rpm", "wheel_mass", "f_max_hz"),
        structural=("wheel_mass", "f_max_hz"),
    ),
    BlockSpec("plant", ("modal_damping",)),
    BlockSpec("cmatrix", ("image_distance",)),
    BlockSpec(
        "iso",
        ("isolator_corner_hz", "isolator_damping"),
        token="ISO",
        trades={"isolator_corner_hz": ("corner_hz",)},
    ),
    BlockSpec("acs", ("acs_bandwidth_factor",), token="ACS"),
    BlockSpec(
        "sn",
        ("sensor_noise_opd", "sensor_noise_dwt", "sensor_noise_dbs", "oc_bandwidth_hz"),
        token="SN",
        trades={"oc_bandwidth_hz": ("corner_hz",)},
        tied=True,
    ),
    BlockSpec(
        "oc", ("oc_bandwidth_hz",), token="OC", trades={"oc_bandwidth_hz": ("bandwidth_hz",)}
    ),
)
#: Fields no block reads: the requirements (`tpf_sci.vocabulary`), out of the FE cache key.
REQUIREMENT_FIELDS = ("requirement_opd", "requirement_dwt", "requirement_dbs")


def optional_blocks() -> dict[str, str]:
    """Variant token -> block name of the optional blocks, in variant-name order."""
    return {b.token: b.name for b in BLOCKS if b.token is not None}


def non_structural_fields() -> frozenset[str]:
    """Fields that cannot change the FE model: read by blocks only non-structurally, or by none
    but the report (the requirements)."""
    read = {f for b in BLOCKS for f in b.reads if f not in b.structural}
    return frozenset(read | set(REQUIREMENT_FIELDS))


def block_fields() -> dict[str, str]:
    """Design field -> the block it trades (its first declaring block that is not tied)."""
    out: dict[str, str] = {}
    for b in BLOCKS:
        if not b.tied:
            for f in b.trades:
                out.setdefault(f, b.name)
    return out
