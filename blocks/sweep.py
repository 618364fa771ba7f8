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

One swept `ChannelFilter` (the same scalar filter ``h(f)`` on every channel, as the isolator):
``H = h I``, and with the eigen-decomposition ``T_uv = V diag(lambda) V^-1`` per frequency::

    T = T_yd + P diag(e) Q,   e_i = h / (1 - h lambda_i),   P = T_yv V,   Q = V^-1 T_ud

so the variance is a quadratic form in ``e`` whose coefficients (``T_yd S T_yd^H``,
``P (Q S T_yd^H)`` and ``P (Q S Q^H) P^H``, per output and frequency) are formed once; a point
then costs a few products of size ``n_f n_y n^2`` instead of a solve and a spectral product per
frequency, and ``de_i/dp = d_i^2 dh/dp`` with ``d_i = 1 / (1 - h lambda_i)`` gives the gradient.
It is used when those coefficients fit in ``memory_bytes`` and ``V`` is well conditioned
(`SCALAR_PATH_MAX_COND`); otherwise, and for several blocks or source parameters, the general
solve. Both agree to rounding (tested).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from blocks import Block, ChannelFilter, Diagram, FrequencyGrid, PerformanceError
from blocks.frequency import (
    DEFAULT_MEMORY_BYTES,
    Column,
    chunk_size,
    chunks,
    compile_diagram,
    compose,
    output_signals,
)
from blocks.lines import reject_lines
from blocks.performance import (
    diag_quadratic,
    evaluate_spectrum,
    group_slices,
    stochastic_groups,
    trapezoid_weights,
)

__all__ = ["SCALAR_PATH_MAX_COND", "BlockSweep", "SweepPoint"]

#: Largest condition number of the eigenvector matrices of ``T_uv`` for the scalar-filter path.
SCALAR_PATH_MAX_COND = 1e6


@dataclass(frozen=True)
class SweepPoint:
    """RMS (and its gradient) of every output at one set of parameter values, SI units.

    Attributes
    ----------
    values : parameter values, ``"block.parameter" -> value``
    output_names : labels of rows
    rms, variance : (ny,)
    d_rms, d_variance : (ny, n_parameters) or None, columns in `BlockSweep.parameters` order
    psd : (nf, ny) or None
        One-sided auto-PSD of every output on the sweep's grid (``variance`` is its trapezoid
        integral), when asked for (``evaluate(..., psd=True)``).
    """

    values: Mapping[str, float]
    output_names: tuple[str, ...]
    rms: np.ndarray
    variance: np.ndarray
    d_rms: np.ndarray | None = None
    d_variance: np.ndarray | None = None
    psd: np.ndarray | None = None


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
        reject_lines(self.groups, f"sweep of {diagram.name}")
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
        self._scalar = self._scalar_path(memory_bytes)

    @property
    def uses_scalar_path(self) -> bool:
        """Whether points are evaluated by the scalar-filter quadratic form (module notes)."""
        return self._scalar is not None

    def _scalar_path(self, memory_bytes: float) -> _ScalarFilterForm | None:
        if self.sources or len(self.blocks) != 1:
            return None
        block = self.diagram.block(self.blocks[0])
        ny, n = self.T_yv.shape[1], self.T_uv.shape[1]
        if (
            not isinstance(block, ChannelFilter)
            or _ScalarFilterForm.nbytes(self.f_hz.size, ny, n) > memory_bytes
        ):
            return None
        lam, V = np.linalg.eig(self.T_uv)
        if not np.all(np.isfinite(lam)) or np.linalg.cond(V).max() > SCALAR_PATH_MAX_COND:
            return None
        Q = np.linalg.solve(V, self.T_ud)
        groups = [
            (self.T_yd[:, :, sl], Q[:, :, sl], self._spectra[g.name])
            for g, sl in zip(self.groups, self.slices, strict=True)
        ]
        return _ScalarFilterForm(lam, self.T_yv @ V, groups, self.weights)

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
        self, values: Mapping[str, float] | None = None, gradient: bool = False, psd: bool = False
    ) -> SweepPoint:
        """RMS of every output with some swept parameters changed (others nominal).

        Parameters
        ----------
        values : mapping ``"block.parameter" -> value``, optional
            Keys must be among `parameters`.
        gradient : bool
            Also return d rms / d parameter for every swept parameter (analytic).
        psd : bool
            Also return the auto-PSD of every output per frequency (``SweepPoint.psd``).
        """
        vals = self.nominal()
        unknown = sorted(set(values or {}) - set(vals))
        if unknown:
            raise PerformanceError(f"parameters {unknown} are not swept; swept: {list(vals)}")
        vals.update(values or {})
        blocks = self._rebuilt(vals)
        if self._scalar is not None:
            return self._scalar_point(vals, blocks[self.blocks[0]], gradient, psd)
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
        density = sum(
            diag_quadratic(T[:, :, s], S) for S, s in zip(S_list, self.slices, strict=True)
        )
        variance = w @ density
        rms = np.sqrt(variance)
        psd_out = density if psd else None
        if not gradient:
            return SweepPoint(dict(vals), self.output_names, rms, variance, psd=psd_out)
        W = np.swapaxes(
            np.linalg.solve(np.swapaxes(eye - H @ self.T_uv, 1, 2), np.swapaxes(self.T_yv, 1, 2)),
            1,
            2,
        )
        dvar = np.zeros((rms.size, len(self.parameters)))
        for k, (name, param) in enumerate(self._refs):
            block = blocks[name]
            if block.is_source:
                gi = next(i for i, g in enumerate(self.groups) if g.source == name)
                s = self.slices[gi]
                dS = block.spectrum_derivative(f, param)
                dvar[:, k] = w @ diag_quadratic(T[:, :, s], dS)
                continue
            dH = block.response_derivative(f, param)
            dT = W[:, :, self._v_off[name]] @ (dH @ Z[:, self._u_off[name]])
            dvar[:, k] = w @ sum(
                2 * diag_quadratic(dT[:, :, s], S, T[:, :, s])
                for S, s in zip(S_list, self.slices, strict=True)
            )
        with np.errstate(divide="ignore", invalid="ignore"):
            drms = np.where(rms[:, None] > 0, dvar / (2 * rms[:, None]), 0.0)
        return SweepPoint(dict(vals), self.output_names, rms, variance, drms, dvar, psd_out)

    def _scalar_point(self, vals, block: ChannelFilter, gradient: bool, psd: bool) -> SweepPoint:
        form = self._scalar
        h = block.scalar_response(self.f_hz)
        d = 1.0 / (1.0 - h[:, None] * form.lam)
        e = h[:, None] * d
        variance = form.variance(e)
        rms = np.sqrt(variance)
        psd_out = form.density(e) if psd else None
        if not gradient:
            return SweepPoint(dict(vals), self.output_names, rms, variance, psd=psd_out)
        dvar = np.column_stack(
            [
                form.d_variance(e, d**2 * block.response_derivative(self.f_hz, q)[:, :1, 0])
                for _, q in self._refs
            ]
        )
        with np.errstate(divide="ignore", invalid="ignore"):
            drms = np.where(rms[:, None] > 0, dvar / (2 * rms[:, None]), 0.0)
        return SweepPoint(dict(vals), self.output_names, rms, variance, drms, dvar, psd_out)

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


