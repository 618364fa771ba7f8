"""Degenerate-model errors of the framework restated in the design's terms (field names).

The eigen solver (`models.structure.DegenerateSpectrumError`) and the grid builder
(`blocks.GridSizeError`) stop at once on a spectrum that collapses to zero, leaves the band or
needs a grid of 10^9 points, and report the numbers in their own terms (``n_rigid``,
``zeta_min``, ``max_points``), since they know nothing of the TPF. `user_terms` turns them into a
`DesignError` that names the fields the user can change, with their values, listing first
those farthest from nominal.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

from blocks.freqgrid import GridSizeError
from models.structure import DegenerateSpectrumError, Modes
from tpf_sci.design.validity import FIRST_MODE_HZ
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector

__all__ = [
    "MASS_FIELDS",
    "STIFFNESS_FIELDS",
    "check_flexible",
    "far_from_nominal",
    "translate",
    "user_terms",
]

#: Fields that set the structure's stiffness.
STIFFNESS_FIELDS = (
    "truss_modulus",
    "mirror_modulus",
    "support_modulus",
    "stiffening_factor",
    "element_radius",
    "frame_width",
    "frame_height",
)
#: Fields that set the structure's mass.
MASS_FIELDS = (
    "truss_density",
    "support_density",
    "mirror_density",
    "mirror_areal_density",
    "combiner_mass",
    "bus_mass",
    "wheel_mass",
)
#: A field this factor or more from nominal is named as a likely cause.
FAR = 10.0


def _value(vector: DesignVector | ConstantsVector, name: str) -> float:
    """The field's value; for a vector field its entry farthest (in log) from 1."""
    value = getattr(vector, name)
    if not isinstance(value, tuple):
        return float(value)
    return max(value, key=lambda v: abs(math.log(abs(v))) if v else math.inf)


def far_from_nominal(
    design: DesignVector, constants: ConstantsVector, names: Sequence[str]
) -> list[str]:
    """``"name = value (nominal x)"`` for each field of ``names`` at least `FAR` times from its
    nominal value, farthest first."""
    found = []
    for name in names:
        vector, nominal = (
            (design, DesignVector()) if hasattr(design, name) else (constants, ConstantsVector())
        )
        value, ref = _value(vector, name), _value(nominal, name)
        if value <= 0 or ref <= 0:
            continue
        distance = abs(math.log10(value / ref))
        if distance >= math.log10(FAR):
            found.append((distance, f"{name} = {value:g} (nominal {ref:g})"))
    return [text for _, text in sorted(found, reverse=True)]


def _fields_hint(design: DesignVector, constants: ConstantsVector, names: Sequence[str]) -> str:
    far = far_from_nominal(design, constants, names)
    if far:
        return f"fields far from nominal: {', '.join(far)}; change them"
    return f"check {', '.join(names)}"


def translate(
    exc: DegenerateSpectrumError | GridSizeError, design: DesignVector, constants: ConstantsVector
) -> DesignError:
    """The `DesignError` that restates ``exc`` in field names (see the module notes)."""
    if isinstance(exc, GridSizeError):
        return DesignError(
            f"the frequency grid from {exc.f_min_hz:.3g} to {exc.f_max_hz:.3g} Hz would need "
            f"{exc.points:.3g} points (at most {exc.max_points}) for the lightest damping ratio "
            f"{exc.zeta_min:.3g}: raise modal_damping (now {constants.modal_damping:g}) or "
            f"isolator_damping (now {design.isolator_damping:g}), or lower f_max_hz (now "
            f"{constants.f_max_hz:g})"
        )
    n = exc.numbers
    both = STIFFNESS_FIELDS + MASS_FIELDS
    if exc.kind == "band":
        return DesignError(
            f"f_max_hz = {constants.f_max_hz:g} ends the band below {n['rigid_tol_hz']:g} Hz, "
            "where every mode counts as a rigid-body mode: raise f_max_hz above the first "
            f"flexible mode (thesis Table 7.1: {FIRST_MODE_HZ} Hz)"
        )
    if exc.kind == "collapsed":
        return DesignError(
            f"the structure's modes collapse to zero ({n['found']:.0f} below "
            f"{n['rigid_tol_hz']:g} Hz, where {n['n_rigid']:.0f} rigid-body modes are expected): "
            f"its stiffness is near zero for its mass; {_fields_hint(design, constants, both)}"
        )
    if exc.kind == "stiffness_scale":
        return DesignError(
            "the structure is so stiff for its mass that the rounding of its stiffness alone is "
            f"{n['scale_hz']:.3g} Hz, which hides its rigid-body modes; "
            f"{_fields_hint(design, constants, both)}"
        )
    return DesignError(
        f"the structure's masses span a factor {n['mass_ratio']:.3g}, beyond what the eigen "
        f"solver resolves; {_fields_hint(design, constants, MASS_FIELDS + STIFFNESS_FIELDS)}"
    )


@contextmanager
def user_terms(design: DesignVector, constants: ConstantsVector) -> Iterator[None]:
    """Re-raise a degenerate-model error of the framework as a `DesignError` in field names."""
    try:
        yield
    except (DegenerateSpectrumError, GridSizeError) as exc:
        raise translate(exc, design, constants) from exc


def check_flexible(modes: Modes, design: DesignVector, constants: ConstantsVector) -> None:
    """Raise `DesignError` if the band below ``f_max_hz`` holds no flexible mode (the spectrum
    lies beyond it: the integrated model needs the first flexible mode)."""
    if modes.n_modes > modes.n_rigid:
        return
    raise DesignError(
        f"no flexible mode below f_max_hz = {constants.f_max_hz:g} Hz (the nominal first is "
        f"{FIRST_MODE_HZ} Hz, thesis Table 7.1): raise f_max_hz, or "
        f"{_fields_hint(design, constants, STIFFNESS_FIELDS + MASS_FIELDS)}"
    )
