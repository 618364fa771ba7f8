"""Interactive design explorer: the 15 RMS of a variant at any block field or structural scale
factor, in a fraction of a second, and an ipywidgets panel around it.

`Explorer.update` keeps every intermediate result that the changed fields do not touch. The
integrated diagram is split at the optical control (``oc``) and the sensor noise (``sn``), which
lie outside every feedback loop, at the output: with ``S_c(f)`` the auto-PSD of the Cmatrix
outputs of the *core* (the variant without ``oc`` and ``sn``: disturbance, isolator, structure,
attitude loop), ``h(f)`` the optical control's scalar high-pass and ``S_n(f)`` the sensor-noise
PSD, every output's auto-PSD is exactly::

    S_y(f) = |h(f)|^2 (S_c(f) + S_n(f))

(``h`` acts the same on every channel, and the noise is independent of the disturbance). So

* the optical-control bandwidth (which also moves the sensor-noise corner when it is tied to it,
  the thesis's choice) and the sensor-noise level cost a few vector operations;
* the isolator corner and damping re-close the attitude loop on the cached open-loop responses
  of the core (`tpf_sci.studies.explore_core`: the plant's rows from one modal product, the
  ACS, the disturbance PSD; a 3 x 3 solve per frequency);
* the modal damping and the structural scale factors (truss and mirror modulus) rebuild the
  plant (and the ACS, whose bandwidth follows the first flexible mode): the moduli through the
  reduced basis of `tpf_sci.studies.trades.fe` (`plant_modes`, no FE solve), then the core's
  responses by one modal product on the new grid.

After every update the closed loop's poles in the right half-plane are counted
(`Explorer.unstable_poles`, a Nyquist count of the loop's return difference, cached with the
isolator's responses): an unstable variant has no RMS (NaN) and is flagged first in
`Explorer.warnings`, never reported as a finite number.

Every update is integrated on the grid `tpf_sci.model.simulation.build_model` would choose for the
same design (`blocks.freqgrid.frequency_grid` of the full diagram, at the model's density). Whether
the fields change that grid is told by its `blocks.freqgrid.GridPlan`, without building it: the
modal damping and a structural change do, and so do an isolator damping below about 0.016 (its
resonance then needs the fine spacing) and, on a model whose modes stop below them, an isolator
corner or optical-control bandwidth that becomes the highest pole; the cached parts are then
recomputed on the new grid. Block
fields therefore give the numbers of `tpf_sci.model.simulation.run_simulation` to rounding;
structural fields those of the reduced basis (`STRUCTURAL_RTOL`).

Every field is checked against its validity range (`tpf_sci.design.validity.RANGES`): outside the
*meaningful* range it is an error before any computation, outside the *plausible* range (the
sliders' range) it is computed and flagged in `Explorer.warnings`. Structural scale factors must
also stay where the reduced basis holds (`Explorer.fields`): beyond it they are refused.

`Explorer.widget` needs the optional ``explore`` extra (``pip install 'tpf-sci[explore]'``,
ipywidgets); `explore_figure` draws the same panels for given fields without it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from blocks.freqgrid import FrequencyGrid, grid_plan
from blocks.performance import trapezoid_weights
from models.structure.modal_sum import modal_sum
from tpf_sci.design.validity import RANGES, ValidityError, relation_warnings
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.model.integrated import OUTPUTS, components_of
from tpf_sci.studies.explore_core import (
    CoreParts,
    LoopForm,
    core_parts,
    group_rows,
    unchecked_psd,
    unstable_poles,
)
from tpf_sci.studies.trades.fe import (
    BASIS_MARGIN,
    plant_basis,
    plant_modes,
    reanalysis_basis,
)
from tpf_sci.thesis import TABLE_7_4, TABLE_7_4_OUTPUTS
from tpf_sci.vocabulary import report_scale, report_unit, requirement

if TYPE_CHECKING:  # matplotlib is loaded by the figures only
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "BLOCK",
    "DAMPING",
    "STRUCTURAL",
    "STRUCTURAL_FIELDS",
    "STRUCTURAL_MAX_SCALE",
    "STRUCTURAL_RTOL",
    "ExploreField",
    "Explorer",
    "draw_explorer",
    "explore_figure",
]

#: Field kinds: what an update of the field recomputes (module notes).
BLOCK, DAMPING, STRUCTURAL = "block", "damping", "structural"
#: Design fields behind the structural scale factors, in the reduced basis's order.
STRUCTURAL_FIELDS = ("truss_modulus", "mirror_modulus")
#: Largest structural scale factor offered: the reduced basis is checked against full FE
#: re-analyses over 0.8-1.2 (``tests/tpf_sci/test_explore.py``, ``test_modulus_points.py``).
STRUCTURAL_MAX_SCALE = 1.25
#: Accuracy of the structural fields: largest relative RMS difference from a full FE
#: re-analysis measured at scale factors 0.8 and 1.2 (the modulus study's criterion).
STRUCTURAL_RTOL = 2e-3
#: Isolator settings whose core responses are kept (the last ones visited).
CORE_CACHE = 4
#: How the stability warnings begin.
_LOOP = "closed loop of"


@dataclass(frozen=True)
class ExploreField:
    """One field of the explorer.

    Attributes
    ----------
    name : keyword of `Explorer.update`
    kind : `BLOCK`, `DAMPING` or `STRUCTURAL`
    label : what the slider shows, with the unit
    nominal : the model's value (a scale factor: 1)
    plausible : ``(low, high)``: the slider's range; outside it a value is flagged
    meaningful : ``(low, high)``: outside it a value is refused
    log : whether the slider is log-scaled (the range spans a decade or more)
    source : where the plausible range comes from
    """

    name: str
    kind: str
    label: str
    nominal: float
    plausible: tuple[float, float]
    meaningful: tuple[float, float]
    log: bool
    source: str


def _relative(name: str, nominal: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Plausible and meaningful ranges of `RANGES[name]` as scale factors on ``nominal``."""
    r = RANGES[name]
    return tuple(v / nominal for v in r.plausible), tuple(v / nominal for v in r.meaningful)


