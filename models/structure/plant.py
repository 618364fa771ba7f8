"""The modal structural plant as a block (blocks.Block), evaluated diagonally in frequency.

Model: ``q'' + 2 zeta_k w_k q' + w_k^2 q = Phi_in^T F`` and ``y = Phi_out q`` with mass-normalised
modes (models.structure.modal). Each input port carries the 6 loads of one node
(``Fx Fy Fz Tx Ty Tz``, N and N m, global axes) and each output port the 6 motions of one node
(``x y z rx ry rz``, m and rad); a port may instead take a subset of DOF, given as
``(node id, "123")``. Rigid-body modes (w = 0) are kept: their response is ``1 / (-w^2)``.

State space (the python-control model), states ``s q`` then ``q'`` with ``s_k = w_k`` for a
flexible mode and 1 for a rigid one::

    A = [[0, diag(s)], [-diag(w^2 / s), -diag(2 zeta w)]],  B = [[0], [Phi_in^T]],
    C = [Phi_out diag(1 / s), 0],  D = 0

The scaling makes each mode's 2x2 block ``[[0, w], [-w, -2 zeta w]]``, of norm ~w instead of
w^2: python-control's response of a beam plant to 3 kHz then agrees with the modal sum to
2.5e-15 (5.8e-12 with states ``q, q'``), and to 1e-11 on a TPF closed loop (5e-10).

The fast path ``response`` is ``sum_k phi_out_k phi_in_k^T / (w_k^2 - w^2 + 2 j zeta_k w_k w)``:
O(modes) per frequency and input-output pair. The block implements the modal protocol of
blocks.performance (``modal_terms``, ``natural_frequencies_hz``, ``damping_ratios``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from blocks.block import Block, BlockError
from blocks.ports import Port
from blocks.spectra import check_frequencies
from models.dof import LOAD_LABELS, LOAD_UNITS, MOTION_LABELS, MOTION_UNITS
from models.structure.eigen import Modes
from models.structure.modal import (
    expand_points,
    modal_damping,
    modal_transfer,
    modal_transfer_derivative,
    mode_rows,
)

__all__ = ["ModalPlant"]

NodeSpec = int | tuple[int, str]


def _points(spec: NodeSpec) -> list[tuple[int, int]]:
    if isinstance(spec, tuple):
        return expand_points([spec])
    return expand_points([(spec, "123456")])


def _ports(
    specs: Mapping[str, NodeSpec], labels: tuple[str, ...], units: tuple[str, ...]
) -> tuple[list[Port], list[tuple[int, int]]]:
    ports, rows = [], []
    for name, spec in specs.items():
        pts = _points(spec)
        ports.append(Port(name, tuple(labels[d] for _, d in pts), tuple(units[d] for _, d in pts)))
        rows.extend(pts)
    return ports, rows


class ModalPlant(Block):
    """Modal plant from FE modes, forces at input nodes to motions at output nodes.

    Parameters
    ----------
    name : str
        Block name.
    modes : Modes
        Mass-normalised modes (models.structure.solve_modes).
    inputs : mapping of port name to node id or (node id, dofs)
        Load input ports, in order.
    outputs : mapping of port name to node id or (node id, dofs)
        Motion output ports, in order.
    damping : float or sequence of float
        Modal damping ratio(s) zeta, one for all modes or one per mode. A scalar is the
        perturbable parameter ``zeta``.
    """

    def __init__(
        self,
        name: str,
        modes: Modes,
        inputs: Mapping[str, NodeSpec],
        outputs: Mapping[str, NodeSpec],
        damping: float | Sequence[float],
    ) -> None:
        in_ports, in_rows = _ports(inputs, LOAD_LABELS, LOAD_UNITS)
        out_ports, out_rows = _ports(outputs, MOTION_LABELS, MOTION_UNITS)
        scalar = np.ndim(damping) == 0
        super().__init__(name, in_ports, out_ports, {"zeta": float(damping)} if scalar else None)
        self.modes = modes
        self._spec = (dict(inputs), dict(outputs))
        self.zeta = modal_damping(modes, damping)
        self.omega = np.asarray(modes.omega, dtype=float)
        self.phi_in = mode_rows(modes, in_rows)
        self.phi_out = mode_rows(modes, out_rows)

    @property
    def input_nodes(self) -> dict[str, NodeSpec]:
        """Load input port name -> node id (or ``(node id, dofs)``), in port order."""
        return dict(self._spec[0])

    @property
    def output_nodes(self) -> dict[str, NodeSpec]:
        """Motion output port name -> node id (or ``(node id, dofs)``), in port order."""
        return dict(self._spec[1])

    # ----- modal protocol ----------------------------------------------------------------------
    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Natural frequencies, Hz (n_modes,)."""
        return np.asarray(self.modes.frequencies_hz)

    @property
    def damping_ratios(self) -> np.ndarray:
        """Modal damping ratios (n_modes,)."""
        return self.zeta.copy()

    def modal_terms(self, f_hz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(g, C_modes, B_modes)``: (n_f, n_modes) modal transfer, Phi_out, Phi_in^T.

        ``g`` is the transposed view of a contiguous modes-first array, the layout the engine's
        dense modal product reads (`blocks.frequency`)."""
        f = check_frequencies(f_hz)
        g = modal_transfer(self.omega, self.zeta, f, modes_first=True).T
        return g, self.phi_out, self.phi_in.T

    def mode_contributions(self, f_hz: np.ndarray) -> np.ndarray:
        """Per-mode terms of the response, complex (n_f, n_modes, n_out, n_in); they sum to
        ``response(f_hz)``. Memory grows as n_f n_modes n_out n_in."""
        g, C, B = self.modal_terms(f_hz)
        return np.einsum("fk,ok,ki->fkoi", g, C, B, optimize=True)

    # ----- Block contract ----------------------------------------------------------------------
    @property
    def feedthrough(self) -> bool:
        return False

    def _response(self, f: np.ndarray) -> np.ndarray:
        g = modal_transfer(self.omega, self.zeta, f)
        return np.einsum("ok,fk,ik->foi", self.phi_out, g, self.phi_in, optimize=True)

    def _realization(self) -> tuple[np.ndarray, ...]:
        n = self.omega.size
        scale = np.where(self.omega > 0, self.omega, 1.0)
        A = np.block(
            [
                [np.zeros((n, n)), np.diag(scale)],
                [-np.diag(self.omega**2 / scale), -np.diag(2 * self.zeta * self.omega)],
            ]
        )
        B = np.vstack([np.zeros((n, self.n_inputs)), self.phi_in.T])
        C = np.hstack([self.phi_out / scale, np.zeros((self.n_outputs, n))])
        return A, B, C, np.zeros((self.n_outputs, self.n_inputs))

    def _rebuild(self, params: dict[str, float]) -> Block:
        if "zeta" not in params:
            raise BlockError(f"block {self.name!r} has per-mode damping: no parameters")
        return ModalPlant(self.name, self.modes, *self._spec, damping=params["zeta"])

    def response_derivative(self, f_hz: np.ndarray, parameter: str) -> np.ndarray:
        """Analytic d response / d zeta: dg_k/dzeta = -2 j w_k w g_k^2."""
        if parameter != "zeta" or "zeta" not in self._parameters:
            return super().response_derivative(f_hz, parameter)
        f = check_frequencies(f_hz)
        g = modal_transfer(self.omega, self.zeta, f)
        dg = modal_transfer_derivative(g, self.omega, self.zeta, f, d_zeta=1.0)
        return np.einsum("ok,fk,ik->foi", self.phi_out, dg, self.phi_in, optimize=True)
