"""Time-domain simulation of a diagram: modal blocks per mode, the other blocks in state space.

`discretize` turns a diagram into a discrete-time model of step ``dt`` without forming the
dense interconnected state matrix:

- each mode of a modal block (``modal_terms``: ``q'' + 2 zeta w q' + w^2 q = B u``, ``y = C q``)
  is a 2-state system discretised exactly (rigid modes included, ``w = 0``);
- every other block's realization is split into the weakly connected parts of its ``A``
  (each chain of a shaping filter, each channel of a filter bank) and each part is
  discretised exactly;
- the blocks exchange their signals as first-order holds (piecewise linear between samples):
  block ``b`` with input ``v`` advances as ``x+ = Phi x + Ga v_k + Gb v_{k+1}``, which is
  exact for inputs linear over the step. The interconnection ``v = P y + E e`` with
  ``y = C x + D v`` is then one linear system per step in the outputs ``y_{k+1}``, solved with a
  matrix factored once (`DiscreteDiagram.coupling`), so feedback loops and algebraic
  paths (gains, sums) are closed exactly at every sample.

The only approximation is the hold: a signal of angular frequency ``w`` passes each
block-to-block link with a relative error of about ``(w dt)^2 / 12`` (the triangle hold's
``sinc^2(w dt / 2)``), which sets ``dt``. Stochastic sources (`blocks.SourceBlock` with a shaping
filter) are driven by unit white noise (one-sided PSD 1 per Hz, intensity 1/2) held constant
over each step, samples of variance ``1 / (2 dt)``; sources listed as ``driven`` and the
diagram's exported inputs take prescribed signals instead (`DiscreteDiagram.run`).

The per-step work is sparse: ``O(modes x ports)`` for a modal block and ``O(sum n_part^2)``
for the rest, against ``O(n^2)`` for a dense propagation of the interconnected model (what
``control.forced_response`` does; `benchmarks/bench_timesim.py` compares them).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from blocks.block import Block
from blocks.diagram import Diagram
from blocks.frequency import is_modal, modal_terms

__all__ = ["DiscreteDiagram", "SimulationError", "TimeHistory", "discretize"]

Exogenous = Callable[[np.ndarray], np.ndarray]
"""``e(t) -> (len(t), n_exogenous)``: prescribed signals at times ``t`` (s)."""


class SimulationError(ValueError):
    """Bad input to the time-domain simulation; the message names the field and value."""


@dataclass(frozen=True)
class TimeHistory:
    """Recorded outputs of a simulation.

    Attributes
    ----------
    t : (n,) times, s
    outputs : (n, n_out) exported outputs, SI
    output_names : names of the columns
    """

    t: np.ndarray
    outputs: np.ndarray
    output_names: tuple[str, ...]

    def rms(self, start_s: float = 0.0) -> np.ndarray:
        """RMS of each output over ``t >= start_s``, shape (n_out,)."""
        keep = self.t >= start_s
        return np.sqrt(np.mean(self.outputs[keep] ** 2, axis=0))


@dataclass(frozen=True)
class _Part:
    """The FOH discretisation of one group of states: ``x+ = Phi x + Ga v + Gb v+ + Gn n``."""

    states: np.ndarray  # global state indices
    inputs: np.ndarray  # global input (v) indices
    noise: np.ndarray  # global noise indices
    Phi: np.ndarray
    Ga: np.ndarray
    Gb: np.ndarray
    Gn: np.ndarray


@dataclass(frozen=True)
class DiscreteDiagram:
    """A diagram discretised at step ``dt`` (see the module notes); build with `discretize`.

    One step works on ``z = [x; y; e; n]`` (states, block outputs, exogenous signals, noise
    held over the step)::

        xi = advance @ z_k                     # Phi x + Ga (P y + E e) + Gn n
        y+ = coupling @ (C @ xi + H e+)        # the interconnection, closed exactly
        x+ = xi + inject @ [y+; e+]            # Gb (P y+ + E e+)

    Attributes
    ----------
    dt : step, s
    output_names : exported outputs, in diagram order
    exogenous_names : prescribed signals (driven source outputs, then exported inputs)
    noise_names : unit-white-noise inputs of the stochastic sources' shaping filters
    n_states : number of states
    n_outputs : number of block outputs ``y`` (all blocks)
    """

    dt: float
    output_names: tuple[str, ...]
    exogenous_names: tuple[str, ...]
    noise_names: tuple[str, ...]
    n_states: int
    n_outputs: int
    advance: sp.csr_matrix | np.ndarray
    inject: sp.csr_matrix | np.ndarray
    C: sp.csr_matrix | np.ndarray
    coupling: np.ndarray
    H: np.ndarray
    initial: np.ndarray
    rows: np.ndarray  # exported outputs = y[rows]

    def run(
        self,
        n_steps: int,
        exogenous: Exogenous | None = None,
        rng: np.random.Generator | None = None,
        record_every: int = 1,
        chunk: int = 2048,
        progress: Callable[[int], None] | None = None,
    ) -> TimeHistory:
        """Simulate ``n_steps`` steps from rest (``x = 0``) at ``t = 0``.

        Parameters
        ----------
        n_steps : int
            Steps of ``dt``.
        exogenous : callable, optional
            ``e(t) -> (len(t), n_exogenous)`` prescribed signals; required when the diagram
            has any (`exogenous_names`).
        rng : numpy Generator, optional
            Source of the white noise; None holds the noise at zero (deterministic run).
        record_every : int
            Keep every ``record_every``-th sample (``t = 0`` included).
        chunk : int
            Steps per batch of exogenous signals and noise.
        progress : callable, optional
            Called with the number of steps done after each batch.
        """
        n_steps = _count("n_steps", n_steps, 1)
        record_every = _count("record_every", record_every, 1)
        n_x, n_y = self.n_states, self.n_outputs
        n_e, n_n = len(self.exogenous_names), len(self.noise_names)
        if n_e and exogenous is None:
            raise SimulationError(f"exogenous signals needed for {list(self.exogenous_names)}")
        z = np.zeros(n_x + n_y + n_e + n_n)
        ye = z[n_x : n_x + n_y + n_e]
        e0 = self._exogenous(exogenous, np.zeros(1), n_e)[0]
        z[n_x : n_x + n_y] = self.initial @ e0  # x = 0: only the feedthrough
        z[n_x + n_y : n_x + n_y + n_e] = e0
        t_rec, out = [0.0], [z[n_x + self.rows]]
        scale = 1.0 / np.sqrt(2.0 * self.dt)
        done = 0
        while done < n_steps:
            m = min(chunk, n_steps - done)
            t = (done + 1 + np.arange(m)) * self.dt
            e = self._exogenous(exogenous, t, n_e)
            He = e @ self.H.T
            noise = np.zeros((m, n_n)) if rng is None else rng.standard_normal((m, n_n)) * scale
            for i in range(m):
                z[n_x + n_y + n_e :] = noise[i]
                xi = self.advance @ z
                z[n_x + n_y : n_x + n_y + n_e] = e[i]
                z[n_x : n_x + n_y] = self.coupling @ (self.C @ xi + He[i])
                z[:n_x] = xi + self.inject @ ye
                if (done + i + 1) % record_every == 0:
                    t_rec.append(t[i])
                    out.append(z[n_x + self.rows])
            done += m
            if progress is not None:
                progress(done)
        return TimeHistory(np.asarray(t_rec), np.asarray(out), self.output_names)

    @staticmethod
    def _exogenous(func: Exogenous | None, t: np.ndarray, n_e: int) -> np.ndarray:
        if not n_e:
            return np.zeros((t.size, 0))
        e = np.asarray(func(t), dtype=float)
        if e.shape != (t.size, n_e):
            raise SimulationError(
                f"exogenous signals must have shape ({t.size}, {n_e}), got {e.shape}"
            )
        return e


def discretize(diagram: Diagram, dt: float, driven: Sequence[str] = ()) -> DiscreteDiagram:
    """The diagram discretised at step ``dt`` (see the module notes).

    Parameters
    ----------
    diagram : Diagram
        A valid diagram; every block needs a realization or the modal protocol.
    dt : float
        Step, s (> 0).
    driven : sequence of str
        Source blocks whose outputs are prescribed signals (`DiscreteDiagram.run`'s
        ``exogenous``, first, in this order); the other sources are their shaping filters
        driven by white noise.

    Raises
    ------
    SimulationError
        Bad ``dt``, an unknown or non-source ``driven`` name, a stochastic source without a
        shaping filter, or a block with neither a realization nor modes.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise SimulationError(f"dt must be a finite step > 0 s, got {dt!r}")
    diagram.validate()
    names = {b.name for b in diagram.sources}
    bad = [n for n in driven if n not in names]
    if bad:
        raise SimulationError(f"driven {bad} are not sources of {diagram.name}: {sorted(names)}")
    layout = _Layout(diagram, tuple(driven))
    parts, C, G, F = [], [], [], []
    for block in diagram.blocks:
        p, c, g, f = _block_parts(block, layout, dt)
        parts += p
        C.append(c)
        G.append(g)
        F.append(f)
    Phi_Ga, Gb, Gn = _step_matrices(parts, layout)
    n_x = layout.n_x
    Phi, Ga = Phi_Ga[:, :n_x], Phi_Ga[:, n_x:]
    C_all, F_all = sp.csr_matrix(sp.vstack(C)), sp.csr_matrix(sp.vstack(F))
    G_all = sp.csr_matrix(sp.vstack(G)) + C_all @ Gb  # y+ = C xi + (D + C Gb) v+ + F e+
    P, E = layout.interconnection()
    K = np.linalg.inv(np.eye(layout.n_y) - (G_all @ P).toarray())
    H = (G_all @ sp.csr_matrix(E) + F_all).toarray()
    D_all = sp.csr_matrix(sp.vstack(G))
    initial = np.linalg.solve(
        np.eye(layout.n_y) - (D_all @ P).toarray(), (D_all @ sp.csr_matrix(E) + F_all).toarray()
    )
    return DiscreteDiagram(
        dt=float(dt),
        output_names=tuple(diagram.output_names),
        exogenous_names=tuple(layout.exogenous_names),
        noise_names=tuple(layout.noise_names),
        n_states=n_x,
        n_outputs=layout.n_y,
        advance=_operator(sp.hstack([Phi, Ga @ P, Ga @ E, Gn])),
        inject=_operator(sp.hstack([Gb @ P, Gb @ E])),
        C=_operator(C_all),
        coupling=K,
        H=H,
        initial=initial,
        rows=layout.exported_rows(),
    )