def _fields(model, basis_low: float | None) -> dict[str, ExploreField]:
    d, c = model.design, model.constants
    out = {}
    for name, label, value in (
        ("isolator_corner_hz", "isolator corner [Hz]", d.isolator_corner_hz),
        ("isolator_damping", "isolator damping", d.isolator_damping),
        ("oc_bandwidth_hz", "optical control [Hz]", d.oc_bandwidth_hz),
    ):
        r = RANGES[name]
        out[name] = ExploreField(
            name, BLOCK, label, value, r.plausible, r.meaningful, True, r.source
        )
    noise = ("sensor_noise_opd", "sensor_noise_dwt", "sensor_noise_dbs")
    ranges = [_relative(n, getattr(c, n)) for n in noise if getattr(c, n) > 0]
    plaus = (max(r[0][0] for r in ranges), min(r[0][1] for r in ranges))
    mean = (0.0, min(r[1][1] for r in ranges))  # zero switches the noise off
    out["sensor_noise_scale"] = ExploreField(
        "sensor_noise_scale",
        BLOCK,
        "sensor noise [x nominal]",
        1.0,
        plaus,
        mean,
        True,
        RANGES["sensor_noise_opd"].source,
    )
    r = RANGES["modal_damping"]
    out["modal_damping"] = ExploreField(
        "modal_damping",
        DAMPING,
        "modal damping",
        c.modal_damping,
        r.plausible,
        r.meaningful,
        True,
        r.source,
    )
    if basis_low is not None:
        for field in STRUCTURAL_FIELDS:
            plaus, mean = _relative(field, getattr(d, field))
            lo, hi = max(plaus[0], basis_low), min(plaus[1], STRUCTURAL_MAX_SCALE)
            out[f"{field}_scale"] = ExploreField(
                f"{field}_scale",
                STRUCTURAL,
                f"{field.replace('_', ' ')} [x nominal]",
                1.0,
                (lo, hi),
                (lo, hi),
                False,
                f"reduced basis (nominal modes to {1 / math.sqrt(basis_low):.3g} f_max) within "
                f"{RANGES[field].source}",
            )
    return out


@dataclass(frozen=True)
class _Structure:
    """Plant and ACS at the modal damping and structural scale factors of ``key``."""

    key: tuple[float, ...]
    plant: Any
    acs: Any


