"""``make docs``: the Sphinx site builds with warnings as errors.

The sources are copied to a temporary directory (the build generates its API pages and notebook
copies beside them, which must not land in the repository) and built in a subprocess. The fast
build (default run) covers the pages, the notebooks without their outputs and the API of
``blocks``; the full build (``slow``) covers everything `make docs` does.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")
pytest.importorskip("numpydoc")
pytest.importorskip("myst_nb")

ROOT = Path(__file__).resolve().parents[1]
PAGES = ("index", "getting_started", "gap", "api", "notebooks")


def _build(tmp_path: Path, fast: bool) -> Path:
    src = tmp_path / "docs"
    shutil.copytree(
        ROOT / "docs",
        src,
        ignore=shutil.ignore_patterns(
            "_build", "_autosummary", "_generated", "notebooks", "api.rst"
        ),
    )
    env = {**os.environ, "TPF_SCI_DOCS_ROOT": str(ROOT), "TPF_SCI_DOCS_FAST": "1" if fast else ""}
    out = tmp_path / "html"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "sphinx",
            "-W",
            "--keep-going",
            "-q",
            "-b",
            "html",
            str(src),
            str(out),
        ],
        capture_output=True,
        text=True,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-5000:]
    return out


def _check_site(out: Path) -> None:
    for page in PAGES:
        assert (out / f"{page}.html").is_file(), page
    gap = (out / "gap.html").read_text()
    assert (
        "relay optics" in gap
    )  # the report's own text on the gap (tpf_sci.analysis.report.GAP_CAUSES)
    api = (out / "_autosummary" / "blocks.freqgrid.html").read_text()
    assert "GridSizeError" in api and "Parameters" in api  # numpydoc sections rendered
    assert (out / "notebooks" / "ch7_performance.html").is_file()


def test_docs_fast_build(tmp_path):
    _check_site(_build(tmp_path, fast=True))


@pytest.mark.slow
def test_docs_full_build(tmp_path):
    out = _build(tmp_path, fast=False)
    _check_site(out)
    assert (out / "_autosummary" / "tpf_sci.design.validity.html").is_file()
    assert (out / "_modules").is_dir()  # source pages
