"""Design and constants vectors of the TPF SCI integrated model (thesis Tables 3.1-3.4, ch. 5-6).

`DesignVector` holds what a designer changes; `ConstantsVector` what the study holds fixed. Both
are frozen dataclasses validated on construction; every error names the offending field. SI units
throughout (m, kg, Pa, Hz, rpm for wheel speed).

Truss geometry convention: the truss has ``n_bays`` bays of equal length ``baseline / n_bays``
along x. ``frame_width`` and ``frame_height`` give the cross-section at each of the
``n_bays + 1`` frame stations (so a bay may be tapered: its two end frames differ);
``element_radius`` gives the rod radius of the members of each bay. All three must be symmetric
about the truss centre (the central y-z plane), as the thesis's generator guarantees.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

__all__ = [
    "ConstantsVector",
    "DesignError",
    "DesignVector",
    "load_design",
    "save_design",
    "uniform",
]

NOMINAL_BAYS = 40
#: Largest accepted ``n_bays``, ``mesh_res``, ``n_wheels`` (sanity bounds, far above any study).
MAX_BAYS = 1000
MAX_MESH_RES = 100
MAX_WHEELS = 100


class DesignError(ValueError):
    """Invalid design or constants input; the message names the field."""


def uniform(value: float, n: int) -> tuple[float, ...]:
    """A constant vector of ``n`` entries (per bay or per frame)."""
    return tuple(float(value) for _ in range(n))


@dataclass(frozen=True)
class DesignVector:
    """Parameters expected to vary during design (thesis Tables 3.2, 3.4 and ch. 6).

    Attributes
    ----------
    n_bays : int
        Number of truss bays along the baseline (nominal 40).
    element_radius : tuple of float
        Rod radius of the truss members of each bay, m (``n_bays`` values, nominal 0.01016).
    frame_width, frame_height : tuple of float
        Truss cross-section (y width, z height) at each frame station, m (``n_bays + 1``
        values, nominal 1).
    truss_density, truss_modulus : float
        Truss material, kg/m^3 and Pa (aluminium: 2800, 72e9).
    mirror_modulus : float
        Mirror equivalent modulus, Pa (beryllium 300e9, before the chapter-7 stiffening factor).
    support_modulus, support_density : float
        Mirror mount and secondary strut material, Pa and kg/m^3.
    primary_diameter, primary_roc, primary_conic : float
        Primary prescription: m, m (vertex radius of curvature, concave toward +z), conic K.
    secondary_diameter, secondary_roc, secondary_conic : float
        Secondary prescription: m, m (negative: convex), conic K.
    ps_separation : float
        Primary-to-secondary vertex separation, m. Nominal f1 + f2 = (R1 + R2) / 2, afocal.
    isolator_corner_hz, isolator_damping : float
        RWA isolator 2nd-order low-pass corner (Hz) and damping ratio (eq. 6.1).
    oc_bandwidth_hz : float
        Optical control 1st-order high-pass corner, Hz (eq. 6.2).
    acs_bandwidth_factor : float
        ACS bandwidth as a fraction of the first flexible mode (thesis 6.3: 0.01).
    """

    n_bays: int = NOMINAL_BAYS
    element_radius: tuple[float, ...] = field(default=uniform(0.01016, NOMINAL_BAYS))
    frame_width: tuple[float, ...] = field(default=uniform(1.0, NOMINAL_BAYS + 1))
    frame_height: tuple[float, ...] = field(default=uniform(1.0, NOMINAL_BAYS + 1))
    truss_density: float = 2800.0
    truss_modulus: float = 72e9
    mirror_modulus: float = 300e9
    support_modulus: float = 72e9
    support_density: float = 2800.0
    primary_diameter: float = 3.5
    primary_roc: float = 7.0
    primary_conic: float = -0.9999964
    secondary_diameter: float = 0.4
    secondary_roc: float = -0.4076273
    secondary_conic: float = -0.9999393
    ps_separation: float = (7.0 - 0.4076273) / 2.0
    isolator_corner_hz: float = 10.0
    isolator_damping: float = 0.4
    oc_bandwidth_hz: float = 100.0
    acs_bandwidth_factor: float = 0.01

    def __post_init__(self) -> None:
        if (
            not isinstance(self.n_bays, int)
            or isinstance(self.n_bays, bool)
            or not 2 <= self.n_bays <= MAX_BAYS
        ):
            raise DesignError(f"n_bays must be an integer in [2, {MAX_BAYS}], got {self.n_bays!r}")
        _coerce_vectors(self)
        if self.n_bays % 2:
            raise DesignError(
                f"n_bays must be even so the truss has a centre frame, got {self.n_bays}"
            )
        _check_vector(self, "element_radius", self.n_bays)
        _check_vector(self, "frame_width", self.n_bays + 1)
        _check_vector(self, "frame_height", self.n_bays + 1)
        for name in (
            "truss_density",
            "truss_modulus",
            "mirror_modulus",
            "support_modulus",
            "support_density",
            "primary_diameter",
            "primary_roc",
            "secondary_diameter",
            "ps_separation",
            "isolator_corner_hz",
            "isolator_damping",
            "oc_bandwidth_hz",
            "acs_bandwidth_factor",
        ):
            _check_positive(name, getattr(self, name))
        if not self.secondary_roc < 0:
            raise DesignError(
                f"secondary_roc must be negative (convex secondary), got {self.secondary_roc}"
            )
        for name in ("primary_conic", "secondary_conic"):
            _check_finite(name, getattr(self, name))
        if self.secondary_diameter >= self.primary_diameter:
            raise DesignError(
                "secondary_diameter must be smaller than primary_diameter, got "
                f"{self.secondary_diameter} >= {self.primary_diameter}"
            )

    @property
    def bay_length(self) -> float:
        """Length of one bay along x for the nominal 40 m baseline, m (see `ConstantsVector`)."""
        return ConstantsVector().baseline / self.n_bays

    def replace(self, **changes: Any) -> DesignVector:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def tapered(cls, taper: float, n_bays: int = NOMINAL_BAYS, **kw: Any) -> DesignVector:
        """Square-section truss with a symmetric linear taper at (about) constant truss mass.

        Parameters
        ----------
        taper : float
            Fractional decrease of the end-frame side relative to nominal, in [0, 1). The centre
            frame grows by the same amount (thesis 7.2.2: 30% gives 1.3 m centre, 0.7 m ends).
        """
        if not 0.0 <= taper < 1.0:
            raise DesignError(f"taper must be in [0, 1), got {taper}")
        half = n_bays // 2
        sides = [1.0 + taper - 2.0 * taper * abs(i - half) / half for i in range(n_bays + 1)]
        return cls(
            n_bays=n_bays,
            element_radius=uniform(0.01016, n_bays),
            frame_width=tuple(sides),
            frame_height=tuple(sides),
            **kw,
        )


@dataclass(frozen=True)
class ConstantsVector:
    """Parameters held constant in the study (thesis Tables 3.1, 3.3, ch. 4-6).

    Attributes
    ----------
    baseline : float
        Distance between the outer apertures, m (40).
    n_apertures : int
        Number of collector apertures (4), equally spaced on the baseline.
    combiner_mass, bus_mass : float
        Point masses at the truss centre, kg (430, 520).
    wheel_mass : float
        Mass of one reaction wheel, kg (10.8); ``n_wheels`` wheels (3).
    f_max_hz : float
        Upper frequency limit of the modal model and the disturbance band, Hz (278).
    modal_damping : float
        Modal damping ratio of every flexible mode (0.001).
    mirror_density : float
        Mirror material density, kg/m^3 (beryllium 1850).
    mirror_areal_density : float
        Mirror areal density, kg/m^2 (15); thickness = areal density / density.
    mesh_res : int
        Mirror mesh resolution (element edges along each of the four axis radii, 6).
    stiffening_factor : float
        Factor on mirror and mount moduli used in chapter 7 (100; thesis 3.2).
    truss_poisson, mirror_poisson, support_poisson : float
        Poisson ratios (aluminium 0.33, beryllium 0.08, aluminium 0.33). Not given in the thesis.
    wheel_speed_min_rpm, wheel_speed_max_rpm : float
        Range of the uniformly distributed wheel speed (0-3000 rpm).
    primary_standoff : float
        Height of the primary vertex above the truss top at its aperture, m. Not given in the
        thesis; 0.5 m leaves room for the hexapod mount.
    image_distance : float
        Distance from the combiner fold to the common image plane, m (thesis: SI - PS - 20 = 2).
    sensor_noise_opd, sensor_noise_dwt, sensor_noise_dbs : float
        Sensor-noise RMS per output, m, rad, m (half the requirement; thesis 5.2).
    requirement_opd, requirement_dwt, requirement_dbs : float
        RMS requirements, m, rad, m (Table 4.1: 1.01 nm, 50.81 nrad, 1.59 um).
    """

    baseline: float = 40.0
    n_apertures: int = 4
    combiner_mass: float = 430.0
    bus_mass: float = 520.0
    wheel_mass: float = 10.8
    n_wheels: int = 3
    f_max_hz: float = 278.0
    modal_damping: float = 0.001
    mirror_density: float = 1850.0
    mirror_areal_density: float = 15.0
    mesh_res: int = 6
    stiffening_factor: float = 100.0
    truss_poisson: float = 0.33
    mirror_poisson: float = 0.08
    support_poisson: float = 0.33
    wheel_speed_min_rpm: float = 0.0
    wheel_speed_max_rpm: float = 3000.0
    primary_standoff: float = 0.5
    image_distance: float = 2.0
    sensor_noise_opd: float = 0.505e-9
    sensor_noise_dwt: float = 25.4e-9
    sensor_noise_dbs: float = 0.795e-6
    requirement_opd: float = 1.01e-9
    requirement_dwt: float = 50.81e-9
    requirement_dbs: float = 1.59e-6

    def __post_init__(self) -> None:
        for name in ("n_apertures", "n_wheels", "mesh_res"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise DesignError(f"{name} must be a positive integer, got {value!r}")
        for name, bound in (("mesh_res", MAX_MESH_RES), ("n_wheels", MAX_WHEELS)):
            if getattr(self, name) > bound:
                raise DesignError(f"{name} must be <= {bound}, got {getattr(self, name)}")
        if self.n_apertures != 4:
            raise DesignError(
                f"n_apertures must be 4 (the dual-Bracewell layout), got {self.n_apertures}"
            )
        for f in fields(self):
            if f.type == "float":
                _check_finite(f.name, getattr(self, f.name))
        for name in (
            "baseline",
            "combiner_mass",
            "bus_mass",
            "wheel_mass",
            "f_max_hz",
            "modal_damping",
            "mirror_density",
            "mirror_areal_density",
            "stiffening_factor",
            "primary_standoff",
            "image_distance",
            "wheel_speed_max_rpm",
            "requirement_opd",
            "requirement_dwt",
            "requirement_dbs",
        ):
            _check_positive(name, getattr(self, name))
        for name in (
            "sensor_noise_opd",
            "sensor_noise_dwt",
            "sensor_noise_dbs",
            "wheel_speed_min_rpm",
        ):
            if getattr(self, name) < 0:
                raise DesignError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.wheel_speed_min_rpm >= self.wheel_speed_max_rpm:
            raise DesignError(
                "wheel_speed_min_rpm must be below wheel_speed_max_rpm, got "
                f"{self.wheel_speed_min_rpm} >= {self.wheel_speed_max_rpm}"
            )
        for name in ("truss_poisson", "mirror_poisson", "support_poisson"):
            if not -1.0 < getattr(self, name) < 0.5:
                raise DesignError(f"{name} must be in (-1, 0.5), got {getattr(self, name)}")

    @property
    def mirror_thickness(self) -> float:
        """Mirror plate thickness from the areal density, m (thesis Table 3.3: 15 / rho)."""
        return self.mirror_areal_density / self.mirror_density

    def replace(self, **changes: Any) -> ConstantsVector:
        """A copy with some fields changed (validated)."""
        return dataclasses.replace(self, **changes)


def _coerce_vectors(design: DesignVector) -> None:
    for name in ("element_radius", "frame_width", "frame_height"):
        value = getattr(design, name)
        if isinstance(value, int | float) and not isinstance(value, bool):
            n = design.n_bays if name == "element_radius" else design.n_bays + 1
            object.__setattr__(design, name, uniform(_as_float(name, value), n))
        elif isinstance(value, list | tuple):
            values = tuple(_as_float(f"{name}[{i}]", v) for i, v in enumerate(value))
            object.__setattr__(design, name, values)
        else:
            raise DesignError(f"{name} must be a number or a sequence, got {value!r}")


def _check_vector(design: DesignVector, name: str, length: int) -> None:
    values = getattr(design, name)
    if len(values) != length:
        raise DesignError(f"{name} must have {length} values, got {len(values)}")
    for i, v in enumerate(values):
        if not math.isfinite(v) or v <= 0:
            raise DesignError(f"{name}[{i}] must be finite and > 0, got {v}")
    if any(
        not math.isclose(a, b, rel_tol=1e-12) for a, b in zip(values, values[::-1], strict=False)
    ):
        raise DesignError(f"{name} must be symmetric about the truss centre, got {values}")


def _as_float(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DesignError(f"{name} must be a number, got {value!r}")
    try:
        return float(value)
    except OverflowError:
        raise DesignError(f"{name} is too large (beyond the float range)") from None


def _check_finite(name: str, value: Any) -> None:
    if not math.isfinite(_as_float(name, value)):
        raise DesignError(f"{name} must be a finite number, got {value!r}")


def _check_positive(name: str, value: Any) -> None:
    _check_finite(name, value)
    if value <= 0:
        raise DesignError(f"{name} must be > 0, got {value}")


def load_design(path: str | Path) -> tuple[DesignVector, ConstantsVector]:
    """Read a TOML file with optional ``[design]`` and ``[constants]`` tables.

    Fields not given keep their nominal values. Unknown tables or fields raise `DesignError`
    naming the key.
    """
    if not isinstance(path, str | Path):
        raise DesignError(f"design file path must be a str or Path, got {type(path).__name__}")
    try:
        data = tomllib.loads(Path(path).read_bytes().decode("utf-8-sig"))  # BOM allowed
    except UnicodeDecodeError as exc:
        raise DesignError(f"{path}: not UTF-8 text (byte {exc.start})") from exc
    except ValueError as exc:  # TOMLDecodeError, or an integer beyond Python's digit limit
        raise DesignError(f"{path}: malformed TOML: {exc}") from exc
    except OSError as exc:
        raise DesignError(f"{path}: cannot read: {exc.strerror}") from exc
    unknown = set(data) - {"design", "constants"}
    if unknown:
        raise DesignError(f"{path}: unknown table(s) {sorted(unknown)}; use [design], [constants]")
    return (
        _build(DesignVector, data.get("design", {}), path, "design"),
        _build(ConstantsVector, data.get("constants", {}), path, "constants"),
    )


def _build(cls: type, table: Any, path: str | Path, section: str) -> Any:
    if not isinstance(table, dict):
        raise DesignError(f"{path}: [{section}] must be a table")
    names = {f.name for f in fields(cls)}
    for key in table:
        if key not in names:
            raise DesignError(f"{path}: unknown field {section}.{key}")
    if cls is DesignVector and "n_bays" in table:
        n = table["n_bays"]
        if isinstance(n, int):
            table = dict(table)
            table.setdefault("element_radius", 0.01016)
            table.setdefault("frame_width", 1.0)
            table.setdefault("frame_height", 1.0)
    try:
        return cls(**table)
    except DesignError as exc:
        raise DesignError(f"{path}: {section}.{exc}") from exc
    except TypeError as exc:
        raise DesignError(f"{path}: [{section}]: {exc}") from exc


def save_design(path: str | Path, design: DesignVector, constants: ConstantsVector) -> None:
    """Write both vectors as TOML (readable by `load_design`), atomically."""
    lines = []
    for section, obj in (("design", design), ("constants", constants)):
        lines.append(f"[{section}]")
        for f in fields(obj):
            lines.append(f"{f.name} = {_toml_value(getattr(obj, f.name))}")
        lines.append("")
    from blocks.atomic import write_text_atomic  # numerical stack only when writing

    write_text_atomic(path, "\n".join(lines))


def _toml_value(value: Any) -> str:
    if isinstance(value, tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)
