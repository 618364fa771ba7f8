"""The tpf-sci command line: bad input gives one line and exit status 2."""

import subprocess
import sys

import pytest

from tpf_sci.cli.main import main


def _run(args, capsys):
    status = main(args)
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.mark.parametrize(
    ("toml", "needle"),
    [
        ("[design]\nno_such_field = 3\n", "unknown field design.no_such_field"),
        ("[design\nn_bays = 3\n", "malformed TOML"),
        ("[design]\nn_bays = 0\n", "design.n_bays must be an integer"),
        ("[design]\nelement_radius = -1.0\n", "element_radius[0] must be finite and > 0"),
        ("[other]\nx = 1\n", "unknown table(s) ['other']"),
    ],
)
def test_bad_design_file_is_one_line(tmp_path, capsys, toml, needle):
    path = tmp_path / "design.toml"
    path.write_text(toml)
    status, _out, err = _run(["mass", "--design", str(path), "--quiet"], capsys)
    assert status == 2
    assert needle in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_unknown_variant_is_one_line(capsys):
    status, _, err = _run(["table", "--variants", "CL_FOO", "--quiet"], capsys)
    assert status == 2
    assert "unknown model variant 'CL_FOO'" in err
    assert len(err.strip().splitlines()) == 1


def test_missing_design_file(capsys):
    status, _, err = _run(["modes", "--design", "/nonexistent/x.toml", "--quiet"], capsys)
    assert status == 2 and "cannot read" in err


def test_entry_point_usage_error_exits_nonzero():
    proc = subprocess.run(
        [sys.executable, "-m", "tpf_sci.cli.main", "bogus-command"], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert "invalid choice" in proc.stderr


def test_contributions_top_must_be_positive(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["contributions", "OL", "--top", "0"])
    assert exc.value.code == 2
    assert "--top: must be >= 1, got 0" in capsys.readouterr().err


#: Runs the parser on --help and on usage errors, then prints the heavy packages it loaded.
_LIGHT_SCRIPT = """
import sys
from tpf_sci.cli.main import main

for argv in (["--help"], ["sweep", "--help"], ["uncertainty", "--help"], ["table", "--bogus"],
             ["table", "--variants", "CL_FOO"], ["uncertainty", "--variant", "CL_FOO"],
             ["mass", "--design", sys.argv[1]]):
    try:
        main(argv)
    except SystemExit:
        pass
heavy = {"numpy", "scipy", "matplotlib", "control", "dask", "distributed", "networkx", "tqdm",
         "blocks", "models", "nbformat", "nbclient"}
print(sorted({m.split(".")[0] for m in sys.modules} & heavy))
"""


def test_help_and_usage_errors_load_no_numerical_modules(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[design]\nno_such_field = 1\n")
    proc = subprocess.run(
        [sys.executable, "-c", _LIGHT_SCRIPT, str(bad)], capture_output=True, text=True, check=True
    )
    assert proc.stdout.strip().splitlines()[-1] == "[]"
    assert proc.stderr.count("unknown model variant 'CL_FOO'") == 2
    assert "unknown field design.no_such_field" in proc.stderr


def test_cmatrix_command_uses_the_cache(tmp_path, capsys):
    argv = ["cmatrix", "--json", "--cache", str(tmp_path)]
    assert main(argv) == 0
    first = capsys.readouterr().out
    (stored,) = tmp_path.glob("cmatrix_*.npz")
    stamp = stored.stat().st_mtime_ns
    assert main(argv) == 0
    assert capsys.readouterr().out == first
    assert stored.stat().st_mtime_ns == stamp  # read, not rewritten
