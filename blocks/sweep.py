"""Block-parameter sweeps reusing everything that does not change (thesis 7.2, Figs. 7-5 to 7-10).

The diagram is cut at the swept blocks: with ``d`` the stochastic inputs, ``v`` the swept
blocks' outputs (treated as injections) and ``u`` their inputs, one composition of the rest of
the diagram gives, per frequency, the linear fractional form::

    y = T_yd d + T_yv v,    u = T_ud d + T_uv v,    v = H(p) u

(``H`` block-diagonal over the swept blocks). For any parameter values only ``H(p)`` changes, so
the closed loop is recovered exactly by a small solve per frequency::

    Z = (I - T_uv H)^-1 T_ud,    T = T_yd + T_yv H Z

(size: the swept blocks' inputs, 6 for the isolator, 15 for the optical control). Gradients
follow from ``dT = W dH Z`` with ``W = T_yv (I - H T_uv)^-1``, and source-spectrum parameters
(the sensor-noise corner) from ``T dS T^H``. Each RMS is integrated on the fixed grid of the
sweep (the same trapezoid rule as `blocks.performance.analyze`, against which it is checked).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from blocks import Block, Diagram, FrequencyGrid, PerformanceError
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
    stochastic_groups,
    trapezoid_weights,
)

__all__ = ["BlockSweep", "SweepPoint"]


@dataclass(frozen=True)
class SweepPoint:
    """RMS (and its gradient) of every output at one set of parameter values, SI units.

    Attributes
    ----------
    values : parameter values, ``"block.parameter" -> value``
    output_names : labels of rows
    rms, variance : (ny,)
    d_rms, d_variance : (ny, n_parameters) or None, columns in `BlockSweep.parameters` order
    """

    values: Mapping[str, float]
    output_names: tuple[str, ...]
    rms: np.ndarray
    variance: np.ndarray
    d_rms: np.ndarray | None = None
    d_variance: np.ndarray | None = None


class BlockSweep:
    """Cached cut of a diagram around the blocks whose parameters are swept.

    Parameters
    ----------
    diagram : Diagram
    parameters : sequence of ``"block.parameter"``
        Parameters of non-source blocks (the block is cut out) or of sources (their spectrum is
        re-evaluated).
    grid : FrequencyGrid or array
        Fixed analysis grid, Hz.
    outputs : sequence of str, optional
        Exported outputs (default all).
    memory_bytes : float
        Working-memory budget of one composition chunk. The cached arrays take
        ``16 nf (ny + nu)(ns + nv)`` bytes (``ns`` stochastic signals).

    Raises
    ------
    PerformanceError
        Unknown block or parameter, a swept block fed by an exported input, no stochastic input.
    """

    def __init__(
        self,
        diagram: Diagram,
        parameters: Sequence[str],
        grid: FrequencyGrid | np.ndarray,
        outputs: Sequence[str] | None = None,
        memory_bytes: float = DEFAULT_MEMORY_BYTES,
    ) -> None:
        self.diagram = diagram
        self.parameters = tuple(parameters)
        self._refs = [_parse(diagram, p) for p in self.parameters]
        self.f_hz = grid.f_hz if isinstance(grid, FrequencyGrid) else np.asarray(grid, float)
        self.weights = trapezoid_weights(self.f_hz)
        self.groups, _ = stochastic_groups(diagram)
        if not self.groups:
            raise PerformanceError(f"{diagram.name}: no stochastic input")
        self.slices = group_slices(self.groups)
        self.blocks = list(
            dict.fromkeys(b for b, _ in self._refs if not diagram.block(b).is_source)
        )
        self.sources = list(dict.fromkeys(b for b, _ in self._refs if diagram.block(b).is_source))
        outs, self.output_names = output_signals(diagram, outputs)
        self.output_names = tuple(self.output_names)
        self._u_off, self._v_off, u_rows = {}, {}, []
        nv = 0
        for name in self.blocks:
            block = diagram.block(name)
            if any(e.block == name for e in diagram.exported_inputs):
                raise PerformanceError(f"swept block {name!r} has an exported input")
            self._u_off[name] = slice(len(u_rows), len(u_rows) + block.n_inputs)
            self._v_off[name] = slice(nv, nv + block.n_outputs)
            u_rows += diagram.input_drivers(name)
            nv += block.n_outputs
        stoch = [c for g in self.groups for c in g.columns]
        inj = [
            Column("output", name, i, n)
            for name in self.blocks
            for i, n in enumerate(diagram.block(name).output_names)
        ]
        self._compose(outs, u_rows, stoch, inj, memory_bytes)
        # spectra of the sources that are not swept are evaluated (and checked) once
        self._spectra = {
            g.name: evaluate_spectrum(g, self.f_hz)
            for g in self.groups
            if g.source not in self.sources
        }

    def _compose(self, outs, u_rows, stoch, inj, memory_bytes) -> None:
        plan = compile_diagram(self.diagram, cut=self.blocks)
        columns = stoch + inj
        rows = outs + [r for r in u_rows if r is not None]
        present = np.array([r is not None for r in u_rows], bool)
        ny, nu, ns, nf = len(outs), len(u_rows), len(stoch), self.f_hz.size
        full = np.zeros((nf, ny + nu, ns + len(inj)), dtype=complex)
        u_index = ny + np.flatnonzero(present)
        for sl in chunks(nf, chunk_size(plan, len(columns), memory_bytes)):
            Y, _ = compose(plan, self.f_hz[sl], columns, rows, cut=self.blocks)
            full[sl, :ny] = Y[:, :ny]
            full[sl, u_index] = Y[:, ny:]
        self.T_yd, self.T_yv = full[:, :ny, :ns], full[:, :ny, ns:]
        self.T_ud, self.T_uv = full[:, ny:, :ns], full[:, ny:, ns:]

    # ----------------------------------------------------------------------------------------
    def nominal(self) -> dict[str, float]:
        """The diagram's values of the swept parameters."""
        return {
            p: self.diagram.block(b).parameters[q]
            for p, (b, q) in zip(self.parameters, self._refs, strict=True)
        }

    def evaluate(
        self, values: Mapping[str, float] | None = None, gradient: bool = False
    ) -> SweepPoint:
        """RMS of every output with some swept parameters changed (others nominal).

        Parameters
        ----------
        values : mapping ``"block.parameter" -> value``, optional
            Keys must be among `parameters`.
        gradient : bool
            Also return d rms / d parameter for every swept parameter (analytic).
        """
        vals = self.nominal()
        unknown = sorted(set(values or {}) - set(vals))
        if unknown:
            raise PerformanceError(f"parameters {unknown} are not swept; swept: {list(vals)}")
        vals.update(values or {})
        blocks = self._rebuilt(vals)
        f, w = self.f_hz, self.weights
        H = self._stacked(blocks, f)
        nu = self.T_uv.shape[1]
        eye = np.eye(nu)[None]
        Z = np.linalg.solve(eye - self.T_uv @ H, self.T_ud)
        T = self.T_yd + (self.T_yv @ H) @ Z
        S_list = [
            self._spectra[g.name]
            if g.name in self._spectra
            else evaluate_spectrum(_group(g, blocks), f)
            for g in self.groups
        ]
        variance = w @ sum(
            _diag_quad(T[:, :, s], S, T[:, :, s]) for S, s in zip(S_list, self.slices, strict=True)
        )
        rms = np.sqrt(variance)
        if not gradient:
            return SweepPoint(dict(vals), self.output_names, rms, variance)
        W = np.swapaxes(
            np.linalg.solve(np.swapaxes(eye - H @ self.T_uv, 1, 2), np.swapaxes(self.T_yv, 1, 2)),
            1, 2,
        )  # fmt: skip
        dvar = np.zeros((rms.size, len(self.parameters)))
        for k, (name, param) in enumerate(self._refs):
            block = blocks[name]
            if block.is_source:
                gi = next(i for i, g in enumerate(self.groups) if g.source == name)
                s = self.slices[gi]
                dS = block.spectrum_derivative(f, param)
                dvar[:, k] = w @ _diag_quad(T[:, :, s], dS, T[:, :, s])
                continue
            dH = block.response_derivative(f, param)
            dT = W[:, :, self._v_off[name]] @ (dH @ Z[:, self._u_off[name]])
            dvar[:, k] = w @ sum(
                2 * _diag_quad(dT[:, :, s], S, T[:, :, s])
                for S, s in zip(S_list, self.slices, strict=True)
            )
        with np.errstate(divide="ignore", invalid="ignore"):
            drms = np.where(rms[:, None] > 0, dvar / (2 * rms[:, None]), 0.0)
        return SweepPoint(dict(vals), self.output_names, rms, variance, drms, dvar)

    def _rebuilt(self, vals: Mapping[str, float]) -> dict[str, Block]:
        per_block: dict[str, dict[str, float]] = {}
        for p, (b, q) in zip(self.parameters, self._refs, strict=True):
            per_block.setdefault(b, {})[q] = vals[p]
        return {b: self.diagram.block(b).with_parameters(**kw) for b, kw in per_block.items()}

    def _stacked(self, blocks: Mapping[str, Block], f: np.ndarray) -> np.ndarray:
        nv, nu = self.T_yv.shape[2], self.T_uv.shape[1]
        H = np.zeros((f.size, nv, nu), dtype=complex)
        for name in self.blocks:
            H[:, self._v_off[name], self._u_off[name]] = blocks[name].response(f)
        return H


def _group(group, blocks: Mapping[str, Block]):
    """The stochastic group with the rebuilt source's spectrum (if its source is swept)."""
    if group.source in blocks:
        from dataclasses import replace

        return replace(group, spectrum=blocks[group.source].spectrum)
    return group


def _diag_quad(X: np.ndarray, S: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """``Re diag(X S Y^H)`` per frequency, ``(nf, ny)``."""
    return np.sum((X @ S) * np.conj(Y), axis=2).real


def _parse(diagram: Diagram, ref: str) -> tuple[str, str]:
    if not isinstance(ref, str) or ref.count(".") != 1:
        raise PerformanceError(f"parameter reference must be 'block.parameter', got {ref!r}")
    name, param = ref.split(".")
    if name not in diagram.block_names:
        raise PerformanceError(
            f"no block {name!r} in {diagram.name}; blocks: {diagram.block_names}"
        )
    block = diagram.block(name)
    if param not in block.parameters:
        raise PerformanceError(
            f"block {name!r} has no parameter {param!r}; it has {sorted(block.parameters)}"
        )
    return name, param
