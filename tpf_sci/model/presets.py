"""Run-size presets of the notebooks: the faithful nominal model, or a fast smoke-test size.

Set the environment variable ``TPF_SCI_FAST=1`` (or ``true``/``yes``/``on``) to run the notebooks in
*fast mode*: the modal model and the disturbance band stop at 30 Hz (27 modes instead of the 558
below 278 Hz; the FE solve takes seconds instead of minutes) and the RMS grid has half a point
per half-power bandwidth instead of 4 (a few thousand frequencies instead of about 30,000). Fast
mode exists so the tests can execute every notebook in seconds and keep them from rotting; its
numbers are NOT the model's results (the band above 30 Hz, which carries much of the variance,
is missing and the RMS error estimates grow to tens of percent). Unset (or ``0``) gives the
nominal thesis setup.

`small_model` is the reduced-size spacecraft of the trade tests, the trades notebook's fast mode
and ``bench_trades.py --small``: 8 bays with the nominal rods and frames, the coarsest mirror
mesh (``mesh_res`` 1) and modes to 20 Hz (54 modes; the FE solve and the dense exact solve take
well under a second), so that finite differences of full re-analyses are affordable.
"""

from __future__ import annotations

import os

from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.model.simulation import SimulationOptions

__all__ = [
    "FAST_ENV",
    "FAST_F_MAX_HZ",
    "FAST_POINTS_PER_BANDWIDTH",
    "fast_mode",
    "notebook_constants",
    "notebook_options",
    "small_model",
]

#: Environment variable switching the notebooks to fast mode.
FAST_ENV = "TPF_SCI_FAST"
#: Upper frequency of the modal model and the disturbance band in fast mode, Hz.
FAST_F_MAX_HZ = 30.0
#: RMS grid density in fast mode, points per half-power bandwidth (nominal 4).
FAST_POINTS_PER_BANDWIDTH = 0.5

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"", "0", "false", "no", "off"}


def fast_mode() -> bool:
    """Whether ``$TPF_SCI_FAST`` asks for fast mode.

    Raises
    ------
    ValueError
        If the variable holds something other than 1/0, true/false, yes/no, on/off.
    """
    value = os.environ.get(FAST_ENV, "").strip().lower()
    if value not in _TRUE | _FALSE:
        raise ValueError(f"{FAST_ENV} must be 1 or 0 (true/false, yes/no, on/off), got {value!r}")
    return value in _TRUE


def notebook_constants() -> ConstantsVector:
    """Nominal constants, with ``f_max_hz`` = `FAST_F_MAX_HZ` in fast mode."""
    nominal = ConstantsVector()
    return nominal.replace(f_max_hz=FAST_F_MAX_HZ) if fast_mode() else nominal


def notebook_options(**changes: object) -> SimulationOptions:
    """`SimulationOptions` with the given fields, and the coarse grid in fast mode.

    Parameters
    ----------
    **changes
        Fields of `tpf_sci.model.simulation.SimulationOptions` (e.g. ``integrated=...``).
    """
    if fast_mode():
        changes.setdefault("points_per_bandwidth", FAST_POINTS_PER_BANDWIDTH)
    return SimulationOptions(**changes)


def small_model() -> tuple[DesignVector, ConstantsVector]:
    """Design and constants of the reduced-size spacecraft (see the module notes)."""
    design = DesignVector(n_bays=8, element_radius=0.01016, frame_width=1.0, frame_height=1.0)
    return design, ConstantsVector(mesh_res=1, f_max_hz=20.0)
