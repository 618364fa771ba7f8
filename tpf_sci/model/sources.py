"""Disturbance sources of the integrated model beyond the reaction wheels (thesis 8.1.2).

A `DisturbanceSource` is declared once: its name (the block's and the plant input port's), the
structural node it loads (a critical point such as ``"combiner"`` or any FE node id), a factory
of its `blocks.SourceBlock` (six loads ``Fx .. Tz`` at the node) from the design and constants,
and the design fields it exposes as block parameters (for block trades). Give the sources in
`tpf_sci.model.simulation.SimulationOptions.sources`. Each added source or filter is a
`Component`, like the built-in blocks (`tpf_sci.model.simulation.model_components`): its
declaration (`spec`, a `tpf_sci.wiring.BlockSpec`) and its factory (`make`), so
`tpf_sci.model.simulation.build_model` builds and wires both the same way (a plant input port at
the source's node, the connection; every variant keeps the sources, they are not optional
components). The cryocooler (`cryocooler_disturbance`) is the worked example.

`source_contributions` splits each output's variance of a variant over its independent sources
(the wheels ``rwa``, the sensor noise ``sn`` and any added source): each source alone through the
same diagram, so the parts add up to the total variance.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from blocks import SourceBlock
from blocks.performance import analyze_variants
from models.disturbances.cryocooler import Cryocooler, cryocooler_source
from models.dof import LOAD_LABELS
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.vocabulary import report_scale, report_unit
from tpf_sci.wiring import BLOCKS, BlockSpec

__all__ = [
    "BuildContext",
    "Component",
    "DisturbanceSource",
    "OptionalFilter",
    "SourceContributions",
    "added_tokens",
    "cryocooler_disturbance",
    "node_id",
    "source_contributions",
]

SourceFactory = Callable[[DesignVector, ConstantsVector], SourceBlock]
#: Names an added source cannot take: the built-in blocks (`tpf_sci.wiring.BLOCKS`).
BUILTIN_NAMES = frozenset(b.name for b in BLOCKS)


@dataclass(frozen=True)
class BuildContext:
    """What a component's factory builds its block from.

    Attributes
    ----------
    design, constants : DesignVector, ConstantsVector
    options : SimulationOptions
        `tpf_sci.model.simulation.SimulationOptions` of the model.
    solution : FESolution
        The FE solution (`tpf_sci.structure.fe_cache.FESolution`: modes, inertia, critical nodes).
    cmatrix : array (15, 54)
        The optical sensitivity matrix, SI.
    """

    design: DesignVector
    constants: ConstantsVector
    options: Any
    solution: Any
    cmatrix: np.ndarray


@dataclass(frozen=True)
class Component:
    """One block of the integrated model: its declaration and its factory.

    Attributes
    ----------
    spec : tpf_sci.wiring.BlockSpec
        Name, role, attachment, fields read, variant token, block trades.
    make : callable
        ``make(context: BuildContext) -> Block`` named ``spec.name``.
    """

    spec: BlockSpec
    make: Callable[[BuildContext], Any]


@dataclass(frozen=True)
class DisturbanceSource:
    """One disturbance source of the integrated model, declared once.

    Attributes
    ----------
    name : str
        Name of the source block and of the plant input port it drives.
    node : str or int
        The node it loads: a critical point of `tpf_sci.design.layout.critical_points` or an FE node
        id.
    block : callable
        ``block(design, constants) -> SourceBlock`` named ``name`` with one port of six loads
        (Fx, Fy, Fz in N; Tx, Ty, Tz in N m; global axes).
    fields : mapping of str to str
        Design fields of this source -> the block parameter each sets (block trades,
        `tpf_sci.studies.trades.block_sweep`); the fields are non-structural.
    """

    name: str
    node: str | int
    block: SourceFactory
    fields: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.name.isidentifier() or self.name in BUILTIN_NAMES:
            raise DesignError(
                f"source name {self.name!r} must be an identifier other than the built-in "
                f"blocks {sorted(BUILTIN_NAMES)}"
            )
        object.__setattr__(self, "fields", dict(self.fields))

    @property
    def spec(self) -> BlockSpec:
        """Its declaration: a ``source`` at ``node`` whose fields are block trades."""
        trades = {f: (p,) for f, p in self.fields.items()}
        return BlockSpec(self.name, "source", self.node, trades=trades)

    def make(self, context: BuildContext) -> SourceBlock:
        """The source block of the context's design and constants (`build`)."""
        return self.build(context.design, context.constants)

    def build(self, design: DesignVector, constants: ConstantsVector) -> SourceBlock:
        """The source block, checked: named ``name``, six loads."""
        src = self.block(design, constants)
        if (
            not isinstance(src, SourceBlock)
            or src.name != self.name
            or tuple(src.outputs[0].labels) != LOAD_LABELS
        ):
            raise DesignError(
                f"source {self.name!r}: the factory must return a SourceBlock named "
                f"{self.name!r} with one port of the 6 loads {LOAD_LABELS}, got {src!r}"
            )
        return src


def node_id(spec: BlockSpec, critical_nodes: Mapping[str, int]) -> int:
    """The FE node id a source declaration loads (``critical_nodes``: name -> id of the solution).

    Raises
    ------
    DesignError
        A node name that is no critical point.
    """
    if isinstance(spec.at, str):
        if spec.at not in critical_nodes:
            raise DesignError(
                f"source {spec.name!r}: node {spec.at!r} is not a critical point; "
                f"choose from {sorted(critical_nodes)} or give an FE node id"
            )
        return critical_nodes[spec.at]
    return int(spec.at)


