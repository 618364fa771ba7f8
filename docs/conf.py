"""Sphinx configuration of the tpf-sci documentation (``make docs``; HTML in docs/_build/html).

The chapter notebooks are rendered from their stored outputs (``make notebooks`` executes them
at full size), never executed here. The API reference comes from the numpydoc docstrings.
``TPF_SCI_DOCS_FAST=1`` is the fast build of the test suite: the notebooks without their outputs,
the API of ``blocks`` only, no source pages. Generated here (git-ignored): ``api.rst``,
``_autosummary/``, ``_generated/``, ``notebooks/``.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: The repository (``TPF_SCI_DOCS_ROOT`` when the sources are built from a copy, as the test does).
ROOT = Path(os.environ.get("TPF_SCI_DOCS_ROOT", HERE.parent)).resolve()
sys.path.insert(0, str(ROOT))
FAST = os.environ.get("TPF_SCI_DOCS_FAST", "") not in ("", "0")

project = "tpf-sci"
author = "tpf-sci developers"
copyright = "2026, tpf-sci developers"
release = "0.1.0"

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
]
if not FAST:
    extensions.append("sphinx.ext.viewcode")
autosummary_generate = True
autosummary_imported_members = False
# Members defined in each module only: a package's re-exports are documented where defined.
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()
nb_execution_mode = "off"
myst_heading_anchors = 3
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
html_theme = "alabaster"
html_title = "tpf-sci"
suppress_warnings = ["myst.header"]
# Docstrings refer to code with `name` (the default role): shown as code, never a broken link.
default_role = "code"

# The notebooks live in notebooks/ (where the tests execute them): copied in at build time,
# in the fast build without their outputs.
_NOTEBOOKS = HERE / "notebooks"
shutil.rmtree(_NOTEBOOKS, ignore_errors=True)
_NOTEBOOKS.mkdir()
for _nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
    _text = _nb.read_text()
    if FAST:
        _doc = json.loads(_text)
        for _cell in _doc["cells"]:
            if _cell["cell_type"] == "code":
                _cell["outputs"], _cell["execution_count"] = [], None
        _text = json.dumps(_doc)
    (_NOTEBOOKS / _nb.name).write_text(_text)

# The API reference: the three packages (the fast build: the framework only).
_API = ["blocks"] if FAST else ["blocks", "models", "tpf_sci"]
(HERE / "api.rst").write_text(
    "API reference\n=============\n\n"
    "Three packages, each importing only the ones before it: ``blocks`` (the framework),\n"
    "``models`` (subsystems built on it) and ``tpf_sci`` (the TPF application). Generated from\n"
    "the numpydoc docstrings.\n\n"
    ".. autosummary::\n   :toctree: _autosummary\n   :recursive:\n\n"
    + "".join(f"   {name}\n" for name in _API)
)
shutil.rmtree(HERE / "_autosummary", ignore_errors=True)

# The gap text, from the code that prints it under Table 7.4.
_GENERATED = HERE / "_generated"
_GENERATED.mkdir(exist_ok=True)
from tpf_sci.analysis.report import GAP_CAUSES  # noqa: E402

(_GENERATED / "gap_causes.md").write_text(
    "\n".join(line if line.startswith("*") else line + "\n" for line in GAP_CAUSES) + "\n"
)


def _escape_bars(app, what, name, obj, options, lines) -> None:
    """Docstrings write absolute values and norms as ``|x|``: escape the bars, which
    reStructuredText would read as substitutions."""
    for i, line in enumerate(lines):
        lines[i] = line.replace("|", "\\|")


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _escape_bars, priority=100)