class _Layout:
    """Offsets of every block's outputs (y), inputs (v), states (x), noise and exogenous."""

    def __init__(self, diagram: Diagram, driven: tuple[str, ...]) -> None:
        self.diagram, self.driven = diagram, driven
        self.y, self.v, self.x, self.n, self.e = {}, {}, {}, {}, {}
        n_y = n_v = n_x = n_n = 0
        n_e = sum(diagram.block(d).n_outputs for d in driven)
        e_off = 0
        for d in driven:
            self.e[d], e_off = e_off, e_off + diagram.block(d).n_outputs
        self.exogenous_names = [s for d in driven for s in diagram.block(d).output_names]
        self.noise_names: list[str] = []
        for b in diagram.blocks:
            self.y[b.name], n_y = n_y, n_y + b.n_outputs
            self.v[b.name], n_v = n_v, n_v + b.n_inputs
            self.x[b.name] = n_x
            n_x += self._states(b)
            if b.is_source and b.name not in driven:
                if b.shaping is None:
                    raise SimulationError(
                        f"source {b.name!r} has no shaping filter: list it in driven= or give "
                        "it a filter"
                    )
                self.n[b.name], n_n = n_n, n_n + b.shaping.ninputs
                self.noise_names += b.noise_names
        self.export_e = {}
        for ex in diagram.exported_inputs:
            self.export_e[(ex.block, ex.port)] = n_e
            n_e += len(ex.names)
            self.exogenous_names += list(ex.names)
        self.n_y, self.n_v, self.n_x, self.n_n, self.n_e = n_y, n_v, n_x, n_n, n_e

    def _states(self, b: Block) -> int:
        if b.is_source:
            return 0 if b.name in self.driven else b.shaping.A.shape[0] if b.shaping else 0
        if is_modal(b):
            return 2 * modal_terms(b, np.ones(1))[0].shape[1]
        return b.realization()[0].shape[0]

    def interconnection(self) -> tuple[sp.csr_array, np.ndarray]:
        """``P`` (n_v, n_y) and ``E`` (n_v, n_e): ``v = P y + E e``."""
        d = self.diagram
        rows, cols = [], []
        for c in d.connections:
            src, dst = d.block(c.src_block), d.block(c.dst_block)
            for i, j in c.pairs:
                rows.append(self.v[dst.name] + dst.input_offset(c.dst_port) + j)
                cols.append(self.y[src.name] + src.output_offset(c.src_port) + i)
        P = sp.csr_array((np.ones(len(rows)), (rows, cols)), shape=(self.n_v, self.n_y))
        E = np.zeros((self.n_v, self.n_e))
        for ex in d.exported_inputs:
            blk, k = d.block(ex.block), self.export_e[(ex.block, ex.port)]
            for j in range(len(ex.names)):
                E[self.v[blk.name] + blk.input_offset(ex.port) + j, k + j] = 1.0
        return P, E

    def exported_rows(self) -> np.ndarray:
        d = self.diagram
        rows = []
        for ex in d.exported_outputs:
            blk = d.block(ex.block)
            rows += [
                self.y[blk.name] + blk.output_offset(ex.port) + i for i in range(len(ex.names))
            ]
        return np.asarray(rows, dtype=int)


