"""Output paths are checked before any computation and written atomically with umask modes;
``nastran-deck`` honours ``--design`` and ``--cache``; ``sweep`` refuses absurd N up front;
long steps report progress."""

from __future__ import annotations

import time

import pytest

from tpf_sci.cli.main import main
from tpf_sci.cli.progress import heartbeat


def _fails_fast(argv, capsys, needle):
    start = time.perf_counter()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert time.perf_counter() - start < 5.0  # before any computation
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("command", [["cmatrix"], ["nastran-deck"]])
def test_file_outputs_are_checked_first(tmp_path, capsys, command):
    existing = tmp_path / "existing.dat"
    existing.write_text("keep me")
    _fails_fast([*command, "--out", str(tmp_path / "no" / "x.dat")], capsys, "does not exist")
    _fails_fast([*command, "--out", str(tmp_path)], capsys, "is a directory")
    _fails_fast([*command, "--out", str(existing)], capsys, "use --force")
    assert existing.read_text() == "keep me"


@pytest.mark.parametrize(
    "argv", [["report", "--out"], ["sweep", "truss_modulus", "1", "2", "2", "--out"]]
)
def test_directory_outputs_refuse_a_file(tmp_path, capsys, argv):
    existing = tmp_path / "existing"
    existing.write_text("")
    _fails_fast([*argv, str(existing)], capsys, "is a file, not a directory")


@pytest.mark.parametrize("command", ["table", "mass", "cmatrix", "nastran-deck"])
def test_cache_pointing_at_a_file_is_refused(tmp_path, capsys, command):
    cache = tmp_path / "cache"
    cache.write_text("")
    argv = [command, "--cache", str(cache)]
    if command == "nastran-deck":
        argv += ["--out", str(tmp_path / "x.dat")]
    _fails_fast(argv, capsys, "the cache must be a directory")


@pytest.mark.parametrize("n", ["10000000000000", "0", "1001"])
def test_sweep_refuses_absurd_point_counts(capsys, n):
    _fails_fast(["sweep", "truss_modulus", "7e10", "8e10", n], capsys, "N must be in [1, 1000]")


def test_sweep_refuses_a_meaningless_endpoint(capsys):
    _fails_fast(["sweep", "truss_modulus", "1e-300", "8e10", "3"], capsys, "sweep START = 1e-300")


def test_nastran_deck_honours_design_and_force(tmp_path, capsys):
    soft = tmp_path / "soft.toml"
    soft.write_text("[design]\ntruss_modulus = 36e9\n")
    bad = tmp_path / "bad.toml"
    bad.write_text("[design\n")
    nominal, changed = tmp_path / "nominal.dat", tmp_path / "soft.dat"
    _fails_fast(
        ["nastran-deck", "--out", str(nominal), "--design", str(bad)], capsys, "malformed TOML"
    )
    assert not nominal.exists()
    assert main(["nastran-deck", "--out", str(nominal), "--cache", str(tmp_path / "c")]) == 0
    assert main(["nastran-deck", "--out", str(changed), "--design", str(soft)]) == 0
    assert "3.6" in changed.read_text() and "3.6" not in nominal.read_text().split("MAT1")[1][:80]
    assert nominal.read_text() != changed.read_text()
    assert main(["nastran-deck", "--out", str(nominal), "--design", str(soft), "--force"]) == 0
    assert nominal.read_text() == changed.read_text()


def test_heartbeat_reports_a_long_step_line_by_line():
    lines: list[str] = []
    with heartbeat("elasticities of OL", lines.append, every_s=0.05):
        time.sleep(0.3)
    assert lines[0] == "elasticities of OL"
    assert len(lines) >= 4 and lines[1].startswith("elasticities of OL: ")
    assert lines[-1].startswith("elasticities of OL: done in")
    with heartbeat("quiet", None):
        pass


def test_study_progress_is_line_per_step_off_a_terminal(capsys):
    from blocks.execution import progress_bar

    with progress_bar(3, None, "study abc [serial]") as bar:  # stderr is captured: no terminal
        bar.update(2)
        bar.update(1)
    assert capsys.readouterr().err.splitlines() == [
        "... study abc [serial]: 2/3 pt",
        "... study abc [serial]: 3/3 pt",
    ]


def test_design_file_with_a_byte_order_mark_is_read(tmp_path):
    from tpf_sci.design.vector import load_design

    path = tmp_path / "bom.toml"
    path.write_bytes("\ufeff[design]\nisolator_corner_hz = 5.0\n".encode())
    design, _ = load_design(path)
    assert design.isolator_corner_hz == 5.0


def test_a_corrupt_cache_entry_is_rebuilt_with_a_warning(tmp_path, capsys):
    from tpf_sci.cache import CacheWarning
    from tpf_sci.design.vector import ConstantsVector, DesignVector
    from tpf_sci.optics.cmatrix_cache import cached_cmatrix

    first = cached_cmatrix(DesignVector(), ConstantsVector(), tmp_path)
    (stored,) = tmp_path.glob("cmatrix_*.npz")
    stored.write_bytes(b"not a zip file")
    with pytest.warns(CacheWarning, match="unreadable cache file.*recomputing it"):
        again = cached_cmatrix(DesignVector(), ConstantsVector(), tmp_path)
    assert (again.matrix == first.matrix).all()
    stored.write_bytes(b"not a zip file")
    assert main(["cmatrix", "--json", "--cache", str(tmp_path), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("tpf-sci: warning: ") and "recomputing it" in err
    assert len(err.strip().splitlines()) == 1


def test_sweep_beyond_the_plausible_range_warns_in_json(tmp_path, capsys):
    import json

    design = tmp_path / "small.toml"
    design.write_text("[design]\nn_bays = 8\n[constants]\nmesh_res = 1\nf_max_hz = 20.0\n")
    out = tmp_path / "sweep"
    argv = [
        "sweep",
        "isolator_damping",
        "0.4",
        "2.0",
        "2",
        "--json",
        "--out",
        str(out),
        "--variant",
        "OL",
        "--design",
        str(design),
        "--cache",
        str(tmp_path / "c"),
    ]
    assert main(argv) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert any(w.startswith("sweep STOP = 2: isolator_damping = 2") for w in data["warnings"])
    assert "tpf-sci: warning: sweep STOP = 2" in captured.err
    assert "... sweep of isolator_damping over 2 value(s)" in captured.err
    assert json.loads((out / "sweep.json").read_text())["warnings"] == data["warnings"]
