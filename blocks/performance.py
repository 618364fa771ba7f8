"""Stochastic performance of a diagram: output PSD, RMS with error estimate, cumulative variance,
per-mode variance contributions, transfer functions.

Exogenous stochastic signals are the diagram's sources (their ``spectrum``, one-sided per Hz,
Hermitian, possibly with cross-spectra between a source's own signals) plus any exported input
port given a spectrum in ``input_spectra`` (keyed ``"block.port"``). Distinct sources are
independent, so their contributions add::

    S_y(f) = sum_groups T_g(f) S_g(f) T_g(f)^H,      var_i = integral S_y,ii df  (trapezoid)

where ``T_g`` is the diagram response from the group's signals to the outputs
(`blocks.frequency`). Exported inputs without a spectrum are deterministic injection points: their
transfer functions are in the result but they carry no power.

Many variants of one diagram are analysed together by `analyze_variants` (`analyze` is the case
of one): on each frequency chunk a block's own response is computed once for every variant
holding the same block object, each independent group's columns are composed alone (a group
reaches only the blocks downstream of it), and a composed step (a block, or a feedback loop) is
reused by every variant whose step has the same blocks, connections and upstream
(`blocks.frequency.compose`). Results are lean (RMS, error estimates, auto-PSDs); cross-spectra,
transfer data and mode contributions are computed on request (`Detail`) or on first access.

Modal protocol
--------------
A block is *modal* if it has a method ``modal_terms(f_hz) -> (g, C_modes, B_modes)`` with

* ``g``: complex ``(n_freq, n_modes)``, the scalar modal responses at ``s = 2 pi j f``
  (e.g. ``1 / (w_k^2 - w^2 + 2 j zeta_k w_k w)`` for force -> modal displacement); any memory
  layout, but the engine's dense product reads it modes-first, so the transposed view of a
  contiguous ``(n_modes, n_freq)`` array (``g = G.T``, ``G`` computed modes-first) spares a
  copy;
* ``C_modes``: real ``(n_out, n_modes)``; ``B_modes``: real ``(n_modes, n_in)``;

such that its response is exactly ``C_modes diag(g) B_modes`` (include any static correction
as extra "modes" with constant ``g``). It should also expose ``natural_frequencies_hz`` and
``damping_ratios`` (``(n_modes,)``) for grid selection and labels. The engine then evaluates the
block in O(modes) per frequency and column, and splits the output variance by mode: with ``Q``
the diagram response from the block's outputs (cut, i.e. replaced by injections) to the
diagram outputs and ``U`` the block's closed-loop input response, mode k's part of the diagram
response is ``H_k = Q c_k g_k b_k^T U`` and its contribution to output i is (the DOCS
definition) ``sigma2_ik = integral Re[(H_k S H^H)_ii] df``. Contributions of all modes plus the
*non-modal* remainder (paths that bypass the block) sum to the total variance.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from blocks.block import Block
from blocks.diagram import Diagram
from blocks.errors import PerformanceError
from blocks.freqgrid import FrequencyGrid, frequency_grid
from blocks.frequency import (
    DEFAULT_MEMORY_BYTES,
    Column,
    Plan,
    TransferFunctionData,
    chunk_size,
    chunks,
    compile_diagram,
    compose,
    is_modal,
    modal_terms,
    output_signals,
    real_left,
    real_right,
)
from blocks.lines import line_variance
from blocks.spectra import Spectrum, SpectrumError, check_psd_matrices
from blocks.stability import StabilityChecker, UnstableError

__all__ = [
    "FULL",
    "LEAN",
    "Detail",
    "PerformanceResult",
    "StochasticGroup",
    "UnstableError",
    "analyze",
    "analyze_variants",
    "check_psd",
    "diag_quadratic",
    "stochastic_groups",
    "trapezoid_weights",
]


@dataclass(frozen=True)
class StochasticGroup:
    """Signals of one independent stochastic input and their spectrum."""

    name: str
    columns: tuple[Column, ...]
    spectrum: Spectrum
    source: str | None = None


def stochastic_groups(
    diagram: Diagram, input_spectra: Mapping[str, Spectrum] | None = None
) -> tuple[list[StochasticGroup], list[Column]]:
    """Independent stochastic groups (sources, exported ports with a spectrum) and the
    remaining deterministic exported-input columns.

    Raises
    ------
    PerformanceError
        An ``input_spectra`` key that is not an exported input port, or a size mismatch.
    """
    input_spectra = dict(input_spectra or {})
    groups, deterministic = [], []
    ports = {f"{e.block}.{e.port}": e for e in diagram.exported_inputs}
    unknown = sorted(set(input_spectra) - set(ports))
    if unknown:
        raise PerformanceError(
            f"{diagram.name}: input_spectra keys {unknown} are not exported input ports; "
            f"exported ports are {sorted(ports)}"
        )
    for ref, e in ports.items():
        offset = diagram.block(e.block).input_offset(e.port)
        cols = tuple(Column("input", e.block, offset + j, n) for j, n in enumerate(e.names))
        spec = input_spectra.get(ref)
        if spec is None:
            deterministic += cols
            continue
        if not isinstance(spec, Spectrum) or spec.size != len(cols):
            size = getattr(spec, "size", type(spec).__name__)
            raise PerformanceError(
                f"{diagram.name}: spectrum for exported input {ref} has size {size}, "
                f"expected {len(cols)} ({', '.join(e.names)})"
            )
        groups.append(StochasticGroup(ref, cols, spec))
    for src in diagram.sources:
        cols = tuple(Column("output", src.name, i, n) for i, n in enumerate(src.output_names))
        groups.append(StochasticGroup(src.name, cols, src.spectrum, src.name))
    return groups, deterministic


def check_psd(S: np.ndarray, size: int, who: str) -> np.ndarray:
    """Check evaluated PSD matrices ``(nf, size, size)``: finite, Hermitian, PSD."""
    S = np.asarray(S, dtype=complex)
    if S.ndim != 3 or S.shape[1:] != (size, size):
        raise PerformanceError(f"{who}: PSD has shape {S.shape}, expected (nf, {size}, {size})")
    try:
        return check_psd_matrices(S, size, who)
    except SpectrumError as exc:
        raise PerformanceError(str(exc)) from None


def evaluate_spectrum(group: StochasticGroup, f: np.ndarray) -> np.ndarray:
    """The group's PSD on ``f``, checked (values only when the spectrum does not check them
    itself, `Spectrum.checks_values`); spectrum errors are re-raised naming the group."""
    try:
        S = group.spectrum(f)
    except SpectrumError as exc:
        raise PerformanceError(f"spectrum of {group.name}: {exc}") from None
    who, n = f"spectrum of {group.name}", len(group.columns)
    if group.spectrum.checks_values:
        S = np.asarray(S, dtype=complex)
        if S.shape != (f.size, n, n):
            raise PerformanceError(f"{who}: PSD has shape {S.shape}, expected ({f.size}, {n}, {n})")
        return S
    return check_psd(S, n, who)


def trapezoid_weights(f: np.ndarray) -> np.ndarray:
    """Weights ``w`` with ``sum(w * y) == np.trapezoid(y, f)``."""
    w = np.zeros(f.size)
    if f.size > 1:
        d = np.diff(f)
        w[:-1] += d / 2
        w[1:] += d / 2
    return w


def output_psd(T: np.ndarray, S_list: Sequence[np.ndarray], slices: Sequence[slice]) -> np.ndarray:
    """``sum_g T_g S_g T_g^H`` for the column slices of each group, ``(nf, ny, ny)``."""
    psd = np.zeros((T.shape[0], T.shape[1], T.shape[1]), dtype=complex)
    for S, sl in zip(S_list, slices, strict=True):
        Tg = T[:, :, sl]
        psd += Tg @ S @ np.conj(np.swapaxes(Tg, 1, 2))
    return psd


def group_slices(groups: Sequence[StochasticGroup]) -> list[slice]:
    """Column slices of each group when their columns are stacked in order."""
    out, start = [], 0
    for g in groups:
        out.append(slice(start, start + len(g.columns)))
        start += len(g.columns)
    return out


# ----- result ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Detail:
    """What an analysis computes beyond RMS, error estimates and auto-PSDs (all off: lean).

    Attributes
    ----------
    cross_spectra : bool
        The full ``(nf, ny, ny)`` output PSD matrices (cross-spectra between outputs).
    transfer : bool
        Transfer data from every exogenous signal to the outputs, ``(nf, ny, n_signals)``.
    modes : bool
        Per-mode variance contributions of the diagram's modal block (a second composition
        on a cut at the block and an ``(nf, ny, n_modes)`` density per chunk).
    """

    cross_spectra: bool = False
    transfer: bool = False
    modes: bool = False

    def union(self, other: Detail) -> Detail:
        """Everything either asks for."""
        return Detail(
            self.cross_spectra or other.cross_spectra,
            self.transfer or other.transfer,
            self.modes or other.modes,
        )


LEAN = Detail()
FULL = Detail(cross_spectra=True, transfer=True, modes=True)


@dataclass(frozen=True)
class _Recipe:
    """How to recompute a result with more detail (the same diagram, grid and spectra)."""

    diagram: Diagram
    grid: FrequencyGrid
    input_spectra: Mapping[str, Spectrum] | None
    outputs: tuple[str, ...]
    memory_bytes: float

    def compute(self, detail: Detail) -> dict[str, object]:
        name = self.diagram.name
        result = analyze_variants(
            {name: self.diagram},
            self.grid,
            self.input_spectra,
            self.outputs,
            detail,
            check_stability=False,
            memory_bytes=self.memory_bytes,
        )[name]
        return result._extras


@dataclass(frozen=True, eq=False)
class PerformanceResult:
    """Performance of a diagram on a grid.

    Lean by default: RMS, error estimates and the auto-PSD of each output are stored; the
    cross-spectra (`psd`), the transfer data and the per-mode contributions are computed on
    first access (one more composition of this diagram on the same grid) unless the analysis
    asked for them (`Detail`), and then kept.

    Attributes
    ----------
    f_hz : (nf,) grid, Hz
    output_names : output labels
    auto_psd : (nf, ny) one-sided auto-PSD of each output, output units^2 per Hz
    variance, rms : (ny,) trapezoid variance of the densities plus the exact variance of any
        discrete lines (`blocks.spectra.LineSpectrum`, `blocks.lines`), and its square root
    rms_error_grid : (ny,) ``|rms(grid) - rms(half grid)|`` (half grid: every other point,
        ends and breakpoint pairs kept)
    rms_error_tail : (ny,) estimated RMS outside the grid, ``var_tail / (2 rms)`` with
        ``var_tail = f_min S(f_min)`` (flat below) when the inputs have power below ``f_min``,
        plus ``f_max S(f_max)`` (``1/f^2`` decay above) when they have power above ``f_max``
    stochastic_inputs : names of the signals carrying power
    mode_frequencies_hz : (n_modes,) or None, for a diagram with one modal block
    marginal_poles : poles with ``|Re p|`` within tolerance of zero (RMS may not converge)
    """

    f_hz: np.ndarray
    output_names: tuple[str, ...]
    auto_psd: np.ndarray
    variance: np.ndarray
    rms: np.ndarray
    rms_error_grid: np.ndarray
    rms_error_tail: np.ndarray
    stochastic_inputs: tuple[str, ...]
    mode_frequencies_hz: np.ndarray | None = None
    marginal_poles: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    _recipe: _Recipe | None = field(default=None, repr=False)
    _extras: dict[str, object] = field(default_factory=dict, repr=False)

    def _extra(self, key: str, detail: Detail) -> object:
        if key not in self._extras:
            if self._recipe is None:
                raise PerformanceError(f"no {key} in this result and no way to compute it")
            self._extras.update(self._recipe.compute(detail))
        return self._extras[key]

    @property
    def psd(self) -> np.ndarray:
        """``(nf, ny, ny)`` complex one-sided output PSD matrices (computed on first access)."""
        return self._extra("psd", Detail(cross_spectra=True))

    @property
    def transfer_data(self) -> TransferFunctionData:
        """Transfer data from every exogenous signal to the outputs (computed on first access)."""
        return self._extra("transfer_data", Detail(transfer=True))

    @property
    def mode_variance(self) -> np.ndarray | None:
        """``(ny, n_modes)`` per-mode variance contributions (DOCS definition), or None without
        exactly one modal block (computed on first access)."""
        if self.mode_frequencies_hz is None:
            return None
        return self._extra("mode_variance", Detail(modes=True))

    @property
    def nonmodal_variance(self) -> np.ndarray | None:
        """``(ny,)`` ``variance - mode_variance.sum(axis=1)``, or None without a modal block."""
        modes = self.mode_variance
        return None if modes is None else self.variance - modes.sum(axis=1)

    @property
    def rms_error(self) -> np.ndarray:
        """Error estimate of each RMS (grid halving plus tails), output units."""
        return self.rms_error_grid + self.rms_error_tail

    def index(self, output: str) -> int:
        """Position of an output name."""
        if output not in self.output_names:
            raise PerformanceError(f"no output {output!r}; outputs are {list(self.output_names)}")
        return self.output_names.index(output)

    def psd_of(self, output: str) -> np.ndarray:
        """Auto-PSD of one output, ``(nf,)`` real."""
        return self.auto_psd[:, self.index(output)]

    def cumulative_variance(self) -> np.ndarray:
        """Variance accumulated from ``f_hz[0]`` up to each frequency, ``(nf, ny)``."""
        diag = self.auto_psd
        steps = 0.5 * (diag[1:] + diag[:-1]) * np.diff(self.f_hz)[:, None]
        return np.vstack([np.zeros((1, diag.shape[1])), np.cumsum(steps, axis=0)])

    def cumulative_rms(self) -> np.ndarray:
        """Square root of `cumulative_variance` (thesis Fig. 7-4), ``(nf, ny)``."""
        return np.sqrt(self.cumulative_variance())

    def transfer(self, input: str, output: str) -> np.ndarray:
        """Transfer function from an exogenous signal to an output, ``(nf,)`` complex."""
        return self.transfer_data.transfer(input, output)

    def mode_fraction(self) -> np.ndarray:
        """Per-mode share of each output's variance, ``(ny, n_modes)``."""
        if self.mode_variance is None:
            raise PerformanceError("no modal block in the diagram: no mode contributions")
        return self.mode_variance / self.variance[:, None]

    def table(self, scale: float = 1.0, unit: str = "") -> str:
        """Text table of RMS and error estimate per output, values multiplied by ``scale``."""
        lines = [f"{'output':<16}{'RMS ' + unit:>16}{'error':>14}"]
        for name, r, e in zip(self.output_names, self.rms, self.rms_error, strict=True):
            lines.append(f"{name:<16}{r * scale:>16.6g}{e * scale:>14.3g}")
        return "\n".join(lines)


