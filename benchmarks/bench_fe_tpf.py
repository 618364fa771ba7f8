"""Time the nominal TPF SCI structural model: build, assembly, eigen solution to f_max (278 Hz).

The eigen solution is timed by the former solver (ARPACK, ``solver="arpack"``) and the current
one (Sturm-checked Lanczos, ``solver="sparse"``) in the same run: CPU (``time.process_time``)
and wall time, their ratio, the machine load (``os.getloadavg``) before and after each, and how
far the two solutions differ (frequencies, mode subspaces, residuals). Both end in the same
Rayleigh-Ritz step (about 0.5 s here; the former solver used per-vector Rayleigh quotients).
Then the mass breakdown against thesis Table 7.2, modes 7-18 against Table 7.1.

Run: ``.venv/bin/python benchmarks/bench_fe_tpf.py``. OpenBLAS threads are limited to one (set
before numpy loads), the project's default.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time
from collections.abc import Callable

import numpy as np

from models.structure import Modes, assemble, mass_properties, reduce, solve_modes
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.structure.mode_shapes import mode_table
from tpf_sci.structure.spacecraft import build_spacecraft

THESIS_MASS = {
    "truss": 585.0,
    "bus": 520.0,
    "combiner": 430.0,
    "RWA": 32.0,
    "collectors": 639.0,
    "total": 2206.0,
}
THESIS_MODES = {
    7: (1.2121, "1st bending about y-axis"),
    8: (1.243, "1st bending about z-axis"),
    9: (3.3983, "2nd bending about z-axis with mirror tilt"),
    10: (3.744, "2nd bending about y-axis"),
    11: (3.7939, "Torsion mode. Apertures 1&2 in phase, 3&4 in phase"),
    12: (4.437, "Torsion mode. Apertures 1&4 in phase, 2&3 in phase"),
}
#: Modes whose frequencies lie closer than this (relative) to a neighbour's count as repeated:
#: their individual shapes are not unique, only the subspace they span.
REPEATED_REL = 1e-4


def _timed(fn: Callable[[], Modes]) -> tuple[Modes, float, float, float, float]:
    """Result, CPU s, wall s, and the 1-minute load before and after."""
    load0 = os.getloadavg()[0]
    c0, w0 = time.process_time(), time.perf_counter()
    result = fn()
    c1, w1 = time.process_time(), time.perf_counter()
    return result, c1 - c0, w1 - w0, load0, os.getloadavg()[0]


def _compare(old: Modes, new: Modes, model) -> None:
    """Frequency differences, subspace overlap and residuals of two solutions of one model."""
    Kr, Mr, _, retained = reduce(model, *assemble(model))
    if old.n_modes != new.n_modes:
        print(f"  mode counts differ: {old.n_modes} (ARPACK) vs {new.n_modes} (Lanczos)")
        return
    r = old.n_rigid
    f_old, f_new = old.frequencies_hz[r:], new.frequencies_hz[r:]
    rel = np.abs(f_new - f_old) / f_old
    print(
        f"  frequencies: max rel. difference {rel.max():.1e} (median {np.median(rel):.1e}, "
        f"max above 10 Hz {rel[f_old > 10].max():.1e}); rigid modes exactly 0: "
        f"{bool(np.all(new.frequencies_hz[:r] == 0))}"
    )
    q_old, q_new = old.shapes[retained], new.shapes[retained]  # T is the identity there
    overlap = q_old.T @ (Mr @ q_new)
    sv = np.linalg.svd(overlap, compute_uv=False)
    print(f"  subspace of all modes: 1 - cos of the principal angles <= {1 - sv.min():.1e}")
    gaps = np.diff(f_old) / f_old[1:]
    simple = np.r_[True, gaps > REPEATED_REL] & np.r_[gaps > REPEATED_REL, True]
    diag = np.abs(np.diag(overlap)[r:])
    print(
        f"  {simple.sum()} simple flexible modes: 1 - |phi_old^T M phi_new| max "
        f"{np.max(1 - diag[simple]):.1e}; {np.count_nonzero(~simple)} in nearly repeated groups"
    )
    for name, m, q in (("ARPACK", old, q_old), ("Lanczos", new, q_new)):
        Kq, Mq = Kr @ q[:, r:], Mr @ q[:, r:]
        res = np.linalg.norm(Kq - Mq * m.omega[r:] ** 2, axis=0) / np.linalg.norm(Kq, axis=0)
        ortho = np.abs(q.T @ (Mr @ q) - np.eye(m.n_modes)).max()
        print(
            f"  {name:<8} max rel. residual |K phi - w^2 M phi| / |K phi| {res.max():.1e}, "
            f"max |phi^T M phi - I| {ortho:.1e}"
        )


def _eigen_benchmark(model, f_max_hz: float) -> Modes:
    """Old and new eigen solution timed side by side; returns the new one."""
    runs = {}
    for name, solver in (("ARPACK (old)", "arpack"), ("Lanczos (new)", "sparse")):
        runs[name] = _timed(lambda s=solver: solve_modes(model, f_max_hz, solver=s))
        modes, cpu, wall, l0, l1 = runs[name]
        print(
            f"  eigen solve {name:<14} CPU {cpu:6.2f} s  wall {wall:6.2f} s  "
            f"({modes.n_modes} modes <= {f_max_hz} Hz; load {l0:.2f} -> {l1:.2f})"
        )
    (old, c_old, w_old, *_), (new, c_new, w_new, *_) = runs.values()
    print(
        f"  speed-up old / new: CPU {c_old / c_new:.2f}x, wall {w_old / w_new:.2f}x "
        f"({os.cpu_count()} CPUs, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']})"
    )
    _compare(old, new, model)
    return new


def main() -> None:
    design, constants = DesignVector(), ConstantsVector()
    t0 = time.perf_counter()
    sc = build_spacecraft(design, constants)
    t1 = time.perf_counter()
    K, _ = assemble(sc.model, beam_mass="consistent")
    t2 = time.perf_counter()
    print(f"nominal spacecraft: {len(sc.model.node_ids)} nodes, {K.shape[0]} DOF")
    print(f"  build        {t1 - t0:7.2f} s")
    print(f"  assembly     {t2 - t1:7.2f} s")
    modes = _eigen_benchmark(sc.model, constants.f_max_hz)
    props = mass_properties(sc.model)
    print("\nmass breakdown (kg)      ours    thesis Table 7.2")
    for name, mass in sc.mass_breakdown().items():
        print(f"  {name:<12} {mass:12.1f} {THESIS_MASS[name]:9.0f}")
    print(f"  FE mass matrix total {props.mass:8.1f}")
    print("\nmode   ours (Hz)  thesis (Hz)  ours / thesis description")
    for k, f, text in mode_table(sc, modes, range(6, 18)):
        thesis_f, thesis_text = THESIS_MODES.get(k, (float("nan"), ""))
        print(f"  {k:<3} {f:10.4f} {thesis_f:11.4f}   {text}")
        if thesis_text:
            print(f"  {'':<3} {'':10} {'':11}   thesis: {thesis_text}")


if __name__ == "__main__":
    main()
