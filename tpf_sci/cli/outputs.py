"""Output paths of the command line, checked before any computation.

Rules (the same for every command):

* a file output (``cmatrix --out``, ``nastran-deck --out``) needs an existing, writable parent
  directory and must not be a directory; an existing file is replaced only with ``--force``;
* a directory output (``report --out``, ``sweep --out``) must not be an existing file; it is
  created if missing (its parent must exist); files the command writes into it are replaced
  (they are the command's own outputs: ``report.txt``, ``table7_4.json``, figures, ``sweep.json``);
* the cache directory (``--cache`` or ``$TPF_SCI_CACHE``) must not be an existing file.

Files are then written atomically by `blocks.atomic.write_atomic` (a reader never sees a partial
file, an interrupted run leaves the old file, the mode is the usual ``0o666`` less the umask).
Standard library only.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = [
    "OutputError",
    "check_cache_dir",
    "check_output_dir",
    "check_output_file",
]


class OutputError(ValueError):
    """An output path that cannot be written (the message names the option and path)."""


def check_output_file(path: str | os.PathLike, option: str, force: bool = False) -> Path:
    """Check a file output before any computation; returns it as a `Path`.

    Raises
    ------
    OutputError
        The parent directory is missing or not writable, the path is a directory, or it exists
        and ``force`` is false.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a directory; give a file name")
    _check_parent(path, option)
    if path.exists() and not force:
        raise OutputError(f"{option} {path}: file exists; use --force to replace it")
    return path


def check_output_dir(path: str | os.PathLike, option: str) -> Path:
    """Check a directory output before any computation; returns it as a `Path`.

    Raises
    ------
    OutputError
        The path is an existing non-directory, or it is missing and its parent cannot hold it.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{option} {path}: is a file, not a directory")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputError(f"{option} {path}: directory is not writable")
        return path
    _check_parent(path, option)
    return path


def check_cache_dir(path: str | os.PathLike | None, env_var: str = "TPF_SCI_CACHE") -> None:
    """Refuse a cache location (``--cache`` or ``$TPF_SCI_CACHE``) that is an existing file."""
    option, value = (
        ("--cache", path) if path is not None else (f"${env_var}", os.environ.get(env_var))
    )
    if value and Path(value).exists() and not Path(value).is_dir():
        raise OutputError(f"{option} {value}: is a file; the cache must be a directory")


def _check_parent(path: Path, option: str) -> None:
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{option} {path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: directory {parent} is not writable")
