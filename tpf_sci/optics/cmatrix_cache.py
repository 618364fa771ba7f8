"""Content-addressed cache of the optical sensitivity matrix
(`tpf_sci.optics.cmatrix.compute_cmatrix`).

The Cmatrix depends on the design only through the optical layout (`tpf_sci.optics.layout.
optical_trains`): the mirror prescriptions and spacing (`OPTICAL_DESIGN_FIELDS`), the primary
heights, which follow the truss height at the apertures (``n_bays`` and ``frame_height``), and the
aperture positions, standoff and image distance (`OPTICAL_CONSTANTS_FIELDS`). The key is the
sha256 of the repr of those field values, every `compute_cmatrix` option (defaults filled in; the
effective `LayoutOptions`) and `CODE_VERSION`; bump `CODE_VERSION` whenever the ray tracer
(`models.optics`), the layout or `tpf_sci.optics.cmatrix` change their results. A field added to
`DesignVector` or `ConstantsVector` and read by the layout must be added to the field lists (the
tests perturb every other field and check that the layout does not change).

A matrix is one ``.npz`` file in the cache directory of `tpf_sci.cache` (shared with the FE
cache), written atomically. On reading, the stored key, the row and column names, the shape and
finiteness are checked; a file that cannot be read or fails a check is recomputed and replaced.
"""

from __future__ import annotations

import dataclasses
import hashlib
import inspect
import os
from functools import partial
from typing import Any

import numpy as np

from tpf_sci.cache import (
    CacheError,
    load_or_build,
    read_npz,
    write_npz_atomic,
)
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.optics.cmatrix import COLUMN_NAMES, Cmatrix, compute_cmatrix
from tpf_sci.optics.layout import LayoutOptions
from tpf_sci.vocabulary import OUTPUTS

__all__ = [
    "CODE_VERSION",
    "OPTICAL_CONSTANTS_FIELDS",
    "OPTICAL_DESIGN_FIELDS",
    "cached_cmatrix",
    "cmatrix_key",
    "load_cmatrix",
    "save_cmatrix",
]

#: Version of the code that produces a Cmatrix; part of every key.
CODE_VERSION = "tpf_sci.optics.cmatrix/1"
#: `DesignVector` fields the optical layout reads.
OPTICAL_DESIGN_FIELDS = (
    "n_bays",
    "frame_height",
    "primary_diameter",
    "primary_roc",
    "primary_conic",
    "secondary_diameter",
    "secondary_roc",
    "secondary_conic",
    "ps_separation",
)
#: `ConstantsVector` fields the optical layout reads.
OPTICAL_CONSTANTS_FIELDS = ("baseline", "n_apertures", "primary_standoff", "image_distance")
_LAYOUT_ARGUMENTS = ("chief_ray", "return_fold", "extra_fold_node")
_SIGNATURE = inspect.signature(compute_cmatrix)


def cmatrix_key(design: DesignVector, constants: ConstantsVector, **options: Any) -> str:
    """Hex sha256 of the optical fields, the `compute_cmatrix` options and `CODE_VERSION`.

    ``options`` are keyword arguments of `compute_cmatrix`; an unknown one raises `TypeError`.
    Equivalent spellings of one layout (``layout=LayoutOptions()`` or the defaults) give one key.
    """
    bound = _SIGNATURE.bind(design, constants, **options)
    bound.apply_defaults()
    args = dict(bound.arguments)
    del args["design"], args["constants"]
    layout = args.pop("layout") or LayoutOptions(**{k: args[k] for k in _LAYOUT_ARGUMENTS})
    for name in _LAYOUT_ARGUMENTS:
        del args[name]
    text = repr(
        (
            CODE_VERSION,
            {name: getattr(design, name) for name in OPTICAL_DESIGN_FIELDS},
            {name: getattr(constants, name) for name in OPTICAL_CONSTANTS_FIELDS},
            sorted(args.items()),
            dataclasses.asdict(layout),
        )
    )
    return hashlib.sha256(text.encode()).hexdigest()


def cached_cmatrix(
    design: DesignVector,
    constants: ConstantsVector,
    directory: str | os.PathLike | None = None,
    **options: Any,
) -> Cmatrix:
    """The Cmatrix from the cache, computing and storing it when absent or unreadable.

    Parameters
    ----------
    design, constants : DesignVector, ConstantsVector
    directory : path, optional
        Cache directory (default ``$TPF_SCI_CACHE`` or ``./.tpf_cache``, `tpf_sci.cache`).
    **options
        Keyword arguments of `compute_cmatrix` (tilt definition, chief ray, layout...).

    Returns
    -------
    Cmatrix
        Bit for bit the matrix ``compute_cmatrix(design, constants, **options)`` returns.
    """
    key = cmatrix_key(design, constants, **options)
    build = partial(compute_cmatrix, design, constants, **options)
    return load_or_build("cmatrix", key, directory, load_cmatrix, build, save_cmatrix)


def save_cmatrix(path: str | os.PathLike, cmatrix: Cmatrix, key: str) -> None:
    """Write a Cmatrix with its key atomically (the directory must exist)."""
    arrays = {
        "key": np.array(key),
        "matrix": cmatrix.matrix,
        "rows": np.array(cmatrix.rows),
        "columns": np.array(cmatrix.columns),
    }
    write_npz_atomic(path, arrays)


def load_cmatrix(path: str | os.PathLike, key: str) -> Cmatrix:
    """Read and verify a cached Cmatrix; `CacheError` if unreadable, of another key or invalid."""
    a = read_npz(path)
    missing = {"key", "matrix", "rows", "columns"} - set(a)
    if missing:
        raise CacheError(f"{path}: missing arrays {sorted(missing)}")
    if a["key"].shape != () or str(a["key"]) != key:
        raise CacheError(f"{path}: stored key does not match {key}")
    if tuple(map(str, a["rows"])) != OUTPUTS or tuple(map(str, a["columns"])) != COLUMN_NAMES:
        raise CacheError(f"{path}: row or column names differ from tpf_sci.optics.cmatrix's")
    if a["matrix"].dtype != np.float64:
        raise CacheError(f"{path}: matrix has dtype {a['matrix'].dtype}, expected float64")
    try:
        return Cmatrix(a["matrix"])
    except DesignError as exc:  # wrong shape or non-finite values
        raise CacheError(f"{path}: {exc}") from exc
