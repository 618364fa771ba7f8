"""NASTRAN interoperability: field formats, card parsing, malformed decks, round trips of our FE
models through a deck, and the cross-check against a real NASTRAN normal-modes run.

The reference run (deck, include and .f06) is read from ``../shared/reference/nastran`` next to
the repository, or from the folder named by ``TPF_NASTRAN_REFERENCE``; those tests are skipped
when it is absent.
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse.linalg as spla

from models.structure import (
    BeamSection,
    FEModel,
    Material,
    assemble,
    mass_properties,
    reduce,
    solve_modes,
)
from models.structure.nastran import (
    F06Error,
    NastranError,
    NastranWarning,
    deck_text,
    deck_to_model,
    format_bulk,
    parse_deck,
    read_deck,
    read_model,
    write_deck,
)
from models.structure.nastran.cards import Conm2, Grid, Mat1, Pbarl, Pbeaml
from models.structure.nastran.f06 import parse_f06, read_f06
from models.structure.nastran.fields import format_real, parse_real
from models.structure.nastran.modal import modal_model

REPO = Path(__file__).resolve().parents[2]
REFERENCE = Path(
    os.environ.get("TPF_NASTRAN_REFERENCE", REPO.parent / "shared" / "reference" / "nastran")
)
BEAM = REFERENCE / "beam_modes"
needs_reference = pytest.mark.skipif(
    not (BEAM / "beam_modes.dat").exists(), reason=f"NASTRAN reference run not found at {BEAM}"
)


def quiet(function, *args, **kwargs):
    """Call ``function`` with NastranWarnings silenced (they are tested separately)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NastranWarning)
        return function(*args, **kwargs)


# ---------------------------------------------------------------- fields
@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("7.4851-4", 7.4851e-4),
        ("3.0000+7", 3.0e7),
        ("1.+3", 1000.0),
        ("-.5-2", -0.005),
        ("1.5E-3", 1.5e-3),
        ("1.5e+03", 1500.0),
        ("2.5D2", 250.0),
        (".29", 0.29),
        ("1e-05", 1e-05),
        ("-0.0", 0.0),
    ],
)
def test_real_notation(text, value):
    assert parse_real(text) == value


@pytest.mark.parametrize("text", ["0", "12", "-3", "1.2.3", "1+", "abc", "1.0E", "", "1. 0"])
def test_not_reals(text):
    assert parse_real(text) is None


@pytest.mark.parametrize("width", [8, 16])
def test_format_real_keeps_the_digits_the_width_allows(width):
    """At least the digits of the compact exponent form: width minus sign, point, exponent."""
    rng = np.random.default_rng(1)
    values = rng.choice([-1.0, 1.0], 400) * 10.0 ** rng.uniform(-12, 12, 400)
    for v in values:
        text = format_real(v, width)
        assert len(text) <= width and "e" not in text.lower()
        exponent = len(f"{math.floor(math.log10(abs(v))):+d}")
        digits = width - (v < 0) - 1 - exponent
        assert abs(parse_real(text) - v) <= 0.5 * 10.0 ** (1 - digits) * abs(v)


def test_format_real_exact_when_possible():
    for v in (0.0, 1.0, -20.0, 0.5, 2.59e-3, 3.0e7, 1.1628e7):
        assert parse_real(format_real(v, 8)) == v
    with pytest.raises(ValueError, match="non-finite"):
        format_real(float("nan"), 16)


# ---------------------------------------------------------------- card formats
SMALL = """\
GRID          21       0   1.25  -2.5-3    40.0
CBAR         101      7      21      22     0.0     1.0     0.0
CONM2         31      22       0    2.51     0.1     0.0     0.0       +C1
+C1          1.0     0.2     2.0     0.3     0.4     3.0
"""
LARGE = """\
GRID*                 21               0            1.25         -2.5E-3*G
*G                  40.0
CBAR*                101               7              21              22
*                    0.0             1.0             0.0
CONM2*                31              22               0            2.51
*                    0.1             0.0             0.0
*                    1.0             0.2             2.0             0.3
*                    0.4             3.0
"""
FREE = """\
GRID,21,0,1.25,-.0025,40.
CBAR,101,7,21,22,0.,1.,0.
CONM2,31,22,0,2.51,.1,0.,0.,,+
+,1.,.2,2.,.3,.4,3.
"""


def _records(bulk: str):
    extra = "GRID,22,,1.,2.,3.\nMAT1,1,7.e10,,.3,2700.\nPBAR,7,1,1.e-4,1.e-9,2.e-9,3.e-9\n"
    return quiet(parse_deck, bulk + extra).cards


def test_small_large_and_free_field_give_the_same_cards():
    small, large, free = _records(SMALL), _records(LARGE), _records(FREE)
    assert small == large == free
    conm2 = next(c for c in small if isinstance(c, Conm2))
    assert conm2.inertia == (1.0, 0.2, 2.0, 0.3, 0.4, 3.0)
    assert small[0] == Grid(21, (1.25, -2.5e-3, 40.0))


