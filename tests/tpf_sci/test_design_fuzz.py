"""Fuzzing the design-file loader: the only exception `load_design` may raise is `DesignError`.

Three generators: arbitrary text and bytes; well-formed TOML whose tables mix real field names,
unknown keys and values of every TOML type (huge integers, inf/nan, strings, dates, nested
tables, vectors of random length and content); and random edits of a valid saved design.
Where a key is at fault, the message must name it.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import re
import tempfile
from dataclasses import fields
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tpf_sci.design.vector import (
    ConstantsVector,
    DesignError,
    DesignVector,
    load_design,
    save_design,
)

FIELDS = {
    "design": [f.name for f in fields(DesignVector)],
    "constants": [f.name for f in fields(ConstantsVector)],
}
SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
_DIR = Path(tempfile.mkdtemp(prefix="design_fuzz_"))


def load_text(data: str | bytes):
    path = _DIR / "design.toml"
    if isinstance(data, bytes):
        path.write_bytes(data)
    else:
        path.write_bytes(data.encode("utf-8", "surrogatepass"))
    return load_design(path)


def check(data: str | bytes, keys: set[str] = frozenset()):
    """Load; accept success or DesignError only; a key-related error must name a key."""
    try:
        design, constants = load_text(data)
    except DesignError as exc:
        message = str(exc)
        if keys and "malformed TOML" not in message:
            named = any(k in message or repr(k) in message for k in keys)
            assert named, f"no offending key named in {message!r}"
        return None
    assert isinstance(design, DesignVector) and isinstance(constants, ConstantsVector)
    return design, constants


# ---- a small TOML writer (every TOML value type) ----------------------------------------------


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, dt.datetime | dt.date | dt.time):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml_document(tables: dict) -> str:
    lines = []
    for name, table in tables.items():
        if not isinstance(table, dict):
            lines.append(f"{json.dumps(name)} = {toml_value(table)}")
    for name, table in tables.items():
        if isinstance(table, dict):
            lines.append(f"[{json.dumps(name)}]")
            lines += [f"{json.dumps(k)} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


scalars = st.one_of(
    st.integers(min_value=-(10**30), max_value=10**30),
    st.integers(min_value=-3, max_value=100),
    st.integers(min_value=-(2**63), max_value=2**63),
    st.integers(min_value=10**300, max_value=10**400),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-10.0, max_value=1e12),
    st.booleans(),
    st.text(max_size=8),
    st.sampled_from(["1.0", "nan", "inf", "0.01"]),
    st.dates(),
    st.datetimes(),
)
values = st.recursive(
    scalars,
    lambda children: st.one_of(
        st.lists(children, max_size=45), st.dictionaries(st.text(max_size=5), children, max_size=3)
    ),
    max_leaves=50,
)
vectors = st.builds(
    lambda n, v, sym: [v] * n if sym else [v * (1 + i) for i in range(n)],
    st.integers(min_value=0, max_value=45),
    st.floats(min_value=-1.0, max_value=2.0),
    st.booleans(),
)


def table(section: str):
    known = st.sampled_from(FIELDS[section])
    key = st.one_of(known, known, st.text(min_size=1, max_size=10))
    value = st.one_of(values, vectors, st.floats(min_value=0.5, max_value=2.0) | scalars)
    return st.dictionaries(key, value, max_size=6)


documents = st.dictionaries(
    st.one_of(st.sampled_from(["design", "constants"]), st.text(min_size=1, max_size=8)),
    st.one_of(table("design"), table("constants"), values),
    max_size=3,
)


@SETTINGS
@given(st.one_of(st.text(max_size=300), st.binary(max_size=300)))
def test_arbitrary_text_only_raises_design_error(data):
    check(data)


@SETTINGS
@given(documents)
def test_structured_tables_only_raise_design_error_naming_the_key(doc):
    keys = set(doc) | {k for t in doc.values() if isinstance(t, dict) for k in t}
    result = check(toml_document(doc), keys)
    if result is not None:
        design, _ = result
        for k, v in doc.get("design", {}).items():
            if isinstance(v, float) and k in ("truss_modulus", "truss_density"):
                assert getattr(design, k) == v


def _valid_text() -> str:
    path = _DIR / "valid.toml"
    save_design(path, DesignVector(), ConstantsVector())
    return path.read_text()


VALID = _valid_text()


@SETTINGS
@given(
    st.lists(
        st.tuples(st.integers(0, len(VALID) - 1), st.integers(0, 20), st.text(max_size=6)),
        min_size=1,
        max_size=4,
    )
)
def test_edited_valid_files_only_raise_design_error(edits):
    text = VALID
    for pos, cut, insert in edits:
        text = text[:pos] + insert + text[pos + cut :]
    check(text)


def test_round_trip_of_a_valid_file():
    design, constants = load_text(VALID)
    assert design == DesignVector() and constants == ConstantsVector()


def test_missing_file_is_a_design_error():
    try:
        load_design(_DIR / "absent.toml")
    except DesignError as exc:
        assert "cannot read" in str(exc)
    else:
        raise AssertionError("no error for a missing file")


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (b"\x80", "UTF-8"),
        ("[design]\ntruss_modulus = 1" + "0" * 400, "design.truss_modulus"),
        ("[design]\nelement_radius = [1" + "0" * 400 + "]", "design.element_radius[0]"),
        ("[design]\nframe_width = 1" + "0" * 400, "design.frame_width"),
        ("[design]\nframe_width = ['1.0']", "design.frame_width[0]"),
        ("[design]\nn_bays = 4\nelement_radius = [true, true, true, true]", "element_radius[0]"),
        ("[design]\nn_bays = 9223372036854775806", "design.n_bays"),
        ("[constants]\nmesh_res = 1000000000000", "constants.mesh_res"),
        ("[constants]\nn_wheels = 1" + "0" * 400, "constants.n_wheels"),
        ("[design]\ntruss_modulus = 1" + "0" * 5000, "malformed TOML"),
        ("[design.x]\na = 1", "design.x"),
    ],
)
def test_found_by_fuzzing(text, key):
    """Inputs that once crashed the loader (OverflowError, UnicodeDecodeError, memory)."""
    with pytest.raises(DesignError, match=re.escape(key)):
        load_text(text)
