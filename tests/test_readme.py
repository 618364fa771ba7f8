"""The README's Python examples run as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_framework_example_runs():
    """The diagram example runs as written (the run_simulation example is the notebooks' job)."""
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    (code,) = [b for b in blocks if 'Diagram("demo")' in b]
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)
    assert namespace["sys"].noutputs == 2
    assert "iso" not in namespace["no_iso"].block_names


def test_readme_documents_the_two_commands_first():
    text = README.read_text()
    first_code = re.search(r"```sh\n(.*?)```", text, re.S).group(1)
    assert first_code.splitlines()[0].startswith("make run")
    assert first_code.splitlines()[1].startswith("make test")


def test_readme_trades_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    (code,) = [b for b in blocks if "reanalysis_basis" in b]
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)
    assert namespace["iso"].d_rms.shape == (8, 15)
    assert namespace["grad"].d_rms.shape == (15, 2)
    nominal = namespace["model"].solution.modes.frequencies_hz
    assert namespace["softer"].frequencies_hz[6] < nominal[6]
    assert namespace["study"].rms["rwa"]["exact"].shape == (2, 3)
    assert namespace["contour_grid"].d_rms.shape == (5, 5, 15, 2)


def test_readme_sources_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    (code,) = [b for b in blocks if "cryocooler_disturbance" in b]
    namespace: dict = {}
    exec(compile(code, str(README), "exec"), namespace)
    assert set(namespace["split"].variance) == {"rwa", "sn", "cryo"}
