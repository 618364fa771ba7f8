"""Cmatrix cache: key, exact round trip, corrupt and stale files, atomic writes."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from tpf_sci import cache
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.optics import cmatrix_cache
from tpf_sci.optics.cmatrix import Cmatrix, compute_cmatrix
from tpf_sci.optics.cmatrix_cache import (
    OPTICAL_CONSTANTS_FIELDS,
    OPTICAL_DESIGN_FIELDS,
    cached_cmatrix,
    cmatrix_key,
    load_cmatrix,
    save_cmatrix,
)
from tpf_sci.optics.layout import LayoutOptions, optical_trains
from tpf_sci.vocabulary import OUTPUTS

DESIGN, CONSTANTS = DesignVector(), ConstantsVector()
KEY = cmatrix_key(DESIGN, CONSTANTS)


@pytest.fixture(scope="module")
def fresh() -> Cmatrix:
    return compute_cmatrix(DESIGN, CONSTANTS)


@pytest.fixture
def counted(monkeypatch):
    """Count the ray-traced computations done through the cache."""
    calls = []
    real = cmatrix_cache.compute_cmatrix

    def compute(*args, **kwargs):
        calls.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(cmatrix_cache, "compute_cmatrix", compute)
    return calls


def _only_file(directory: Path) -> Path:
    files = list(directory.iterdir())
    assert [f.name for f in files] == [f"cmatrix_{KEY}.npz"], files  # no temporary left behind
    return files[0]


def _perturbed(value):
    """A different valid value of a field (the fields' validity rules allow all of these)."""
    if isinstance(value, tuple):
        return tuple(1.1 * v for v in value)
    if isinstance(value, int):
        return value + 2
    return 1.1 * value + 0.01


def _layout_values(design: DesignVector, constants: ConstantsVector) -> list:
    """Everything `compute_cmatrix` reads of the design: the optical trains, as exact numbers."""
    out = []
    for train in optical_trains(design, constants):
        out += [train.aperture, train.nodes, [tuple(p) for p in train.pivots]]
        for obj in (*train.surfaces, train.beam):
            out.append(type(obj).__name__)
            out += [
                tuple(np.ravel(v)) if isinstance(v, np.ndarray) else v for v in vars(obj).values()
            ]
    return out


def test_fields_outside_the_key_do_not_change_the_layout():
    """Every field the key leaves out, including fields added later, is perturbed here."""
    reference = _layout_values(DESIGN, CONSTANTS)
    for vector, keyed in ((DESIGN, OPTICAL_DESIGN_FIELDS), (CONSTANTS, OPTICAL_CONSTANTS_FIELDS)):
        names = {f.name for f in dataclasses.fields(vector)}
        assert set(keyed) <= names
        for name in sorted(names - set(keyed)):
            changed = dataclasses.replace(vector, **{name: _perturbed(getattr(vector, name))})
            design, constants = (changed, CONSTANTS) if vector is DESIGN else (DESIGN, changed)
            assert cmatrix_key(design, constants) == KEY, name
            assert _layout_values(design, constants) == reference, name


def test_key_follows_optical_fields_and_options():
    assert len(KEY) == 64
    assert cmatrix_key(DESIGN.replace(isolator_corner_hz=3.0), CONSTANTS) == KEY
    assert cmatrix_key(DESIGN, CONSTANTS.replace(modal_damping=0.002)) == KEY
    changed = [
        (DESIGN.replace(primary_roc=7.1), CONSTANTS, {}),
        (DESIGN.replace(secondary_conic=-0.9), CONSTANTS, {}),
        (DesignVector.tapered(0.3), CONSTANTS, {}),
        (DesignVector.tapered(0.0, n_bays=20), CONSTANTS, {}),
        (DESIGN, CONSTANTS.replace(image_distance=2.5), {}),
        (DESIGN, CONSTANTS.replace(primary_standoff=0.6), {}),
        (DESIGN, CONSTANTS, {"tilt": "chief"}),
        (DESIGN, CONSTANTS, {"chief_ray": "fixed"}),
        (DESIGN, CONSTANTS, {"return_fold": "flat"}),
        (DESIGN, CONSTANTS, {"extra_fold_node": "own"}),
        (DESIGN, CONSTANTS, {"method": "central"}),
        (DESIGN, CONSTANTS, {"step": 1e-6}),
        (DESIGN, CONSTANTS, {"layout": LayoutOptions(roof_height=0.25)}),
    ]
    keys = {cmatrix_key(d, c, **kw) for d, c, kw in changed}
    assert len(keys) == len(changed) and KEY not in keys
    # one layout, two spellings: one key
    assert cmatrix_key(DESIGN, CONSTANTS, layout=LayoutOptions()) == KEY
    assert cmatrix_key(DESIGN, CONSTANTS, layout=LayoutOptions(chief_ray="fixed")) == (
        cmatrix_key(DESIGN, CONSTANTS, chief_ray="fixed")
    )
    with pytest.raises(TypeError, match="tilts"):
        cmatrix_key(DESIGN, CONSTANTS, tilts="chief")


def test_cache_hit_is_bit_identical_to_a_fresh_computation(tmp_path, counted, fresh):
    first = cached_cmatrix(DESIGN, CONSTANTS, tmp_path)
    second = cached_cmatrix(DESIGN, CONSTANTS, tmp_path)
    assert len(counted) == 1  # the second call read the file
    _only_file(tmp_path)
    assert second.matrix.dtype == np.float64
    assert np.array_equal(first.matrix, fresh.matrix)
    assert np.array_equal(second.matrix, fresh.matrix)
    assert second.rows == fresh.rows and second.columns == fresh.columns


def test_environment_variable_sets_the_directory(tmp_path, monkeypatch, counted, fresh):
    monkeypatch.setenv(cache.ENV_VAR, str(tmp_path))
    save_cmatrix(tmp_path / f"cmatrix_{KEY}.npz", fresh, KEY)
    assert np.array_equal(cached_cmatrix(DESIGN, CONSTANTS).matrix, fresh.matrix)
    assert counted == []


def test_corrupt_file_is_recomputed_and_replaced(tmp_path, counted, fresh):
    path = tmp_path / f"cmatrix_{KEY}.npz"
    path.write_bytes(b"not a zip file")
    assert np.array_equal(cached_cmatrix(DESIGN, CONSTANTS, tmp_path).matrix, fresh.matrix)
    assert len(counted) == 1
    assert np.array_equal(load_cmatrix(_only_file(tmp_path), KEY).matrix, fresh.matrix)


def _tampered(tmp_path: Path, fresh: Cmatrix, **arrays) -> Path:
    path = tmp_path / "c.npz"
    data = {
        "key": np.array(KEY),
        "matrix": fresh.matrix,
        "rows": np.array(fresh.rows),
        "columns": np.array(fresh.columns),
    } | arrays
    np.savez(path, **{k: v for k, v in data.items() if v is not None})
    return path


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"key": np.array("0" * 64)}, "stored key does not match"),
        ({"key": None}, "missing arrays ['key']"),
        ({"rows": np.array(OUTPUTS[::-1])}, "row or column names"),
        ({"matrix": np.full((15, 54), np.nan)}, "non-finite"),
        ({"matrix": np.zeros((15, 53))}, "shape"),
        ({"matrix": np.zeros((15, 54), dtype=np.float32)}, "float64"),
    ],
)
def test_mismatched_file_is_refused(tmp_path, fresh, change, needle):
    with pytest.raises(cache.CacheError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        load_cmatrix(_tampered(tmp_path, fresh, **change), KEY)


def test_stale_file_is_recomputed(tmp_path, counted, fresh):
    path = tmp_path / f"cmatrix_{KEY}.npz"
    save_cmatrix(path, Cmatrix(np.zeros((15, 54))), "0" * 64)
    assert np.array_equal(cached_cmatrix(DESIGN, CONSTANTS, tmp_path).matrix, fresh.matrix)
    assert len(counted) == 1


def test_failed_write_leaves_no_temporary_file(tmp_path, monkeypatch, fresh):
    def fail(*_args, **_kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(cache.np, "savez", fail)
    with pytest.raises(OSError, match="disk full"):
        save_cmatrix(tmp_path / f"cmatrix_{KEY}.npz", fresh, KEY)
    assert list(tmp_path.iterdir()) == []
