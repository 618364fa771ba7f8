"""The declarative description of the integrated model's blocks: each declared once.

For every block of the diagram (thesis Fig. 1-7): its role in the signal flow (`KINDS`) and where
it attaches (the node a source loads, the path a filter sits on), the design and constants fields
it reads, which of them change the finite-element model (structural), its variant token if it is
optional, and the block parameters a design field sets (its block trades; a field may set
parameters of two blocks: the sensor-noise corner follows the optical-control bandwidth). The
diagram (`tpf_sci.model.integrated.build_integrated`), the plant's input ports, the variant names
(`tpf_sci.model.variants`), the FE cache key (`tpf_sci.structure.fe_cache.NON_STRUCTURAL_FIELDS`),
the block trades and elasticities (`tpf_sci.studies.trades.block_trades`) and the uncertain
parameters (`tpf_sci.studies.uncertainty`) read it; added sources and filters declare the same
(`tpf_sci.model.sources.DisturbanceSource.spec`, `tpf_sci.model.sources.OptionalFilter.spec`) and
go through the same path. Standard library only (the command line reads the variant tokens before
it loads numpy).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

__all__ = [
    "BLOCKS",
    "KINDS",
    "OPTICS",
    "REQUIREMENT_FIELDS",
    "UNCERTAIN_PARAMETERS",
    "BlockSpec",
    "block_fields",
    "non_structural_fields",
    "optional_blocks",
    "readers",
    "source_names",
]

#: Roles of a block in the signal flow (`BlockSpec.kind`): a disturbance ``source`` loads a node
#: (the plant input port of its name); the ``plant`` maps the loads to the motions of the
#: critical nodes; the ``optics`` block (Cmatrix) maps those to the performance outputs; a
#: ``filter`` passes the signals of its path through (a source's loads or the `OPTICS` path); a
#: ``noise`` source is summed into the optics path after its filters, a ``control`` block follows
#: (the optical control, whose output is the diagram's); the ``feedback`` block reads the plant's
#: ``bus`` attitude and sums its torques into the path of its source (before that path's filters
#: or after them, `tpf_sci.model.integrated.IntegratedOptions.acs_through_isolator`).
KINDS = ("source", "plant", "optics", "filter", "noise", "control", "feedback")
#: The path of the 15 performance signals, from the Cmatrix to the diagram's output.
OPTICS = "optics"


@dataclass(frozen=True)
class BlockSpec:
    """One block of the integrated model.

    Attributes
    ----------
    name : str
        Block name in the diagram.
    kind : str
        Its role in the signal flow, one of `KINDS`.
    at : str or int or None
        Where it attaches: the node a ``source`` loads (a critical point of
        `tpf_sci.design.layout.critical_points` or an FE node id); the path of a ``filter`` or
        ``feedback`` block (a source's name or `OPTICS`); None otherwise.
    reads : tuple of str
        Design and constants fields the block is built from.
    structural : tuple of str
        Those of ``reads`` that also change the FE model (they stay in the FE cache key).
    token : str or None
        Variant token of an optional block (``ISO`` ...), None for a block every variant has.
    trades : mapping of str to tuple of str
        Design field -> the block's parameters it sets (its block trades).
    parameters : mapping of str to str
        Field -> the block parameter equal to it (changed in place without a rebuild, e.g. the
        plant's damping ratio; uncertainty analysis), for fields that are no block trade.
    tied : bool
        The trades follow a field of another block only while the model ties them
        (`tpf_sci.model.integrated.IntegratedOptions.sensor_noise_corner_hz` None).
    """

    name: str
    kind: str
    at: str | int | None = None
    reads: tuple[str, ...] = ()
    structural: tuple[str, ...] = ()
    token: str | None = None
    trades: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    parameters: Mapping[str, str] = field(default_factory=dict)
    tied: bool = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"block {self.name!r}: kind must be one of {KINDS}, got {self.kind!r}")
        if (self.at is None) == (self.kind in ("source", "filter", "feedback")):
            raise ValueError(
                f"block {self.name!r}: a {self.kind} block needs 'at' exactly when it is a "
                f"source, filter or feedback block, got at={self.at!r}"
            )


#: The blocks of the integrated TPF model, optional ones in variant-name order.
BLOCKS = (
    BlockSpec(
        "rwa",
        "source",
        "rwa",
        ("wheel_speed_min_rpm", "wheel_speed_max_rpm", "wheel_mass", "f_max_hz"),
        structural=("wheel_mass", "f_max_hz"),
    ),
    BlockSpec("plant", "plant", reads=("modal_damping",), parameters={"modal_damping": "zeta"}),
    BlockSpec("cmatrix", "optics", reads=("image_distance",)),
    BlockSpec(
        "iso",
        "filter",
        "rwa",
        ("isolator_corner_hz", "isolator_damping"),
        token="ISO",
        trades={"isolator_corner_hz": ("corner_hz",)},
    ),
    BlockSpec("acs", "feedback", "rwa", ("acs_bandwidth_factor",), token="ACS"),
    BlockSpec(
        "sn",
        "noise",
        reads=("sensor_noise_opd", "sensor_noise_dwt", "sensor_noise_dbs", "oc_bandwidth_hz"),
        token="SN",
        trades={"oc_bandwidth_hz": ("corner_hz",)},
        tied=True,
    ),
    BlockSpec(
        "oc",
        "control",
        reads=("oc_bandwidth_hz",),
        token="OC",
        trades={"oc_bandwidth_hz": ("bandwidth_hz",)},
    ),
)
#: Uncertain parameters of `tpf_sci.studies.uncertainty` and what they change: a field some
#: block sets as a parameter (`BlockSpec.parameters`), the sensor-noise factor (the ``noise``
#: block's level), a field the blocks reading it are rebuilt for (`readers`), or a structural
#: field (the FE model).
UNCERTAIN_PARAMETERS = {
    "modal_damping": "modal damping ratio of every flexible mode (plant zeta)",
    "sensor_noise": "factor on the sensor-noise RMS levels (sn level; 1 = nominal)",
    "wheel_speed_max_rpm": "upper end of the uniform wheel-speed range, rpm",
    "truss_modulus": "truss Young's modulus, Pa (FE model regenerated per sample)",
}
#: Fields no block reads: the requirements (`tpf_sci.vocabulary`), out of the FE cache key.
REQUIREMENT_FIELDS = ("requirement_opd", "requirement_dwt", "requirement_dbs")


def optional_blocks(specs: Sequence[BlockSpec] = BLOCKS) -> dict[str, str]:
    """Variant token -> block name of the optional blocks, in variant-name order."""
    return {b.token: b.name for b in specs if b.token is not None}


def source_names(specs: Sequence[BlockSpec] = BLOCKS) -> tuple[str, ...]:
    """Names of the disturbance sources (``kind == "source"``), the wheels first."""
    return tuple(b.name for b in specs if b.kind == "source")


def readers(field_name: str, specs: Sequence[BlockSpec] = BLOCKS) -> tuple[BlockSpec, ...]:
    """The blocks that read a design or constants field."""
    return tuple(b for b in specs if field_name in b.reads)


def non_structural_fields() -> frozenset[str]:
    """Fields that cannot change the FE model: read by blocks only non-structurally, or by none
    but the report (the requirements)."""
    read = {f for b in BLOCKS for f in b.reads if f not in b.structural}
    return frozenset(read | set(REQUIREMENT_FIELDS))


def block_fields(specs: Sequence[BlockSpec] = BLOCKS) -> dict[str, str]:
    """Design field -> the block it trades (its first declaring block that is not tied)."""
    out: dict[str, str] = {}
    for b in specs:
        if not b.tied:
            for f in b.trades:
                out.setdefault(f, b.name)
    return out