# ----- analysis ---------------------------------------------------------------------------------
def analyze(
    diagram: Diagram,
    grid: FrequencyGrid | np.ndarray | None = None,
    input_spectra: Mapping[str, Spectrum] | None = None,
    outputs: Sequence[str] | None = None,
    modal: bool = False,
    check_stability: bool = True,
    memory_bytes: float = DEFAULT_MEMORY_BYTES,
    detail: Detail = LEAN,
) -> PerformanceResult:
    """Output PSDs, RMS (with error estimate), and on request transfer functions, cross-spectra
    and mode contributions, of one diagram (`analyze_variants` with one variant).

    Parameters
    ----------
    diagram : Diagram
    grid : FrequencyGrid or array, optional
        Default `frequency_grid` (diagram, input_spectra). A plain array is wrapped with
        `FrequencyGrid.from_array` (its ends and points at spectrum breakpoints are kept in the
        half grid).
    input_spectra : mapping ``"block.port" -> Spectrum``, optional
        Spectra for exported input ports (e.g. white levels for a transfer-function study).
    outputs : sequence of str, optional
        Exported outputs to analyse; default all.
    modal : bool
        Compute the per-mode contributions now (``detail.modes``); otherwise they are computed
        on first access of ``mode_variance``.
    check_stability : bool
        Check the poles first (`blocks.stability`: each feedback loop's closed-loop
        eigenvalues, O(n_loop_states^3), and the other blocks' own poles); unstable poles raise
        `UnstableError`. Turn off in parameter sweeps of a model already checked.
    memory_bytes : float
        Working-memory budget per frequency chunk.
    detail : Detail
        Extras to compute now (default none: lean).

    Raises
    ------
    PerformanceError
        No stochastic input, a bad spectrum (size, non-Hermitian, negative), a bad grid.
    UnstableError
        Unstable poles (listed).
    """
    detail = detail.union(Detail(modes=True)) if modal else detail
    results = analyze_variants(
        {diagram.name: diagram},
        grid,
        input_spectra,
        outputs,
        detail,
        check_stability,
        memory_bytes,
    )
    return results[diagram.name]