class Explorer:
    """RMS of the 15 outputs of a variant at any block field and structural scale factor.

    Parameters
    ----------
    model : tpf_sci.model.simulation.TPFModel
        The nominal model (its design and constants are the fields' nominal values).
    variant : str
        Model name (Table 7.3), default ``CL_ISO_ACS_SN_OC``.
    structural : bool
        Offer the structural scale factors (truss and mirror modulus): builds, or reads from
        the cache, the reduced basis of both fields (`tpf_sci.studies.trades.fe.reanalysis_basis`; a
        cold build of the nominal model's basis takes minutes of CPU, a cached one seconds).
    basis_margin : float
        Margin of that basis; structural scale factors down to ``1 / (1 + margin)**2``.
    cache_dir : path, optional
        Cache of the basis (default ``$TPF_SCI_CACHE`` or ``./.tpf_cache``).

    Attributes
    ----------
    fields : dict of str to `ExploreField`
        Every field `update` takes, with its slider range.
    values : dict of str to float
        The current value of every field.
    rms : dict of str to float
        RMS of every output at `values`, SI (m, rad).
    warnings : tuple of str
        Why the current values are flagged (outside their plausible range, or a relation).
    psd : ndarray (nf, 15)
        One-sided auto-PSD of every output on `f_hz` at `values`, SI units squared per Hz.
    nominal_rms : dict of str to float
        RMS of every output at the nominal values, SI.
    unstable_poles, stable : int or None, bool or None
        The closed loop's right-half-plane poles at `values` (None: undecided), and whether
        there are none.
    """

    def __init__(
        self,
        model,
        variant: str = "CL_ISO_ACS_SN_OC",
        *,
        structural: bool = True,
        basis_margin: float = BASIS_MARGIN,
        cache_dir=None,
    ) -> None:
        self.model = model
        self._variant = self._checked_variant(variant)
        self._plant_basis = None
        low = None
        if structural:
            basis = reanalysis_basis(model, STRUCTURAL_FIELDS, basis_margin, cache_dir=cache_dir)
            self._plant_basis = plant_basis(model, basis)
            low = (model.constants.f_max_hz / basis.complete_to_hz) ** 2
        self.fields = _fields(model, low)
        self.values = {name: f.nominal for name, f in self.fields.items()}
        self.warnings: tuple[str, ...] = ()
        plant, acs = model.full.block("plant"), model.full.block("acs")
        self._structure = _Structure(self._structure_key(self.values), plant, acs)
        self._grid: FrequencyGrid = model.grid  # built by build_model from this plan
        self._plan = grid_plan(model.full, points_per_bandwidth=self._density)
        self._noise: tuple[float, np.ndarray] | None = None
        self._disturbance: np.ndarray | None = None
        self._parts: dict[bool, CoreParts] = {}
        self._core: dict[tuple, tuple[np.ndarray, np.ndarray, int | None]] = {}
        self._groups: dict[int, tuple[list[tuple[str, str]], np.ndarray]] = {}
        self._unstable: int | None = 0
        self._forms: dict[bool, LoopForm | None] = {}
        self._moved: dict[bool, bool] = {}
        self._eager = True
        self.psd = self._evaluate()
        self._eager = False
        self.warnings = self._stability_warnings() + self.warnings
        self.nominal_rms = dict(self.rms)

    # ---------------------------------------------------------------------------- state
    @property
    def variant(self) -> str:
        """The analysed variant (settable: a Table 7.3 name)."""
        return self._variant

    @variant.setter
    def variant(self, name: str) -> None:
        self._variant = self._checked_variant(name)
        self.warnings = tuple(w for w in self.warnings if not w.startswith(_LOOP))
        self.psd = self._evaluate()
        self.warnings = self._stability_warnings() + self.warnings

    @property
    def _density(self) -> float:
        return self.model.options.points_per_bandwidth

    @staticmethod
    def _checked_variant(name: str) -> str:
        components_of(name)
        return name

    @property
    def f_hz(self) -> np.ndarray:
        """The analysis grid of the current values, Hz."""
        return self._grid.f_hz

    @property
    def rms(self) -> dict[str, float]:
        """RMS of every output at the current values, SI; NaN when the closed loop is
        unstable (`unstable_poles`: the RMS is undefined)."""
        variance = trapezoid_weights(self.f_hz) @ self.psd
        if self._unstable:
            variance = np.full(len(OUTPUTS), np.nan)
        return dict(zip(OUTPUTS, map(float, np.sqrt(variance)), strict=True))

    @property
    def unstable_poles(self) -> int | None:
        """Poles of the variant's closed loop (the ACS through the isolator and the plant) in
        the right half-plane at the current values: 0 when it is stable (or has no loop),
        None when the Nyquist count could not be resolved (flagged in `warnings`)."""
        return self._unstable

    @property
    def stable(self) -> bool | None:
        """Whether the variant is stable at the current values (None: undecided)."""
        return None if self._unstable is None else self._unstable == 0

    def _stability_warnings(self) -> tuple[str, ...]:
        if self._unstable is None:
            return (
                f"{_LOOP} {self._variant}: stability undecided (the phase of the loop's "
                "return difference is not resolved); the RMS may be meaningless",
            )
        if self._unstable:
            return (
                f"{_LOOP} {self._variant} is UNSTABLE: {self._unstable} closed-loop "
                "pole(s) in the right half-plane; the RMS is undefined (NaN)",
            )
        return ()

    @property
    def margins(self) -> dict[str, float]:
        """Requirement over RMS per output (above 1: met, by that factor)."""
        return {o: requirement(self.model.constants, o) / v for o, v in self.rms.items()}

    def design(self) -> tuple[DesignVector, ConstantsVector]:
        """The design and constants whose analysis the current values stand for."""
        v, d, c = self.values, self.model.design, self.model.constants
        design_changes = {
            "isolator_corner_hz": v["isolator_corner_hz"],
            "isolator_damping": v["isolator_damping"],
            "oc_bandwidth_hz": v["oc_bandwidth_hz"],
        }
        for field in STRUCTURAL_FIELDS:
            if f"{field}_scale" in v:
                design_changes[field] = getattr(d, field) * v[f"{field}_scale"]
        s = v["sensor_noise_scale"]
        constants = dataclasses.replace(
            c,
            modal_damping=v["modal_damping"],
            sensor_noise_opd=s * c.sensor_noise_opd,
            sensor_noise_dwt=s * c.sensor_noise_dwt,
            sensor_noise_dbs=s * c.sensor_noise_dbs,
        )
        return dataclasses.replace(d, **design_changes), constants

    # ---------------------------------------------------------------------------- update
    def reset(self) -> dict[str, float]:
        """Every field back to its nominal value; returns the RMS (`update`)."""
        return self.update(**{name: f.nominal for name, f in self.fields.items()})

    def update(self, **fields: float) -> dict[str, float]:
        """RMS of every output (SI: m, rad) with the given fields changed (others kept).

        Parameters
        ----------
        **fields : float
            Any of `fields`: ``isolator_corner_hz`` and ``oc_bandwidth_hz`` (Hz),
            ``isolator_damping`` and ``modal_damping`` (damping ratios), the scale factors
            ``sensor_noise_scale`` (on the constants' three noise levels) and, with the
            structural basis, ``truss_modulus_scale`` and ``mirror_modulus_scale``.

        Raises
        ------
        DesignError
            An unknown field (named), or a value outside its meaningful range (`ValidityError`,
            naming the field, the value and the range): nothing is computed then.
        """
        previous = self.values, self.warnings
        values = self._checked({**self.values, **fields}, fields)
        self.values = values
        try:
            self.psd = self._evaluate()
        except Exception:
            self.values, self.warnings = previous
            raise
        self.warnings = self._stability_warnings() + self.warnings
        return self.rms

    def _checked(self, values: dict[str, float], changed: Mapping[str, float]) -> dict:
        unknown = sorted(set(changed) - set(self.fields))
        if unknown:
            raise DesignError(f"unknown explorer field(s) {unknown}; fields: {list(self.fields)}")
        warnings = []
        for name, value in values.items():
            f = self.fields[name]
            if not isinstance(value, int | float) or math.isnan(value):
                raise ValidityError(f"{name} must be a number, got {value!r}")
            lo, hi = f.meaningful
            if not lo <= value <= hi:
                raise ValidityError(
                    f"{name} = {value:g} is outside [{lo:g}, {hi:g}] ({f.source}); nothing computed"
                )
            lo, hi = f.plausible
            if not lo <= value <= hi:
                warnings.append(
                    f"{name} = {value:g} is outside the plausible range "
                    f"[{lo:g}, {hi:g}] ({f.source})"
                )
        saved = self.values
        self.values = dict(values)
        try:
            warnings += relation_warnings(*self.design())
        finally:
            self.values = saved
        self.warnings = tuple(warnings)
        return dict(values)

    def _structure_key(self, values: Mapping[str, float]) -> tuple[float, ...]:
        return (
            values["modal_damping"],
            *(values.get(f"{f}_scale", 1.0) for f in STRUCTURAL_FIELDS),
        )

    def _rebuilt_structure(self, key: tuple[float, ...]) -> _Structure:
        zeta, *scales = key
        model = self.model
        if tuple(scales) == self._structure.key[1:]:  # the damping alone: same modes
            plant, acs = self._structure.plant, self._structure.acs
        elif all(s == 1.0 for s in scales):
            plant, acs = model.full.block("plant"), model.full.block("acs")
        else:
            ds = np.array(scales) - 1.0
            modes = plant_modes(self._plant_basis, ds, model.constants.f_max_hz)
            inertia = np.diag(model.solution.inertia) + ds @ self._plant_basis.d_inertia
            plant, acs = model.structure_blocks(modes, inertia)
        if zeta != plant.parameters["zeta"]:
            plant = plant.with_parameters(zeta=zeta)
        return _Structure(key, plant, acs)

    def _full(self):
        """The full diagram at the current values."""
        v, s = self.values, self._structure
        full = self.model.full.copy()
        full.replace(s.plant)
        full.replace(s.acs)
        full.replace(
            full.block("iso").with_parameters(
                corner_hz=v["isolator_corner_hz"], damping=v["isolator_damping"]
            )
        )
        full.replace(full.block("oc").with_parameters(bandwidth_hz=v["oc_bandwidth_hz"]))
        sn = {"level": v["sensor_noise_scale"]}
        if self.model.options.integrated.sensor_noise_corner_hz is None:
            sn["corner_hz"] = v["oc_bandwidth_hz"]
        full.replace(full.block("sn").with_parameters(**sn))
        return full

    def _evaluate(self) -> np.ndarray:
        """Auto-PSD ``(nf, 15)`` of the variant's outputs at the current values; also decides
        the closed loop's stability (`unstable_poles`)."""
        key = self._structure_key(self.values)
        if key != self._structure.key:
            self._structure = self._rebuilt_structure(key)
            self._invalidate()
        full = self._full()
        plan = grid_plan(full, points_per_bandwidth=self._density)
        if not plan.same_as(self._plan):
            self._plan, self._grid = plan, plan.build()
            self._invalidate()
            self._noise = None
        enabled = components_of(self._variant)
        total = self._core_psd(full, enabled)
        if "sn" in enabled:
            total = total + self._noise_psd(full.block("sn"))
        if "oc" in enabled:
            total = total * self._oc_gain(full, enabled)[:, None]
        return total

    def _invalidate(self) -> None:
        """Forget what depends on the structure or the grid."""
        self._parts.clear()
        self._core.clear()
        self._groups.clear()
        self._forms.clear()
        self._moved.clear()
        self._disturbance = None

    def _oc_gain(self, full, enabled: frozenset[str]) -> np.ndarray:
        """``|h_oc(f)|^2`` of the optical control (1 without it)."""
        if "oc" not in enabled:
            return np.ones(self.f_hz.size)
        return np.abs(full.block("oc").scalar_response(self.f_hz)) ** 2

    def _noise_psd(self, sn) -> np.ndarray:
        """Sensor-noise auto-PSDs ``(nf, 15)``: the unit-level spectrum cached per corner,
        scaled by the level squared (the noise RMS is ``level`` times the nominal)."""
        corner, level = sn.parameters["corner_hz"], sn.parameters["level"]
        if self._noise is None or self._noise[0] != corner:
            spectrum = sn.with_parameters(level=1.0).spectrum
            self._noise = (corner, np.einsum("fii->fi", unchecked_psd(spectrum, self.f_hz)).real)
        return level**2 * self._noise[1]

    def _core_parts(self, full, acs: bool) -> CoreParts:
        """The core's open-loop parts on the current grid and structure (`core_parts`)."""
        if acs not in self._parts:
            if self._disturbance is None:
                self._disturbance = unchecked_psd(full.block("rwa").spectrum, self.f_hz)
            self._parts[acs] = core_parts(full, self.f_hz, self._disturbance, acs)
        return self._parts[acs]

    def _core_state(self, full, enabled: frozenset[str]) -> tuple[CoreParts, Any, tuple]:
        """The core's parts, its isolator (None: bypassed) and their cache key."""
        parts = self._core_parts(full, "acs" in enabled)
        iso = full.block("iso") if "iso" in enabled else None
        key = ("acs" in enabled, None if iso is None else tuple(iso.parameters.items()))
        return parts, iso, key

    def _core_psd(self, full, enabled: frozenset[str]) -> np.ndarray:
        """``S_c``: PSD of the variant without ``oc`` and ``sn``, cached per isolator values,
        with the closed loop's right-half-plane poles (`unstable_poles`)."""
        parts, iso, key = self._core_state(full, enabled)
        if key not in self._core:
            h = None if iso is None else iso.scalar_response(self.f_hz)
            form = self._loop_form(parts, key[0]) if h is not None else None
            if form is not None:
                e = form.factors(h)
                psd, F = form.output_psd(h, e), form.return_difference(h)
                transfer = partial(form.transfer, h, e)  # evaluated on demand
            else:
                W, F = parts.transfer(h)
                psd, transfer = parts.output_psd(W), partial(np.asarray, W)
            while len(self._core) >= CORE_CACHE:
                self._core.pop(next(iter(self._core)))
            self._core[key] = (transfer, psd, unstable_poles(parts, iso, F))
        self._unstable = self._core[key][2]
        return self._core[key][1]

    def _loop_form(self, parts: CoreParts, acs: bool) -> LoopForm | None:
        """The isolator's quadratic form on ``parts`` (`LoopForm`): built at construction and
        once the isolator moves on a new structure or grid (its first setting there is
        analysed directly, as a modal-damping or structural update needs no form)."""
        if parts.K is None:
            return None
        if acs not in self._forms:
            if not (self._eager or self._moved.get(acs)):
                self._moved[acs] = True
                return None
            self._forms[acs] = LoopForm.of(parts)
        return self._forms[acs]

    def _transfer(self, key: tuple) -> np.ndarray:
        """``W`` of the cached isolator setting ``key`` (`CoreParts.transfer`)."""
        return self._core[key][0]()

    # ---------------------------------------------------------------------------- views
    def cumulative_rms(self, output: str) -> np.ndarray:
        """RMS accumulated from the lowest frequency up to each grid point, SI ``(nf,)``."""
        S = self.psd[:, _index(output)]
        steps = 0.5 * (S[1:] + S[:-1]) * np.diff(self.f_hz)
        return np.sqrt(np.concatenate([[0.0], np.cumsum(steps)]))

    def mode_bands(self, output: str) -> tuple[np.ndarray, np.ndarray]:
        """Flexible-mode frequencies (Hz) of the current structure and the share of
        ``output``'s variance in each mode's band (between the geometric means with its
        neighbours; below the first and above the last band: not counted).

        For lightly damped, separated modes each band holds the resonance of its mode, so the
        shares say which modes carry the variance; close modes share a band's credit (the
        engine's exact per-mode split is ``PerformanceResult.mode_fraction``).
        """
        plant = self._structure.plant
        fn = np.asarray(plant.natural_frequencies_hz)[plant.modes.n_rigid :]
        edges = np.sqrt(fn[1:] * fn[:-1])
        edges = np.concatenate([[fn[0] ** 2 / edges[0]], edges, [fn[-1] ** 2 / edges[-1]]])
        f = self.f_hz
        cum = self.cumulative_rms(output) ** 2
        at = np.interp(edges, f, cum)
        return fn, np.diff(at) / cum[-1]

    def contributions(self, output: str, by: str = "node") -> dict[str, float]:
        """Shares of ``output``'s variance by critical node or axis (``by``) at the current
        values, largest magnitude first, with ``"bypass"`` the sensor noise's part: the split
        of `tpf_sci.analysis.contributions.grouped_shares` over the Cmatrix's inputs (the
        engine's `blocks.contributions.input_contributions`), computed for this output's groups
        only. Their open-loop rows (one modal product) are kept per output until the structure
        or the grid changes; a change of any other field costs a few small products."""
        o = _index(output)
        if by not in ("node", "axis"):
            raise DesignError(f"by must be 'node' or 'axis', got {by!r}")
        full, enabled = self._full(), components_of(self._variant)
        parts, _, key = self._core_state(full, enabled)
        self._core_psd(full, enabled)
        W = self._transfer(key)
        groups, P = self._group_responses(full, parts, o)
        weights = trapezoid_weights(self.f_hz) * self._oc_gain(full, enabled)
        yc = np.conj(np.einsum("fi,fij->fj", parts.Pc[:, o], W))
        cross = np.einsum("fgi,fij,fjk,fk->fg", P, W, parts.S, yc, optimize=True).real
        total = trapezoid_weights(self.f_hz) @ self.psd[:, o]
        shares = {
            name: float(v)
            for (kind, name), v in zip(groups, weights @ cross / total, strict=True)
            if kind == by
        }
        shares["bypass"] = (
            float(weights @ self._noise_psd(full.block("sn"))[:, o] / total)
            if "sn" in enabled
            else 0.0
        )
        return dict(sorted(shares.items(), key=lambda kv: -abs(kv[1])))

    def _group_responses(self, full, parts: CoreParts, o: int):
        """Groups of output ``o`` and their open-loop rows ``(nf, n_groups, 6)``, kept for the
        last two outputs."""
        if o not in self._groups:
            groups, R = group_rows(full, o, ("node", "axis"))
            P = modal_sum(parts.omega, parts.zeta, R, self.f_hz)
            while len(self._groups) >= 2:
                self._groups.pop(next(iter(self._groups)))
            self._groups[o] = (groups, P.reshape(self.f_hz.size, len(groups), 6))
        return self._groups[o]

    def figure(self, output: str = "OPD13", contributions: bool = True, **fields) -> Figure:
        """`update` with ``fields`` and the explorer's panels as one figure (`explore_figure`)."""
        return explore_figure(self, output, contributions, **fields)

    def widget(self, output: str = "OPD13"):
        """An ipywidgets panel: sliders, variant and output selectors, live figure.

        Raises
        ------
        ImportError
            Without ipywidgets (the ``explore`` extra); `figure` draws the same panels.
        """
        from tpf_sci.studies.explore_widget import ExplorerWidget

        return ExplorerWidget(self, output)


