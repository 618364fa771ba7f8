"""The README's Python examples run as written."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_examples_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert blocks
    for code in blocks:
        namespace: dict = {}
        exec(compile(code, str(README), "exec"), namespace)
    assert namespace["sys"].noutputs == 2
    assert "iso" not in namespace["no_iso"].block_names


def test_readme_documents_the_two_commands_first():
    text = README.read_text()
    first_code = re.search(r"```sh\n(.*?)```", text, re.S).group(1)
    assert first_code.splitlines()[0].startswith("make run")
    assert first_code.splitlines()[1].startswith("make test")
