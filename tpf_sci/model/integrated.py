"""The integrated TPF SCI block diagram (thesis Fig. 1-7) and its model variants (Table 7.3).

Signal flow::

    rwa (source, 6) -> acs_sum (+ ACS torques) -> iso (2nd-order low-pass) -> plant.rwa
    plant.<critical node> (9 x 6) -> cmatrix (15) -> sn_sum (+ sensor noise) -> oc (high-pass)
    plant.bus (attitude) -> acs (PD) -> acs_sum

A variant disables some of the optional blocks ``iso``, ``acs``, ``sn``, ``oc``: the isolator and
the optical control are bypassed, the ACS feedback path and the sensor noise are removed.

`build_integrated` wires this flow from the blocks' declarations alone (`tpf_sci.wiring.BLOCKS`,
each block's role and attachment), so an added source or filter
(`tpf_sci.model.sources.DisturbanceSource`, `tpf_sci.model.sources.OptionalFilter`) takes the
same path as the built-in ones.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from blocks import Block, Diagram, GainBlock, Port, SumBlock
from models.control import AttitudeController
from models.dof import LOAD_LABELS, LOAD_UNITS, MOTION_LABELS, MOTION_UNITS
from tpf_sci.design.layout import CRITICAL_NODES
from tpf_sci.model.variants import (
    COMPONENTS,
    MODEL_NAMES,
    VariantError,
    components_of,
    variant_name,
)
from tpf_sci.vocabulary import OUTPUTS, output_units
from tpf_sci.wiring import BLOCKS, KINDS, OPTICS, BlockSpec, source_names

__all__ = [
    "COMPONENTS",
    "MODEL_NAMES",
    "OUTPUTS",
    "IntegratedOptions",
    "VariantError",
    "attitude_controller",
    "build_integrated",
    "components_of",
    "select_variant",
    "variant_name",
    "with_disturbance_input",
]


def node_port(name: str) -> Port:
    """Port of the 6 motions of a node: translations (m) and small rotations (rad)."""
    return Port(name, MOTION_LABELS, MOTION_UNITS)


def force_port(name: str) -> Port:
    """Port of the 6 loads at a node: forces (N) and torques (N m)."""
    return Port(name, LOAD_LABELS, LOAD_UNITS)


def performance_port(name: str) -> Port:
    """Port of the 15 performance outputs."""
    return Port(name, OUTPUTS, tuple(output_units(o) for o in OUTPUTS))


@dataclass(frozen=True)
class IntegratedOptions:
    """Modeling choices of the integrated diagram the thesis leaves open.

    Attributes
    ----------
    acs_through_isolator : bool
        Whether ACS torques pass through the RWA isolator (default True: the wheels produce
        them, so they reach the structure through the isolator like the disturbance).
    acs_damping : float
        Closed-loop damping ratio of the attitude loop (default 0.7; not in the thesis).
    acs_rolloff_factor : float
        Roll-off corner of the PD controller, a multiple of its bandwidth (default 10; see
        DESIGN.md "ACS derivative roll-off").
    acs_rolloff_order : int
        Order of the PD roll-off, 1 (proper: a residual high-frequency torsional stiffness at
        the bus) or 2 (default: strictly proper); see `models.control.AttitudeController`.
    sensor_noise_corner_hz : float or None
        Corner of the sensor-noise low-pass, Hz; None (default) ties it to the optical-control
        bandwidth as thesis 5.2 does.
    """

    acs_through_isolator: bool = True
    acs_damping: float = 0.7
    acs_rolloff_factor: float = 10.0
    acs_rolloff_order: int = 2
    sensor_noise_corner_hz: float | None = None


def build_integrated(
    blocks: Mapping[str, Block],
    specs: Sequence[BlockSpec] = BLOCKS,
    options: IntegratedOptions = IntegratedOptions(),
) -> Diagram:
    """The full diagram with every optional block enabled (``CL_ISO_ACS_SN_OC`` and any added
    tokens), wired from the declarations alone (`tpf_sci.wiring.KINDS`).

    Each ``source`` drives the plant input port of its name through the ``filter`` blocks of
    its path (in declaration order) and, for the path of the ``feedback`` block, the sum with its
    torques (``acs_sum``: before the filters when ``options.acs_through_isolator``, else after);
    the ``optics`` block reads the plant's critical nodes (`tpf_sci.design.layout.CRITICAL_NODES`);
    the `tpf_sci.wiring.OPTICS` path runs through its filters, a sum with each ``noise`` source
    (``<name>_sum``) and the ``control`` blocks to the diagram's output.

    Parameters
    ----------
    blocks : mapping of str to Block
        Block of every declaration, by name: the plant has an input port per source (six
        loads) and output ports named by CRITICAL_NODES plus ``bus`` (six motions each); the
        sources one port of six loads, the optics block (15 x 54 Cmatrix) one input port per
        critical node and one of the 15 performance signals; filters one input and one output
        port of the signals of their path; the feedback block ``theta`` (rx, ry, rz of the bus)
        in and ``torque`` (Tx, Ty, Tz) out; noise sources one port of the 15 signals.
    specs : sequence of BlockSpec
        The declarations (default the built-in `tpf_sci.wiring.BLOCKS`; added sources and
        filters follow them, `tpf_sci.model.simulation.model_components`).
    options : IntegratedOptions
        ``acs_through_isolator``: where the feedback torques join their path.
    """
    by_kind = {k: [s for s in specs if s.kind == k] for k in KINDS}
    for kind in ("plant", "optics"):
        if len(by_kind[kind]) != 1:
            raise ValueError(f"the diagram needs exactly one {kind} block, got {by_kind[kind]}")
    plant, optics = by_kind["plant"][0].name, by_kind["optics"][0].name
    d = Diagram("CL_ISO_ACS_SN_OC")
    for spec in specs:
        d.add(blocks[spec.name])
    for node in CRITICAL_NODES:
        d.connect(f"{plant}.{node}", f"{optics}.{node}")
    stages = {s.name: [] for s in by_kind["source"]}
    for f in by_kind["filter"]:
        if f.at != OPTICS and f.at not in stages:
            raise ValueError(f"filter {f.name!r}: path {f.at!r} is neither {OPTICS!r} nor a source")
        if f.at != OPTICS:
            stages[f.at].append(_through(d, f.name))
    for spec in by_kind["feedback"]:
        stage = _feedback(d, spec.name, plant)
        path = stages[spec.at]
        path.insert(0 if options.acs_through_isolator else len(path), stage)
    for spec in by_kind["source"]:
        end = _chain(d, _out(d, spec.name), stages[spec.name], _load_map(blocks[spec.name]))
        d.connect(end, f"{plant}.{spec.name}")
    optics_path = [
        *(_through(d, f.name) for f in by_kind["filter"] if f.at == OPTICS),
        *(_noise_sum(d, n.name) for n in by_kind["noise"]),
        *(_through(d, c.name) for c in by_kind["control"]),
    ]
    d.export_output(_chain(d, f"{optics}.y", optics_path), prefix="")
    d.validate()
    return d


Stage = tuple[str, str]
"""A block on a signal path: its input and output endpoints (``block.port``)."""


def _out(d: Diagram, name: str) -> str:
    return f"{name}.{d.block(name).outputs[0].name}"


def _through(d: Diagram, name: str) -> Stage:
    """A pass-through block's stage: its first input and first output."""
    return f"{name}.{d.block(name).inputs[0].name}", _out(d, name)


