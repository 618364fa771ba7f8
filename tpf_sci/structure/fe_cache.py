"""Content-addressed cache of the spacecraft FE solution (modes, critical-node rows, mass).

The key is the sha256 of the repr of the design, constants and `StructureOptions` field values
(`dataclasses.asdict`), the mass options and `CODE_VERSION`; bump `CODE_VERSION` whenever the
generators or the FE code change their results. A solution is one ``.npz`` file (numpy arrays
only: written with `numpy.savez`, read with ``allow_pickle=False``), written to a temporary file in
the cache directory and moved into place with `os.replace` (atomic). On reading, the stored key and
every array's shape are checked; a file that cannot be read or fails the checks is rebuilt.

Directory and file handling: `tpf_sci.cache` (argument, else ``$TPF_SCI_CACHE``, else
``./.tpf_cache``).
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np

from models.structure import Modes, mass_properties, solve_modes
from tpf_sci.cache import (
    ENV_VAR,
    CacheError,
    cache_dir,
    load_or_build,
    read_npz,
    write_npz_atomic,
)
from tpf_sci.design.diagnose import check_flexible, user_terms
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.structure.spacecraft import StructureOptions, build_spacecraft
from tpf_sci.wiring import non_structural_fields

__all__ = [
    "CODE_VERSION",
    "ENV_VAR",
    "CacheError",
    "FESolution",
    "cache_dir",
    "cache_key",
    "fe_solution",
    "load_solution",
    "save_solution",
    "solve_spacecraft",
]

#: Version of the code that produces a solution; part of every key (2: the Lanczos eigen-solver,
#: whose shapes of nearly repeated modes differ from ARPACK's within their common subspace).
CODE_VERSION = "tpf_sci.fe/2"
#: Fields that cannot change the FE model (control, disturbance, optics-only, requirements; from
#: the block declarations, `tpf_sci.wiring`): left out of the cache key, so a control trade
#: reuses the cached modes. Any other field, including one added later, is part of the key.
NON_STRUCTURAL_FIELDS = non_structural_fields()


@dataclass(frozen=True)
class FESolution:
    """The FE results the integrated model needs.

    Attributes
    ----------
    key : str
        The cache key (hex sha256) of the inputs.
    modes : Modes
        Normal modes up to ``constants.f_max_hz`` (full DOF shapes, mass-normalised).
    critical_nodes : Mapping[str, int]
        Node id per critical-node name (`Spacecraft.critical_nodes`).
    critical_rows : ndarray, shape (n_critical, 6, n_modes)
        Mode-shape rows (x, y, z, rx, ry, rz) of the critical nodes, in `critical_nodes` order.
    mass : float
        Total mass, kg.
    center : ndarray, shape (3,)
        Centre of mass, m.
    inertia : ndarray, shape (3, 3)
        Inertia tensor about the centre of mass, kg m^2.
    """

    key: str
    modes: Modes
    critical_nodes: Mapping[str, int]
    critical_rows: np.ndarray
    mass: float
    center: np.ndarray
    inertia: np.ndarray

    def rows(self, name: str) -> np.ndarray:
        """Mode-shape rows of a critical node, shape (6, n_modes)."""
        names = list(self.critical_nodes)
        if name not in names:
            raise KeyError(f"unknown critical node {name!r}; known: {names}")
        return self.critical_rows[names.index(name)]


def cache_key(
    design: DesignVector,
    constants: ConstantsVector,
    options: StructureOptions | None = None,
    beam_mass: str = "consistent",
    shell_mass: str = "consistent",
) -> str:
    """Hex sha256 of the structural field values, the mass options and `CODE_VERSION`.

    Fields in `NON_STRUCTURAL_FIELDS` are left out (they do not change the FE model).
    """
    options = options or StructureOptions()
    text = repr(
        (
            CODE_VERSION,
            _structural(design),
            _structural(constants),
            dataclasses.asdict(options),
            beam_mass,
            shell_mass,
        )
    )
    return hashlib.sha256(text.encode()).hexdigest()


def _structural(vector: DesignVector | ConstantsVector) -> dict:
    return {k: v for k, v in dataclasses.asdict(vector).items() if k not in NON_STRUCTURAL_FIELDS}


def solve_spacecraft(
    design: DesignVector,
    constants: ConstantsVector,
    options: StructureOptions | None = None,
    beam_mass: str = "consistent",
    shell_mass: str = "consistent",
    solver: str = "auto",
) -> FESolution:
    """Build the spacecraft and solve its modes up to ``constants.f_max_hz`` (no cache);
    ``solver`` as in `models.structure.solve_modes`.

    Raises
    ------
    DesignError
        A degenerate structure (modes collapsed to zero or beyond the band, stiffness or masses
        beyond double precision), naming the fields to change (`tpf_sci.design.diagnose`).
    """
    options = options or StructureOptions()
    sc = build_spacecraft(design, constants, options)
    with user_terms(design, constants):
        modes = solve_modes(
            sc.model, constants.f_max_hz, beam_mass=beam_mass, shell_mass=shell_mass, solver=solver
        )
    check_flexible(modes, design, constants)
    props = mass_properties(sc.model, beam_mass=beam_mass, shell_mass=shell_mass)
    rows = np.array([modes.at(nid) for nid in sc.critical_nodes.values()])
    return FESolution(
        key=cache_key(design, constants, options, beam_mass, shell_mass),
        modes=modes,
        critical_nodes=sc.critical_nodes,
        critical_rows=rows,
        mass=props.mass,
        center=np.asarray(props.center),
        inertia=np.asarray(props.inertia),
    )


def fe_solution(
    design: DesignVector,
    constants: ConstantsVector,
    options: StructureOptions | None = None,
    directory: str | Path | None = None,
    beam_mass: str = "consistent",
    shell_mass: str = "consistent",
) -> FESolution:
    """The FE solution from the cache, solving and storing it when absent or unreadable."""
    key = cache_key(design, constants, options, beam_mass, shell_mass)
    return load_or_build(
        "fe",
        key,
        directory,
        load_solution,
        lambda: solve_spacecraft(design, constants, options, beam_mass, shell_mass),
        lambda path, solution, _key: save_solution(path, solution),
    )


def save_solution(path: str | Path, solution: FESolution) -> None:
    """Write a solution atomically (temporary file in the same directory, then `os.replace`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    m = solution.modes
    arrays = {
        "key": np.array(solution.key),
        "frequencies_hz": m.frequencies_hz,
        "omega": m.omega,
        "shapes": m.shapes,
        "node_ids": np.array(m.node_ids, dtype=np.int64),
        "n_rigid": np.array(m.n_rigid, dtype=np.int64),
        "critical_names": np.array(list(solution.critical_nodes), dtype=str),
        "critical_ids": np.array(list(solution.critical_nodes.values()), dtype=np.int64),
        "critical_rows": solution.critical_rows,
        "mass": np.array(solution.mass),
        "center": solution.center,
        "inertia": solution.inertia,
    }
    write_npz_atomic(path, arrays)


def load_solution(path: str | Path, key: str) -> FESolution:
    """Read and verify a solution; `CacheError` if unreadable, of another key or inconsistent."""
    arrays = read_npz(path)
    _verify(path, arrays, key)
    names = [str(s) for s in arrays["critical_names"]]
    modes = Modes(
        arrays["frequencies_hz"],
        arrays["omega"],
        arrays["shapes"],
        tuple(int(n) for n in arrays["node_ids"]),
        int(arrays["n_rigid"]),
    )
    return FESolution(
        key=key,
        modes=modes,
        critical_nodes=MappingProxyType(
            dict(zip(names, (int(n) for n in arrays["critical_ids"]), strict=True))
        ),
        critical_rows=arrays["critical_rows"],
        mass=float(arrays["mass"]),
        center=arrays["center"],
        inertia=arrays["inertia"],
    )


def _verify(path: str | Path, a: dict[str, np.ndarray], key: str) -> None:
    missing = {
        "key",
        "frequencies_hz",
        "omega",
        "shapes",
        "node_ids",
        "n_rigid",
        "critical_names",
        "critical_ids",
        "critical_rows",
        "mass",
        "center",
        "inertia",
    } - set(a)
    if missing:
        raise CacheError(f"{path}: missing arrays {sorted(missing)}")
    if a["key"].shape != () or str(a["key"]) != key:
        raise CacheError(f"{path}: stored key does not match {key}")
    n_modes, n_nodes, n_crit = a["frequencies_hz"].size, a["node_ids"].size, a["critical_ids"].size
    expected = {
        "frequencies_hz": (n_modes,),
        "omega": (n_modes,),
        "shapes": (6 * n_nodes, n_modes),
        "n_rigid": (),
        "critical_names": (n_crit,),
        "critical_rows": (n_crit, 6, n_modes),
        "mass": (),
        "center": (3,),
        "inertia": (3, 3),
    }
    for name, shape in expected.items():
        if a[name].shape != shape:
            raise CacheError(f"{path}: {name} has shape {a[name].shape}, expected {shape}")
    for name in ("frequencies_hz", "omega", "shapes", "critical_rows", "mass", "center", "inertia"):
        if not np.all(np.isfinite(a[name])):
            raise CacheError(f"{path}: {name} holds non-finite values")
