"""Execute every notebook in notebooks/ top to bottom in fast mode, so none of them rots, without
rewriting the stored files (they carry the full-size outputs of ``make notebooks``).

Each notebook runs in a fresh kernel of this interpreter (a kernelspec resolved from
``sys.executable`` is written to a temporary Jupyter path, so no installed kernel is needed), with
``TPF_SCI_FAST=1`` (`tpf_sci.model.presets`), the working directory and the FE cache in a temporary
directory, and the Agg matplotlib backend. A failing cell fails the test named after its notebook.
"""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat
import pytest
from ipykernel.kernelspec import write_kernel_spec
from nbclient import NotebookClient

from tpf_sci.design.vector import ConstantsVector
from tpf_sci.model.presets import FAST_ENV, fast_mode, notebook_constants, notebook_options
from tpf_sci.model.simulation import SimulationOptions

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
KERNEL = "tpf-sci-test"
CELL_TIMEOUT_S = 300


@pytest.fixture(scope="module")
def jupyter_dirs(tmp_path_factory):
    """A Jupyter data dir with a kernelspec for this interpreter, and a shared FE cache."""
    root = tmp_path_factory.mktemp("jupyter")
    write_kernel_spec(path=str(root / "kernels" / KERNEL), overrides={"display_name": KERNEL})
    spec = (root / "kernels" / KERNEL / "kernel.json").read_text()
    assert sys.executable in spec.replace("\\\\", "\\")
    return root, tmp_path_factory.mktemp("tpf_cache")


@pytest.mark.parametrize("value", ["1", "true", " Yes ", "ON"])
def test_fast_mode_on(value, monkeypatch):
    monkeypatch.setenv(FAST_ENV, value)
    assert fast_mode()
    assert notebook_constants() == ConstantsVector().replace(f_max_hz=30.0)
    assert notebook_options().points_per_bandwidth < SimulationOptions().points_per_bandwidth
    assert notebook_options(points_per_bandwidth=2.0).points_per_bandwidth == 2.0


@pytest.mark.parametrize("value", [None, "", "0", "false", "off"])
def test_fast_mode_off_gives_the_nominal_setup(value, monkeypatch):
    if value is None:
        monkeypatch.delenv(FAST_ENV, raising=False)
    else:
        monkeypatch.setenv(FAST_ENV, value)
    assert not fast_mode()
    assert notebook_constants() == ConstantsVector()
    assert notebook_options() == SimulationOptions()


def test_fast_mode_rejects_other_values(monkeypatch):
    monkeypatch.setenv(FAST_ENV, "fast")
    with pytest.raises(ValueError, match=FAST_ENV):
        notebook_constants()


def test_notebooks_found():
    assert len(NOTEBOOKS) >= 6, NOTEBOOKS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, jupyter_dirs, tmp_path, monkeypatch):
    jupyter_path, cache = jupyter_dirs
    monkeypatch.setenv("JUPYTER_PATH", str(jupyter_path))
    monkeypatch.setenv("TPF_SCI_FAST", "1")
    monkeypatch.setenv("TPF_SCI_CACHE", str(cache))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("IPYTHONDIR", str(tmp_path / "ipython"))
    stored = path.read_bytes()
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb,
        kernel_name=KERNEL,
        timeout=CELL_TIMEOUT_S,
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()
    errors = [
        o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"
    ]
    assert not errors
    assert path.read_bytes() == stored  # executed in memory: the stored outputs stay


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_with_outputs(path):
    """``make notebooks`` stores them executed at full size: a reader of the repository sees
    the figures and numbers. Every code cell has run, in order, without an error; cells that
    print show it and a notebook that plots shows its figures."""
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code" and c.source.strip()]
    counts = [c.execution_count for c in code]
    if all(n is None for n in counts):
        pytest.fail(f"{path.name} is stored without outputs: run make notebooks")
    assert None not in counts and counts == sorted(counts), f"{path.name}: partly executed"
    assert not [o for c in code for o in c.outputs if o.output_type == "error"], path.name
    assert all(c.outputs for c in code if "print(" in c.source), f"{path.name}: output lost"
    if any("plt." in c.source or "fig" in c.source for c in code):
        assert any(o.get("data", {}).get("image/png") for c in code for o in c.outputs), (
            f"{path.name}: no figure stored"
        )
