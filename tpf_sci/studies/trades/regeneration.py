"""DesignVector regeneration trades: every point rebuilds the FE model (cached) and re-analyses.

`taper_sweep` is thesis 7.2.2 (Fig. 7-13): square truss sections with a symmetric linear taper
(`DesignVector.tapered`), the rod radius rescaled uniformly so that the truss mass equals the
untapered truss's exactly (the thesis: "constant total truss mass"). `design_sweep` sweeps any
numeric field (block fields on a cached cut, without regeneration); ``tpf-sci sweep FIELD START
STOP N`` runs it (`tpf_sci.cli.run_sweep`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector, uniform
from tpf_sci.studies.trades.block_trades import BLOCK_FIELDS, block_sweep
from tpf_sci.studies.trades.fe import scaled

__all__ = ["RegenerationSweep", "design_sweep", "field_values", "taper_design", "taper_sweep"]


@dataclass(frozen=True)
class RegenerationSweep:
    """Results of a regeneration sweep: per value, first flexible mode (Hz), truss mass (kg) and
    the RMS of every output of each variant (SI)."""

    field: str
    values: np.ndarray
    first_flexible_hz: np.ndarray
    truss_mass: np.ndarray
    rms: dict[str, np.ndarray]
    output_names: tuple[str, ...]

    def to_json(self) -> dict:
        """JSON-serialisable form."""
        return {
            "field": self.field,
            "values": self.values.tolist(),
            "first_flexible_hz": self.first_flexible_hz.tolist(),
            "truss_mass_kg": self.truss_mass.tolist(),
            "outputs": list(self.output_names),
            "rms": {k: v.tolist() for k, v in self.rms.items()},
        }


def taper_design(taper: float, base: DesignVector | None = None, constants=None) -> DesignVector:
    """Square-section linear taper at the truss mass of ``base`` (uniform radius rescaled)."""
    from tpf_sci.structure.spacecraft import build_spacecraft

    base = base or DesignVector()
    constants = constants or ConstantsVector()
    keep = {k: getattr(base, k) for k in ("truss_density", "truss_modulus", "mirror_modulus")}
    tapered = DesignVector.tapered(taper, n_bays=base.n_bays, **keep)
    m0 = build_spacecraft(base, constants).component_masses["truss"]
    m1 = build_spacecraft(tapered, constants).component_masses["truss"]
    r = base.element_radius[0] * math.sqrt(m0 / m1)
    return tapered.replace(element_radius=uniform(r, base.n_bays))


def field_values(design, constants, field: str, value: float):
    """``(design, constants)`` with one numeric field set to ``value`` (a vector field scaled by
    it, `tpf_sci.studies.trades.fe.scaled`).

    Raises
    ------
    DesignError
        An unknown or non-numeric field.
    """
    for vec, kind in ((design, "d"), (constants, "c")):
        if hasattr(vec, field):
            current = getattr(vec, field)
            if isinstance(current, tuple):
                return scaled(design, constants, field, value)
            if isinstance(current, bool) or not isinstance(current, int | float):
                raise DesignError(f"field {field!r} is not numeric")
            new = round(value) if isinstance(current, int) else float(value)
            changed = vec.replace(**{field: new}) if kind == "d" else _replace(vec, field, new)
            return (changed, constants) if kind == "d" else (design, changed)
    raise DesignError(f"unknown design or constants field {field!r}")


def _replace(vec, field, value):
    import dataclasses

    return dataclasses.replace(vec, **{field: value})


def design_sweep(
    field: str,
    values: Sequence[float],
    design: DesignVector | None = None,
    constants: ConstantsVector | None = None,
    variants: Sequence[str] = ("CL_ISO_ACS_SN_OC",),
    cache_dir=None,
    progress=None,
    options=None,
) -> RegenerationSweep:
    """Regenerate and analyse at each value of ``field`` (absolute for a number, a uniform scale
    factor for a vector field; ``field="taper"`` for `taper_design`); ``options`` is passed to
    `tpf_sci.model.simulation.run_simulation`. A block field (`BLOCK_FIELDS`: the isolator corner,
    the optical-control bandwidth) changes no structure: it is swept on one model by the cached cut
    of `block_sweep` (the same grid and RMS as `run_simulation`, to rounding)."""
    from tpf_sci.model.simulation import run_simulation

    design, constants = design or DesignVector(), constants or ConstantsVector()
    if field in BLOCK_FIELDS:
        return _block_field_sweep(
            field, values, design, constants, variants, cache_dir, progress, options
        )
    first, mass, rms = [], [], {v: [] for v in variants}
    names: tuple[str, ...] = ()
    for value in values:
        if field == "taper":
            d, c = taper_design(value, design, constants), constants
        else:
            d, c = field_values(design, constants, field, value)
        res = run_simulation(
            d, c, variants=variants, options=options, cache_dir=cache_dir, progress=progress
        )
        first.append(res.model.first_flexible_hz)
        mass.append(res.model.mass_breakdown["truss"])
        for v in variants:
            names = tuple(res.results[v].rms)
            rms[v].append(list(res.results[v].rms.values()))
    return RegenerationSweep(
        field,
        np.asarray(values, float),
        np.array(first),
        np.array(mass),
        {k: np.array(v) for k, v in rms.items()},
        names,
    )


def _block_field_sweep(field, values, design, constants, variants, cache_dir, progress, options):
    from tpf_sci.model.simulation import build_model

    values = np.asarray(values, float)
    model = build_model(design, constants, options=options, cache_dir=cache_dir, progress=progress)
    sweeps = {v: block_sweep(model, v, field, values) for v in variants}
    n = values.size
    return RegenerationSweep(
        field,
        values,
        np.full(n, model.first_flexible_hz),
        np.full(n, model.mass_breakdown["truss"]),
        {v: s.rms for v, s in sweeps.items()},
        next(iter(sweeps.values())).output_names,
    )


def taper_sweep(
    tapers: Sequence[float] = tuple(np.linspace(0, 0.6, 10)), **kw
) -> RegenerationSweep:
    """Thesis Fig. 7-13: first flexible mode and optical metrics versus taper (0-60 %)."""
    return design_sweep("taper", tapers, **kw)
