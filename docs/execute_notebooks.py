"""Execute notebooks in place at full size, so they are stored with their outputs (``make
notebooks``).

Each notebook runs top to bottom in a fresh kernel of this interpreter, from a temporary working
directory (nothing is left beside the notebooks), with the repository's FE cache unless
``$TPF_SCI_CACHE`` says otherwise, and ``TPF_SCI_FAST`` unset (the full-size model). A failing
cell stops with its error and leaves the stored notebook unchanged.

Usage: ``python docs/execute_notebooks.py [NOTEBOOK.ipynb ...]`` (default: every notebook).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

from blocks.atomic import write_text_atomic

ROOT = Path(__file__).resolve().parents[1]
#: Longest a cell may run, s (the uncertainty and trade chapters at full size take minutes).
CELL_TIMEOUT_S = 3600


def execute(path: Path) -> None:
    """Execute ``path`` and write it back with its outputs (atomically)."""
    nb = nbformat.read(path, as_version=4)
    with tempfile.TemporaryDirectory(prefix="tpf_nb_") as cwd:
        # --matplotlib=inline: figures shown or returned as a cell's value are stored as PNG
        client = NotebookClient(
            nb,
            kernel_name="python3",
            timeout=CELL_TIMEOUT_S,
            extra_arguments=["--matplotlib=inline"],
            resources={"metadata": {"path": cwd}},
        )
        client.execute()
    write_text_atomic(path, nbformat.writes(nb) + "\n")


def main(argv: list[str]) -> int:
    os.environ.pop("TPF_SCI_FAST", None)
    os.environ.setdefault("TPF_SCI_CACHE", str(ROOT / ".tpf_cache"))
    # the kernel's inline backend stores each figure in the notebook (Agg would show none)
    os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"
    paths = [Path(a) for a in argv] or sorted((ROOT / "notebooks").glob("*.ipynb"))
    for path in paths:
        start = time.time()
        print(f"executing {path.name} ...", file=sys.stderr, flush=True)
        execute(path)
        print(f"  {path.name}: {time.time() - start:.0f} s wall", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
