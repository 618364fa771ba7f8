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

Modal protocol
--------------
A block is *modal* if it has a method ``modal_terms(f_hz) -> (g, C_modes, B_modes)`` with

* ``g``: complex ``(n_freq, n_modes)``, the scalar modal responses at ``s = 2 pi j f``
  (e.g. ``1 / (w_k^2 - w^2 + 2 j zeta_k w_k w)`` for force -> modal displacement);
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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from blocks.diagram import Diagram
from blocks.freqgrid import FrequencyGrid, frequency_grid
from blocks.frequency import (
    DEFAULT_MEMORY_BYTES,
    Column,
    PerformanceError,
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
from blocks.spectra import Spectrum, SpectrumError

__all__ = [
    "PerformanceResult",
    "StochasticGroup",
    "UnstableError",
    "analyze",
    "check_psd",
    "stochastic_groups",
    "trapezoid_weights",
]


class UnstableError(PerformanceError):
    """The diagram has unstable poles, so RMS is undefined; the message lists them."""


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
    if not np.all(np.isfinite(S)):
        raise PerformanceError(f"{who}: PSD has non-finite values")
    scale = max(float(np.max(np.abs(S))), 1e-300)
    if np.max(np.abs(S - np.conj(np.swapaxes(S, 1, 2)))) > 1e-10 * scale:
        raise PerformanceError(f"{who}: PSD matrix is not Hermitian")
    low = float(np.min(np.linalg.eigvalsh(S)))
    if low < -1e-10 * scale:
        raise PerformanceError(f"{who}: PSD matrix is negative (eigenvalue {low:.3g})")
    return S


def evaluate_spectrum(group: StochasticGroup, f: np.ndarray) -> np.ndarray:
    """The group's PSD on ``f``, checked; spectrum errors are re-raised naming the group."""
    try:
        S = group.spectrum(f)
    except SpectrumError as exc:
        raise PerformanceError(f"spectrum of {group.name}: {exc}") from None
    return check_psd(S, len(group.columns), f"spectrum of {group.name}")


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
class PerformanceResult:
    """Performance of a diagram on a grid.

    Attributes
    ----------
    f_hz : (nf,) grid, Hz
    output_names : output labels
    psd : (nf, ny, ny) complex one-sided output PSD matrices, output units^2 per Hz
    variance, rms : (ny,) trapezoid variance and its square root
    rms_error : (ny,) error estimate of ``rms``: ``rms_error_grid + rms_error_tail``
    rms_error_grid : (ny,) ``|rms(grid) - rms(half grid)|`` (half grid: every other point,
        ends and breakpoint pairs kept)
    rms_error_tail : (ny,) estimated RMS outside the grid, ``var_tail / (2 rms)`` with
        ``var_tail = f_min S(f_min)`` (flat below) when the inputs have power below ``f_min``,
        plus ``f_max S(f_max)`` (``1/f^2`` decay above) when they have power above ``f_max``
    transfer_data : TransferFunctionData from every exogenous signal to the outputs
    stochastic_inputs : names of the signals carrying power
    mode_frequencies_hz : (n_modes,) or None, for a diagram with one modal block
    mode_variance : (ny, n_modes) or None, per-mode variance contributions (DOCS definition)
    nonmodal_variance : (ny,) or None, ``variance - mode_variance.sum(axis=1)``
    marginal_poles : poles with ``|Re p|`` within tolerance of zero (RMS may not converge)
    """

    f_hz: np.ndarray
    output_names: tuple[str, ...]
    psd: np.ndarray
    variance: np.ndarray
    rms: np.ndarray
    rms_error_grid: np.ndarray
    rms_error_tail: np.ndarray
    transfer_data: TransferFunctionData
    stochastic_inputs: tuple[str, ...]
    mode_frequencies_hz: np.ndarray | None = None
    mode_variance: np.ndarray | None = None
    nonmodal_variance: np.ndarray | None = None
    marginal_poles: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))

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
        k = self.index(output)
        return self.psd[:, k, k].real

    def cumulative_variance(self) -> np.ndarray:
        """Variance accumulated from ``f_hz[0]`` up to each frequency, ``(nf, ny)``."""
        diag = np.einsum("fii->fi", self.psd).real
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
    modal: bool = True,
    check_stability: bool = True,
    memory_bytes: float = DEFAULT_MEMORY_BYTES,
) -> PerformanceResult:
    """Output PSD, RMS (with error estimate), transfer functions and mode contributions.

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
        Compute per-mode contributions if the diagram has exactly one modal block. It adds a
        second composition and an ``(nf, ny, n_modes)`` density, about 3-6x the cost of the RMS
        alone on a 300-mode model: pass False in sweeps.
    check_stability : bool
        Check the poles first (`blocks.lyapunov.diagram_poles`: eigenvalues of the assembled
        A, O(n_states^3), seconds for ~600 states) when every non-source block has a
        realization; unstable poles raise `UnstableError`. Turn off in parameter sweeps of a
        model already checked.
    memory_bytes : float
        Working-memory budget per frequency chunk.

    Raises
    ------
    PerformanceError
        No stochastic input, a bad spectrum (size, non-Hermitian, negative), a bad grid.
    UnstableError
        Unstable poles (listed).
    """
    groups, deterministic = stochastic_groups(diagram, input_spectra)
    if not groups:
        raise PerformanceError(
            f"{diagram.name}: no stochastic input (no sources and no input_spectra); RMS needs one"
        )
    marginal = _stability(diagram) if check_stability else np.zeros(0, complex)
    if grid is None:
        grid = frequency_grid(diagram, input_spectra=input_spectra)
    elif not isinstance(grid, FrequencyGrid):
        bps = [b for g in groups for b in g.spectrum.breakpoints]
        grid = FrequencyGrid.from_array(grid, bps)
    f = grid.f_hz
    plan = compile_diagram(diagram)
    outs, out_names = output_signals(diagram, outputs)
    stoch_cols = [c for g in groups for c in g.columns]
    columns = stoch_cols + deterministic
    slices = group_slices(groups)
    modal_blocks = [b for b in diagram.blocks if is_modal(b)] if modal else []
    plant = modal_blocks[0] if len(modal_blocks) == 1 else None

    ny = len(outs)
    T = np.empty((f.size, ny, len(columns)), dtype=complex)
    psd = np.empty((f.size, ny, ny), dtype=complex)
    weights = trapezoid_weights(f)
    mode_var = None
    if plant is not None:
        mode_var = np.zeros((ny, plant.modal_terms(f[:1])[0].shape[1]))
        cut_plan = compile_diagram(diagram, cut=[plant.name])
    width = len(columns) + (plant.n_outputs if plant is not None else 0)
    for sl in chunks(f.size, chunk_size(plan, width, memory_bytes)):
        cache: dict = {}
        record = [plant.name] if plant is not None else []
        T[sl], U = compose(plan, f[sl], columns, outs, record, cache=cache)
        S_list = [evaluate_spectrum(g, f[sl]) for g in groups]
        Ts = T[sl, :, : len(stoch_cols)]
        psd[sl] = output_psd(Ts, S_list, slices)
        if plant is not None:
            density = _mode_density(cut_plan, plant, f[sl], outs, Ts, S_list, slices, U, cache)
            mode_var += np.tensordot(weights[sl], density, axes=(0, 0))
    diag = np.einsum("fii->fi", psd).real
    variance = weights @ diag
    half = grid.half()
    var_half = trapezoid_weights(f[half]) @ diag[half]
    rms = np.sqrt(variance)
    tail = _tail_variance(groups, f, diag)
    with np.errstate(divide="ignore", invalid="ignore"):
        tail_rms = np.where(rms > 0, tail / (2 * rms), np.sqrt(tail))
    tf = TransferFunctionData(f, T, tuple(out_names), tuple(c.name for c in columns))
    return PerformanceResult(
        f_hz=f,
        output_names=tuple(out_names),
        psd=psd,
        variance=variance,
        rms=rms,
        rms_error_grid=np.abs(rms - np.sqrt(var_half)),
        rms_error_tail=tail_rms,
        transfer_data=tf,
        stochastic_inputs=tuple(c.name for c in stoch_cols),
        mode_frequencies_hz=(
            np.asarray(getattr(plant, "natural_frequencies_hz", np.full(mode_var.shape[1], np.nan)))
            if plant is not None
            else None
        ),
        mode_variance=mode_var,
        nonmodal_variance=None if mode_var is None else variance - mode_var.sum(axis=1),
        marginal_poles=marginal,
    )


def _mode_density(plan, plant, f, outs, Ts, S_list, slices, U, cache) -> np.ndarray:
    """``Re[(H_k S H^H)_ii]`` per frequency, output and mode, ``(nf, ny, n_modes)``."""
    cut_cols = [Column("output", plant.name, i, n) for i, n in enumerate(plant.output_names)]
    Q, _ = compose(plan, f, cut_cols, outs, cut=[plant.name], cache=cache)
    key = (plant.name, "modal")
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


def _stability(diagram: Diagram) -> np.ndarray:
    """Raise `UnstableError` for unstable poles; return the marginal ones (if checkable)."""
    from blocks.lyapunov import classify_poles, diagram_poles

    if not all(b.has_statespace for b in diagram.blocks if not b.is_source):
        return np.zeros(0, complex)
    unstable, marginal = classify_poles(*diagram_poles(diagram))
    if unstable.size:
        listed = ", ".join(f"{p.real:.4g}{p.imag:+.4g}j" for p in unstable[:20])
        raise UnstableError(
            f"{diagram.name}: unstable closed loop, RMS is undefined; {unstable.size} "
            f"unstable pole(s) (rad/s): {listed}"
        )
    return marginal
