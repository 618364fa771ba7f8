"""Content-addressed cache of FE sensitivities and reanalysis bases (as
`tpf_sci.structure.fe_cache`).

Two kinds of ``.npz`` file, numpy arrays only (sparse matrices as their CSC/CSR arrays):

- ``sens_<key>.npz``: an `FESensitivities` (nominal reduced K, M and reduction, dK/ds, dM/ds,
  the Nelson mode and eigenvalue derivatives, d inertia/ds). Its key is the sha256 of
  `SENS_VERSION`, the FE solution's key (structural fields and options), a digest of the modes'
  eigenvalues and shapes (so a dense and a sparse solve of the same design never share a file),
  the fields and the difference step.
- ``basis_<key>.npz``: the `ReducedBasis` arrays and ``complete_to_hz``; key from `BASIS_VERSION`,
  the sensitivities key and the cutoff. Loading a basis loads its sensitivities file too.

Files are written atomically and verified on reading (stored key, every array's shape, finite
values); a file that fails is recomputed and overwritten. Bump the versions whenever
`models.structure.sensitivity` or `models.structure.reduced` change their results.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from models.structure.reduced import ReducedBasis
from models.structure.sensitivity import ModalSensitivity
from tpf_sci.cache import CacheError, read_npz, write_npz_atomic

__all__ = [
    "BASIS_VERSION",
    "SENS_VERSION",
    "basis_key",
    "load_basis",
    "load_sensitivities",
    "save_basis",
    "save_sensitivities",
    "sensitivities_key",
]

#: Version of the sensitivity code; part of every sensitivities key.
SENS_VERSION = "tpf_sci.sens/1"
#: Version of the reduced-basis code; part of every basis key.
BASIS_VERSION = "tpf_sci.basis/2"


def _sha(*parts: object) -> str:
    h = hashlib.sha256()
    for part in parts:
        data = np.ascontiguousarray(part).tobytes() if isinstance(part, np.ndarray) else repr(part)
        h.update(data if isinstance(data, bytes) else data.encode())
        h.update(b"|")
    return h.hexdigest()


def sensitivities_key(solution, fields: Sequence[str], rel_step: float) -> str:
    """Key of the sensitivities of an `FESolution` to scale factors on ``fields``."""
    modes = solution.modes
    return _sha(
        SENS_VERSION, solution.key, modes.omega, modes.shapes, tuple(fields), float(rel_step)
    )


def basis_key(sens_key: str, complete_to_hz: float, drop_tol: float) -> str:
    """Key of the reduced basis built from the sensitivities ``sens_key`` with ``drop_tol``."""
    return _sha(BASIS_VERSION, sens_key, float(complete_to_hz), float(drop_tol))


# --- sparse matrices as arrays ---------------------------------------------------------------


def _pack(name: str, A, out: dict[str, np.ndarray]) -> None:
    A = sp.csc_matrix(A)
    out[f"{name}.data"], out[f"{name}.indices"] = A.data, A.indices.astype(np.int64)
    out[f"{name}.indptr"] = A.indptr.astype(np.int64)
    out[f"{name}.shape"] = np.array(A.shape, dtype=np.int64)


def _unpack(path, name: str, a: Mapping[str, np.ndarray], shape: tuple[int, int]) -> sp.csc_matrix:
    try:
        parts = [a[f"{name}.{p}"] for p in ("data", "indices", "indptr", "shape")]
    except KeyError as exc:
        raise CacheError(f"{path}: missing array {exc}") from None
    data, indices, indptr, stored = parts
    if tuple(stored) != shape or indptr.shape != (shape[1] + 1,) or data.shape != indices.shape:
        raise CacheError(f"{path}: sparse matrix {name} is inconsistent")
    if not np.all(np.isfinite(data)):
        raise CacheError(f"{path}: {name} holds non-finite values")
    try:
        return sp.csc_matrix((data, indices, indptr), shape=shape)
    except ValueError as exc:
        raise CacheError(f"{path}: sparse matrix {name}: {exc}") from None


def _check(path, a: Mapping[str, np.ndarray], key: str, shapes: Mapping[str, tuple]) -> None:
    missing = ({"key"} | set(shapes)) - set(a)
    if missing:
        raise CacheError(f"{path}: missing arrays {sorted(missing)}")
    if a["key"].shape != () or str(a["key"]) != key:
        raise CacheError(f"{path}: stored key does not match {key}")
    for name, shape in shapes.items():
        if a[name].shape != shape:
            raise CacheError(f"{path}: {name} has shape {a[name].shape}, expected {shape}")
        if a[name].dtype.kind == "f" and not np.all(np.isfinite(a[name])):
            raise CacheError(f"{path}: {name} holds non-finite values")


# --- FE sensitivities ------------------------------------------------------------------------


def save_sensitivities(path: str | Path, sens, key: str) -> None:
    """Write an `FESensitivities` atomically."""
    m = sens.matrices
    arrays = {
        "key": np.array(key),
        "fields": np.array(sens.fields, dtype=str),
        "retained": np.asarray(m.retained, dtype=np.int64),
        "shapes": sens.shapes,
        "d_inertia": sens.d_inertia,
        "eigenvalues": sens.modal[0].eigenvalues,
        "d_eigenvalues": np.array([ms.d_eigenvalues for ms in sens.modal]),
        "d_shapes": np.array([ms.d_shapes for ms in sens.modal]),
    }
    for name, A in (("K", m.K), ("M", m.M), ("T", m.T)):
        _pack(name, A, arrays)
    for i, (dk, dm) in enumerate(zip(sens.dK, sens.dM, strict=True)):
        _pack(f"dK{i}", dk, arrays)
        _pack(f"dM{i}", dm, arrays)
    write_npz_atomic(path, arrays)


def load_sensitivities(path: str | Path, key: str):
    """Read and verify an `FESensitivities`; `CacheError` if unreadable, stale or inconsistent."""
    from tpf_sci.studies.trades.fe import FESensitivities, StructuralMatrices

    a = read_npz(path)
    if "fields" not in a or "shapes" not in a or "T.shape" not in a or a["shapes"].ndim != 2:
        raise CacheError(f"{path}: not a sensitivities file")
    nf, (n, m), n_full = a["fields"].size, a["shapes"].shape, int(a["T.shape"][0])
    _check(
        path,
        a,
        key,
        {
            "fields": (nf,),
            "retained": (n,),
            "d_inertia": (nf, 3),
            "eigenvalues": (m,),
            "d_eigenvalues": (nf, m),
            "d_shapes": (nf, n, m),
        },
    )
    K, M = (_unpack(path, name, a, (n, n)) for name in ("K", "M"))
    T = sp.csr_matrix(_unpack(path, "T", a, (n_full, n)))
    dK = tuple(_unpack(path, f"dK{i}", a, (n, n)) for i in range(nf))
    dM = tuple(_unpack(path, f"dM{i}", a, (n, n)) for i in range(nf))
    modal = tuple(
        ModalSensitivity(a["d_eigenvalues"][i], a["d_shapes"][i], a["eigenvalues"])
        for i in range(nf)
    )
    return FESensitivities(
        tuple(str(f) for f in a["fields"]),
        StructuralMatrices(K, M, T, a["retained"]),
        dK,
        dM,
        modal,
        a["shapes"],
        a["d_inertia"],
    )


# --- reduced bases ---------------------------------------------------------------------------


def save_basis(path: str | Path, basis: ReducedBasis, key: str) -> None:
    """Write a `ReducedBasis` atomically."""
    write_npz_atomic(
        path,
        {
            "key": np.array(key),
            "V": basis.V,
            "k0": basis.k0,
            "m0": basis.m0,
            "dk": np.array(basis.dk),
            "dm": np.array(basis.dm),
            "n_rigid": np.array(basis.n_rigid, dtype=np.int64),
        },
    )


def load_basis(path: str | Path, key: str) -> ReducedBasis:
    """Read and verify a `ReducedBasis`; `CacheError` if unreadable, stale or inconsistent."""
    a = read_npz(path)
    if "V" not in a or "dk" not in a or a["V"].ndim != 2 or a["dk"].ndim != 3:
        raise CacheError(f"{path}: not a basis file")
    (n, nb), nf = a["V"].shape, a["dk"].shape[0]
    _check(
        path,
        a,
        key,
        {
            "V": (n, nb),
            "k0": (nb, nb),
            "m0": (nb, nb),
            "dk": (nf, nb, nb),
            "dm": (nf, nb, nb),
            "n_rigid": (),
        },
    )
    return ReducedBasis(a["V"], a["k0"], a["m0"], list(a["dk"]), list(a["dm"]), int(a["n_rigid"]))