def test_written_cards_read_back_identical():
    cards = _records(SMALL)
    for fmt in ("small", "large"):
        text = "\n".join(format_bulk(cards, fmt))
        assert all(len(line) <= 80 for line in text.splitlines())
        assert quiet(parse_deck, text).cards == tuple(cards)


def test_include_relative_nested_and_multiline(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "grids.blk").write_text("GRID,1,,0.,0.,0.\nINCLUDE 'more.blk'\n")
    (sub / "more.blk").write_text("GRID,2,,1.,0.,0.\n")
    (tmp_path / "main.dat").write_text(
        "SOL 103\nCEND\nBEGIN BULK\nINCLUDE 'sub/\n grids.blk'\nGRID,3,,2.,0.,0.\nENDDATA\n"
    )
    deck = read_deck(tmp_path / "main.dat")
    assert sorted(deck.grids) == [1, 2, 3]
    assert deck.sol == "103"
    assert deck.grids[2].source.file.endswith("more.blk")
    (tmp_path / "bad.dat").write_text("BEGIN BULK\nINCLUDE 'nothere.blk'\n")
    with pytest.raises(NastranError, match=r"bad\.dat:2: cannot read INCLUDE"):
        read_deck(tmp_path / "bad.dat")


# ---------------------------------------------------------------- malformed decks
GOOD_BEAM = """\
SOL 103
CEND
BEGIN BULK
GRID,1,,0.,0.,0.
GRID,2,,1.,0.,0.
MAT1,1,7.e10,,.3,2700.
PBAR,1,1,1.e-4,1.e-9,2.e-9,3.e-9
CBAR,1,1,1,2,0.,1.,0.
ENDDATA
"""


@pytest.mark.parametrize(
    ("replace", "by", "message"),
    [
        ("GRID,2,,1.,0.,0.", "GRID,2,,1.,0,0.", r"line 5: GRID 2: field 5 \(X2\) must be a real"),
        ("GRID,2,,1.,0.,0.", "GRID,2,,1.,0.x,0.", r"line 5: GRID 2: field 5 \(X2\).*not a number"),
        (
            "PBAR,1,1,1.e-4,1.e-9,2.e-9,3.e-9",
            "PBARL,1,1,,ROD",
            r"line 7: PBARL 1: field 2 of continuation 1 \(DIM1\) is missing "
            r"\(missing continuation line\?\)",
        ),
        (
            "PBAR,1,1,1.e-4,1.e-9,2.e-9,3.e-9",
            "PBAR,1,1,1.e-4,1.e-9,2.e-9,3.e-9,,,+P",
            r"line 7: PBAR: field 10 has continuation marker '\+P' but line 8 starts a new card",
        ),
        ("CBAR,1,1,1,2,0.,1.,0.", "CBAR,1,9,1,2,0.,1.,0.", r"line 8: CBAR 1: property 9 is not"),
        ("GRID,2,,1.,0.,0.", "GRID,1,,1.,0.,0.", r"line 5: duplicate GRID id 1: .*line 4"),
        ("CBAR,1,1,1,2,0.,1.,0.", "CROD,1,1,1,2", r"line 8: card CROD is not supported"),
        ("CBAR,1,1,1,2,0.,1.,0.", "CBAR,1,1,1,3,0.,1.,0.", r"line 8: CBAR 1: GB 3 is not a GRID"),
        ("GRID,1,,0.,0.,0.", "+,1.\nGRID,1,,0.,0.,0.", r"line 4: continuation line without a"),
        ("MAT1,1,7.e10,,.3,2700.", "MAT1,1,7.e10,3.e10,.3,2700.", None),
        ("GRID,2,,1.,0.,0.", "GRID,2,,1.,0.,0.,,,,,,,", r"line 5: free-field line has 13"),
        ("GRID,2,,1.,0.,0.", "PARAM,WTMAS,1.\nGRID,2,,1.,0.,0.", r"line 5: PARAM WTMAS is not"),
        ("CBAR,1,1,1,2,0.,1.,0.", "CBAR,1,1,1,2,0.,1.,0.,,+\n+,1", r"line 9: CBAR 1: .*PA.*pin"),
    ],
)
def test_malformed_decks_name_card_and_line(replace, by, message):
    assert replace in GOOD_BEAM
    text = GOOD_BEAM.replace(replace, by)
    if message is None:  # MAT1 with G inconsistent with E and nu: found at conversion
        with pytest.raises(NastranError, match=r"line 6: MAT1 1: G = 3e\+10 differs"):
            quiet(deck_to_model, quiet(parse_deck, text))
        return
    with pytest.raises(NastranError, match=message):
        quiet(parse_deck, text)