@dataclass
class _Variant:
    """One variant's compiled composition and its accumulators over the grid."""

    diagram: Diagram
    plan: Plan
    groups: list[StochasticGroup]
    columns: list[Column]
    deterministic: list[Column]
    outs: list[tuple[str, int]]
    out_names: list[str]
    slices: list[slice]
    plant: Block | None
    cut_plan: Plan | None
    auto: np.ndarray
    cross: np.ndarray | None = None
    T: np.ndarray | None = None
    mode_var: np.ndarray | None = None
    line_var: np.ndarray | float = 0.0

    @property
    def n_stoch(self) -> int:
        return sum(len(g.columns) for g in self.groups)


def analyze_variants(
    diagrams: Mapping[str, Diagram] | Sequence[Diagram],
    grid: FrequencyGrid | np.ndarray | None = None,
    input_spectra: Mapping[str, Spectrum] | None = None,
    outputs: Sequence[str] | None = None,
    detail: Detail = LEAN,
    check_stability: bool = True,
    memory_bytes: float = DEFAULT_MEMORY_BYTES,
    progress: Callable[[str], None] | None = None,
    stability: StabilityChecker | None = None,
) -> dict[str, PerformanceResult]:
    """Analyse several diagrams (typically variants of one) on one grid, sharing their work.

    On each frequency chunk every block's response (a filter's scalar response, a modal block's
    modal terms and its dense response on the rows read, gains folded into it) is computed once
    and reused by every diagram containing the same block object; each diagram then only
    composes its small blocks and closes its loops. Spectra are evaluated and checked once per
    grid, stability once per distinct block and feedback loop (`blocks.stability`). Results
    are lean (`PerformanceResult`); ``detail`` asks for the extras now, for every diagram.

    Parameters
    ----------
    diagrams : mapping name -> Diagram, or sequence of Diagram (keyed by ``diagram.name``)
    grid : FrequencyGrid or array, optional
        One grid for all; default `frequency_grid` over all the diagrams' poles and spectra.
    input_spectra, outputs, check_stability, memory_bytes : as in `analyze`
    detail : Detail
        Extras computed now for every diagram (others are computed on first access).
    progress : callable, optional
        Called with a short message before each frequency chunk.
    stability : StabilityChecker, optional
        The checker to use (e.g. one with a `blocks.stability.PoleStore`, or one shared with
        other analyses); default a new one.

    Returns
    -------
    dict name -> PerformanceResult, in the order given.
    """
    named = _named(diagrams)
    groups_of = {name: stochastic_groups(d, input_spectra) for name, d in named.items()}
    for name, (groups, _) in groups_of.items():
        if not groups:
            raise PerformanceError(
                f"{name}: no stochastic input (no sources and no input_spectra); RMS needs one"
            )
    checker = stability if stability is not None else StabilityChecker()
    marginal = {
        name: checker.check(d, name) if check_stability else np.zeros(0, complex)
        for name, d in named.items()
    }
    grid = _grid(list(named.values()), grid, input_spectra, groups_of)
    f = grid.f_hz
    spectra = _evaluate_spectra([g for gs, _ in groups_of.values() for g in gs], f)
    variants = {
        name: _compile(d, *groups_of[name], outputs, f.size, detail) for name, d in named.items()
    }
    weights = trapezoid_weights(f)
    size = min(
        chunk_size(v.plan, len(v.columns) + (v.plant.n_outputs if v.plant else 0), memory_bytes)
        for v in variants.values()
    )
    parts = list(chunks(f.size, size))
    for k, sl in enumerate(parts):
        if progress:
            progress(f"{len(variants)} variant(s): frequency chunk {k + 1}/{len(parts)}")
        cache: dict = {}
        for v in variants.values():
            _accumulate(v, f, sl, spectra, weights, cache)
    recipe_spectra = None if input_spectra is None else dict(input_spectra)
    for v in variants.values():
        v.line_var = line_variance(v.plan, v.groups, v.outs)
    return {
        name: _result(
            v,
            grid,
            weights,
            marginal[name],
            _Recipe(v.diagram, grid, recipe_spectra, tuple(v.out_names), memory_bytes),
        )
        for name, v in variants.items()
    }