def _index(output: str) -> int:
    if output not in OUTPUTS:
        raise DesignError(f"no output {output!r}; outputs: {list(OUTPUTS)}")
    return OUTPUTS.index(output)


def _unit(output: str) -> tuple[str, float]:
    return report_unit(output), report_scale(output)


def explore_figure(
    explorer: Explorer, output: str = "OPD13", contributions: bool = True, **fields: float
) -> Figure:
    """The explorer's panels for given fields, without ipywidgets (the static fallback).

    Parameters
    ----------
    explorer : Explorer
    output : str
        The output whose cumulative RMS, modes and contributions are drawn.
    contributions : bool
        Draw its shares by critical node and axis (one modal product per output, kept).
    **fields : float
        Passed to `Explorer.update` first (none: the current values).

    Returns
    -------
    matplotlib.figure.Figure
        A figure of its own (no pyplot state): display it, or ``savefig`` it.
    """
    from matplotlib.figure import Figure

    _index(output)
    if fields:
        explorer.update(**fields)
    fig = Figure(figsize=(13, 8.5), layout="constrained")
    draw_explorer(explorer, fig, output, contributions)
    return fig


def draw_explorer(explorer: Explorer, fig: Figure, output: str, contributions: bool = True):
    """Draw the explorer's panels on ``fig``: the 15 RMS over their requirements (now, our
    nominal, the thesis's nominal), the cumulative RMS of ``output`` with the modes that carry
    it, and (``contributions``) its shares by critical node and axis. Returns the axes."""
    grid = fig.add_gridspec(2, 3)
    bars = fig.add_subplot(grid[0, :])
    cum = fig.add_subplot(grid[1, 0:2])
    axes = {"rms": bars, "cumulative": cum}
    _draw_rms(explorer, bars)
    _draw_cumulative(explorer, cum, output)
    if contributions:
        axes["contributions"] = fig.add_subplot(grid[1, 2])
        _draw_contributions(explorer, axes["contributions"], output)
    changed = [
        f"{k} = {v:.4g}" for k, v in explorer.values.items() if v != explorer.fields[k].nominal
    ]
    fig.suptitle(f"{explorer.variant}: " + (", ".join(changed) if changed else "nominal"))
    return axes


