"""Time the nominal TPF SCI structural model: build, assembly, eigen solution to f_max (278 Hz).

Prints the timings, the mass breakdown against thesis Table 7.2, modes 7-12 against Table 7.1
and the number of modes below the cutoff. Run: ``.venv/bin/python benchmarks/bench_fe_tpf.py``.
"""

from __future__ import annotations

import time

from models.structure import assemble, mass_properties, solve_modes
from tpf_sci.design import ConstantsVector, DesignVector
from tpf_sci.spacecraft import build_spacecraft, mode_table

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


def main() -> None:
    design, constants = DesignVector(), ConstantsVector()
    t0 = time.perf_counter()
    sc = build_spacecraft(design, constants)
    t1 = time.perf_counter()
    K, _ = assemble(sc.model, beam_mass="consistent")
    t2 = time.perf_counter()
    modes = solve_modes(sc.model, constants.f_max_hz)
    t3 = time.perf_counter()
    props = mass_properties(sc.model)
    n_dof = K.shape[0]
    print(f"nominal spacecraft: {len(sc.model.node_ids)} nodes, {n_dof} DOF")
    print(f"  build        {t1 - t0:7.2f} s")
    print(f"  assembly     {t2 - t1:7.2f} s")
    print(f"  eigen solve  {t3 - t2:7.2f} s  ({modes.n_modes} modes <= {constants.f_max_hz} Hz)")
    print(f"  total        {t3 - t0:7.2f} s")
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
