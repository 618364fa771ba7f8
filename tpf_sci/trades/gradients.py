"""RMS derivatives along directions given by block-response derivatives (FE parameters).

A structural parameter changes several blocks at once (the modal plant, the ACS gains through
the first flexible mode and the inertia). With ``dH_b`` the derivative of block ``b``'s response
along the direction, the closed-loop change is ``dT = sum_b T_b dH_b U_b`` (``T_b``: response of
the outputs to an injection at ``b``'s outputs; ``U_b``: ``b``'s closed-loop input response), as in
`blocks.sensitivity`, and ``d var_i = 2 integral Re diag(dT S T^H) df`` on the fixed grid.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from blocks import Diagram, FrequencyGrid, PerformanceError
from blocks.frequency import (
    DEFAULT_MEMORY_BYTES,
    Column,
    chunk_size,
    chunks,
    compile_diagram,
    compose,
    output_signals,
)
from blocks.performance import (
    evaluate_spectrum,
    group_slices,
    output_psd,
    stochastic_groups,
    trapezoid_weights,
)

__all__ = ["directional_rms_gradient"]

#: ``f_hz -> dH (nf, n_out, n_in)`` of one block along one direction.
ResponseDerivative = Callable[[np.ndarray], np.ndarray]


def directional_rms_gradient(
    diagram: Diagram,
    grid: FrequencyGrid | np.ndarray,
    directions: Sequence[Mapping[str, ResponseDerivative]],
    outputs: Sequence[str] | None = None,
    memory_bytes: float = DEFAULT_MEMORY_BYTES,
) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray]:
    """``(output_names, rms, d_variance, d_rms)`` along each direction, ``(ny, n_dir)``.

    Parameters
    ----------
    diagram : Diagram
    grid : FrequencyGrid or array, Hz (held fixed)
    directions : sequence of mappings ``block name -> ResponseDerivative``
    outputs : exported outputs (default all)
    """
    f = grid.f_hz if isinstance(grid, FrequencyGrid) else np.asarray(grid, float)
    groups, _ = stochastic_groups(diagram)
    if not groups:
        raise PerformanceError(f"{diagram.name}: no stochastic input")
    names = list(dict.fromkeys(b for d in directions for b in d))
    for name in names:
        diagram.block(name)
    plan = compile_diagram(diagram)
    outs, out_names = output_signals(diagram, outputs)
    stoch = [c for g in groups for c in g.columns]
    n_s, slices = len(stoch), group_slices(groups)
    inj, columns = {}, list(stoch)
    for name in names:
        block = diagram.block(name)
        inj[name] = slice(len(columns), len(columns) + block.n_outputs)
        columns += [Column("output", name, i, n) for i, n in enumerate(block.output_names)]
    w_all = trapezoid_weights(f)
    variance = np.zeros(len(outs))
    dvar = np.zeros((len(outs), len(directions)))
    for sl in chunks(f.size, chunk_size(plan, len(columns), memory_bytes)):
        fc, w = f[sl], w_all[sl]
        Y, U = compose(plan, fc, columns, outs, record_inputs=names)
        T = Y[:, :, :n_s]
        S_list = [evaluate_spectrum(g, fc) for g in groups]
        variance += w @ np.einsum("fii->fi", output_psd(T, S_list, slices)).real
        for k, direction in enumerate(directions):
            dT = sum(Y[:, :, inj[b]] @ (dH(fc) @ U[b][:, :, :n_s]) for b, dH in direction.items())
            d = sum(
                2 * np.sum((dT[:, :, s] @ S) * np.conj(T[:, :, s]), axis=2).real
                for S, s in zip(S_list, slices, strict=True)
            )
            dvar[:, k] += w @ d
    rms = np.sqrt(variance)
    with np.errstate(divide="ignore", invalid="ignore"):
        drms = np.where(rms[:, None] > 0, dvar / (2 * rms[:, None]), 0.0)
    return tuple(out_names), rms, dvar, drms
