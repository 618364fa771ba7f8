"""Cache of FE sensitivities and reanalysis bases: a cached basis equals a fresh one, a second
call does no work, a corrupt or foreign file is recomputed (small model)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from models.structure import Modes
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import build_model
from tpf_sci.studies import basis_cache
from tpf_sci.studies.trades import fe, reanalysis_basis, reduced_modes

DESIGN, CONSTANTS = small_model()
FIELDS = ["truss_modulus"]


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return build_model(DESIGN, CONSTANTS, cache_dir=tmp_path_factory.mktemp("fe"))


@pytest.fixture
def counted(monkeypatch):
    """Count the Nelson sensitivity computations and the basis projections."""
    calls = []
    real_sens, real_basis = fe._fe_sensitivities, fe.reduced_basis

    def sens(*args, **kwargs):
        calls.append("sens")
        return real_sens(*args, **kwargs)

    def basis(*args, **kwargs):
        calls.append("basis")
        return real_basis(*args, **kwargs)

    monkeypatch.setattr(fe, "_fe_sensitivities", sens)
    monkeypatch.setattr(fe, "reduced_basis", basis)
    return calls


def _assert_same(a, b) -> None:
    """Every array of two `ReanalysisBasis` objects equal bit for bit."""
    assert a.fields == b.fields and a.complete_to_hz == b.complete_to_hz
    for name in ("V", "k0", "m0"):
        np.testing.assert_array_equal(getattr(a.basis, name), getattr(b.basis, name))
    np.testing.assert_array_equal(a.basis.dk, b.basis.dk)
    assert a.basis.n_rigid == b.basis.n_rigid
    sa, sb = a.sens, b.sens
    for A, B in [
        (sa.matrices.K, sb.matrices.K),
        (sa.matrices.M, sb.matrices.M),
        (sa.matrices.T, sb.matrices.T),
        *zip(sa.dK, sb.dK, strict=True),
        *zip(sa.dM, sb.dM, strict=True),
    ]:
        assert A.shape == B.shape and abs(A - B).max() == 0
    np.testing.assert_array_equal(sa.shapes, sb.shapes)
    np.testing.assert_array_equal(sa.d_inertia, sb.d_inertia)
    np.testing.assert_array_equal(sa.matrices.retained, sb.matrices.retained)
    for ma, mb in zip(sa.modal, sb.modal, strict=True):
        np.testing.assert_array_equal(ma.d_shapes, mb.d_shapes)
        np.testing.assert_array_equal(ma.d_eigenvalues, mb.d_eigenvalues)


def test_cached_basis_equals_a_fresh_one(model, tmp_path, counted):
    first = reanalysis_basis(model, FIELDS, cache_dir=tmp_path)
    assert counted == ["sens", "basis"]
    assert sorted(
        p.name.split("_")[0] for p in tmp_path.iterdir() if not p.name.startswith("fe_")
    ) == ["basis", "sens"]
    again = reanalysis_basis(model, FIELDS, cache_dir=tmp_path)
    assert counted == ["sens", "basis"]  # read, not recomputed
    _assert_same(first, again)
    # independent of the cache: the uncached Nelson computation and projection
    sens = fe.fe_sensitivities(
        fe.with_solution(model, _solution(model, first)), FIELDS, cache=False
    )
    fresh = fe.ReanalysisBasis(
        sens, fe.reduced_basis(sens, _solution(model, first).modes), first.complete_to_hz
    )
    _assert_same(fresh, again)
    ds = [-0.2]
    np.testing.assert_array_equal(
        reduced_modes(model, again, ds).frequencies_hz,
        reduced_modes(model, fresh, ds).frequencies_hz,
    )
    before = list(counted)
    coarse = reanalysis_basis(model, FIELDS, cache_dir=tmp_path, drop_tol=1e-2)
    assert counted == [*before, "basis"]  # the cached sensitivities, another basis file
    assert coarse.basis.size < again.basis.size


def _solution(model, basis):
    c = CONSTANTS.replace(f_max_hz=basis.complete_to_hz)
    return fe.structural_solution(DESIGN, c, model.options.structure)


@pytest.mark.parametrize("prefix", ["sens", "basis"])
@pytest.mark.parametrize("damage", ["truncate", "foreign"])
def test_corrupt_or_foreign_file_is_recomputed(model, tmp_path, counted, prefix, damage):
    first = reanalysis_basis(model, FIELDS, cache_dir=tmp_path)
    [path] = tmp_path.glob(f"{prefix}_*.npz")
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[:1000])
    else:  # a valid file of another key under this name
        other = next(p for p in tmp_path.glob("*.npz") if p != path and not p.name.startswith("fe"))
        path.write_bytes(other.read_bytes())
    counted.clear()
    again = reanalysis_basis(model, FIELDS, cache_dir=tmp_path)
    assert counted == [prefix]
    _assert_same(first, again)
    basis_cache.load_sensitivities(*_file_and_key(tmp_path, "sens"))  # rewritten and valid


def _file_and_key(directory: Path, prefix: str) -> tuple[Path, str]:
    [path] = directory.glob(f"{prefix}_*.npz")
    return path, path.stem.split("_", 1)[1]


def test_key_depends_on_fields_step_and_modes(model):
    sol = model.solution
    base = basis_cache.sensitivities_key(sol, FIELDS, 0.1)
    assert base == basis_cache.sensitivities_key(sol, tuple(FIELDS), 0.1)
    assert basis_cache.sensitivities_key(sol, ["truss_modulus", "mirror_modulus"], 0.1) != base
    assert basis_cache.sensitivities_key(sol, FIELDS, 0.05) != base
    # same design (same FE key), modes differing in the last bit (another solver): another file
    m = sol.modes
    shapes = m.shapes.copy()
    shapes[0, -1] = np.nextafter(shapes[0, -1], np.inf)
    other = dataclasses.replace(
        sol, modes=Modes(m.frequencies_hz, m.omega, shapes, m.node_ids, m.n_rigid)
    )
    assert other.key == sol.key
    assert basis_cache.sensitivities_key(other, FIELDS, 0.1) != base
    assert basis_cache.basis_key(base, 23.0, 1e-8) != basis_cache.basis_key(base, 23.5, 1e-8)
    assert basis_cache.basis_key(base, 23.0, 1e-8) != basis_cache.basis_key(base, 23.0, 1e-10)