def test_marker_mismatch_and_tapered_beam():
    text = GOOD_BEAM.replace("CBAR,1,1,1,2,0.,1.,0.", "CBAR,1,1,1,2,0.,1.,0.,,+A\n+B,0")
    with pytest.raises(NastranError, match=r"line 9: continuation marker '\+B'"):
        quiet(parse_deck, text)
    tapered = "PBEAML,3,1,,ROD\n,1.,0.,YES,1.,2.,0.\n"
    with pytest.raises(NastranError, match=r"line 2: PBEAML 3: .*tapered"):
        quiet(parse_deck, tapered)
    constant = quiet(parse_deck, "MAT1,1,7.e10,,.3,2700.\nPBEAML,3,1,,ROD\n,1.,0.,YES,1.,1.,0.\n")
    assert constant.properties[3] == Pbeaml(3, 1, "ROD", (1.0,), 0.0)


def test_skipped_cards_warn_and_output_params():
    text = GOOD_BEAM.replace("ENDDATA", "USET,U2,1,123\nPARAM,POST,-1\nENDDATA")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        deck = parse_deck(text)
    messages = [str(w.message) for w in caught if w.category is NastranWarning]
    assert messages == list(deck.warnings)
    assert any(m.startswith("line 9: USET skipped") for m in messages)
    assert any(m.startswith("line 10: PARAM POST ignored") for m in messages)


def test_spc_sets_and_autospc():
    text = GOOD_BEAM.replace("CEND", "CEND\nSPC = 2").replace(
        "ENDDATA", "SPC1,2,123456,1\nSPC,3,2,1\nGRID,9,,5.,5.,5.\nENDDATA"
    )
    dm = quiet(deck_to_model, quiet(parse_deck, text))
    assert dm.model.spcs == {1: set(range(6)), 9: set(range(6))}
    assert any("AUTOSPC" in n for n in dm.notes)
    with pytest.raises(NastranError, match="SPC set 5 is selected but not defined"):
        quiet(deck_to_model, quiet(parse_deck, text), spc_set=5)


def test_cord2r_systems_chained_and_rotated():
    """System 5: origin (1, 2, 3), z along basic x, x-z plane through basic y: its x axis is
    basic y and its y axis basic z. System 6 is system 5 shifted by (1, 0, 0) in 5's axes."""
    text = (
        "CORD2R,5,,1.,2.,3.,2.,2.,3.\n,1.,3.,3.\n"
        "CORD2R,6,5,1.,0.,0.,1.,0.,1.\n,2.,0.,0.\n"
        "GRID,1,5,1.,2.,3.\nGRID,2,6,0.,0.,0.\nGRID,3,7,0.,0.,0.\n"
    )
    with pytest.raises(NastranError, match=r"line 7: GRID 3: CP 7 is not a CORD2R"):
        parse_deck(text)
    positions = parse_deck(text.replace("GRID,3,7,", "GRID,3,,")).positions()
    np.testing.assert_allclose(positions[1], [4.0, 3.0, 5.0], atol=1e-15)
    np.testing.assert_allclose(positions[2], [1.0, 3.0, 3.0], atol=1e-15)


def test_cbar_plane_one_is_resisted_by_i1():
    """NASTRAN: plane 1 holds the bar axis and the orientation vector, and I1 resists bending
    in it. A cantilever along x with v = z, loaded along z, deflects P L^3 / (3 E I1)."""
    text = GOOD_BEAM.replace("0.,1.,0.", "0.,0.,1.").replace("1.e-9,2.e-9", "1.e-9,4.e-9")
    model = quiet(deck_to_model, quiet(parse_deck, text)).model
    model.add_spc(1, "123456")
    K, M = assemble(model)
    Kr, _, T, _ = reduce(model, K, M)
    load = np.zeros(model.n_dof)
    load[model.dof_index(2, 2)] = 1.0
    deflection = (T @ spla.spsolve(Kr.tocsc(), T.T @ load))[model.dof_index(2, 2)]
    assert deflection == pytest.approx(1.0 / (3 * 7.0e10 * 1.0e-9), rel=1e-12)


def test_conm2_cg_position_grid_spc_and_wtmass():
    text = GOOD_BEAM.replace("GRID,2,,1.,0.,0.", "GRID,2,,1.,0.,0.,,3").replace(
        "ENDDATA", "CONM2,5,2,-1,10.,1.,0.5,0.\nPARAM,WTMASS,0.5\nENDDATA"
    )
    model = quiet(deck_to_model, quiet(parse_deck, text)).model
    assert model.spcs == {2: {2}}
    (point,) = model.masses
    assert point.mass == 5.0
    np.testing.assert_array_equal(point.offset, [0.0, 0.5, 0.0])
    beam = 2700.0 * 1.0e-4 * 1.0 * 0.5
    assert mass_properties(model).mass == pytest.approx(5.0 + beam, rel=1e-14)


