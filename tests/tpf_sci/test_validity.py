"""Validity ranges: every physical field at absurd values gives an error or a warning, at once.

The table-driven test builds each field at 0, negative, NaN, inf, 1e-300, 1e300 and just outside
its plausible and meaningful ranges and checks the validation layer directly (construction of
the vectors, then `check_design`): a `DesignError` naming the field, or a warning naming it,
within a fraction of a second. The command-line tests check exit status 2 and one line.
"""

from __future__ import annotations

import math
import time
from dataclasses import fields

import pytest

from tpf_sci.cli import main as cli
from tpf_sci.cli.main import main
from tpf_sci.design.validity import RANGES, UNRANGED, ValidityError, check_design
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.model.presets import small_model

FIELDS = [("design", f.name) for f in fields(DesignVector)] + [
    ("constants", f.name) for f in fields(ConstantsVector) if f.name not in UNRANGED
]
ABSURD = [0.0, -1.0, math.nan, math.inf, -math.inf, 1e-300, 1e300, -1e300]


def _is_int(section: str, name: str) -> bool:
    return isinstance(
        getattr(DesignVector() if section == "design" else ConstantsVector(), name), int
    )


def _outside(section: str, name: str) -> list[float]:
    """Just outside both ranges: one unit for integer fields, 0.1 % otherwise."""
    r = RANGES[name]
    values = []
    for lo, hi in (r.plausible, r.meaningful):
        if _is_int(section, name):
            values += [lo - 1, hi + 1]
        else:
            values += [lo - 1e-3 * max(abs(lo), 1.0), hi + 1e-3 * max(abs(hi), 1.0)]
    return values


def _build(section: str, name: str, value: float):
    """The vectors with one field at ``value`` (integers rounded when finite and small)."""
    if _is_int(section, name) and math.isfinite(value) and abs(value) < 1e18:
        value = round(value)
    if name == "n_bays":
        design = DesignVector(
            n_bays=value, element_radius=0.01016, frame_width=1.0, frame_height=1.0
        )
        return design, ConstantsVector()
    if section == "design":
        return DesignVector().replace(**{name: value}), ConstantsVector()
    return DesignVector(), ConstantsVector().replace(**{name: value})


CASES = [(s, n, v) for s, n in FIELDS for v in ABSURD + _outside(s, n)]


def test_every_field_has_a_range_with_its_source():
    names = {n for _, n in FIELDS}
    assert names == set(RANGES)
    for r in RANGES.values():
        assert r.source and r.reason
        assert r.meaningful[0] <= r.plausible[0] <= r.plausible[1] <= r.meaningful[1]


def test_nominal_design_gives_no_warning():
    assert check_design(DesignVector(), ConstantsVector()) == []


@pytest.mark.parametrize(("section", "name", "value"), CASES)
def test_absurd_value_is_an_error_or_a_warning(section, name, value):
    """Outside the plausible range: an error or a warning naming the field; inside it (a
    conic of -1, a Poisson ratio or minimum wheel speed of 0 are physical): neither."""
    lo, hi = RANGES[name].plausible
    if lo <= value <= hi:
        assert not any(name in w for w in check_design(*_build(section, name, value)))
        return
    start = time.perf_counter()
    try:
        warnings = check_design(*_build(section, name, value))
    except DesignError as exc:
        assert name in str(exc) or "secondary" in str(exc) or "wheel_speed" in str(exc)
        assert "\n" not in str(exc)
    else:
        assert any(name in w for w in warnings), (name, value, warnings)
    assert time.perf_counter() - start < 1.0


@pytest.mark.parametrize(
    ("changes", "kind"),
    [
        ({"isolator_corner_hz": 1e-12}, "design"),
        ({"oc_bandwidth_hz": 1e15}, "design"),
        ({"isolator_damping": 1e6}, "design"),
        ({"truss_modulus": 1e-300}, "design"),
        ({"truss_modulus": 1e300}, "design"),
        ({"wheel_speed_max_rpm": 1e12}, "constants"),
        ({"modal_damping": 5.0}, "constants"),
        ({"modal_damping": 1e-300}, "constants"),
        ({"combiner_mass": 1e30}, "constants"),
        ({"f_max_hz": 1e-6}, "constants"),
    ],
)
def test_issue_examples_are_errors_in_user_terms(changes, kind):
    design, constants = DesignVector(), ConstantsVector()
    if kind == "design":
        design = design.replace(**changes)
    else:
        constants = constants.replace(**changes)
    (name,) = changes
    with pytest.raises(ValidityError, match=rf"^{name} = .* change {name}$"):
        check_design(design, constants)


