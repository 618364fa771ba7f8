"""Attitude control: a three-axis PD controller with a derivative roll-off (thesis 6.3)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from blocks import Block, BlockError, Port
from blocks.spectra import check_frequencies

__all__ = ["AttitudeController", "attitude_ports"]

TWO_PI = 2.0 * np.pi


def attitude_ports() -> tuple[Port, Port]:
    """Default ports: attitude angles ``(rx, ry, rz)`` in rad in, torques ``(Tx, Ty, Tz)`` out."""
    return Port("theta", ("rx", "ry", "rz"), "rad"), Port("torque", ("Tx", "Ty", "Tz"), "N*m")


class AttitudeController(Block):
    """Three independent PD loops with a first-order roll-off on the derivative.

    Per axis i, ``T_i(s) = -(Kp_i + Kd_i s / (tau s + 1)) theta_i(s)`` with
    ``Kp_i = I_i wn^2``, ``Kd_i = 2 zeta I_i wn``, ``wn = 2 pi bandwidth_hz`` (the rigid-body
    closed loop then has natural frequency wn and damping zeta), and
    ``tau = 1 / (rolloff_factor * wn)``.

    The roll-off is a modeling choice the thesis leaves open (DESIGN.md): an unfiltered
    derivative acts as a broadband damper on the bus rotation and damps the flexible modes that
    carry the variance. ``rolloff_factor = 10`` filters it a decade above the crossover, which
    reproduces the thesis's finding that the ACS barely changes RMS.

    Parameters
    ----------
    name : str
    inertia : sequence of 3 float
        Principal moments of inertia about x, y, z, kg m^2 (from the FE mass properties).
    bandwidth_hz : float
        Closed-loop rigid-body bandwidth, Hz (thesis: 0.01 x first flexible mode).
    damping : float
        Closed-loop damping ratio zeta (not given in the thesis; default 0.7).
    rolloff_factor : float
        Derivative roll-off corner as a multiple of the bandwidth (default 10).
    ports : (Port, Port), optional
        Input (3 angles) and output (3 torques) ports; default `attitude_ports`.
    """

    def __init__(
        self,
        name: str,
        inertia: Sequence[float],
        bandwidth_hz: float,
        damping: float = 0.7,
        rolloff_factor: float = 10.0,
        ports: tuple[Port, Port] | None = None,
    ) -> None:
        port_in, port_out = ports or attitude_ports()
        super().__init__(
            name,
            [port_in],
            [port_out],
            {
                "bandwidth_hz": bandwidth_hz,
                "damping": damping,
                "rolloff_factor": rolloff_factor,
            },
        )
        inertia_arr = np.asarray(inertia, dtype=float)
        if port_in.size != 3 or port_out.size != 3:
            raise BlockError(f"attitude controller {name!r}: ports must carry 3 signals")
        if inertia_arr.shape != (3,) or np.any(inertia_arr <= 0):
            raise BlockError(
                f"attitude controller {name!r}: inertia must be 3 positive values, got {inertia}"
            )
        self.inertia = inertia_arr
        self._validate(self._parameters)

    def _validate(self, params: dict[str, float]) -> None:
        for key in ("bandwidth_hz", "damping", "rolloff_factor"):
            if not params[key] > 0:
                raise BlockError(
                    f"attitude controller {self.name!r}: {key} must be > 0, got {params[key]}"
                )

    def _rebuild(self, params: dict[str, float]) -> Block:
        return AttitudeController(
            self.name,
            self.inertia,
            params["bandwidth_hz"],
            params["damping"],
            params["rolloff_factor"],
            (self.inputs[0], self.outputs[0]),
        )

    def gains(self) -> tuple[np.ndarray, np.ndarray, float]:
        """``(Kp (3,), Kd (3,), tau)`` in N m/rad, N m s/rad, s."""
        wn = TWO_PI * self._parameters["bandwidth_hz"]
        zeta, r = self._parameters["damping"], self._parameters["rolloff_factor"]
        return self.inertia * wn**2, 2 * zeta * self.inertia * wn, 1.0 / (r * wn)

    @property
    def feedthrough(self) -> bool:
        return True

    def _axis_response(self, f: np.ndarray) -> np.ndarray:
        kp, kd, tau = self.gains()
        s = (2j * np.pi * f)[:, None]
        return -(kp + kd * s / (tau * s + 1.0))

    def _response(self, f: np.ndarray) -> np.ndarray:
        return self._axis_response(f)[:, :, None] * np.eye(3)[None]

    def response_derivative(self, f_hz: np.ndarray, parameter: str) -> np.ndarray:
        if parameter not in self._parameters:
            raise BlockError(f"block {self.name!r} has no parameter {parameter!r}")
        f = check_frequencies(f_hz)
        wn = TWO_PI * self._parameters["bandwidth_hz"]
        zeta, r = self._parameters["damping"], self._parameters["rolloff_factor"]
        _kp, kd, tau = self.gains()
        inertia = self.inertia
        if parameter == "bandwidth_hz":
            dkp, dkd, dtau = (
                2 * inertia * wn * TWO_PI,
                2 * zeta * inertia * TWO_PI,
                (-TWO_PI / (r * wn**2)),
            )
        elif parameter == "damping":
            dkp, dkd, dtau = 0 * inertia, 2 * inertia * wn, 0.0
        else:
            dkp, dkd, dtau = 0 * inertia, 0 * inertia, -1.0 / (r**2 * wn)
        s = (2j * np.pi * f)[:, None]
        d_axis = -(dkp + dkd * s / (tau * s + 1.0) - kd * s**2 * dtau / (tau * s + 1.0) ** 2)
        return d_axis[:, :, None] * np.eye(3)[None]

    def _realization(self) -> tuple[np.ndarray, ...]:
        # per axis: T = -(Kp + Kd/tau) theta + x,  x' = -x/tau + (Kd/tau^2) theta
        kp, kd, tau = self.gains()
        A = -np.eye(3) / tau
        B = np.diag(kd / tau**2)
        C = np.eye(3)
        D = -np.diag(kp + kd / tau)
        return A, B, C, D