class _ScalarFilterForm:
    """The variance as a quadratic form in ``e`` (module notes), coefficients weighted by the
    trapezoid rule and laid out for one matrix-vector product per point: the cross term ``b``
    (ny, nf n) and the quadratic term ``c`` on the pairs ``i <= j`` only (ny, nf n(n+1)/2, it is
    Hermitian in ``i, j``), off-diagonal pairs counted twice."""

    def __init__(self, lam, P, groups, w) -> None:
        """``groups``: per independent stochastic group ``(T_yd, Q, S)``, its columns of
        ``T_yd`` and ``Q`` and its PSD (the terms are linear in S, so they add up)."""
        nf, ny, n = P.shape
        self.lam, self.w = lam, w
        self.pairs = np.triu_indices(n)
        i, j = self.pairs
        a_f, cross, M = (
            np.zeros((nf, ny)),
            np.zeros((nf, n, ny), complex),
            np.zeros((nf, n, n), complex),
        )
        for T_yd, Q, S in groups:
            QS = Q @ S
            a_f += diag_quadratic(T_yd, S)
            cross += QS @ np.conj(np.swapaxes(T_yd, 1, 2))
            M += QS @ np.conj(np.swapaxes(Q, 1, 2))
        self.a_f, self.a = a_f, w @ a_f
        self.b = (2 * np.einsum("f,foi,fio->ofi", w, P, cross)).reshape(ny, nf * n)
        c = P[:, :, i] * M[:, None, i, j] * np.conj(P[:, :, j]) * np.where(i == j, 1.0, 2.0)
        self.c = np.ascontiguousarray(np.swapaxes(c * w[:, None, None], 0, 1)).reshape(ny, -1)

    @staticmethod
    def nbytes(nf: int, ny: int, n: int) -> int:
        """Memory of the coefficients, bytes."""
        return 16 * nf * ny * (n + n * (n + 1) // 2)

    def variance(self, e: np.ndarray) -> np.ndarray:
        i, j = self.pairs
        quad = self.c @ (e[:, i] * np.conj(e[:, j])).ravel()
        return self.a + (self.b @ e.ravel()).real + quad.real

    def density(self, e: np.ndarray) -> np.ndarray:
        """``(nf, ny)`` auto-PSD per frequency: the terms of `variance` before the frequency
        sum, divided by the (positive) trapezoid weights."""
        nf, ny = self.a_f.shape
        i, j = self.pairs
        pairs = e[:, i] * np.conj(e[:, j])
        cross = np.einsum("ofk,fk->fo", self.b.reshape(ny, nf, -1), e).real
        quad = np.einsum("ofk,fk->fo", self.c.reshape(ny, nf, -1), pairs).real
        return self.a_f + (cross + quad) / self.w[:, None]

    def d_variance(self, e: np.ndarray, de: np.ndarray) -> np.ndarray:
        i, j = self.pairs
        d_pairs = de[:, i] * np.conj(e[:, j]) + e[:, i] * np.conj(de[:, j])
        return (self.b @ de.ravel()).real + (self.c @ d_pairs.ravel()).real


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
