"""Validity ranges of every physical field of `DesignVector` and `ConstantsVector`.

Each field has two ranges, both stated with their source in `RANGES`:

* the *plausible* range: where the model was built and checked (the thesis's values and trades,
  the wheel data's measured speed range, engineering materials). Outside it the model still
  computes, but its assumptions are stretched: `check_design` returns a warning naming the
  field, the value, the range and its source. Trade studies may go outside it on purpose;
  the command line never does so silently (``--strict`` turns these warnings into errors).
* the *meaningful* range: beyond it the model cannot mean anything (an isolator that blocks the
  attitude-control torques, damping that removes every resonance, a structure many orders from
  nominal whose modes collapse to zero or leave the band, so that the FE solve never ends).
  `check_design` raises `DesignError`, before any computation.

Vector fields (``element_radius``, ``frame_width``, ``frame_height``) are checked entry by
entry. A few relations between fields are checked too (`relation_warnings`). Standard library
only: the command line validates before it loads the numerical stack.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector

__all__ = [
    "FIRST_MODE_HZ",
    "RANGES",
    "UNRANGED",
    "WHEEL_DATA_MAX_RPM",
    "Range",
    "ValidityError",
    "check_design",
    "relation_warnings",
]

#: Thesis Table 7.1: the first flexible mode of the nominal spacecraft, Hz.
FIRST_MODE_HZ = 1.2121
#: Upper end of the wheel speeds the E-wheel data were measured over, rpm (thesis 5.1).
WHEEL_DATA_MAX_RPM = 3000.0

_MATERIAL = "engineering materials (polymers ~1 GPa to diamond ~1 TPa; foams to tungsten)"
_ORDERS = (
    "three orders from nominal: the stiffness-to-mass ratio moves the modes by 1.5 orders, so "
    "they collapse toward zero (the FE solve then finds every DOF in the band) or leave it"
)
_OPTICS = "optical prescription (thesis Table 3.2): a factor 10 changes the telescope's type"


class ValidityError(DesignError):
    """A field outside the range where the model means anything (the message names it)."""


@dataclass(frozen=True)
class Range:
    """Plausible and meaningful ranges of one field (SI units of the field).

    Attributes
    ----------
    name : str
        Field of `DesignVector` or `ConstantsVector`.
    plausible : tuple of float
        Closed range ``(low, high)`` outside which a warning is given.
    meaningful : tuple of float
        Closed range ``(low, high)`` outside which the value is an error.
    source : str
        Where the plausible range comes from.
    reason : str
        Why the model means nothing outside the meaningful range.
    """

    name: str
    plausible: tuple[float, float]
    meaningful: tuple[float, float]
    source: str
    reason: str

    def check(self, value: float, label: str | None = None) -> str | None:
        """A warning for ``value`` (None if plausible); `ValidityError` if not meaningful."""
        label = label or self.name
        if not isinstance(value, int | float) or math.isnan(value):
            raise ValidityError(f"{label} must be a number, got {value!r}")
        lo, hi = self.meaningful
        if not lo <= value <= hi:
            raise ValidityError(
                f"{label} = {value:g} is outside [{lo:g}, {hi:g}], beyond which the model "
                f"means nothing ({self.reason}); change {self.name}"
            )
        lo, hi = self.plausible
        if lo <= value <= hi:
            return None
        return (
            f"{label} = {value:g} is outside the plausible range [{lo:g}, {hi:g}] ({self.source})"
        )


def _scaled(
    name: str, nominal: float, source: str, warn: float = 10.0, error: float = 1e3, reason=_ORDERS
) -> Range:
    """A range of a factor ``warn`` (plausible) and ``error`` (meaningful) about ``nominal``."""
    a, b = sorted((nominal / warn, nominal * warn))
    c, d = sorted((nominal / error, nominal * error))
    return Range(name, (a, b), (c, d), source, reason)


def _ranges() -> dict[str, Range]:
    dv, cv = DesignVector(), ConstantsVector()
    noise = "sensor noise: half the requirement (thesis 5.2), a factor 10 either way"
    req = "requirements of thesis Table 4.1, a factor 10 either way"
    speed = f"the E-wheel data were measured over 0-{WHEEL_DATA_MAX_RPM:g} rpm (thesis 5.1)"
    extrapolated = "the harmonic law C R^2 extrapolated by a factor 10 in speed, 100 in force"
    table = [
        Range(
            "n_bays",
            (8, 100),
            (2, 1000),
            "thesis: 40 bays of 1 m; 8 in the small model",
            "design.MAX_BAYS",
        ),
        Range(
            "element_radius",
            (1e-3, 0.1),
            (1e-5, 0.5),
            "thesis Table 3.2: 1.016 cm rods; a factor 10 either way",
            "rods thinner than 10 um or as thick as the 1 m bay are not truss members",
        ),
        Range(
            "frame_width",
            (0.2, 5.0),
            (0.01, 40.0),
            "thesis 7.2.2: 0.7-1.3 m frames",
            "a frame of 1 cm or wider than the baseline is not a truss cross-section",
        ),
        Range(
            "frame_height",
            (0.2, 5.0),
            (0.01, 40.0),
            "thesis 7.2.2: 0.7-1.3 m frames",
            "a frame of 1 cm or wider than the baseline is not a truss cross-section",
        ),
        _scaled("truss_density", dv.truss_density, _MATERIAL),
        _scaled("truss_modulus", dv.truss_modulus, _MATERIAL),
        _scaled("mirror_modulus", dv.mirror_modulus, _MATERIAL),
        _scaled("support_modulus", dv.support_modulus, _MATERIAL),
        _scaled("support_density", dv.support_density, _MATERIAL),
        _scaled(
            "primary_diameter",
            dv.primary_diameter,
            _OPTICS,
            2.0,
            3.0,
            "apertures 13.3 m apart must not overlap",
        ),
        _scaled("primary_roc", dv.primary_roc, _OPTICS, 2.0, 10.0, _OPTICS),
        Range(
            "primary_conic",
            (-1.5, -0.5),
            (-10.0, 10.0),
            "thesis Table 3.2: a paraboloid (K = -1)",
            _OPTICS,
        ),
        _scaled("secondary_diameter", dv.secondary_diameter, _OPTICS, 2.0, 10.0, _OPTICS),
        _scaled("secondary_roc", dv.secondary_roc, _OPTICS, 2.0, 10.0, _OPTICS),
        Range(
            "secondary_conic",
            (-1.5, -0.5),
            (-10.0, 10.0),
            "thesis Table 3.2: a paraboloid (K = -1)",
            _OPTICS,
        ),
        _scaled(
            "ps_separation",
            dv.ps_separation,
            "afocal: (R1 + R2) / 2 (thesis 4.2)",
            1.2,
            10.0,
            _OPTICS,
        ),
        Range(
            "isolator_corner_hz",
            (0.5, 100.0),
            (0.05, 1e4),
            "thesis 7.2.1: isolator trades over 1-100 Hz, nominal 10 Hz",
            "at a few times the ACS bandwidth (~0.012 Hz) the isolator filters the "
            "attitude-control torques, which the model does not represent; above 10 kHz "
            "it is no isolator",
        ),
        Range(
            "isolator_damping",
            (0.01, 1.0),
            (1e-4, 10.0),
            "passive isolators: damping ratio 0.01-1 (thesis eq. 6.1: 0.4)",
            "beyond 10 the 2nd-order low-pass acts as a 1st-order one at corner / (2 zeta): "
            "set isolator_corner_hz instead; below 1e-4 its resonance needs > 1e7 grid points",
        ),
        Range(
            "oc_bandwidth_hz",
            (1.0, 200.0),
            (1e-3, 1e4),
            "thesis 6.2: 100 Hz; a loop bandwidth is at most a tenth of its sensor's "
            "sample rate (fringe trackers ~1-2 kHz)",
            "no optical sensor samples fast enough for a 10 kHz loop; below 1 mHz there is "
            "no optical control",
        ),
        Range(
            "acs_bandwidth_factor",
            (1e-3, 0.1),
            (1e-6, 0.5),
            "thesis 6.3: 0.01 of the first flexible mode",
            "the rigid-body PD attitude control must stay well below the first flexible mode",
        ),
        _scaled(
            "baseline",
            cv.baseline,
            "thesis Table 3.1: 40 m",
            2.0,
            10.0,
            "the truss generator and layout are those of a 40 m interferometer",
        ),
        _scaled("combiner_mass", cv.combiner_mass, "thesis Table 3.1: 430 kg"),
        _scaled("bus_mass", cv.bus_mass, "thesis Table 3.1: 520 kg"),
        _scaled("wheel_mass", cv.wheel_mass, "thesis 5.1: 10.8 kg (E-wheel)"),
        Range("n_wheels", (3, 6), (1, 100), "thesis Fig. 5-3: 3 wheels", "design.MAX_WHEELS"),
        Range(
            "f_max_hz",
            (10.0, 1000.0),
            (1.0, 1e4),
            "thesis 5.1: 278 Hz; the fast and small models use 20-30 Hz",
            f"below 1 Hz the band holds no flexible mode (the first is {FIRST_MODE_HZ} Hz, "
            "Table 7.1); above 10 kHz the truss mesh does not resolve the modes",
        ),
        Range(
            "modal_damping",
            (1e-5, 0.2),
            (1e-6, 0.99),
            "thesis 3.3: 0.001; lightly damped structures 1e-5 to 0.2",
            "the frequency grid needs ~30,000 x (0.001 / zeta) points (> 3e7 below 1e-6); at "
            "zeta >= 1 the modes are overdamped and the modal model's resonances vanish",
        ),
        _scaled("mirror_density", cv.mirror_density, _MATERIAL),
        _scaled("mirror_areal_density", cv.mirror_areal_density, "thesis Table 3.3: 15 kg/m^2"),
        Range("mesh_res", (1, 12), (1, 100), "thesis Fig. 3-5: 6", "design.MAX_MESH_RES"),
        Range(
            "stiffening_factor",
            (1.0, 1000.0),
            (1e-2, 1e5),
            "thesis 3.2: 100 (stiffened mirrors), 1 = plain beryllium",
            _ORDERS,
        ),
        Range(
            "truss_poisson",
            (0.0, 0.45),
            (-0.99, 0.49),
            "isotropic engineering materials",
            "an isotropic solid needs -1 < nu < 0.5",
        ),
        Range(
            "mirror_poisson",
            (0.0, 0.45),
            (-0.99, 0.49),
            "isotropic engineering materials",
            "an isotropic solid needs -1 < nu < 0.5",
        ),
        Range(
            "support_poisson",
            (0.0, 0.45),
            (-0.99, 0.49),
            "isotropic engineering materials",
            "an isotropic solid needs -1 < nu < 0.5",
        ),
        Range(
            "wheel_speed_min_rpm",
            (0.0, WHEEL_DATA_MAX_RPM),
            (0.0, 10 * WHEEL_DATA_MAX_RPM),
            speed,
            extrapolated,
        ),
        Range(
            "wheel_speed_max_rpm",
            (100.0, WHEEL_DATA_MAX_RPM),
            (1.0, 10 * WHEEL_DATA_MAX_RPM),
            speed,
            extrapolated,
        ),
        _scaled(
            "primary_standoff",
            cv.primary_standoff,
            "assumed 0.5 m (not in the thesis)",
            4.0,
            20.0,
            "the hexapod mount geometry is that of a 0.5 m standoff",
        ),
        _scaled("image_distance", cv.image_distance, "thesis 4.2: 2 m", 5.0, 100.0, _OPTICS),
        _scaled("sensor_noise_opd", cv.sensor_noise_opd, noise, error=1e4),
        _scaled("sensor_noise_dwt", cv.sensor_noise_dwt, noise, error=1e4),
        _scaled("sensor_noise_dbs", cv.sensor_noise_dbs, noise, error=1e4),
        _scaled("requirement_opd", cv.requirement_opd, req, error=1e4),
        _scaled("requirement_dwt", cv.requirement_dwt, req, error=1e4),
        _scaled("requirement_dbs", cv.requirement_dbs, req, error=1e4),
    ]
    return {r.name: r for r in table}


#: Range of every physical field, by field name (see the module notes).
RANGES: dict[str, Range] = _ranges()
#: Fields with no range: fixed by the model (``n_apertures`` must be 4).
UNRANGED = frozenset({"n_apertures"})
# Sensor noise may be switched off: zero is allowed (with a warning, never an error).
_ZERO_ALLOWED = frozenset({"sensor_noise_opd", "sensor_noise_dwt", "sensor_noise_dbs"})


def _field_warnings(obj: DesignVector | ConstantsVector) -> list[str]:
    warnings = []
    for f in fields(obj):
        if f.name in UNRANGED:
            continue
        value = getattr(obj, f.name)
        values = value if isinstance(value, tuple) else (value,)
        for i, v in enumerate(values):
            label = f"{f.name}[{i}]" if isinstance(value, tuple) else f.name
            if v == 0 and f.name in _ZERO_ALLOWED:
                warnings.append(
                    f"{label} = 0: no {f.name.removeprefix('sensor_noise_')} sensor noise"
                )
                continue
            message = RANGES[f.name].check(v, label)
            if message and message not in warnings:
                warnings.append(message)
    return _collapse(warnings)


def _collapse(warnings: list[str]) -> list[str]:
    """One warning per vector field (the first entry out of range, and how many)."""
    seen: dict[str, list[str]] = {}
    for w in warnings:
        seen.setdefault(w.split("[")[0].split(" ")[0], []).append(w)
    return [
        ws[0] + (f" (and {len(ws) - 1} more entries)" if len(ws) > 1 else "")
        for ws in seen.values()
    ]


def relation_warnings(design: DesignVector, constants: ConstantsVector) -> list[str]:
    """Warnings on relations between fields (each message names the fields)."""
    out = []
    acs_hz = design.acs_bandwidth_factor * FIRST_MODE_HZ
    if design.isolator_corner_hz < 10 * acs_hz:
        out.append(
            f"isolator_corner_hz = {design.isolator_corner_hz:g} is within a factor 10 of the "
            f"ACS bandwidth (acs_bandwidth_factor x first mode ~ {acs_hz:.3g} Hz): the isolator "
            "filters the attitude-control torques"
        )
    if design.oc_bandwidth_hz > constants.f_max_hz:
        out.append(
            f"oc_bandwidth_hz = {design.oc_bandwidth_hz:g} is above f_max_hz = "
            f"{constants.f_max_hz:g}: the whole modelled band lies below the optical-control "
            "corner"
        )
    afocal = (design.primary_roc + design.secondary_roc) / 2.0
    if abs(design.ps_separation - afocal) > 0.01 * abs(afocal):
        out.append(
            f"ps_separation = {design.ps_separation:g} differs by more than 1 % from the afocal "
            f"(primary_roc + secondary_roc) / 2 = {afocal:g}: the exit beam is not collimated"
        )
    return out


def check_design(design: DesignVector, constants: ConstantsVector) -> list[str]:
    """Check every field against `RANGES` and the relations between fields.

    Parameters
    ----------
    design, constants : DesignVector, ConstantsVector
        The vectors to check (already valid by their own construction rules).

    Returns
    -------
    list of str
        One warning per field outside its plausible range, then the relation warnings.

    Raises
    ------
    ValidityError
        A field outside the range where the model means anything.
    """
    return (
        _field_warnings(design) + _field_warnings(constants) + relation_warnings(design, constants)
    )