# ---------------------------------------------------------------- round trips of our models
def representative_model() -> FEModel:
    """Beams in several orientations with unequal Iy/Iz, a warped quad and triangles away from
    the origin, rigid links, offset point masses with full inertia, partial SPCs."""
    m = FEModel()
    steel = Material(E=2.1e11, nu=0.29, rho=7850.0)
    alu = Material(E=70_000_000_000, nu=0.33, rho=2700)  # integers must be written as reals
    sec = BeamSection(A=3.1e-4, Iy=2.3e-8, Iz=7.9e-8, J=4.4e-8)
    rod = BeamSection.rod(0.0125)
    x0 = np.array([-19.87654321987, 7.123456789, -3.3333333333333])
    pts = {
        1: (0, 0, 0),
        2: (1.1, 0.2, 0),
        3: (2.3, -0.1, 0.4),
        4: (1.0, 1.3, 0.9),
        5: (0.1, 1.2, 1.1),
        6: (2.0, 1.4, 1.3),
        7: (0.05, 2.6, 1.6),
        8: (1.7, 2.5, 1.9),
    }
    for nid, p in pts.items():
        m.add_node(nid, x0 + np.array(p) / math.pi)
    m.add_beam(1, 2, sec, steel, (0.3, 1.0, 0.2))
    m.add_beam(2, 3, sec, alu, (0.0, 0.4, 1.0))
    m.add_beam(1, 4, rod, steel, (1.0, 0.0, 0.0))
    m.add_beam(3, 4, sec, steel, (0.2, 0.1, 1.0))
    m.add_shell((4, 6, 8, 7), 0.004, alu)
    m.add_shell((4, 7, 5), 0.003, alu)
    m.add_shell((4, 5, 2), 0.003, steel)
    m.add_node(20, x0 + np.array([1.2, 0.3, -0.5]))
    m.add_node(21, x0 + np.array([1.3, 0.1, -0.7]))
    m.add_rigid(3, (20, 21))
    inertia = np.array([[0.30, 0.02, -0.01], [0.02, 0.25, 0.03], [-0.01, 0.03, 0.40]])
    m.add_mass(21, 3.7, inertia=inertia, offset=(0.05, -0.02, 0.11))
    m.add_mass(8, 0.9)
    m.add_spc(1, "123456")
    m.add_spc(5, "3")
    return m


def _matrices_close(m0: FEModel, m1: FEModel, mass: str, rtol: float) -> None:
    assert m1.node_ids == m0.node_ids
    K0, M0 = assemble(m0, beam_mass=mass, shell_mass=mass)
    K1, M1 = assemble(m1, beam_mass=mass, shell_mass=mass)
    assert spla.norm(K1 - K0) <= rtol * spla.norm(K0)
    assert spla.norm(M1 - M0) <= rtol * spla.norm(M0)
    assert abs(K1 - K0).max() <= 10 * rtol * abs(K0).max()


@pytest.mark.parametrize("mass", ["consistent", "lumped"])
def test_round_trip_large_field(tmp_path, mass):
    m0 = representative_model()
    path = write_deck(m0, tmp_path / "model.dat", f_max_hz=2000.0, mass=mass)
    dm = read_model(path)
    assert not dm.notes
    assert (dm.mass, dm.f_max_hz) == (mass, 2000.0)
    _matrices_close(m0, dm.model, mass, 1e-12)
    assert dm.model.spcs == m0.spcs
    modes0 = solve_modes(m0, 2000.0, n_rigid=0, beam_mass=mass, shell_mass=mass)
    modes1 = solve_modes(dm.model, 2000.0, n_rigid=0, beam_mass=mass, shell_mass=mass)
    assert modes0.n_modes == modes1.n_modes > 5
    np.testing.assert_allclose(modes1.frequencies_hz, modes0.frequencies_hz, rtol=1e-10)
    mac = np.abs(np.sum(modes0.shapes * modes1.shapes, axis=0)) / (
        np.linalg.norm(modes0.shapes, axis=0) * np.linalg.norm(modes1.shapes, axis=0)
    )
    np.testing.assert_allclose(mac, 1.0, atol=1e-9)


def test_integer_properties_are_written_as_reals():
    """NASTRAN rejects an integer in a real field (and so does our reader)."""
    m = FEModel()
    m.add_node(1, (0, 0, 0))
    m.add_node(2, (1, 0, 0))
    m.add_beam(1, 2, BeamSection(A=1, Iy=2, Iz=3, J=4), Material(E=7, nu=0, rho=2), (0, 1, 0))
    m.add_spc(1, "123456")
    for fmt in ("small", "large"):
        back = deck_to_model(parse_deck(deck_text(m, 10.0, field_format=fmt))).model
        assert back.beams[0].section == m.beams[0].section
        assert back.beams[0].material == m.beams[0].material


def test_round_trip_small_field_keeps_about_six_digits():
    m0 = representative_model()
    text = deck_text(m0, 2000.0, field_format="small")
    assert all(len(line) <= 80 for line in text.splitlines())
    m1 = deck_to_model(parse_deck(text)).model
    _matrices_close(m0, m1, "consistent", 5e-5)
    with pytest.raises(AssertionError):
        _matrices_close(m0, m1, "consistent", 1e-9)  # the check can fail: 8 columns round