def _named(diagrams: Mapping[str, Diagram] | Sequence[Diagram]) -> dict[str, Diagram]:
    if isinstance(diagrams, Mapping):
        return dict(diagrams)
    named: dict[str, Diagram] = {}
    for d in diagrams:
        if d.name in named:
            raise PerformanceError(f"two diagrams named {d.name!r}: pass a mapping of names")
        named[d.name] = d
    return named


def _grid(
    diagrams: list[Diagram],
    grid: FrequencyGrid | np.ndarray | None,
    input_spectra: Mapping[str, Spectrum] | None,
    groups_of: dict,
) -> FrequencyGrid:
    if grid is None:
        return frequency_grid(diagrams, input_spectra=input_spectra)
    if isinstance(grid, FrequencyGrid):
        return grid
    bps = [b for gs, _ in groups_of.values() for g in gs for b in g.spectrum.breakpoints]
    return FrequencyGrid.from_array(grid, bps)


def _spectrum_key(group: StochasticGroup) -> tuple:
    return (id(group.spectrum), group.name, len(group.columns))


def _evaluate_spectra(groups: Sequence[StochasticGroup], f: np.ndarray) -> dict:
    """Each distinct group's PSD on the whole grid, evaluated and checked once, and whether
    its channels are independent (diagonal matrices)."""
    out: dict = {}
    for g in groups:
        key = _spectrum_key(g)
        if key not in out:
            S = evaluate_spectrum(g, f)
            out[key] = (S, np.count_nonzero(S) == np.count_nonzero(np.einsum("fmm->fm", S)))
    return out