def _draw_rms(explorer: Explorer, ax: Axes) -> None:
    constants = explorer.model.constants
    req = np.array([requirement(constants, o) for o in OUTPUTS])
    now = np.array([explorer.rms[o] for o in OUTPUTS]) / req
    nominal = np.array([explorer.nominal_rms[o] for o in OUTPUTS]) / req
    x = np.arange(len(OUTPUTS))
    ax.bar(x - 0.27, now, 0.27, color="tab:blue", label="now")
    ax.bar(x, nominal, 0.27, color="tab:cyan", label="nominal (ours)")
    thesis = TABLE_7_4.get(explorer.variant)
    if thesis is not None:
        idx = [OUTPUTS.index(o) for o in TABLE_7_4_OUTPUTS]
        values = [
            t / _unit(o)[1] / req[i] for t, o, i in zip(thesis, TABLE_7_4_OUTPUTS, idx, strict=True)
        ]
        ax.bar(np.array(idx) + 0.27, values, 0.27, color="tab:gray", label="nominal (thesis)")
    ax.axhline(1.0, color="tab:red", ls="--", label="requirement")
    ax.set_yscale("log")
    drawn = np.concatenate([now[np.isfinite(now)], nominal, [1.0]])  # NaN: an unstable loop
    ax.set_ylim(bottom=0.3 * drawn.min())  # every bar visibly drawn
    ax.set_xticks(x, OUTPUTS, rotation=45, fontsize=8)
    ax.set_ylabel("RMS / requirement")
    ax.legend(fontsize=7, ncol=4)
    if explorer.warnings:
        ax.set_title(
            "flagged: " + "; ".join(explorer.warnings), fontsize=7, color="tab:red", wrap=True
        )


