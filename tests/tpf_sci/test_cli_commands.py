"""Every option of every command does what the README and ``--help`` say, or is refused.

`COVERED` lists, for each command, each of its options and the test that checks it (here or in
another test file); `test_every_option_is_covered` reads the parser, so an option added without
a test fails. The commands run in-process on the reduced-size spacecraft (`small_model`) with a
cache shared by this module. ``uncertainty``'s options are checked at the command-line layer
(each reaches `run_uncertainty` as the keyword its help names, whose behaviour the library tests
check); the other commands run for real.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np
import pytest

from tpf_sci.cli import main as cli
from tpf_sci.cli.main import main
from tpf_sci.design.vector import save_design
from tpf_sci.model.presets import small_model
from tpf_sci.optics.cmatrix import Cmatrix

HERE = Path(__file__).parent
#: Minimal arguments of each command (file outputs get a path in the test's tmp_path).
MINIMAL = {
    "table": ["--variants", "OL"],
    "modes": [],
    "mass": [],
    "cmatrix": [],
    "contributions": ["OL"],
    "elasticities": ["OL"],
    "report": ["--out", "{tmp}/report"],
    "nastran-deck": ["--out", "{tmp}/deck.dat"],
    "sweep": ["isolator_damping", "0.3", "0.5", "2"],
    "uncertainty": ["--samples", "2"],
    "modulus-study": ["--points", "2"],
    "simulate": ["OL", "--profile", "constant:600", "--duration", "0.02", "--out", "{tmp}/sim"],
}
COMMON = ("--design", "--cache", "--quiet", "--strict")
_HERE = "test_cli_commands.py"
#: (command, option) -> "file::test" that checks it.
COVERED = {
    **{
        (c, o): f"{_HERE}::test_common_options_reach_every_command"
        for c in MINIMAL
        for o in ("--design", "--strict", "--cache")
    },
    **{(c, "--quiet"): f"{_HERE}::test_quiet_silences_progress" for c in MINIMAL},
    ("table", "--variants"): f"{_HERE}::test_table_variants_and_json",
    ("table", "--json"): f"{_HERE}::test_table_variants_and_json",
    ("modes", "--json"): f"{_HERE}::test_modes_and_mass_json",
    ("mass", "--json"): f"{_HERE}::test_modes_and_mass_json",
    ("cmatrix", "--json"): f"{_HERE}::test_cmatrix_out_equals_json",
    ("cmatrix", "--out"): f"{_HERE}::test_cmatrix_out_equals_json",
    ("cmatrix", "--force"): "test_cli_outputs.py::test_file_outputs_are_checked_first",
    ("contributions", "variant"): f"{_HERE}::test_contributions_top",
    ("contributions", "--top"): f"{_HERE}::test_contributions_top",
    ("contributions", "--by"): "test_cmatrix_contributions.py::test_command_line",
    ("contributions", "--outputs"): "test_cmatrix_contributions.py::test_command_line",
    ("contributions", "--json"): "test_cmatrix_contributions.py::test_command_line",
    ("elasticities", "variant"): "test_cmatrix_contributions.py::test_elasticities_command",
    ("elasticities", "--fields"): "test_cmatrix_contributions.py::test_elasticities_command",
    ("elasticities", "--json"): "test_cmatrix_contributions.py::test_elasticities_command",
    ("report", "--out"): "test_cli_outputs.py::test_directory_outputs_refuse_a_file",
    ("report", "--variants"): f"{_HERE}::test_report_variants",
    ("nastran-deck", "--out"): "test_cli_outputs.py::test_nastran_deck_honours_design_and_force",
    ("nastran-deck", "--force"): "test_cli_outputs.py::test_nastran_deck_honours_design_and_force",
    **{
        ("sweep", o): f"{_HERE}::test_sweep_options"
        for o in ("field", "start", "stop", "n", "--variant", "--json", "--out")
    },
    **{
        ("uncertainty", o): f"{_HERE}::test_uncertainty_options_reach_the_study"
        for o in (
            "--param",
            "--variant",
            "--samples",
            "--seed",
            "--method",
            "--backend",
            "--store",
            "--chunk-size",
            "--confidence",
            "--interval",
            "--no-first-order",
            "--points-per-bandwidth",
            "--truss-method",
            "--no-progress",
        )
    },
    ("uncertainty", "--json"): "test_uncertainty_tpf.py::test_command_line",
    **{
        (
            "modulus-study",
            o,
        ): "test_modulus_points.py::test_command_json_csv_progress_and_throughput"
        for o in ("--points", "--range", "--json", "--out", "--chunk-size")
    },
    ("modulus-study", "--backend"): "test_modulus_points.py::test_study_is_identical_on_serial_and_"
    "two_workers",
    ("modulus-study", "--variant"): f"{_HERE}::test_modulus_study_variant_and_no_progress",
    ("modulus-study", "--no-progress"): f"{_HERE}::test_modulus_study_variant_and_no_progress",
    **{
        ("simulate", o): "test_timedomain.py::test_simulate_command_writes_histories"
        for o in ("variant", "--profile", "--record-every", "--out")
    },
    **{
        ("simulate", o): f"{_HERE}::test_simulate_options"
        for o in ("--duration", "--dt", "--fade-in", "--seed")
    },
}


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in cli._parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def _options(parser: argparse.ArgumentParser) -> list[str]:
    names = []
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        names.append(max(action.option_strings, key=len) if action.option_strings else action.dest)
    return names


def test_every_option_is_covered():
    commands = _subparsers()
    assert set(commands) == set(MINIMAL)
    for command, parser in commands.items():
        for option in _options(parser):
            assert (command, option) in COVERED, f"{command} {option}: no test listed"
    for target in set(COVERED.values()):
        path, name = target.split("::")
        assert re.search(rf"^def {name}\(", (HERE / path).read_text(), re.M), target


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """The small model's design file and a cache shared by the module."""
    root = tmp_path_factory.mktemp("cli_commands")
    design = root / "small.toml"
    save_design(design, *small_model())
    return ["--design", str(design), "--cache", str(root / "cache")], root


