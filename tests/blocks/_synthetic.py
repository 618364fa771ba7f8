"""Synthetic models for the frequency-engine tests and benchmark (test helpers, not API).

`SyntheticModalPlant` is a test-local modal block implementing the modal protocol of
`blocks.performance` (``modal_terms``, ``natural_frequencies_hz``, ``damping_ratios``) with a
state-space realization in modal coordinates, so every fast-path result has an oracle in
`control.frequency_response` / Lyapunov of `Diagram.to_statespace`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from blocks import Block, BlockError, Diagram, GainBlock, Port, SumBlock
from blocks.spectra import check_frequencies
from models.control import AttitudeController
from models.filters import Isolator, OpticalControl, sensor_noise
from models.structure.modal import modal_transfer, modal_transfer_derivative

TWO_PI = 2 * np.pi
FORCE = Port("u", ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz"), ("N",) * 3 + ("N*m",) * 3)


class SyntheticModalPlant(Block):
    """``y = C_m diag(g) B_m u`` with ``g_k = 1 / (w_k^2 - w^2 + 2 j zeta w_k w)``.

    Parameter ``zeta`` (uniform modal damping) has an analytic response derivative.
    """

    def __init__(
        self,
        name: str,
        freqs_hz: np.ndarray,
        zeta: float,
        B_modes: np.ndarray,
        C_modes: np.ndarray,
        inputs: Sequence[Port],
        outputs: Sequence[Port],
    ) -> None:
        super().__init__(name, inputs, outputs, {"zeta": zeta})
        self.freqs = np.asarray(freqs_hz, float)
        self.B_modes = np.asarray(B_modes, float)
        self.C_modes = np.asarray(C_modes, float)
        n = self.freqs.size
        if self.B_modes.shape != (n, self.n_inputs) or self.C_modes.shape != (self.n_outputs, n):
            raise BlockError(f"{name}: mode shape matrices do not fit")

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        return self.freqs

    @property
    def damping_ratios(self) -> np.ndarray:
        return np.full(self.freqs.size, self._parameters["zeta"])

    def modal_terms(self, f_hz: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        zeta = np.full(self.freqs.size, self._parameters["zeta"])
        g = modal_transfer(TWO_PI * self.freqs, zeta, np.asarray(f_hz), modes_first=True).T
        return g, self.C_modes, self.B_modes

    def _response(self, f: np.ndarray) -> np.ndarray:
        g, C, B = self.modal_terms(f)
        return np.einsum("im,fm,mj->fij", C, g, B)

    def response_derivative(self, f_hz: np.ndarray, parameter: str) -> np.ndarray:
        if parameter != "zeta":
            raise BlockError(f"{self.name}: no parameter {parameter!r}")
        f = check_frequencies(f_hz)
        g, C, B = self.modal_terms(f)
        dg = modal_transfer_derivative(g, TWO_PI * self.freqs, self.damping_ratios, f, d_zeta=1.0)
        return np.einsum("im,fm,mj->fij", C, dg, B)

    @property
    def feedthrough(self) -> bool:
        return False

    def _rebuild(self, params: dict[str, float]) -> Block:
        return SyntheticModalPlant(
            self.name,
            self.freqs,
            params["zeta"],
            self.B_modes,
            self.C_modes,
            self.inputs,
            self.outputs,
        )

    def _realization(self) -> tuple[np.ndarray, ...]:
        # states (s_k q_k, dq_k/dt) per mode with s_k = w_k (1 for rigid-body modes): ||A|| ~ w_max
        # instead of w_max^2, which keeps the evaluation of (sI - A)^-1 near lightly damped low
        # modes accurate (the test oracle).
        n = self.freqs.size
        wk = TWO_PI * self.freqs
        sk = np.where(wk > 0, wk, 1.0)
        zeta = self._parameters["zeta"]
        A = np.block(
            [[np.zeros((n, n)), np.diag(sk)], [-np.diag(wk**2 / sk), -np.diag(2 * zeta * wk)]]
        )
        B = np.vstack([np.zeros((n, self.n_inputs)), self.B_modes])
        C = np.hstack([self.C_modes / sk, np.zeros((self.n_outputs, n))])
        return A, B, C, np.zeros((self.n_outputs, self.n_inputs))


TORQUE = Port("tau", ("Tx", "Ty", "Tz"), "N*m")
ATTITUDE = Port("att", ("rx", "ry", "rz"), "rad")


def modal_plant(
    n_modes: int = 300,
    n_phys: int = 54,
    zeta: float = 1e-3,
    f_range: tuple[float, float] = (1.0, 300.0),
    seed: int = 0,
) -> SyntheticModalPlant:
    """A random flexible plant: inputs 6 forces/torques ``u`` and 3 control torques ``tau``;
    outputs ``n_phys`` displacements ``y`` and 3 attitude angles ``att`` collocated with
    ``tau`` (their mode-shape rows are the transposed ``tau`` columns)."""
    rng = np.random.default_rng(seed)
    freqs = np.geomspace(*f_range, n_modes) * (1 + 0.002 * rng.standard_normal(n_modes))
    freqs.sort()
    B = rng.standard_normal((n_modes, 9))
    C = np.vstack([rng.standard_normal((n_phys, n_modes)), B[:, 6:].T])
    outputs = [Port("y", tuple(f"d{k}" for k in range(n_phys)), "m"), ATTITUDE]
    return SyntheticModalPlant("plant", freqs, zeta, B, C, [FORCE, TORQUE], outputs)


def flexible_loop(
    n_modes: int = 300,
    n_perf: int = 15,
    zeta: float = 1e-3,
    acs: bool = True,
    seed: int = 0,
    iso_corner_hz: float = 10.0,
    oc_bandwidth_hz: float = 0.5,
    acs_bandwidth_hz: float = 0.05,
    inertia: float = 200.0,
    noise_rms: float | None = None,
) -> Diagram:
    """Disturbance (exported ``Fx..Tz``) -> isolator -> modal plant -> Cmatrix -> high-pass
    (exported ``OPD0..``), with a collocated PD attitude loop plant.att -> acs -> act -> plant.tau
    (``act`` a unit-gain actuator). Without ``acs`` the torque input is grounded. With
    ``noise_rms`` a sensor-noise source (corner 1 Hz) is added to the Cmatrix output before the
    high-pass (block ``meas``)."""
    rng = np.random.default_rng(seed + 1)
    plant = modal_plant(n_modes, zeta=zeta, seed=seed)
    perf_in = plant.outputs[0]
    perf = Port("p", tuple(f"OPD{k}" for k in range(n_perf)), "m")
    d = Diagram("flexible_loop")
    d.add(plant)
    d.add(Isolator("iso", FORCE, FORCE, corner_hz=iso_corner_hz, damping=0.4))
    d.add(GainBlock("cmat", rng.standard_normal((n_perf, perf_in.size)), [perf_in], [perf]))
    d.add(OpticalControl("oc", perf, perf, bandwidth_hz=oc_bandwidth_hz))
    d.connect("iso.u", "plant.u")
    d.connect("plant.y", "cmat.y")
    if noise_rms is None:
        d.connect("cmat.p", "oc.p")
    else:
        d.add(sensor_noise("noise", perf, [noise_rms] * n_perf, corner_hz=1.0))
        d.add(SumBlock("meas", [perf, perf.renamed("n")], perf))
        d.connect("cmat.p", "meas.p")
        d.connect("noise.p", "meas.n")
        d.connect("meas.p", "oc.p")
    d.export_input("iso.u", prefix="")
    d.export_output("oc.p", prefix="")
    if acs:
        # first-order roll-off: the PD is then positive real, so the collocated loop is stable
        # for any gain (the default second-order roll-off is not, and destabilises 20-30 Hz modes)
        d.add(
            AttitudeController(
                "acs",
                [inertia, inertia, 1.5 * inertia],
                acs_bandwidth_hz,
                rolloff_order=1,
                ports=(ATTITUDE, TORQUE),
            )
        )
        d.add(GainBlock("act", np.eye(3), [TORQUE], [TORQUE]))
        d.connect("plant.att", "acs.att")
        d.connect("acs.tau", "act.tau")
        d.connect("act.tau", "plant.tau")
    else:
        d.ground("plant.tau")
    return d