def test_local_systems_are_what_keeps_full_precision():
    """Basic coordinates near x = -19.9 keep 14 digits in 16 columns: K then differs by more
    than 1e-13; the integer-origin CORD2R systems restore it."""
    m0 = representative_model()
    basic = deck_to_model(parse_deck(deck_text(m0, 2000.0, local_systems=False))).model
    local = deck_to_model(parse_deck(deck_text(m0, 2000.0))).model
    K0, _ = assemble(m0)
    err_basic = spla.norm(assemble(basic)[0] - K0) / spla.norm(K0)
    err_local = spla.norm(assemble(local)[0] - K0) / spla.norm(K0)
    assert err_local < 1e-13 < err_basic
    assert "CORD2R" in deck_text(m0, 2000.0)


def test_conm2_inertia_sign_convention():
    """NASTRAN's CONM2 I21 enters the mass matrix as -I21."""
    deck = quiet(parse_deck, GOOD_BEAM.replace("ENDDATA", "CONM2,5,2,,1.,,,,,+\n+,2.,.5,3.,,,4."))
    m = deck_to_model(deck).model
    p = m.masses[0]
    np.testing.assert_array_equal(p.inertia, [[2.0, -0.5, 0.0], [-0.5, 3.0, 0.0], [0, 0, 4.0]])
    text = "\n".join(format_bulk([deck.of_type(Conm2)[0]]))
    assert quiet(parse_deck, GOOD_BEAM.replace("ENDDATA", text)).of_type(Conm2) == [
        deck.of_type(Conm2)[0]
    ]


def test_nominal_tpf_deck_round_trip(tmp_path):
    from tpf_sci.cli.nastran import write_nominal_deck
    from tpf_sci.design.vector import ConstantsVector, DesignVector
    from tpf_sci.structure.spacecraft import build_spacecraft

    path = write_nominal_deck(tmp_path / "tpf.dat")
    assert [p.name for p in tmp_path.iterdir()] == ["tpf.dat"]  # atomic: no temp file left
    m0 = build_spacecraft(DesignVector(), ConstantsVector()).model
    dm = read_model(path)
    assert dm.mass == "consistent" and dm.f_max_hz == ConstantsVector().f_max_hz
    assert not dm.notes
    with warnings.catch_warnings():
        warnings.simplefilter("error", NastranWarning)
        read_deck(path)  # our own deck reads without a single warning
    _matrices_close(m0, dm.model, "consistent", 1e-12)
    _matrices_close(m0, dm.model, "lumped", 1e-12)
    # Same modes: the Rayleigh quotients of the original modes in both models differ by no
    # more than the perturbation bound |phi^T dK phi| <= ||dK|| |phi|^2 (mass-normalised phi).
    # The stiff, light mirrors make the low modes sensitive: ~1e-7 relative for dK ~ 5e-14.
    modes = solve_modes(m0, 20.0)
    Kr0, Mr0, _, kept0 = reduce(m0, *assemble(m0))
    Kr1, Mr1, _, kept1 = reduce(dm.model, *assemble(dm.model))
    np.testing.assert_array_equal(kept1, kept0)
    phi = modes.shapes[kept0]
    q0 = np.einsum("ij,ij->j", phi, Kr0 @ phi) / np.einsum("ij,ij->j", phi, Mr0 @ phi)
    q1 = np.einsum("ij,ij->j", phi, Kr1 @ phi) / np.einsum("ij,ij->j", phi, Mr1 @ phi)
    norm2 = np.sum(phi**2, axis=0)
    bound = (spla.norm(Kr1 - Kr0) + np.abs(q0) * spla.norm(Mr1 - Mr0)) * norm2 * 1.01
    assert np.all(np.abs(q1 - q0) <= bound)
    flexible = slice(modes.n_rigid, None)
    np.testing.assert_allclose(np.sqrt(q1[flexible]), np.sqrt(q0[flexible]), rtol=1e-6)


# ---------------------------------------------------------------- the real NASTRAN run
@pytest.fixture(scope="module")
def beam_deck():
    if not (BEAM / "beam_modes.dat").exists():
        pytest.skip(f"NASTRAN reference run not found at {BEAM}")
    return quiet(read_deck, BEAM / "beam_modes.dat")


@pytest.fixture(scope="module")
def beam_f06():
    if not (BEAM / "beam_modes.f06").exists():
        pytest.skip(f"NASTRAN reference run not found at {BEAM}")
    return read_f06(BEAM / "beam_modes.f06")


@pytest.fixture(scope="module")
def beam_model(beam_deck):
    return quiet(deck_to_model, beam_deck)


@pytest.fixture(scope="module")
def beam_modes(beam_model):
    mass = beam_model.mass
    return solve_modes(beam_model.model, 1e5, n_rigid=0, beam_mass=mass, shell_mass=mass)


