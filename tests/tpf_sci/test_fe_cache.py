"""FE solution cache: key, location, round trip, corruption and stale-file rebuild."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.structure import fe_cache
from tpf_sci.structure.fe_cache import (
    CacheError,
    cache_dir,
    cache_key,
    fe_solution,
    load_solution,
    save_solution,
    solve_spacecraft,
)
from tpf_sci.structure.spacecraft import StructureOptions

# a small model (4 bays, res 2, modes to 8 Hz) keeps every solve to about a second
DESIGN = DesignVector(n_bays=4, element_radius=0.01016, frame_width=1.0, frame_height=1.0)
CONSTANTS = ConstantsVector(mesh_res=2, f_max_hz=8.0)


@pytest.fixture
def counted(monkeypatch):
    """Count the real solves done through the cache."""
    calls = []
    real = fe_cache.solve_spacecraft

    def solve(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(fe_cache, "solve_spacecraft", solve)
    return calls


def _only_file(directory: Path) -> Path:
    files = list(directory.iterdir())
    assert len(files) == 1 and files[0].suffix == ".npz", files  # no temporary left behind
    return files[0]


def test_key_depends_on_every_input():
    base = cache_key(DESIGN, CONSTANTS)
    assert len(base) == 64 and base == cache_key(DESIGN, CONSTANTS, StructureOptions())
    assert cache_key(DESIGN.replace(truss_modulus=70e9), CONSTANTS) != base
    assert cache_key(DESIGN, CONSTANTS.replace(mesh_res=4)) != base
    # control and disturbance fields do not change the FE model: same key, modes reused
    assert cache_key(DESIGN.replace(isolator_corner_hz=3.0), CONSTANTS) == base
    assert cache_key(DESIGN, CONSTANTS.replace(modal_damping=0.002)) == base
    assert cache_key(DESIGN, CONSTANTS, StructureOptions(hexapod_strut_radius=0.02)) != base
    assert cache_key(DESIGN, CONSTANTS, beam_mass="lumped") != base


def test_cache_directory_argument_env_and_default(tmp_path, monkeypatch):
    monkeypatch.delenv(fe_cache.ENV_VAR, raising=False)
    monkeypatch.chdir(tmp_path)
    assert cache_dir() == tmp_path / ".tpf_cache"
    monkeypatch.setenv(fe_cache.ENV_VAR, str(tmp_path / "env"))
    assert cache_dir() == tmp_path / "env"
    assert cache_dir(tmp_path / "arg") == tmp_path / "arg"


def test_round_trip_is_exact(tmp_path, counted):
    first = fe_solution(DESIGN, CONSTANTS, directory=tmp_path)
    second = fe_solution(DESIGN, CONSTANTS, directory=tmp_path)
    assert len(counted) == 1  # the second call read the file
    _only_file(tmp_path)
    for name in ("frequencies_hz", "omega", "shapes"):
        assert np.array_equal(getattr(first.modes, name), getattr(second.modes, name))
    assert first.modes.node_ids == second.modes.node_ids
    assert dict(first.critical_nodes) == dict(second.critical_nodes)
    assert np.array_equal(first.critical_rows, second.critical_rows)
    assert second.mass == first.mass
    assert np.array_equal(second.inertia, first.inertia)
    assert np.array_equal(second.rows("bus"), second.modes.at(second.critical_nodes["bus"]))


def test_solution_content():
    sol = solve_spacecraft(DESIGN, CONSTANTS)
    f = sol.modes.frequencies_hz
    assert np.all(f[:6] == 0.0) and 0 < f[6] and f[-1] <= 8.0
    assert sol.critical_rows.shape == (11, 6, f.size)
    with pytest.raises(KeyError, match="nowhere"):
        sol.rows("nowhere")


def test_truncated_file_is_rebuilt(tmp_path, counted):
    first = fe_solution(DESIGN, CONSTANTS, directory=tmp_path)
    path = _only_file(tmp_path)
    good = path.read_bytes()
    path.write_bytes(good[: len(good) // 3])
    with pytest.raises(CacheError, match="unreadable"):
        load_solution(path, cache_key(DESIGN, CONSTANTS))
    again = fe_solution(DESIGN, CONSTANTS, directory=tmp_path)
    assert len(counted) == 2
    reread = load_solution(path, cache_key(DESIGN, CONSTANTS))  # rewritten and readable
    assert len(path.read_bytes()) == len(good)
    for sol in (again, reread):  # a fresh Lanczos solve agrees to ~1e-8
        assert np.allclose(sol.modes.frequencies_hz, first.modes.frequencies_hz, rtol=1e-6)


def test_garbage_and_wrong_key_are_rebuilt(tmp_path, counted):
    key = cache_key(DESIGN, CONSTANTS)
    path = tmp_path / f"fe_{key}.npz"
    path.write_bytes(b"not a zip file")
    fe_solution(DESIGN, CONSTANTS, directory=tmp_path)
    assert len(counted) == 1
    # a valid file stored under this name but for another key is stale
    other = solve_spacecraft(DESIGN, CONSTANTS.replace(f_max_hz=6.0))
    save_solution(path, other)
    with pytest.raises(CacheError, match="key"):
        load_solution(path, key)
    fe_solution(DESIGN, CONSTANTS, directory=tmp_path)
    assert len(counted) == 2
    assert load_solution(path, key).key == key


def test_inconsistent_shapes_are_rejected(tmp_path):
    sol = solve_spacecraft(DESIGN, CONSTANTS)
    path = tmp_path / "x.npz"
    save_solution(path, sol)
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["critical_rows"] = arrays["critical_rows"][:, :, :-1]
    with path.open("wb") as fh:
        np.savez(fh, **arrays)
    with pytest.raises(CacheError, match="critical_rows"):
        load_solution(path, sol.key)


@pytest.mark.slow
def test_nominal_full_solution_through_the_cache(tmp_path):
    """The nominal model to 278 Hz (about a minute or more): cutoff respected, rows consistent."""
    sol = fe_solution(DesignVector(), ConstantsVector(), directory=tmp_path)
    f = sol.modes.frequencies_hz
    assert f.size > 100 and f[-1] <= 278.0 and np.all(np.diff(f) >= 0)
    assert f[6] == pytest.approx(1.2121, rel=0.10)
    for name, nid in sol.critical_nodes.items():
        assert np.array_equal(sol.rows(name), sol.modes.at(nid))
    again = fe_solution(DesignVector(), ConstantsVector(), directory=tmp_path)
    assert np.array_equal(again.modes.shapes, sol.modes.shapes)