def _block_parts(block: Block, lay: _Layout, dt: float):
    """The block's parts and its rows of ``C`` (n_out x n_x), ``G`` (x n_v), ``F`` (x n_e)."""
    ny = block.n_outputs
    C = sp.lil_array((ny, lay.n_x))
    G = sp.lil_array((ny, lay.n_v))
    F = sp.lil_array((ny, lay.n_e))
    x0 = lay.x[block.name]
    if block.is_source and block.name in lay.driven:
        for i in range(ny):
            F[i, lay.e[block.name] + i] = 1.0
        return [], C, G, F
    if is_modal(block):
        parts, Cm = _modal_parts(block, lay, dt)
        n = Cm.shape[1]
        C[:, x0 : x0 + 2 * n] = np.hstack([Cm, np.zeros_like(Cm)])
        return parts, C, G, F
    if block.is_source:
        A, B, Cb, Db = block.realization()
        if np.any(Db != 0):
            raise SimulationError(
                f"source {block.name!r}: its shaping filter passes white noise straight to its "
                "output (D != 0): infinite variance"
            )
        v_idx, n_idx = np.zeros(0, int), lay.n[block.name] + np.arange(B.shape[1])
    else:
        A, B, Cb, Db = block.realization()
        v_idx, n_idx = lay.v[block.name] + np.arange(block.n_inputs), np.zeros(0, int)
        G[:, v_idx] = Db
    if A.size:
        C[:, x0 : x0 + A.shape[0]] = Cb
    return _state_parts(A, B, x0, v_idx, n_idx, dt), C, G, F