def _compile(
    diagram: Diagram,
    groups: list[StochasticGroup],
    deterministic: list[Column],
    outputs: Sequence[str] | None,
    nf: int,
    detail: Detail,
) -> _Variant:
    plan = compile_diagram(diagram)
    outs, out_names = output_signals(diagram, outputs)
    modal_blocks = [b for b in diagram.blocks if is_modal(b)]
    plant = modal_blocks[0] if detail.modes and len(modal_blocks) == 1 else None
    ny = len(outs)
    columns = [c for g in groups for c in g.columns] + deterministic
    v = _Variant(
        diagram,
        plan,
        groups,
        columns,
        deterministic,
        outs,
        out_names,
        group_slices(groups),
        plant,
        compile_diagram(diagram, cut=[plant.name]) if plant is not None else None,
        np.zeros((nf, ny)),
    )
    if detail.cross_spectra:
        v.cross = np.zeros((nf, ny, ny), dtype=complex)
    if detail.transfer:
        v.T = np.empty((nf, ny, len(columns)), dtype=complex)
    if plant is not None:
        v.mode_var = np.zeros((ny, np.size(plant.natural_frequencies_hz)))
    return v


def _auto_psd(T: np.ndarray, S: np.ndarray, independent: bool) -> np.ndarray:
    """``diag(T S T^H)``, ``(nf, ny)`` real, for ``T (nf, ny, m)`` and ``S (nf, m, m)``;
    ``independent``: ``S`` is diagonal."""
    if independent:
        power = T.real**2 + T.imag**2
        return np.einsum("fim,fm->fi", power, np.einsum("fmm->fm", S).real)
    return diag_quadratic(T, S)