@needs_reference
def test_reference_deck_reads(beam_deck, beam_model):
    assert beam_deck.sol == "SEMODES" and beam_deck.spc_set == 1 and beam_deck.method_set == 1
    assert beam_deck.materials[2] == Mat1(2, 3.0e7, 1.1628e7, 0.29, 7.4851e-4)
    assert beam_deck.properties[1] == Pbarl(1, 2, "ROD", (1.0,), 0.0)
    assert any("USET skipped" in w for w in beam_deck.warnings)
    assert any("PROD 2 is not used" in w for w in beam_deck.warnings)
    assert beam_model.mass == "lumped"  # no PARAM COUPMASS: NASTRAN's lumped bar mass
    assert beam_model.n_modes == 10
    assert beam_model.model.spcs[1] == set(range(6))
    assert beam_model.model.spcs[12] == set(range(6))  # AUTOSPC of the unconnected grid 12
    beam = beam_model.model.beams[0]
    assert beam.section.ky == beam.section.kz == 0.9  # NASTRAN's ROD shear factor


@needs_reference
def test_grid_point_weight_matches_nastran(beam_model, beam_f06):
    """Mass to 1e-6 (printed to 7 digits); centre and inertia about it too. Ixx includes the
    CONM2 inertia and the lumped CBEAM torsional inertia (CBARs carry none)."""
    weight = beam_f06.weight
    props = mass_properties(beam_model.model, beam_mass="lumped", shell_mass="lumped")
    np.testing.assert_allclose(weight.mass, props.mass, rtol=1e-6)
    np.testing.assert_allclose(weight.cg[1:, 0], props.center[0], rtol=1e-6)
    np.testing.assert_allclose(np.diag(weight.inertia), np.diag(props.inertia), rtol=1e-5)
    # The weight table's MO is the rigid-body mass matrix about the origin.
    np.testing.assert_allclose(weight.mo[0, 0], props.mass, rtol=1e-6)
    np.testing.assert_allclose(weight.mo[1, 5], props.mass * props.center[0], rtol=1e-6)


@needs_reference
def test_f06_import_is_self_consistent(beam_f06):
    f = beam_f06
    assert list(f.mode_numbers) == list(range(1, 11))
    assert f.grid_ids == tuple(range(1, 13))
    np.testing.assert_allclose(f.radians**2, f.eigenvalues, rtol=1.5e-6)
    np.testing.assert_allclose(f.cycles * 2 * np.pi, f.radians, rtol=1e-6)
    np.testing.assert_allclose(
        f.generalized_mass * f.eigenvalues, f.generalized_stiffness, rtol=1.5e-6
    )
    # EIGRL NORM=MAX: the largest component of every printed vector is exactly 1.
    np.testing.assert_array_equal(np.abs(f.vectors).reshape(10, -1).max(axis=1), 1.0)
    modes = f.modes()
    assert modes.n_rigid == 0
    np.testing.assert_allclose(modes.frequencies_hz, f.cycles, rtol=1e-6)
    np.testing.assert_array_equal(modes.at(1), 0.0)


@needs_reference
def test_f06_modes_are_mass_orthonormal_in_our_mass_matrix(beam_model, beam_f06):
    """Our lumped mass (bars: translations only; CBEAM torsion; CONM2 inertia) is NASTRAN's:
    the imported, mass-normalised NASTRAN modes satisfy Phi^T M Phi = I to print precision."""
    modes = beam_f06.modes()
    _, M = assemble(beam_model.model, beam_mass="lumped", shell_mass="lumped")
    assert modes.node_ids == beam_model.model.node_ids
    gram = modes.shapes.T @ (M @ modes.shapes)
    np.testing.assert_allclose(gram, np.eye(10), atol=2e-6)


def _shear_free_modes(f06_modes, ours, k: int) -> None:
    """Torsion and axial modes do not involve shear: same shapes as ours (sign aside)."""
    a = f06_modes.shapes[:, k]
    j = int(np.argmin(np.abs(ours.frequencies_hz - f06_modes.frequencies_hz[k])))
    b = ours.shapes[:, j] * np.sign(ours.shapes[:, j] @ a)
    np.testing.assert_allclose(b, a, atol=2e-5 * np.abs(a).max())


@needs_reference
def test_torsion_and_axial_modes_match_nastran(beam_f06, beam_modes):
    nastran = beam_f06.modes()
    for k in (4, 5):  # modes 5 (torsion, 3554.9 Hz) and 6 (axial, 4507.5 Hz)
        f = beam_modes.frequencies_hz
        closest = f[np.argmin(np.abs(f - nastran.frequencies_hz[k]))]
        assert closest == pytest.approx(nastran.frequencies_hz[k], rel=1e-4)
        _shear_free_modes(nastran, beam_modes, k)