def _modal_parts(block: Block, lay: _Layout, dt: float) -> tuple[list[_Part], np.ndarray]:
    """Modes as 2-state parts ``(q, q')``: exact FOH of ``q'' = -w^2 q - 2 zeta w q' + B u``."""
    _, Cm, Bm = modal_terms(block, np.ones(1))
    w = 2 * np.pi * np.asarray(block.natural_frequencies_hz, float)
    zeta = np.asarray(block.damping_ratios, float)
    if w.size != Bm.shape[0]:
        raise SimulationError(
            f"block {block.name!r}: {w.size} natural frequencies for {Bm.shape[0]} modes"
        )
    n, m = w.size, Bm.shape[1]
    M = np.zeros((n, 4, 4))
    M[:, 0, 1] = dt
    M[:, 1, 0] = -(w**2) * dt
    M[:, 1, 1] = -2 * zeta * w * dt
    M[:, 1, 2] = dt
    M[:, 2, 3] = 1.0
    Ex = scipy.linalg.expm(M)
    Phi, g1, g2 = Ex[:, :2, :2], Ex[:, :2, 2], Ex[:, :2, 3]
    x0, v_idx = lay.x[block.name], lay.v[block.name] + np.arange(m)
    parts = [
        _Part(
            states=x0 + np.array([k, n + k]),
            inputs=v_idx,
            noise=np.zeros(0, int),
            Phi=Phi[k],
            Ga=np.outer(g1[k] - g2[k], Bm[k]),
            Gb=np.outer(g2[k], Bm[k]),
            Gn=np.zeros((2, 0)),
        )
        for k in range(n)
    ]
    return parts, Cm


