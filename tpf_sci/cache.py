"""Where the caches live and how their ``.npz`` files are written and read.

Shared by the FE solution cache (`tpf_sci.structure.fe_cache`) and the Cmatrix cache
(`tpf_sci.optics.cmatrix_cache`). Files hold numpy arrays only: written with `numpy.savez` to a
uniquely named temporary file in the target directory and moved into place with `os.replace`
(`blocks.atomic.write_atomic`: atomic, so a reader never sees a partial file), read with
``allow_pickle=False``.

Directory: the ``directory`` argument, else the environment variable ``TPF_SCI_CACHE``, else
``.tpf_cache/`` in the current working directory.
"""

from __future__ import annotations

import os
import warnings
import zipfile
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from blocks.atomic import write_atomic

__all__ = [
    "ENV_VAR",
    "CacheError",
    "CacheWarning",
    "cache_dir",
    "load_or_build",
    "read_npz",
    "write_npz_atomic",
]

#: Environment variable overriding the default cache directory.
ENV_VAR = "TPF_SCI_CACHE"
_DEFAULT_DIR = ".tpf_cache"


class CacheError(ValueError):
    """A cache file that is unreadable or does not match its key (the message says which)."""


class CacheWarning(UserWarning):
    """A cache file was unreadable or stale and is being rebuilt (the message says which)."""


def cache_dir(directory: str | os.PathLike | None = None) -> Path:
    """The cache directory: argument, else ``$TPF_SCI_CACHE``, else ``./.tpf_cache``."""
    if directory is not None:
        return Path(directory)
    return Path(os.environ.get(ENV_VAR) or Path.cwd() / _DEFAULT_DIR)


def write_npz_atomic(path: str | os.PathLike, arrays: Mapping[str, np.ndarray]) -> None:
    """Write ``arrays`` to ``path`` atomically (mode 0o666 less the umask); the directory must
    exist."""
    write_atomic(path, lambda fh: np.savez(fh, **arrays))


def read_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """All arrays of an ``.npz`` file (no pickle); `CacheError` if it cannot be read."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise CacheError(f"{path}: unreadable cache file ({exc})") from exc


def load_or_build(
    prefix: str,
    key: str,
    directory: str | os.PathLike | None,
    load: Callable[[Path, str], object],
    build: Callable[[], object],
    save: Callable[[Path, object, str], None],
):
    """``load(path, key)`` from ``<cache dir>/<prefix>_<key>.npz``; when the file is absent,
    or unreadable or stale (a `CacheError`, reported as a `CacheWarning`), ``build()`` the
    value and ``save(path, value, key)`` it."""
    path = cache_dir(directory) / f"{prefix}_{key}.npz"
    if path.exists():
        try:
            return load(path, key)
        except CacheError as exc:
            warnings.warn(f"{exc}; recomputing it", CacheWarning, stacklevel=3)
    value = build()
    path.parent.mkdir(parents=True, exist_ok=True)
    save(path, value, key)
    return value