def diag_quadratic(X: np.ndarray, S: np.ndarray, Y: np.ndarray | None = None) -> np.ndarray:
    """``Re diag(X S Y^H)`` per frequency, ``(nf, n)`` real, for ``X, Y (nf, n, m)`` (``Y``
    defaults to ``X``: the auto-PSD) and ``S (nf, m, m)``; in real arithmetic, without the
    complex product's temporaries."""
    Y = X if Y is None else Y
    XS = X @ S
    return np.einsum("fim,fim->fi", XS.real, Y.real) + np.einsum("fim,fim->fi", XS.imag, Y.imag)


def _accumulate(
    v: _Variant, f: np.ndarray, sl: slice, spectra: dict, weights: np.ndarray, cache: dict
) -> None:
    """One variant on one chunk: compose each independent group's columns alone (a group
    reaches only the blocks downstream of it), add its auto-PSDs; then the extras asked for."""
    record = [v.plant.name] if v.plant is not None else []
    T_groups, U_groups, S_list = [], [], []
    for g in v.groups:
        T, U = compose(v.plan, f[sl], list(g.columns), v.outs, record, cache=cache)
        S, independent = spectra[_spectrum_key(g)]
        S = S[sl]
        auto_key = ("auto", id(T), _spectrum_key(g))
        if auto_key not in cache:
            cache[auto_key] = (T, _auto_psd(T, S, independent))  # T kept: its id stays unique
        v.auto[sl] += cache[auto_key][1]
        T_groups.append(T)
        S_list.append(S)
        if v.plant is not None:
            shape = (T.shape[0], v.plant.n_inputs, T.shape[2])
            U_groups.append(U.get(v.plant.name, np.zeros(shape, dtype=complex)))
    if v.T is None and v.cross is None and v.plant is None:
        return
    Ts = np.concatenate(T_groups, axis=2)
    if v.T is not None:
        v.T[sl, :, : Ts.shape[2]] = Ts
        if v.deterministic:
            v.T[sl, :, Ts.shape[2] :] = compose(
                v.plan, f[sl], v.deterministic, v.outs, cache=cache
            )[0]
    if v.cross is not None:
        v.cross[sl] = output_psd(Ts, S_list, v.slices)
    if v.plant is not None:
        U = {v.plant.name: np.concatenate(U_groups, axis=2)}
        density = _mode_density(v.cut_plan, v.plant, f[sl], v.outs, Ts, S_list, v.slices, U, cache)
        v.mode_var += np.tensordot(weights[sl], density, axes=(0, 0))