def _chain(d: Diagram, start: str, stages: Sequence[Stage], first: dict | None = None) -> str:
    """Connect ``start`` through the stages in order; return the last output endpoint.
    ``first`` maps the labels of the first connection."""
    for k, (into, out) in enumerate(stages):
        d.connect(start, into, first if k == 0 else None)
        start = out
    return start


def _load_map(source: Block) -> dict[str, str]:
    """The source's output labels -> the six plant loads `models.dof.LOAD_LABELS`."""
    return dict(zip(source.outputs[0].labels, LOAD_LABELS, strict=True))


def _noise_sum(d: Diagram, name: str) -> Stage:
    """Add ``<name>_sum`` (the path's signal plus the noise source's) and its stage."""
    port = d.block(name).outputs[0]
    total = f"{name}_sum"
    signals = [performance_port("c"), performance_port(port.name)]
    d.add(SumBlock(total, signals, performance_port("y")))
    d.connect(f"{name}.{port.name}", f"{total}.{port.name}")
    return f"{total}.c", f"{total}.y"


def _feedback(d: Diagram, name: str, plant: str) -> Stage:
    """The ACS loop: the bus attitude in, the torques summed into six loads (``<name>_sum``)."""
    total = f"{name}_sum"
    torque = Port("torque", ("Tx", "Ty", "Tz"), "N*m")
    gain = np.hstack([np.eye(6), np.vstack([np.zeros((3, 3)), np.eye(3)])])
    d.add(GainBlock(total, gain, [force_port("dist"), torque], [force_port("u")]))
    d.connect(f"{plant}.bus", f"{name}.theta", {"rx": "rx", "ry": "ry", "rz": "rz"})
    d.connect(f"{name}.torque", f"{total}.torque")
    return f"{total}.dist", f"{total}.u"


def attitude_controller(
    inertia: Sequence[float], bandwidth_hz: float, options: IntegratedOptions = IntegratedOptions()
) -> AttitudeController:
    """The ACS block ``acs`` (PD with roll-off, `models.control.AttitudeController`).

    Parameters
    ----------
    inertia : sequence of 3 float
        Spacecraft principal inertia about x, y, z, kg m^2.
    bandwidth_hz : float
        Rigid-body closed-loop bandwidth, Hz.
    options : IntegratedOptions
        Damping and roll-off of the loop.
    """
    ports = (Port("theta", ("rx", "ry", "rz"), "rad"), Port("torque", ("Tx", "Ty", "Tz"), "N*m"))
    return AttitudeController(
        "acs",
        inertia,
        bandwidth_hz,
        options.acs_damping,
        options.acs_rolloff_factor,
        options.acs_rolloff_order,
        ports,
    )


def select_variant(full: Diagram, name: str, extra: Mapping[str, str] | None = None) -> Diagram:
    """The named variant of the full diagram (Table 7.3 or any canonical combination;
    ``extra``: token -> block of added optional filters, as in `components_of`)."""
    enabled = components_of(name, extra)
    optional = (*COMPONENTS, *(extra or {}).values())
    return full.variant(disable=[c for c in optional if c not in enabled], name=name)


def with_disturbance_input(diagram: Diagram, source: str | None = None) -> Diagram:
    """The diagram with a disturbance source replaced by an exported input ``Fx`` to ``Tz``.

    ``source`` defaults to the first declared source (`tpf_sci.wiring.source_names`: the
    wheels). The result has a state-space realization without the source's shaping filter, so
    its transfer functions from the loads can be compared with python-control's.
    """
    source = source_names()[0] if source is None else source
    if source not in diagram.block_names:
        raise ValueError(f"{diagram.name} has no source {source!r}; it has {diagram.block_names}")
    target = next(c for c in diagram.connections if c.src_block == source)
    out = diagram.variant(disable=[source], name=f"{diagram.name}_u")
    out.export_input(f"{target.dst_block}.{target.dst_port}", prefix="")
    out.validate()
    return out