def _draw_cumulative(explorer: Explorer, ax: Axes, output: str, top: int = 5) -> None:
    unit, scale = _unit(output)
    if not explorer.stable:  # no RMS to accumulate: say why instead
        ax.text(
            0.5,
            0.5,
            "closed loop unstable or undecided: no RMS",
            ha="center",
            color="tab:red",
            transform=ax.transAxes,
        )
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(f"cumulative RMS of {output} [{unit}]")
        return
    cum = explorer.cumulative_rms(output) * scale
    ax.semilogx(explorer.f_hz, cum, color="tab:blue")
    fn, share = explorer.mode_bands(output)
    for rank, k in enumerate(np.argsort(-share)[:top]):  # staggered: close modes stay legible
        ax.axvline(fn[k], color="tab:orange", lw=0.8, alpha=0.7)
        ax.annotate(
            f"mode at {fn[k]:.3g} Hz: {share[k]:.0%}",
            (fn[k], cum[-1] * (1 - 0.16 * rank)),
            fontsize=7,
            va="top",
            ha="right",
            color="tab:orange",
        )
    ax.axhline(requirement(explorer.model.constants, output) * scale, color="tab:red", ls="--")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"cumulative RMS of {output} [{unit}]")
    ax.set_xlim(max(float(explorer.f_hz[0]), 1e-3), float(explorer.f_hz[-1]))


def _draw_contributions(explorer: Explorer, ax: Axes, output: str, top: int = 6) -> None:
    ax.set_xlabel(f"share of {output} variance")
    if not explorer.stable:
        return
    labels, values = [], []
    for by in ("node", "axis"):
        shares = [(k, v) for k, v in explorer.contributions(output, by).items() if k != "bypass"]
        for k, v in shares[: top if by == "node" else 3]:
            labels.append(f"{by} {k}")
            values.append(v)
    y = np.arange(len(values))
    ax.barh(y, values, color=["tab:green" if v >= 0 else "tab:purple" for v in values])
    ax.set_yticks(y, labels, fontsize=7)
    ax.invert_yaxis()