def _state_parts(
    A: np.ndarray, B: np.ndarray, x0: int, v_idx: np.ndarray, n_idx: np.ndarray, dt: float
) -> list[_Part]:
    """Exact FOH discretisation of each weakly connected part of ``A``.

    The columns of ``B`` are the block inputs ``v_idx`` (first-order hold) or, for a source,
    its noise inputs ``n_idx`` (held constant over the step: ``Gn`` is the ZOH integral).
    """
    if not A.size:
        return []
    n_comp, label = connected_components(sp.csr_array(A != 0), directed=True, connection="weak")
    parts = []
    for c in range(n_comp):
        s = np.flatnonzero(label == c)
        used = np.flatnonzero(np.any(B[s] != 0, axis=0))
        k, m = s.size, used.size
        M = np.zeros((k + 2 * m, k + 2 * m))
        M[:k, :k] = A[np.ix_(s, s)] * dt
        M[:k, k : k + m] = B[np.ix_(s, used)] * dt
        M[k : k + m, k + m :] = np.eye(m)
        Ex = scipy.linalg.expm(M)
        Phi, g1, g2 = Ex[:k, :k], Ex[:k, k : k + m], Ex[:k, k + m :]
        none = np.zeros((k, 0))
        if n_idx.size:
            parts.append(_Part(x0 + s, np.zeros(0, int), n_idx[used], Phi, none, none, g1))
        else:
            parts.append(_Part(x0 + s, v_idx[used], np.zeros(0, int), Phi, g1 - g2, g2, none))
    return parts


def _step_matrices(parts: list[_Part], lay: _Layout):
    """Sparse ``[Phi Ga]`` (n_x x (n_x + n_v)), ``Gb`` (n_x x n_v), ``Gn`` (n_x x n_noise)."""
    rows, cols, vals = [], [], []
    rb, cb, vb = [], [], []
    rn, cn, vn = [], [], []
    for p in parts:
        r = np.repeat(p.states, p.states.size)
        rows.append(r)
        cols.append(np.tile(p.states, p.states.size))
        vals.append(p.Phi.ravel())
        if p.inputs.size:
            r = np.repeat(p.states, p.inputs.size)
            rows.append(r)
            cols.append(lay.n_x + np.tile(p.inputs, p.states.size))
            vals.append(p.Ga.ravel())
            rb.append(r)
            cb.append(np.tile(p.inputs, p.states.size))
            vb.append(p.Gb.ravel())
        if p.noise.size:
            rn.append(np.repeat(p.states, p.noise.size))
            cn.append(np.tile(p.noise, p.states.size))
            vn.append(p.Gn.ravel())

    def build(r, c, v, shape):
        if not r:
            return sp.csr_array(shape)
        return sp.csr_array(
            (np.concatenate(v), (np.concatenate(r), np.concatenate(c))), shape=shape
        )

    return (
        build(rows, cols, vals, (lay.n_x, lay.n_x + lay.n_v)),
        build(rb, cb, vb, (lay.n_x, lay.n_v)),
        build(rn, cn, vn, (lay.n_x, lay.n_n)),
    )


DENSE_ENTRIES = 40_000
"""Step matrices up to this many entries (or at least a quarter full) are stored dense: a BLAS
matrix-vector product then costs less than the sparse product's call overhead."""


def _operator(M: sp.spmatrix) -> sp.csr_matrix | np.ndarray:
    M = sp.csr_matrix(M)
    size = M.shape[0] * M.shape[1]
    return M.toarray() if size <= DENSE_ENTRIES or M.nnz >= size / 4 else M


def _count(name: str, value: int, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise SimulationError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)
