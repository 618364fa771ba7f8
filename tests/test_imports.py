"""Import weight: the library loads plotting, python-control, Dask and progress bars only when a
function needs them (python-control imports matplotlib and most of SciPy: seconds of start-up)."""

import subprocess
import sys

import pytest

HEAVY = ("matplotlib", "control", "dask", "distributed", "tqdm")


@pytest.mark.parametrize(
    "modules",
    [
        "blocks, blocks.studies, blocks.sweep",
        "models.disturbances, models.structure, models.optics, models.filters, models.control",
        "tpf_sci.model.simulation, tpf_sci.optics.cmatrix_cache, tpf_sci.studies.trades, "
        "tpf_sci.studies.uncertainty",
    ],
)
def test_library_imports_load_no_heavy_packages(modules):
    script = (
        f"import sys, {modules}\n"
        f"print(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r})))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True
    )
    assert proc.stdout.strip() == "[]"