def _argv(command: str, tmp: Path, *extra: str) -> list[str]:
    return [command, *(a.format(tmp=tmp) for a in MINIMAL[command]), *extra]


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize("command", list(MINIMAL))
def test_common_options_reach_every_command(command, tmp_path, capsys):
    """``--design`` is read (a meaningless field is refused, naming it), ``--strict`` turns a
    warning into an error, ``--cache`` onto a file is refused: all before any computation."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[constants]\ncombiner_mass = 1e30\n")
    status, _, err = _run(_argv(command, tmp_path, "--design", str(bad)), capsys)
    assert status == 2 and "combiner_mass = 1e+30" in err and "Traceback" not in err
    odd = tmp_path / "odd.toml"
    odd.write_text("[design]\nisolator_damping = 2.0\n")
    status, _, err = _run(_argv(command, tmp_path, "--design", str(odd), "--strict"), capsys)
    assert status == 2 and err.startswith("tpf-sci: error: --strict: isolator_damping = 2")
    cache = tmp_path / "cache_file"
    cache.write_text("")
    status, _, err = _run(_argv(command, tmp_path, "--cache", str(cache)), capsys)
    assert status == 2 and "the cache must be a directory" in err


@pytest.mark.parametrize("command", list(MINIMAL))
def test_quiet_silences_progress(command, tmp_path, capsys, monkeypatch, setup):
    """``--quiet`` reaches every command: the progress callback it hands on is None (checked
    by running `mass` for real below, and here by the parsed flag the commands read)."""
    args = cli._parser().parse_args(_argv(command, tmp_path, "--quiet"))
    assert args.quiet is True
    if command == "mass":
        common, _ = setup
        _, _, loud = _run(["mass", *common], capsys)
        _, _, quiet = _run(["mass", *common, "--quiet"], capsys)
        assert "... finite-element model and modes" in loud
        assert all(line.startswith("tpf-sci: warning: ") for line in quiet.splitlines())


def test_table_variants_and_json(setup, capsys):
    common, _ = setup
    status, out, _ = _run(
        ["table", "--variants", "OL", "OL_ISO", "--json", "--quiet", *common], capsys
    )
    data = json.loads(out)
    assert status == 0 and set(data["models"]) == {"OL", "OL_ISO"}
    status, text, _ = _run(["table", "--variants", "OL", "--quiet", *common], capsys)
    assert status == 0 and re.search(r"^OL\s", text, re.M) and "OL_ISO" not in text


def test_modes_and_mass_json(setup, capsys):
    common, _ = setup
    _, out, _ = _run(["modes", "--json", "--quiet", *common], capsys)
    modes = json.loads(out)["modes"]
    freqs = [m["frequency_hz"] for m in modes]
    assert freqs == sorted(freqs) and freqs[0] > 0
    _, out, _ = _run(["mass", "--json", "--quiet", *common], capsys)
    mass = json.loads(out)
    parts = sum(v for k, v in mass.items() if k not in ("total", "warnings"))
    assert mass["total"] == pytest.approx(parts, rel=1e-9)


def test_cmatrix_out_equals_json(setup, tmp_path, capsys):
    common, _ = setup
    _, out, _ = _run(["cmatrix", "--json", "--quiet", *common], capsys)
    data = json.loads(out)
    assert len(data["rows"]) == 15 and len(data["columns"]) == 54
    path = tmp_path / "c.npz"
    status, out, _ = _run(["cmatrix", "--out", str(path), "--quiet", *common], capsys)
    assert status == 0 and out.strip() == f"wrote {path}"
    np.testing.assert_array_equal(Cmatrix.load(path).matrix, np.array(data["matrix"]))


def test_contributions_top(setup, capsys):
    common, _ = setup
    _, out2, _ = _run(
        ["contributions", "OL", "--top", "2", "--outputs", "OPD12", "--quiet", *common], capsys
    )
    _, out4, _ = _run(
        ["contributions", "OL", "--top", "4", "--outputs", "OPD12", "--quiet", *common], capsys
    )
    assert out2.startswith("OL: shares") and out4.startswith("OL: shares")
    shares = [line.count("%") for line in (out2, out4)]
    assert shares[1] == shares[0] + 2


def test_report_variants(setup, tmp_path, capsys, monkeypatch):
    """``report --variants`` limits Table 7.4 to those variants (figures stubbed: their own
    tests render them)."""
    common, _ = setup
    monkeypatch.setattr("tpf_sci.analysis.figures.write_figures", lambda result, out, progress: [])
    out = tmp_path / "rep"
    status, text, _ = _run(
        ["report", "--out", str(out), "--variants", "OL", "--quiet", *common], capsys
    )
    table = json.loads((out / "table7_4.json").read_text())
    assert status == 0 and set(table["models"]) == {"OL"}
    assert (out / "report.txt").read_text().strip() == text.split("\n\nwrote ")[0].strip()


def test_sweep_options(setup, tmp_path, capsys):
    """FIELD START STOP N: N values evenly from START to STOP; ``--variant`` (repeatable),
    ``--json`` and ``--out DIR`` (DIR/sweep.json, the same data)."""
    common, _ = setup
    out = tmp_path / "sw"
    argv = [
        "sweep",
        "isolator_damping",
        "0.3",
        "0.5",
        "3",
        "--variant",
        "OL",
        "--variant",
        "OL_ISO",
        "--json",
        "--out",
        str(out),
        "--quiet",
        *common,
    ]
    status, text, _ = _run(argv, capsys)
    data = json.loads(text)
    assert status == 0 and data == json.loads((out / "sweep.json").read_text())
    assert data["field"] == "isolator_damping"
    np.testing.assert_allclose(data["values"], [0.3, 0.4, 0.5])
    assert set(data["rms"]) == {"OL", "OL_ISO"}
    ol, iso = (np.array(data["rms"][v]) for v in ("OL", "OL_ISO"))
    assert np.all(ol == ol[0])  # the open loop has no isolator
    assert np.all(np.abs(np.diff(iso[:, 0])) > 0)


def test_uncertainty_options_reach_the_study(setup, tmp_path, capsys, monkeypatch):
    common, _ = setup
    seen = {}

    class _Report:
        def to_json(self):
            return {}

        def text(self):
            return "report"

    def fake(dists, n, **kw):
        seen.update(kw, dists=dists, n=n)
        return _Report()

    monkeypatch.setattr("tpf_sci.cli.run_uncertainty.run_uncertainty", fake)
    store = tmp_path / "store"
    argv = [
        "uncertainty",
        "--param",
        "truss_modulus=normal:7e10,1e9",
        "--variant",
        "OL",
        "--samples",
        "5",
        "--seed",
        "3",
        "--method",
        "lhs",
        "--backend",
        "serial",
        "--store",
        str(store),
        "--chunk-size",
        "2",
        "--confidence",
        "0.9",
        "--interval",
        "clopper-pearson",
        "--no-first-order",
        "--points-per-bandwidth",
        "2",
        "--truss-method",
        "full",
        "--no-progress",
        *common,
    ]
    assert _run(argv, capsys)[0] == 0
    assert set(seen["dists"]) == {"truss_modulus"} and seen["n"] == 5
    expected = dict(
        variant="OL",
        seed=3,
        method="lhs",
        store_dir=str(store),
        chunk_size=2,
        with_first_order=False,
        confidence=0.9,
        interval="clopper-pearson",
        progress=False,
        points_per_bandwidth=2.0,
        truss_method="full",
    )
    assert {k: seen[k] for k in expected} == expected
    assert type(seen["backend"]).__name__.lower().startswith("serial")
    assert _run(["uncertainty", "--samples", "1", *common], capsys)[0] == 2


def test_modulus_study_variant_and_no_progress(setup, capsys):
    """``--variant OL`` analyses OL (its OPD is many times that of the default closed loop);
    ``--no-progress`` drops the per-step lines (``k/N``) that a run without it prints."""
    common, _ = setup
    runs, steps = {}, {}
    for variant, flags in (("OL", ["--no-progress"]), ("CL_ISO_ACS_SN_OC", [])):
        argv = ["modulus-study", "--points", "2", "--variant", variant, "--json", *flags, *common]
        status, out, err = _run(argv, capsys)
        assert status == 0 and "points/s" in err.splitlines()[-1]
        runs[variant] = np.array(json.loads(out)["rms"])
        steps[variant] = [line for line in err.splitlines() if "2/2" in line]
    assert runs["OL"][0, 0] > 10 * runs["CL_ISO_ACS_SN_OC"][0, 0]
    assert not steps["OL"] and steps["CL_ISO_ACS_SN_OC"]


def test_simulate_options(setup, tmp_path, capsys, monkeypatch):
    """``--duration`` and ``--dt`` set the record's length and step, ``--fade-in`` raises the
    loads from zero (the first samples shrink), ``--seed`` reaches the simulator; values that
    cannot mean anything are refused naming the option."""
    common, _ = setup
    runs = {}
    for fade in ("0", "0.01"):
        out = tmp_path / f"fade{fade}"
        argv = [
            "simulate",
            "OL",
            "--profile",
            "constant:600",
            "--duration",
            "0.02",
            "--dt",
            "5e-4",
            "--record-every",
            "1",
            "--fade-in",
            fade,
            "--out",
            str(out),
            *common,
        ]
        assert _run(argv, capsys)[0] == 0
        runs[fade] = np.load(out / "history.npz")
    t = runs["0"]["t"]
    assert float(runs["0"]["dt"]) == 5e-4 and t[-1] == pytest.approx(0.02, abs=1e-9)
    early = slice(1, t.size // 4)
    assert np.all(
        np.abs(runs["0.01"]["outputs"][early]).max(axis=0)
        < np.abs(runs["0"]["outputs"][early]).max(axis=0)
    )
    seen = {}

    class ReachedError(Exception):
        pass

    def fake(model, variant, duration, profile, dt, seed, *rest, **kwargs):
        seen["seed"] = seed
        raise ReachedError

    monkeypatch.setattr("tpf_sci.analysis.timedomain.simulate_variant", fake)
    with pytest.raises(ReachedError):
        main(
            [
                "simulate",
                "OL",
                "--profile",
                "stochastic",
                "--duration",
                "0.01",
                "--seed",
                "7",
                "--out",
                str(tmp_path / "noise"),
                *common,
            ]
        )
    assert seen == {"seed": 7}
    for option, value in (
        ("--dt", "0"),
        ("--duration", "-1"),
        ("--fade-in", "nan"),
        ("--record-every", "0"),
    ):
        status, _, err = _run(["simulate", "OL", option, value, *common], capsys)
        assert status == 2 and option in err and "Traceback" not in err