def _result(
    v: _Variant,
    grid: FrequencyGrid,
    weights: np.ndarray,
    marginal: np.ndarray,
    recipe: _Recipe,
) -> PerformanceResult:
    f, diag = grid.f_hz, v.auto
    variance = weights @ diag + v.line_var
    half = grid.half()
    var_half = trapezoid_weights(f[half]) @ diag[half] + v.line_var
    rms = np.sqrt(variance)
    tail = _tail_variance(v.groups, f, diag)
    with np.errstate(divide="ignore", invalid="ignore"):
        tail_rms = np.where(rms > 0, tail / (2 * rms), np.sqrt(tail))
    modal_blocks = [b for b in v.diagram.blocks if is_modal(b)]
    extras: dict[str, object] = {}
    if v.cross is not None:
        extras["psd"] = v.cross
    if v.T is not None:
        names = tuple(c.name for c in v.columns)
        extras["transfer_data"] = TransferFunctionData(f, v.T, tuple(v.out_names), names)
    if v.mode_var is not None:
        extras["mode_variance"] = v.mode_var
    return PerformanceResult(
        f_hz=f,
        output_names=tuple(v.out_names),
        auto_psd=diag,
        variance=variance,
        rms=rms,
        rms_error_grid=np.abs(rms - np.sqrt(var_half)),
        rms_error_tail=tail_rms,
        stochastic_inputs=tuple(c.name for c in v.columns[: v.n_stoch]),
        mode_frequencies_hz=(
            np.asarray(modal_blocks[0].natural_frequencies_hz, float)
            if len(modal_blocks) == 1
            else None
        ),
        marginal_poles=marginal,
        _recipe=recipe,
        _extras=extras,
    )


def _mode_density(plan, plant, f, outs, Ts, S_list, slices, U, cache) -> np.ndarray:
    """``Re[(H_k S H^H)_ii]`` per frequency, output and mode, ``(nf, ny, n_modes)``."""
    cut_cols = [Column("output", plant.name, i, n) for i, n in enumerate(plant.output_names)]
    Q, _ = compose(plan, f, cut_cols, outs, cut=[plant.name], cache=cache)
    key = (id(plant), "modal")
    g, C, B = cache[key] if key in cache else modal_terms(plant, f)
    W = np.concatenate(
        [
            S @ np.conj(np.swapaxes(Ts[:, :, sl], 1, 2))
            for S, sl in zip(S_list, slices, strict=True)
        ],
        axis=1,
    )  # S H^H, (nf, n_stoch, ny)
    V = U[plant.name][:, :, : W.shape[1]] @ W  # (nf, n_in, ny)
    a = real_left(B, np.swapaxes(V, 0, 1))  # (n_modes, nf, ny)
    q = real_right(Q, C)  # (nf, ny, n_modes)
    return (q * g[:, None, :] * np.moveaxis(a, 0, 2)).real


def _tail_variance(groups, f: np.ndarray, diag: np.ndarray) -> np.ndarray:
    lo = min(g.spectrum.band[0] for g in groups)
    hi = max(g.spectrum.band[1] for g in groups)
    tail = np.zeros(diag.shape[1])
    if lo < f[0]:
        tail += f[0] * diag[0]
    if hi > f[-1]:
        tail += f[-1] * diag[-1]
    return tail