def test_relations_warn_with_field_names():
    design, constants = small_model()
    (warning,) = check_design(design, constants)
    assert "oc_bandwidth_hz" in warning and "f_max_hz" in warning
    near_acs = DesignVector(isolator_corner_hz=0.06, acs_bandwidth_factor=0.01)
    assert any("ACS bandwidth" in w for w in check_design(near_acs, ConstantsVector()))
    off_focus = DesignVector(ps_separation=3.5)
    assert any("afocal" in w for w in check_design(off_focus, ConstantsVector()))


def _design_file(tmp_path, text: str) -> str:
    path = tmp_path / "design.toml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize(
    "text",
    [
        "[design]\nisolator_corner_hz = 1e-12\n",
        "[design]\ntruss_modulus = 1e-300\n",
        "[constants]\ncombiner_mass = 1e30\n",
        "[constants]\nmodal_damping = 5.0\n",
    ],
)
def test_cli_refuses_meaningless_design_at_once(tmp_path, capsys, text):
    start = time.perf_counter()
    assert main(["table", "--design", _design_file(tmp_path, text), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert time.perf_counter() - start < 5.0
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert text.split("\n")[1].split(" ")[0] in err


def test_strict_turns_a_warning_into_an_error(tmp_path, capsys):
    design = _design_file(tmp_path, "[design]\ntruss_modulus = 1e9\n")
    assert main(["mass", "--design", design, "--quiet", "--strict"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tpf-sci: error: --strict: truss_modulus = 1e+09 is outside")
    assert len(err.strip().splitlines()) == 1


def test_warnings_on_stderr_and_in_json(tmp_path, capsys):
    design = _design_file(
        tmp_path,
        "[design]\nn_bays = 8\nisolator_damping = 2.0\n[constants]\nmesh_res = 1\n"
        "f_max_hz = 20.0\n",
    )
    assert main(["mass", "--design", design, "--cache", str(tmp_path), "--quiet", "--json"]) == 0
    captured = capsys.readouterr()
    import json

    data = json.loads(captured.out)
    assert any("isolator_damping = 2" in w for w in data["warnings"])
    assert "tpf-sci: warning: isolator_damping = 2" in captured.err
    assert data["truss"] > 0


def _toml_value(section: str, name: str, value: float) -> str:
    """``value`` as TOML (integer fields as integers where the value is one)."""
    if _is_int(section, name) and math.isfinite(value) and abs(value) < 1e18:
        return str(round(value))
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return repr(float(value))


def _named(name: str, line: str) -> bool:
    return name in line or "secondary" in line or "wheel_speed" in line


@pytest.mark.parametrize(("section", "name"), FIELDS, ids=[n for _, n in FIELDS])
def test_cli_absurd_values_exit_2_or_warn(tmp_path, capsys, monkeypatch, section, name):
    """The same table through the command line, in-process, with the command itself stubbed out
    (only the validation before any computation runs): each value outside the plausible range
    exits 2 with one line naming the field under ``--strict``; without it, it exits 2 the same
    way or warns naming the field and runs the command. Never a traceback."""
    ran = []
    monkeypatch.setattr(cli, "cmd_mass", lambda args: ran.append(args))
    parser = cli._parser()  # built once (10 ms each), with the stub
    monkeypatch.setattr(cli, "_parser", lambda: parser)
    lo, hi = RANGES[name].plausible
    for value in [v for v in ABSURD + _outside(section, name) if not lo <= v <= hi]:
        text = f"[{section}]\n{name} = {_toml_value(section, name, value)}\n"
        design = _design_file(tmp_path, text)
        for strict in (True, False):
            ran.clear()
            start = time.process_time()
            status = main(["mass", "--design", design, "--quiet"] + ["--strict"] * strict)
            assert time.process_time() - start < 2.0
            err = capsys.readouterr().err
            lines = err.strip().splitlines()
            assert "Traceback" not in err
            case = (value, strict, lines)
            if status == 2:
                assert len(lines) == 1 and lines[0].startswith("tpf-sci: error: "), case
                assert _named(name, lines[0]) and not ran, case
            else:
                assert not strict and status == 0 and len(ran) == 1, case
                warned = [ln for ln in lines if ln.startswith("tpf-sci: warning: ")]
                assert any(_named(name, ln) for ln in warned), case