def planar_cantilever(deck, shear_factor: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Independent planar model of the reference beam: 2-node Timoshenko elements (shear
    factor k; None = Euler-Bernoulli), lumped translational mass rho A L / 2 per end, the CONM2
    mass and rotary inertia at the tip (NASTRAN's lumped mass; no rotary inertia of bending).
    Returns the bending frequencies (Hz) and shapes (rows v, rz of grids 2..11), ascending."""
    mat = deck.materials[2]
    r = deck.properties[1].dims[0]
    A, inertia = math.pi * r**2, math.pi * r**4 / 4
    x = np.array([deck.grids[n].xyz[0] for n in range(1, 12)])
    tip = deck.of_type(Conm2)[0]
    n_dof = 2 * x.size
    K, M = np.zeros((n_dof, n_dof)), np.zeros((n_dof, n_dof))
    for e, L in enumerate(np.diff(x)):
        phi = 0.0 if shear_factor is None else 12 * mat.E * inertia / (shear_factor * mat.G * A)
        phi /= L**2
        a, b = (4 + phi) * L**2, (2 - phi) * L**2
        k = np.array(
            [
                [12, 6 * L, -12, 6 * L],
                [6 * L, a, -6 * L, b],
                [-12, -6 * L, 12, -6 * L],
                [6 * L, b, -6 * L, a],
            ]
        )
        K[2 * e : 2 * e + 4, 2 * e : 2 * e + 4] += mat.E * inertia / (L**3 * (1 + phi)) * k
        M[2 * e, 2 * e] += mat.rho * A * L / 2
        M[2 * e + 2, 2 * e + 2] += mat.rho * A * L / 2
    M[-2, -2] += tip.mass
    M[-1, -1] += tip.inertia[2]  # I22 = I33 for this CONM2
    lam, vectors = sla.eig(K[2:, 2:], M[2:, 2:])
    finite = np.flatnonzero(np.isfinite(lam))
    order = finite[np.argsort(np.real(lam[finite]))]
    return np.sqrt(np.real(lam[order])) / (2 * np.pi), np.real(vectors[:, order])


@needs_reference
def test_bending_frequencies_are_the_shear_flexible_beam(beam_deck, beam_f06, beam_modes):
    """NASTRAN's PBARL ROD carries shear factors K1 = K2 = 0.9 (printed in the f06's PBAR
    echo). An independent planar Timoshenko model reproduces NASTRAN's 4 bending frequencies with
    k = 0.9; our FE (shear-flexible beam, k = 0.9 from the reader) reproduces the same model.
    Without shear (Euler-Bernoulli) the planar model is 1.4-29% stiffer.
    """
    nastran = np.unique(np.round(beam_f06.cycles[[0, 2, 6, 8]], 2))
    timoshenko = planar_cantilever(beam_deck, 0.9)[0][:4]
    np.testing.assert_allclose(timoshenko, nastran, rtol=2e-6)
    ours = np.unique(np.round(beam_modes.frequencies_hz, 6))
    bending = [ours[np.argmin(np.abs(ours - f))] for f in timoshenko]
    np.testing.assert_allclose(bending, timoshenko, rtol=5e-6)  # the planar model: all CBAR
    euler = planar_cantilever(beam_deck, None)[0][:4]
    assert np.all(euler / timoshenko > 1.01)


@needs_reference
def test_nastran_bending_pairs_span_the_timoshenko_shapes(beam_deck, beam_f06):
    """The printed eigenvectors, to their 7 digits: each degenerate y/z bending pair of the f06
    (any rotation within the pair) contains the independent Timoshenko model's x-y shape."""
    _, shapes = planar_cantilever(beam_deck, 0.9)
    modes = beam_f06.modes()
    rows = [modes.row(g, d) for g in range(2, 12) for d in (1, 5)]  # T2, R3 like (v, rz)
    for j, pair in enumerate(((0, 1), (2, 3), (6, 7), (8, 9))):
        q = modes.shapes[np.ix_(rows, pair)]
        p = shapes[:, j]
        fit = q @ np.linalg.lstsq(q, p, rcond=None)[0]
        assert np.linalg.norm(fit - p) <= 5e-7 * np.linalg.norm(p)


@needs_reference
def test_our_fe_reproduces_the_nastran_frequencies(beam_f06, beam_modes):
    """All 10 within 1e-5 (measured 4e-6; the acceptance asks 0.5%), lumped mass as NASTRAN."""
    np.testing.assert_allclose(
        beam_modes.frequencies_hz[:10], beam_f06.modes().frequencies_hz, rtol=1e-5
    )


@needs_reference
def test_modal_compliance_at_the_tip(beam_deck, beam_model, beam_f06):
    """Truncated modal flexibility sum phi phi^T / w^2 over the 10 NASTRAN modes at grid 11.

    Expected: below NASTRAN's static tip compliance (each omitted mode adds a positive term) and
    within 0.1% of it (the 7 omitted bending modes per plane are above 15 kHz); above the
    dominant first pair's term. NASTRAN's static compliance is our FE static solution (the same
    shear-flexible K = 0.9 bar), checked against beam theory PL^3/(3EI) + PL/(kGA).
    """
    mm = modal_model(beam_f06.modes(), [(11, "T2"), (11, "T3")], [(11, "T2"), (11, "T3")])
    c10 = mm.static_compliance()
    assert mm.input_labels == ("11.y", "11.z")
    np.testing.assert_allclose(c10, np.diag(np.diag(c10)), atol=1e-12 * c10.max())
    model = beam_model.model
    K, M = assemble(model, beam_mass="lumped")
    Kr, _, T, _ = reduce(model, K, M)
    load = np.zeros(model.n_dof)
    load[model.dof_index(11, 1)] = 1.0
    ours_static = (T @ spla.spsolve(Kr.tocsc(), T.T @ load))[model.dof_index(11, 1)]
    mat, r = beam_deck.materials[2], beam_deck.properties[1].dims[0]
    length = beam_deck.grids[11].xyz[0]
    area, inertia = math.pi * r**2, math.pi * r**4 / 4
    nastran_static = length**3 / (3 * mat.E * inertia) + length / (0.9 * mat.G * area)
    np.testing.assert_allclose(ours_static, nastran_static, rtol=1e-4)
    first_pair = mm.static_compliance(n_modes=2)[0, 0]
    assert first_pair < c10[0, 0] < nastran_static
    assert (nastran_static - c10[0, 0]) / nastran_static < 1e-3
    np.testing.assert_allclose(c10[1, 1], c10[0, 0], rtol=1e-6)
    own = solve_modes(model, 1e6, n_rigid=0, beam_mass="lumped", shell_mass="lumped")
    own_mm = modal_model(own, [(11, 1)], [(11, 1)])
    assert own_mm.static_compliance()[0, 0] == pytest.approx(ours_static, rel=1e-10)
    residual = 1 - own_mm.static_compliance(n_modes=10)[0, 0] / ours_static
    assert 0 < residual < 1e-3


# ---------------------------------------------------------------- f06 parser on synthetic pages
def _page(n: int) -> list[str]:
    return [
        f"1    SYNTHETIC TITLE{' ' * 40}DECEMBER 14, 2026  NASTRAN   PAGE {n:5d}",
        "      SUBTITLE",
        "0",
    ]


def synthetic_f06(lam, gen_mass, vectors, grids, rows_per_page=4) -> str:
    """An f06 in NASTRAN's layout, with page breaks inside both kinds of tables."""
    out, page = [], 1
    title = " " * 46 + "R E A L   E I G E N V A L U E S"
    out += [*_page(page), title, "   MODE    EXTRACTION      EIGENVALUE", "    NO.       ORDER"]
    for k, value in enumerate(lam):
        if k and k % rows_per_page == 0:
            page += 1
            out += [*_page(page), title]
        w = math.sqrt(value)
        row = [value, w, w / (2 * math.pi), gen_mass[k], gen_mass[k] * value]
        out.append(f"{k + 1:9d}{k + 1:10d}" + "".join(f"{v:20.6E}" for v in row))
    for k, vec in enumerate(vectors):
        for start in range(0, len(grids), rows_per_page):
            page += 1
            cycles = math.sqrt(lam[k]) / 2 / math.pi
            out += [
                *_page(page),
                f"      EIGENVALUE = {lam[k]:13.6E}",
                f"          CYCLES = {cycles:13.6E}         "
                f"R E A L   E I G E N V E C T O R   N O . {k + 1:10d}",
                "",
                "      POINT ID.   TYPE          T1             T2",
            ]
            for g in range(start, min(start + rows_per_page, len(grids))):
                out.append(f"{grids[g]:14d}      G   " + "".join(f"{v:15.6E}" for v in vec[g]))
        out.append(f"{99:14d}      S   {1.0:15.6E}")
    return "\n".join(out) + "\n"


def test_f06_tables_across_page_breaks():
    rng = np.random.default_rng(7)
    lam = np.sort(rng.uniform(10, 1e6, 9))
    gen_mass = rng.uniform(0.5, 2.0, 9)
    grids = [3, 5, 8, 13, 21, 34, 55, 89, 144, 233]
    vectors = rng.standard_normal((9, len(grids), 6))
    f = parse_f06(synthetic_f06(lam, gen_mass, vectors, grids))
    assert f.scalar_ids == (99,)  # a scalar point (type S) is read beside the grids
    np.testing.assert_array_equal(f.scalar_vectors, np.ones((9, 1)))
    printed = np.vectorize(lambda v: float(f"{v:.6E}"))
    np.testing.assert_array_equal(f.eigenvalues, printed(lam))
    np.testing.assert_array_equal(f.generalized_mass, printed(gen_mass))
    np.testing.assert_array_equal(f.vectors, printed(vectors))
    assert f.grid_ids == tuple(grids)
    modes = f.modes()
    np.testing.assert_allclose(
        modes.shapes, printed(vectors).reshape(9, -1).T / np.sqrt(printed(gen_mass))
    )


def test_f06_errors():
    with pytest.raises(F06Error, match="no R E A L   E I G E N V A L U E S"):
        parse_f06("1    TITLE  PAGE 1\n SUB\n0\n nothing here\n")
    lam, gm = np.array([100.0, 400.0]), np.ones(2)
    vectors = np.ones((2, 3, 6))
    header = "R E A L   E I G E N V E C T O R   N O . {:10d}"
    text = synthetic_f06(lam, gm, vectors, [1, 2, 3])
    text = text.replace(header.format(2), header.format(7))
    with pytest.raises(F06Error, match=r"missing \[2\], unknown \[7\]"):
        quiet(parse_f06, text)