def cryocooler_disturbance(
    cryocooler: Cryocooler | None = None, node: str | int = "combiner", name: str = "cryo"
) -> DisturbanceSource:
    """The cryocooler of the combiner as a disturbance source (tonal lines, exact).

    Its fields ``<name>_drive_hz`` and ``<name>_amplitude_<h>`` (N) set the block parameters
    ``drive_hz`` and ``amplitude_<h>`` (`models.disturbances.cryocooler.cryocooler_source`).
    """
    cryo = cryocooler or Cryocooler()

    def block(_design: DesignVector, _constants: ConstantsVector) -> SourceBlock:
        return cryocooler_source(name, cryo)

    params = ["drive_hz", *(f"amplitude_{h}" for h in range(1, len(cryo.amplitudes_n) + 1))]
    return DisturbanceSource(name, node, block, {f"{name}_{p}": p for p in params})


@dataclass(frozen=True)
class OptionalFilter:
    """An optional pass-through block of the integrated model with its own variant token.

    Attributes
    ----------
    name : str
        Block name (the component name in variants).
    token : str
        Variant token (upper case, e.g. ``"NF"`` for ``CL_ISO_ACS_SN_OC_NF``); the added tokens
        follow the built-in ones in the order the filters are given.
    on : str
        Where it sits: `tpf_sci.wiring.OPTICS` (the 15 performance signals, after the Cmatrix)
        or the name of an added `DisturbanceSource` (between it and the plant).
    block : callable
        ``block(design, constants) -> Block`` named ``name`` with one input and one output port
        carrying the signals of ``on``.
    fields : mapping of str to str
        Its design fields -> block parameters (block trades).
    """

    name: str
    token: str
    on: str
    block: Callable[[DesignVector, ConstantsVector], Any]
    fields: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (self.token.isalpha() and self.token.isupper()) or self.token in ("OL", "CL"):
            msg = f"filter {self.name!r}: token must be upper-case letters, got {self.token!r}"
            raise DesignError(msg)
        object.__setattr__(self, "fields", dict(self.fields))

    @property
    def spec(self) -> BlockSpec:
        """Its declaration: an optional ``filter`` on path ``on`` whose fields are block trades."""
        trades = {f: (p,) for f, p in self.fields.items()}
        return BlockSpec(self.name, "filter", self.on, token=self.token, trades=trades)

    def make(self, context: BuildContext) -> Any:
        """The filter block of the context's design and constants."""
        return self.block(context.design, context.constants)


def added_tokens(options: Any) -> dict[str, str]:
    """Token -> block name of the optional filters of `SimulationOptions` ``options``."""
    return {f.token: f.name for f in options.filters}


@dataclass(frozen=True)
class SourceContributions:
    """Each output's variance of one variant split over its independent sources (SI).

    Attributes
    ----------
    variant : str
    output_names : tuple of str
    variance : dict of str to ndarray
        Source name -> ``(n_outputs,)`` variance due to that source alone.
    """

    variant: str
    output_names: tuple[str, ...]
    variance: dict[str, np.ndarray]

    @property
    def total(self) -> np.ndarray:
        """``(n_outputs,)`` total variance (the sources are independent)."""
        return sum(self.variance.values(), np.zeros(len(self.output_names)))

    def rms(self, source: str) -> np.ndarray:
        """``(n_outputs,)`` RMS due to one source alone, SI."""
        return np.sqrt(self.variance[source])

    def shares(self, output: str) -> dict[str, float]:
        """Fraction of the output's variance due to each source (they sum to 1)."""
        k = self.output_names.index(output)
        total = self.total[k]
        return {s: float(v[k] / total) if total > 0 else 0.0 for s, v in self.variance.items()}

    def to_json(self) -> dict[str, Any]:
        """``{output: {source: {"rms": SI, "share": fraction}}}``."""
        return {
            o: {
                s: {"rms": float(np.sqrt(v[k])), "share": self.shares(o)[s]}
                for s, v in self.variance.items()
            }
            for k, o in enumerate(self.output_names)
        }

    def text(self, outputs: tuple[str, ...] | list[str]) -> str:
        """A table: per output, each source's RMS (report units) and share of the variance."""
        lines = [f"{self.variant}: RMS of each output due to each source alone, share of variance"]
        for o in outputs:
            k = self.output_names.index(o)
            cells = [
                f"{s} {np.sqrt(v[k]) * report_scale(o):.4g} ({100 * self.shares(o)[s]:.1f} %)"
                for s, v in self.variance.items()
            ]
            lines.append(f"  {o:8} [{report_unit(o)}]: " + ", ".join(cells))
        return "\n".join(lines)


def source_contributions(model: Any, variant: str, grid=None) -> SourceContributions:
    """Split every output's variance of ``variant`` over its sources (each alone, one pass).

    ``model`` is a `tpf_sci.model.simulation.TPFModel`; ``grid`` defaults to the model's. The
    variants "one source only" share their blocks, so `blocks.performance.analyze_variants`
    evaluates them together; discrete lines (the cryocooler's tones) are exact.
    """
    diagram = model.variant(variant)
    names = [s.name for s in diagram.sources]
    alone = {
        s: diagram.variant(disable=[o for o in names if o != s], name=f"{variant}_{s}")
        for s in names
    }
    perfs = analyze_variants(alone, model.grid if grid is None else grid, check_stability=False)
    first = next(iter(perfs.values()))
    return SourceContributions(
        variant, tuple(first.output_names), {s: np.asarray(p.variance) for s, p in perfs.items()}
    )
