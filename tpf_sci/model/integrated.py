"""The integrated TPF SCI block diagram (thesis Fig. 1-7) and its model variants (Table 7.3).

Signal flow::

    rwa (source, 6) -> acs_sum (+ ACS torques) -> iso (2nd-order low-pass) -> plant.rwa
    plant.<critical node> (9 x 6) -> cmatrix (15) -> sn_sum (+ sensor noise) -> oc (high-pass)
    plant.bus (attitude) -> acs (PD) -> acs_sum

A variant disables some of the optional blocks ``iso``, ``acs``, ``sn``, ``oc``: the isolator and
the optical control are bypassed, the ACS feedback path and the sensor noise are removed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from blocks import Block, Diagram, GainBlock, Port, SourceBlock, SumBlock
from models.control import AttitudeController
from models.dof import LOAD_LABELS, LOAD_UNITS, MOTION_LABELS, MOTION_UNITS
from models.filters import Isolator, OpticalControl, sensor_noise
from tpf_sci.design.layout import CRITICAL_NODES
from tpf_sci.model.variants import (
    COMPONENTS,
    MODEL_NAMES,
    VariantError,
    components_of,
    variant_name,
)
from tpf_sci.vocabulary import OUTPUTS, output_units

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
    plant: Block,
    cmatrix: np.ndarray,
    rwa: SourceBlock,
    inertia: Sequence[float],
    *,
    isolator_corner_hz: float,
    isolator_damping: float,
    oc_bandwidth_hz: float,
    acs_bandwidth_hz: float,
    sensor_noise_rms: Sequence[float],
    options: IntegratedOptions = IntegratedOptions(),
    sources: Sequence[SourceBlock] = (),
    filters: Sequence[tuple[Block, str]] = (),
) -> Diagram:
    """The full diagram with every optional block enabled (``CL_ISO_ACS_SN_OC``).

    Parameters
    ----------
    plant : Block
        Structural plant named ``plant`` with input port ``rwa`` (6 loads at the RWA node) and
        output ports named by `tpf_sci.design.layout.CRITICAL_NODES` plus ``bus`` (6 motions each).
    cmatrix : array (15, 54)
        Optical sensitivity matrix, columns in CRITICAL_NODES order x (x, y, z, rx, ry, rz).
    rwa : SourceBlock
        Reaction-wheel disturbance with one 6-signal output port (forces and torques).
    inertia : sequence of 3 float
        Spacecraft principal inertia about x, y, z, kg m^2 (for the ACS gains).
    sensor_noise_rms : sequence of 15 float
        Sensor-noise RMS per output, SI.
    sources : sequence of SourceBlock
        Further disturbance sources, each with one port of six loads driving the plant input
        port of its own name (`tpf_sci.model.sources.DisturbanceSource`).
    filters : sequence of (Block, str)
        Optional pass-through blocks and where each sits: ``"optics"`` (the 15 performance
        signals, between the Cmatrix and the sensor-noise sum) or the name of a source of
        ``sources`` (between it and the plant); `tpf_sci.model.sources.OptionalFilter`.
    """
    d = Diagram("CL_ISO_ACS_SN_OC")
    d.add(rwa)
    torque = Port("torque", ("Tx", "Ty", "Tz"), "N*m")
    acs_sum = np.hstack([np.eye(6), np.vstack([np.zeros((3, 3)), np.eye(3)])])
    d.add(GainBlock("acs_sum", acs_sum, [force_port("dist"), torque], [force_port("u")]))
    d.add(Isolator("iso", force_port("u"), force_port("y"), isolator_corner_hz, isolator_damping))
    d.add(plant)
    d.add(GainBlock("cmatrix", cmatrix, [node_port(n) for n in CRITICAL_NODES],
                    [performance_port("y")]))  # fmt: skip
    corner = options.sensor_noise_corner_hz or oc_bandwidth_hz
    d.add(sensor_noise("sn", performance_port("noise"), sensor_noise_rms, corner))
    d.add(SumBlock("sn_sum", [performance_port("c"), performance_port("noise")],
                   performance_port("y")))  # fmt: skip
    d.add(OpticalControl("oc", performance_port("u"), performance_port("y"), oc_bandwidth_hz))
    d.add(attitude_controller(inertia, acs_bandwidth_hz, options))
    rwa_out = f"{rwa.name}.{rwa.outputs[0].name}"
    rwa_map = dict(zip(rwa.outputs[0].labels, LOAD_LABELS, strict=True))
    if options.acs_through_isolator:
        d.connect(rwa_out, "acs_sum.dist", rwa_map)
        d.connect("acs_sum.u", "iso.u")
        d.connect("iso.y", "plant.rwa")
    else:
        d.connect(rwa_out, "iso.u", rwa_map)
        d.connect("iso.y", "acs_sum.dist")
        d.connect("acs_sum.u", "plant.rwa")
    for node in CRITICAL_NODES:
        d.connect(f"plant.{node}", f"cmatrix.{node}")
    d.connect("sn.noise", "sn_sum.noise")
    d.connect("sn_sum.y", "oc.u")
    d.connect("plant.bus", "acs.theta", {"rx": "rx", "ry": "ry", "rz": "rz"})
    d.connect("acs.torque", "acs_sum.torque")
    paths = {"optics": ("cmatrix.y", "sn_sum.c")}
    for src in sources:
        d.add(src)
        paths[src.name] = (f"{src.name}.{src.outputs[0].name}", f"plant.{src.name}")
    for block, on in filters:
        d.add(block)
        src, dst = paths[on]
        paths[on] = (f"{block.name}.{block.outputs[0].name}", dst)
        d.connect(src, f"{block.name}.{block.inputs[0].name}")
    for src, dst in paths.values():
        d.connect(src, dst)
    d.export_output("oc.y", prefix="")
    d.validate()
    return d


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


def with_disturbance_input(diagram: Diagram, source: str = "rwa") -> Diagram:
    """The diagram with the RWA source replaced by an exported input ``Fx`` to ``Tz``.

    The result has a state-space realization without the RWA shaping filter, so its transfer
    functions from the wheel loads can be compared with python-control's.
    """
    target = next(c for c in diagram.connections if c.src_block == source)
    out = diagram.variant(disable=[source], name=f"{diagram.name}_u")
    out.export_input(f"{target.dst_block}.{target.dst_port}", prefix="")
    out.validate()
    return out
