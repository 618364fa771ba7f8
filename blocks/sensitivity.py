"""Analytic gradients of output RMS with respect to block and source parameters.

For a block parameter p of block b, the chain rule along the graph (including every loop solve,
``d (I - L)^-1 = (I - L)^-1 dL (I - L)^-1``) collapses to one expression: a change ``dH_b`` of
the block's response acts like an injection ``dH_b U_b`` at the block's outputs, so

    dT = T_b (dH_b U_b)

with ``U_b`` the block's closed-loop input response to the stochastic inputs and ``T_b`` the
closed-loop response of the outputs to an injection at ``b``'s outputs (both from one
composition, `blocks.frequency.compose`). Then ``dS_y = dT S T^H + T S dT^H`` (+ ``T dS T^H`` for a
source spectrum parameter, `SourceBlock.spectrum_derivative`), ``d var_i = integral Re dS_y,ii``
on the same grid as the variance (so the gradient is that of the discretised RMS), and
``d rms_i = d var_i / (2 rms_i)``.

For block parameters `rms_gradient` never needs ``dH_b`` itself, only its contraction
``d var_i = 2 Re sum_f w_f sum_pq (T_b)_ip dH_pq (U_b S T^H)_qi`` (``w_f`` the quadrature weights),
which a block provides by `Block.contracted_response_derivative` (all its parameters at once:
a modal plant contracts in modal coordinates before forming any ``dH``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from blocks.block import Block, BlockError
from blocks.diagram import Diagram, DiagramError
from blocks.freqgrid import FrequencyGrid, frequency_grid
from blocks.frequency import (
    DEFAULT_MEMORY_BYTES,
    Column,
    PerformanceError,
    chunk_size,
    chunks,
    compile_diagram,
    compose,
    output_signals,
)
from blocks.lines import reject_lines
from blocks.performance import (
    analyze,
    diag_quadratic,
    evaluate_spectrum,
    group_slices,
    output_psd,
    stochastic_groups,
    trapezoid_weights,
)
from blocks.spectra import Spectrum

__all__ = [
    "GradientResult",
    "directional_rms_gradient",
    "finite_difference_gradient",
    "rms_gradient",
]


@dataclass(frozen=True)
class GradientResult:
    """Derivatives of output variance and RMS with respect to parameters.

    Attributes
    ----------
    output_names : labels of rows
    parameters : ``"block.parameter"`` labels of columns
    rms : (ny,) RMS at the nominal parameters
    d_variance : (ny, n_par) d var / d p, output units^2 per parameter unit
    d_rms : (ny, n_par) d rms / d p
    """

    output_names: tuple[str, ...]
    parameters: tuple[str, ...]
    rms: np.ndarray
    d_variance: np.ndarray
    d_rms: np.ndarray

    def of(self, output: str, parameter: str) -> float:
        """d rms(output) / d parameter."""
        for names, name, kind in (
            (self.output_names, output, "output"),
            (self.parameters, parameter, "parameter"),
        ):
            if name not in names:
                raise PerformanceError(f"no {kind} {name!r}; have {list(names)}")
        return float(self.d_rms[self.output_names.index(output), self.parameters.index(parameter)])


def _parse(diagram: Diagram, ref: str) -> tuple[Block, str]:
    if not isinstance(ref, str) or ref.count(".") != 1:
        raise PerformanceError(f"parameter reference must be 'block.parameter', got {ref!r}")
    name, param = ref.split(".")
    try:
        block = diagram.block(name)
    except DiagramError as exc:
        raise PerformanceError(str(exc)) from None
    if param not in block.parameters:
        raise PerformanceError(
            f"block {name!r} has no parameter {param!r}; it has {sorted(block.parameters)}"
        )
    return block, param


def rms_gradient(
    diagram: Diagram,
    parameters: Sequence[str],
    grid: FrequencyGrid | np.ndarray | None = None,
    input_spectra: Mapping[str, Spectrum] | None = None,
    outputs: Sequence[str] | None = None,
    memory_bytes: float = DEFAULT_MEMORY_BYTES,
) -> GradientResult:
    """d(RMS)/d(parameter), analytic through the composition.

    Parameters
    ----------
    diagram : Diagram
    parameters : sequence of ``"block.parameter"``
        Block parameters (through ``response_derivative``) or source parameters (through
        ``spectrum_derivative``).
    grid, input_spectra, outputs :
        As in `blocks.performance.analyze` (the grid is held fixed).

    Raises
    ------
    PerformanceError
        Unknown block or parameter, or an output with zero RMS whose variance changes.
    """
    refs = [_parse(diagram, p) for p in parameters]
    groups, _ = stochastic_groups(diagram, input_spectra)
    reject_lines(groups, f"gradient of {diagram.name}")
    if not groups:
        raise PerformanceError(f"{diagram.name}: no stochastic input")
    if grid is None:
        grid = frequency_grid(diagram, input_spectra=input_spectra)
    f = grid.f_hz if isinstance(grid, FrequencyGrid) else FrequencyGrid.from_array(grid).f_hz
    sources = [k for k, (block, _) in enumerate(refs) if block.is_source]
    directions = [{refs[k][0].name: _derivative(*refs[k])} for k in sources]
    contracted: dict[str, list[str]] = {}
    for block, param in refs:
        if not block.is_source and param not in contracted.setdefault(block.name, []):
            contracted[block.name].append(param)
    out_names, variance, dvar_src, dvar_blk = _variance_derivatives(
        diagram, f, groups, outputs, directions, memory_bytes, contracted
    )
    dvar = np.zeros((len(out_names), len(refs)))
    dvar[:, sources] = dvar_src
    for k, (block, param) in enumerate(refs):
        if not block.is_source:
            dvar[:, k] = dvar_blk[block.name][:, contracted[block.name].index(param)]
    rms = np.sqrt(variance)
    zero = rms == 0
    if np.any(zero & np.any(dvar != 0, axis=1)):
        bad = [out_names[i] for i in np.flatnonzero(zero)]
        raise PerformanceError(f"outputs {bad} have zero RMS: d rms is undefined")
    with np.errstate(divide="ignore", invalid="ignore"):
        drms = np.where(zero[:, None], 0.0, dvar / (2 * rms[:, None]))
    return GradientResult(tuple(out_names), tuple(parameters), rms, dvar, drms)


def finite_difference_gradient(
    diagram: Diagram,
    parameters: Sequence[str],
    grid: FrequencyGrid | np.ndarray,
    input_spectra: Mapping[str, Spectrum] | None = None,
    outputs: Sequence[str] | None = None,
    rel_step: float = 1e-4,
) -> GradientResult:
    """Central finite differences of `analyze` RMS on a fixed grid (a check of `rms_gradient`).

    The step is ``rel_step * |p|`` (``rel_step`` if ``p == 0``).
    """
    nominal = analyze(diagram, grid, input_spectra, outputs, modal=False, check_stability=False)
    cols_v, cols_r = [], []
    for ref in parameters:
        block, param = _parse(diagram, ref)
        p = block.parameters[param]
        h = rel_step * (abs(p) if p != 0 else 1.0)
        res = []
        for value in (p + h, p - h):
            variant = diagram.copy()
            try:
                variant.replace(block.with_parameters(**{param: value}))
            except BlockError as exc:
                raise PerformanceError(f"cannot perturb {ref}: {exc}") from None
            res.append(
                analyze(variant, grid, input_spectra, outputs, modal=False, check_stability=False)
            )
        cols_v.append((res[0].variance - res[1].variance) / (2 * h))
        cols_r.append((res[0].rms - res[1].rms) / (2 * h))
    return GradientResult(
        nominal.output_names,
        tuple(parameters),
        nominal.rms,
        np.column_stack(cols_v),
        np.column_stack(cols_r),
    )


# ----- directions (several blocks changed at once, e.g. by a structural parameter) ----------

#: ``f_hz -> dH (nf, n_out, n_in)`` of one block along one direction.
ResponseDerivative = Callable[[np.ndarray], np.ndarray]


def directional_rms_gradient(
    diagram: Diagram,
    grid: FrequencyGrid | np.ndarray,
    directions: Sequence[Mapping[str, ResponseDerivative]],
    outputs: Sequence[str] | None = None,
    memory_bytes: float = DEFAULT_MEMORY_BYTES,
    input_spectra: Mapping[str, Spectrum] | None = None,
) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    """``(output_names, rms, d_variance, d_rms)`` along each direction, ``(ny, n_dir)``.

    A direction changes several blocks at once (e.g. a structural parameter moves the modal
    plant and the ACS gains): with ``dH_b`` the derivative of block ``b``'s response along it,
    ``dT = sum_b T_b dH_b U_b`` (``T_b``: outputs' response to an injection at ``b``'s outputs;
    ``U_b``: ``b``'s closed-loop input response) and ``d var_i = 2 integral Re diag(dT S T^H) df``
    on the fixed grid.

    Parameters
    ----------
    diagram : Diagram
    grid : FrequencyGrid or array, Hz (held fixed)
    directions : sequence of mappings ``block name -> ResponseDerivative``
    outputs : exported outputs (default all)
    input_spectra : as in `blocks.performance.analyze`
    """
    f = grid.f_hz if isinstance(grid, FrequencyGrid) else np.asarray(grid, float)
    groups, _ = stochastic_groups(diagram, input_spectra)
    reject_lines(groups, f"gradient of {diagram.name}")
    if not groups:
        raise PerformanceError(f"{diagram.name}: no stochastic input")
    out_names, variance, dvar, _ = _variance_derivatives(
        diagram, f, groups, outputs, directions, memory_bytes
    )
    rms = np.sqrt(variance)
    with np.errstate(divide="ignore", invalid="ignore"):
        drms = np.where(rms[:, None] > 0, dvar / (2 * rms[:, None]), 0.0)
    return tuple(out_names), rms, dvar, drms


def _derivative(block: Block, param: str) -> ResponseDerivative:
    """``f -> d spectrum`` of a source parameter, or ``f -> d response`` of a block's."""
    if block.is_source:
        return lambda f: block.spectrum_derivative(f, param)
    return lambda f: block.response_derivative(f, param)


def _variance_derivatives(
    diagram: Diagram,
    f: np.ndarray,
    groups: Sequence,
    outputs: Sequence[str] | None,
    directions: Sequence[Mapping[str, ResponseDerivative]],
    memory_bytes: float,
    contracted: Mapping[str, Sequence[str]] | None = None,
) -> tuple[list[str], np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Output names, variance ``(ny,)``, d variance along each direction ``(ny, n_dir)`` and
    per block of ``contracted`` (block name -> its parameters) ``(ny, n_par)``.

    A direction maps block names to derivatives: of the response for ordinary blocks
    (``dT = T_b dH U_b``, ``d var = 2 Re diag(dT S T^H)``), of the spectrum for sources
    (``d var = Re diag(T dS T^H)``). A contracted block's parameters go through
    `Block.contracted_response_derivative` with ``left = w T_b`` and ``right = U_b S T^H``.
    """
    contracted = dict(contracted or {})
    for name in {b for d in directions for b in d} | set(contracted):
        diagram.block(name)
    perturbed = list(
        dict.fromkeys(
            [b for d in directions for b in d if not diagram.block(b).is_source] + list(contracted)
        )
    )
    plan = compile_diagram(diagram)
    outs, out_names = output_signals(diagram, outputs)
    stoch = [c for g in groups for c in g.columns]
    n_s, slices = len(stoch), group_slices(groups)
    inj, columns = {}, list(stoch)
    for name in perturbed:
        block = diagram.block(name)
        inj[name] = slice(len(columns), len(columns) + block.n_outputs)
        columns += [Column("output", name, i, n) for i, n in enumerate(block.output_names)]
    weights = trapezoid_weights(f)
    variance = np.zeros(len(outs))
    dvar = np.zeros((len(outs), len(directions)))
    dvar_blk = {name: np.zeros((len(outs), len(p))) for name, p in contracted.items()}
    for sl in chunks(f.size, chunk_size(plan, len(columns), memory_bytes)):
        fc, w = f[sl], weights[sl]
        Y, U = compose(plan, fc, columns, outs, record_inputs=perturbed)
        T = Y[:, :, :n_s]
        S_list = [evaluate_spectrum(g, fc) for g in groups]
        variance += w @ np.einsum("fii->fi", output_psd(T, S_list, slices)).real
        for k, direction in enumerate(directions):
            d = np.zeros((fc.size, len(outs)))
            dT = np.zeros_like(T)
            for name, derivative in direction.items():
                if diagram.block(name).is_source:
                    gi = next(i for i, g in enumerate(groups) if g.source == name)
                    Tg = T[:, :, slices[gi]]
                    d += diag_quadratic(Tg, derivative(fc))
                else:
                    dT += Y[:, :, inj[name]] @ (derivative(fc) @ U[name][:, :, :n_s])
            d += 2 * sum(
                diag_quadratic(dT[:, :, s], S, T[:, :, s])
                for S, s in zip(S_list, slices, strict=True)
            )
            dvar[:, k] += w @ d
        for name, params in contracted.items():
            right = sum(
                U[name][:, :, s] @ (S @ np.conj(np.swapaxes(T[:, :, s], 1, 2)))
                for S, s in zip(S_list, slices, strict=True)
            )
            left = w[:, None, None] * Y[:, :, inj[name]]
            block = diagram.block(name)
            dvar_blk[name] += 2 * block.contracted_response_derivative(fc, params, left, right)
    return out_names, variance, dvar, dvar_blk
