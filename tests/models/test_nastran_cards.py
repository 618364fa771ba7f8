"""The NASTRAN cards of issue 17 on decks written here, each against an independent answer:
closed-form spring-mass and beam frequencies, hand-computed MAT1 completions and element
matrices, and hand-built equivalents in our FE. Solids in our own FE are in
tests/models/structure/test_fe_solid.py."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from models.structure import (
    BeamSection,
    FEError,
    FEModel,
    Material,
    assemble,
    constraint_transform,
    solve_modes,
)
from models.structure.nastran import NastranError, NastranWarning, deck_to_model, parse_deck
from models.structure.nastran.cards import Mat1
from models.structure.nastran.writer import format_bulk


def quiet(function, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NastranWarning)
        return function(*args, **kwargs)


def model_of(bulk: str, **options):
    return quiet(deck_to_model, quiet(parse_deck, bulk), **options)


def frequencies(bulk: str, f_max: float, n_rigid: int = 0, mass: str = "consistent"):
    dm = model_of(bulk, mass=mass)
    return solve_modes(dm.model, f_max, n_rigid=n_rigid, beam_mass=mass, shell_mass=mass)


# ---------------------------------------------------------------- skipped and refused cards
AERO = """\
SOL 103
CEND
BEGIN BULK
GRID,1,,0.,0.,0.
GRID,2,,1.,0.,0.
MAT1,1,7.e10,,.3,2700.
PBAR,1,1,1.e-4,1.e-9,2.e-9,3.e-9
CBAR,1,1,1,2,0.,1.,0.
AERO,0,100.,1.,1.
CAERO1,1000,1,,4,4,,,1,+CA
+CA,0.,0.,0.,1.,0.,5.,0.,1.
PAERO1,1
SET1,7,1,2
SPLINE1,11,1000,1000,1015,7
SPLINE1,12,1000,1000,1015,7
MKAERO1,.5,,,,,,,,+MK
+MK,.1
FLFACT,1,1.
FLUTTER,20,PK,1,1,1,L
FORCE,5,2,,1.,0.,0.,1.
EIGR,3,LAN,,100.
ENDDATA
"""


def test_aero_load_and_set_cards_skipped_one_warning_each():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        deck = parse_deck(AERO)
    messages = [str(w.message) for w in caught if w.category is NastranWarning]
    assert messages == list(deck.warnings)
    names = (
        "AERO",
        "CAERO1",
        "PAERO1",
        "SET1",
        "SPLINE1",
        "MKAERO1",
        "FLFACT",
        "FLUTTER",
        "FORCE",
        "EIGR",
    )
    for name in names:
        (hit,) = [m for m in messages if m.split(": ", 1)[1].startswith(f"{name} skipped")]
        assert hit.startswith("line ")
    spline = next(m for m in messages if "SPLINE1 skipped" in m)
    assert spline.startswith("line 14:") and "2 cards, the first here" in spline
    assert "aeroelastic" in spline
    assert len(deck.elements) == 1  # the structure itself is read


def test_unsupported_structural_cards_one_error_with_line():
    text = AERO.replace("ENDDATA", "MPC,1,2,3,1.,1,1,-1.\nCROD,9,1,1,2\nCROD,10,1,1,2\nENDDATA")
    with pytest.raises(NastranError) as err:
        quiet(parse_deck, text)
    message = str(err.value)
    assert message.startswith("line 22: card MPC is not supported")
    assert "also not supported: CROD at line 23 (2 cards, the first here)" in message


# ---------------------------------------------------------------- MAT1 completions
@pytest.mark.parametrize(
    ("fields", "expected"),
    [
        ("7.e10,,.25", (7.0e10, 2.8e10, 0.25)),  # G = 7e10 / 2.5
        (",2.8e10,.25", (7.0e10, 2.8e10, 0.25)),  # E = 2 1.25 2.8e10
        ("7.e10,2.8e10,", (7.0e10, 2.8e10, 0.25)),  # nu = 7 / 5.6 - 1
        ("7.e10,,", (7.0e10, 0.0, 0.0)),  # E alone: G = NU = 0
        (",2.8e10,", (0.0, 2.8e10, 0.0)),  # G alone: E = NU = 0
    ],
)
def test_mat1_completion_as_nastran(fields, expected):
    (mat,) = quiet(parse_deck, f"MAT1,1,{fields}\n").of_type(Mat1)
    np.testing.assert_allclose(mat.completed(), expected, rtol=1e-15)
    assert mat.rho == 0.0  # blank RHO: massless


def test_mat1_e_alone_refused_for_bars_accepted_for_plates():
    bar = "GRID,1,,0.,0.,0.\nGRID,2,,1.,0.,0.\nMAT1,1,7.e10\nPBAR,1,1,1.e-4,1.e-9,2.e-9,3.e-9\n"
    with pytest.raises(NastranError, match=r"line 3: MAT1 1: only E .* CBAR 1 without torsion"):
        model_of(bar + "CBAR,1,1,1,2,0.,1.,0.\n")
    plate = "GRID,1,,0.,0.,0.\nGRID,2,,1.,0.,0.\nGRID,3,,0.,1.,0.\nMAT1,1,7.e10,,,2700.\n"
    dm = model_of(plate + "PSHELL,1,1,.01,1\nCTRIA3,1,1,1,2,3\n")
    assert dm.model.shells[0].material == Material(7.0e10, 0.0, 2700.0)
    with pytest.raises(NastranError, match=r"line 4: MAT1 1: G alone"):
        model_of(
            plate.replace("7.e10,,,2700.", ",3.e10,,2700.") + "PSHELL,1,1,.01,1\nCTRIA3,1,1,1,2,3\n"
        )


E, RADIUS, LENGTH = 7.0e10, 0.01, 1.0
INERTIA = math.pi * RADIUS**4 / 4


def cantilever(n: int, prop: str, mat: str = f"MAT1,1,{E:.6e},,.3,2700.") -> str:
    grids = "".join(f"GRID,{i + 1},,{LENGTH * i / n:.12f},0.,0.\n" for i in range(n + 1))
    bars = "".join(f"CBAR,{i + 1},1,{i + 1},{i + 2},0.,1.,0.\n" for i in range(n))
    return (
        grids
        + bars.replace("CBAR", "CBEAM" if prop.startswith("PBEAM") else "CBAR")
        + (f"{mat}\n{prop}\nSPC1,1,123456,1\n")
    )


def test_blank_rho_with_conm2_is_the_massless_cantilever_with_a_tip_mass():
    """Massless bar (blank RHO), consistent mass, tip CONM2 without inertia: the massless
    rotations are condensed by the solver and f = sqrt(3 E I / L^3 / m) / 2 pi exactly."""
    a = math.pi * RADIUS**2
    prop = f"PBAR,1,1,{a:.10e},{INERTIA:.10e},{INERTIA:.10e},{2 * INERTIA:.10e}"
    bulk = cantilever(4, prop, f"MAT1,1,{E:.6e},,.3") + "CONM2,99,5,,2.5\n"
    modes = frequencies(bulk, 100.0)
    f_exact = math.sqrt(3 * E * INERTIA / LENGTH**3 / 2.5) / (2 * math.pi)
    assert modes.frequencies_hz[:2] == pytest.approx([f_exact] * 2, rel=1e-10)


@pytest.mark.parametrize("rho", ["1.e-20", "1.e-12", "1.e-8"])
def test_near_zero_rho_with_conm2_is_the_massless_cantilever_with_a_tip_mass(rho):
    """Near-zero RHO with consistent mass: M is positive definite but its smallest eigenvalues
    are below its rounding (cond(M) > 1e16; 1e6 at RHO = 2700), so the dense solver must not
    reduce by its Cholesky factor (that gave a negative eigenvalue at 1e-20 and 1e-12 and f 31 %
    low at 1e-8); the distributed mass lowers f by < 1e-11."""
    a = math.pi * RADIUS**2
    prop = f"PBAR,1,1,{a:.10e},{INERTIA:.10e},{INERTIA:.10e},{2 * INERTIA:.10e}"
    bulk = cantilever(4, prop, f"MAT1,1,{E:.6e},,.3,{rho}") + "CONM2,99,5,,2.5\n"
    modes = frequencies(bulk, 100.0)
    f_exact = math.sqrt(3 * E * INERTIA / LENGTH**3 / 2.5) / (2 * math.pi)
    assert modes.frequencies_hz[:2] == pytest.approx([f_exact] * 2, rel=1e-10)


@pytest.mark.parametrize("rho", ["", ",1.e-20"], ids=["blank", "1e-20"])
def test_massless_cantilever_of_720_dof_by_the_sparse_solver(rho):
    """Above DENSE_MAX_DOF the Lanczos solver: with 3 DOF carrying mass its Krylov space is
    exhausted after 3 vectors (it used to stop with "could not resolve ... raise
    window_modes"). Dense gives 1.1e-8 on this mesh (the rounding of K, elements 1/120 long);
    Lanczos 1.2e-8 for both of the y/z pair since its Ritz vectors are purified (the second,
    grown from rounding after the invariant subspace, was 2.6e-6 to 5.2e-5 off before,
    depending on the BLAS)."""
    a = math.pi * RADIUS**2
    prop = f"PBAR,1,1,{a:.10e},{INERTIA:.10e},{INERTIA:.10e},{2 * INERTIA:.10e}"
    bulk = cantilever(120, prop, f"MAT1,1,{E:.6e},,.3{rho}") + "CONM2,9999,121,,2.5\n"
    modes = frequencies(bulk, 100.0)
    f_exact = math.sqrt(3 * E * INERTIA / LENGTH**3 / 2.5) / (2 * math.pi)
    assert modes.frequencies_hz == pytest.approx([f_exact] * 2, rel=1e-7)


def test_failed_solve_with_near_massless_dof_names_them():
    a = math.pi * RADIUS**2
    prop = f"PBAR,1,1,{a:.10e},{INERTIA:.10e},{INERTIA:.10e},{2 * INERTIA:.10e}"
    bulk = cantilever(4, prop, f"MAT1,1,{E:.6e},,.3,1.e-20") + "CONM2,99,5,,2.5\n"
    with pytest.raises(
        FEError,
        match=r"only 0 modes .* 21 DOF have a mass below 1e-12 of the "
        r"largest \(first: DOF 1 of node 2\).* blank RHO",
    ):
        frequencies(bulk, 100.0, n_rigid=6)


def test_pbeam_constant_section_euler_bernoulli_and_its_pbar_equivalent():
    a, j = math.pi * RADIUS**2, 2 * INERTIA
    rigid_shear = f"PBEAM,1,1,{a:.10e},{INERTIA:.10e},{INERTIA:.10e},,{j:.10e}\n,\n,0.,0."
    modes = frequencies(cantilever(40, rigid_shear), 200.0)
    beta = 1.8751040687
    f_eb = beta**2 / (2 * math.pi) * math.sqrt(E * INERTIA / (2700.0 * a * LENGTH**4))
    assert modes.frequencies_hz[0] == pytest.approx(f_eb, rel=1e-6)
    # blank K1, K2: NASTRAN's default 1.0 shear factor; the station repeats end A
    default = f"PBEAM,1,1,{a:.10e},{INERTIA:.10e},{INERTIA:.10e},,{j:.10e}\n,\n,NO,1.\n"
    pbar = f"PBAR,1,1,{a:.10e},{INERTIA:.10e},{INERTIA:.10e},{j:.10e}\n,,,,,,,,,\n,1.,1."
    m1 = model_of(cantilever(3, default.strip()), mass="consistent")
    m2 = model_of(cantilever(3, pbar), mass="consistent")
    for x, y in zip(assemble(m1.model), assemble(m2.model), strict=True):
        np.testing.assert_allclose(x.toarray(), y.toarray(), rtol=1e-14, atol=1e-9)
    tapered = default.replace(",NO,1.", f",NO,1.,{2 * a:.6e}")
    with pytest.raises(NastranError, match=r"PBEAM 1: .*tapered"):
        model_of(cantilever(3, tapered.strip()))


# ---------------------------------------------------------------- springs and masses
def test_celas_chain_two_masses_closed_form():
    """ground -k1- m1 -k2- m2 along x; CELAS2 and CELAS1 + PELAS; other DOF AUTOSPC'd."""
    k1, k2, m1, m2 = 4.0e4, 1.0e4, 2.0, 1.0
    bulk = (
        "GRID,1,,0.,0.,0.\nGRID,2,,1.,0.,0.\n"
        f"CELAS2,1,{k1},1,1\nCELAS1,2,7,1,1,2,1\nPELAS,7,{k2}\n"
        f"CONM2,11,1,,{m1}\nCONM2,12,2,,{m2}\n"
    )
    modes = frequencies(bulk, 1e3)
    K = np.array([[k1 + k2, -k2], [-k2, k2]])
    lam = np.linalg.eigvals(np.linalg.solve(np.diag([m1, m2]), K))
    np.testing.assert_allclose(modes.frequencies_hz, np.sort(np.sqrt(lam)) / 2 / np.pi, rtol=1e-12)
    dm = model_of(bulk)
    assert dm.model.spcs[1] == dm.model.spcs[2] == {1, 2, 3, 4, 5}
    assert any("AUTOSPC: DOF 23456 of grids [1, 2]" in n for n in dm.notes)


def test_cbush_isolator_six_frequencies():
    """A rigid payload (CONM2 with inertia) on a grounded CBUSH, coincident grids, CID 0."""
    k = (1.0e5, 2.0e5, 3.0e5, 4.0e3, 5.0e3, 6.0e3)
    m, inertia = 10.0, (0.5, 0.8, 1.2)
    bulk = (
        "GRID,1,,0.,0.,0.\nGRID,2,,0.,0.,0.\nSPC1,1,123456,1\n"
        "CBUSH,5,9,1,2,,,,0\nPBUSH,9,K," + ",".join(f"{v:.1f}" for v in k) + "\n,,B,1.\n"
        f"CONM2,3,2,,{m},,,,,+C\n+C,{inertia[0]},,{inertia[1]},,,{inertia[2]}\n"
    )
    modes = frequencies(bulk, 1e3)
    expected = np.sqrt(np.array(k) / np.array([m, m, m, *inertia])) / (2 * np.pi)
    np.testing.assert_allclose(modes.frequencies_hz, np.sort(expected), rtol=1e-12)
    with pytest.raises(NastranError, match="CBUSH 5: CID must be given"):
        model_of(bulk.replace("CBUSH,5,9,1,2,,,,0", "CBUSH,5,9,1,2"))


def test_cbush_offset_spring_hand_computed():
    """GA-GB 2 m along x, only K2 = k, at S = 0.5 (the mid point), axes from the orientation
    vector: relative y motion at the mid point is u_by - theta_bz (1 m) - u_ay - theta_az (1 m)."""
    k = 1.0e4
    bulk = "GRID,1,,0.,0.,0.\nGRID,2,,2.,0.,0.\nCBUSH,5,9,1,2,0.,1.,0.\nPBUSH,9,K,,1.e4\n"
    K = assemble(model_of(bulk).model)[0].toarray()
    b = np.zeros(12)
    b[[1, 5, 7, 11]] = [-1.0, -1.0, 1.0, -1.0]
    np.testing.assert_allclose(K, k * np.outer(b, b), atol=1e-9)


def test_cbush_axes_of_a_cord2r_chain_hand_computed():
    """CID 5 is defined in CORD2R 4: by hand, system 4 has x = basic y, z = basic z; system 5
    (z along x4, x along y4) has x = -basic x, y = basic z, z = basic y. So K1 acts on basic x,
    K2 on basic z, K3 on basic y, and likewise K4, K5, K6 on the rotations."""
    k = (1.0e5, 2.0e5, 3.0e5, 4.0e2, 5.0e2, 6.0e2)
    bulk = (
        "GRID,1,,.5,-.25,2.\nCORD2R,4,,0.,0.,0.,0.,0.,1.,+A\n+A,0.,1.,0.\n"
        "CORD2R,5,4,1.,2.,3.,2.,2.,3.,+B\n+B,1.,3.,3.\n"
        "CBUSH,7,9,1,,,,,5\nPBUSH,9,K," + ",".join(f"{v:.1f}" for v in k) + "\n"
    )
    K = assemble(model_of(bulk).model)[0].toarray()
    np.testing.assert_allclose(K, np.diag(np.array(k)[[0, 2, 1, 3, 5, 4]]), rtol=0, atol=1e-9)
    with pytest.raises(NastranError, match="CBUSH 7: CID 6 is not a CORD2R"):
        model_of(bulk.replace("CBUSH,7,9,1,,,,,5", "CBUSH,7,9,1,,,,,6"))
    with pytest.raises(NastranError, match=r"CBUSH 7: field 9 \(CID\) must be >= 0"):
        model_of(bulk.replace("CBUSH,7,9,1,,,,,5", "CBUSH,7,9,1,,,,,-1"))


def test_conm1_equals_the_conm2_it_writes_out():
    """CONM1 with the 6x6 matrix of a point mass at an offset == that CONM2 (hand-built)."""
    m, c = 3.0, np.array([0.1, -0.2, 0.3])
    S = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    M = np.block([[m * np.eye(3), -m * S], [m * S, -m * S @ S + np.diag([0.4, 0.5, 0.6])]])
    values = [f"{v:.15e}" for v in M[np.tril_indices(6)]]
    lines = [",".join(values[:5])] + [",".join(values[k : k + 8]) for k in (5, 13)]
    one = model_of("GRID,1,,0.,0.,0.\nCONM1,1,1,," + "\n,".join(lines) + "\n").model
    two = FEModel()
    two.add_node(1, (0, 0, 0))
    two.add_mass(1, m, np.diag([0.4, 0.5, 0.6]), c)
    np.testing.assert_allclose(assemble(one)[1].toarray(), assemble(two)[1].toarray(), atol=1e-14)


# ---------------------------------------------------------------- rigid elements
FRAME = """\
GRID,1,,0.,0.,0.
GRID,2,,1.,0.,0.
GRID,3,,1.5,.5,.2
MAT1,1,7.e10,,.3,2700.
PBAR,1,1,1.e-4,1.e-9,2.e-9,3.e-9
CBAR,1,1,1,2,0.,1.,0.
CONM2,9,3,,.5,,,,,+C
+C,.01,,.02,,,.03
"""


def test_rbar_any_independent_split_equals_rbe2():
    """RBAR ties both ends rigidly whichever six components are independent: the same modes as
    an RBE2 (free-free, 6 rigid modes), with CNA 123456 or split CNA 123 / CNB 456."""
    ref = frequencies(FRAME + "RBE2,5,2,123456,3\n", 5e3, n_rigid=6).frequencies_hz
    for card in ("RBAR,5,2,3,123456", "RBAR,5,2,3,123,456", "RBAR,5,2,3,123456,,,123456"):
        f = frequencies(FRAME + card + "\n", 5e3, n_rigid=6).frequencies_hz
        np.testing.assert_allclose(f, ref, rtol=1e-9, atol=1e-9)
    with pytest.raises(NastranError, match="RBAR 5: field 5 .*need 6"):
        model_of(FRAME + "RBAR,5,2,3,12345\n")


def test_rbe2_subset_components():
    """RBE2 CM = 123 ties only the translations: the payload's inertia then has its own
    rotations (massive, no stiffness: AUTOSPC fixes them) and the modes are those of the
    bar with a point mass at the offset (hand-built: a CONM2 with offset, no inertia)."""
    dm = model_of(FRAME + "RBE2,5,2,123,3\n")
    assert dm.model.spcs[3] == {3, 4, 5}
    hand = FEModel()
    hand.add_node(1, (0, 0, 0))
    hand.add_node(2, (1, 0, 0))
    sec = BeamSection(A=1e-4, Iy=2e-9, Iz=1e-9, J=3e-9)
    hand.add_beam(1, 2, sec, Material(7e10, 0.3, 2700.0), (0, 1, 0))
    hand.add_mass(2, 0.5, offset=(0.5, 0.5, 0.2))
    f1 = solve_modes(dm.model, 5e3, n_rigid=6).frequencies_hz
    f2 = solve_modes(hand, 5e3, n_rigid=6).frequencies_hz
    np.testing.assert_allclose(f1, f2, rtol=1e-9, atol=1e-9)


def test_rbe3_reference_is_the_least_squares_average():
    """Square of corner grids (+-a, +-b), reference at the centre, weights 1, 123: reference
    translation = mean corner translation, theta_z = sum(x v - y u) / sum(x^2 + y^2),
    theta_x = sum(y w) / sum(y^2), theta_y = -sum(x w) / sum(x^2)."""
    a, b = 2.0, 1.0
    corners = [(a, b), (-a, b), (-a, -b), (a, -b)]
    grids = "".join(f"GRID,{k + 1},,{x},{y},0.\n" for k, (x, y) in enumerate(corners))
    bulk = grids + "GRID,10,,0.,0.,0.\nRBE3,7,,10,123456,1.,123,1,2,+R\n+R,3,4\n"
    T, retained = constraint_transform(model_of(bulk).model)
    rng = np.random.default_rng(3)
    u = rng.standard_normal(retained.size)
    full = (T @ u).reshape(-1, 6)
    xy = np.array(corners)
    t = full[:4, :3]
    ref = full[4]
    np.testing.assert_allclose(ref[:3], t.mean(axis=0), rtol=1e-12)
    theta_z = np.sum(xy[:, 0] * t[:, 1] - xy[:, 1] * t[:, 0]) / np.sum(xy**2)
    theta_x = np.sum(xy[:, 1] * t[:, 2]) / np.sum(xy[:, 1] ** 2)
    theta_y = -np.sum(xy[:, 0] * t[:, 2]) / np.sum(xy[:, 0] ** 2)
    np.testing.assert_allclose(ref[3:], [theta_x, theta_y, theta_z], rtol=1e-12)
    with pytest.raises(NastranError, match="RBE3 7: .*only translations"):
        model_of(bulk.replace("1.,123,1", "1.,123456,1"))


def test_rbe3_adds_no_stiffness_and_carries_mass():
    """A free plate with an RBE3 (mass on the reference) keeps exactly 6 rigid-body modes."""
    plate = (
        "GRID,1,,0.,0.,0.\nGRID,2,,1.,0.,0.\nGRID,3,,1.,1.,0.\nGRID,4,,0.,1.,0.\n"
        "MAT1,1,7.e10,,.3,2700.\nPSHELL,1,1,.01,1\nCQUAD4,1,1,1,2,3,4\n"
        "GRID,10,,.5,.5,.3\nRBE3,7,,10,123456,1.,123,1,2\n,3,4\nCONM2,8,10,,1.\n"
    )
    modes = frequencies(plate, 2e3, n_rigid=6)
    assert modes.n_rigid == 6 and modes.frequencies_hz[6] > 1.0


# ---------------------------------------------------------------- round trip of the new cards
def test_new_cards_written_read_back_identical():
    bulk = (
        FRAME + "RBAR,5,2,3,123,456\nRBE3,7,,3,123456,1.,123,1,2,+R\n+R,2.5,12,1\n"
        "CELAS2,20,1.e4,1,1,2,2\nCELAS1,21,7,1,3\nPELAS,7,2.e3\nCBUSH,22,9,1,2,0.,1.,0.\n"
        "PBUSH,9,K,1.,2.,3.,4.,5.,6.\nCONM1,23,2,,1.,,1.\n,1.\nCHEXA,30,40,1,2,3,4,5,6,+H\n"
        "+H,7,8\nCPENTA,31,40,1,2,3,4,5,6\nCTETRA,32,40,1,2,3,4\nPSOLID,40,1\n"
        "PBEAM,50,1,1.,2.,3.,,4.\n,\n,.5,.6\n"
    )
    extra = "".join(f"GRID,{n},,{n}.,{n % 3}.,{n % 2}.\n" for n in range(4, 9))
    cards = quiet(parse_deck, bulk + extra).cards
    for fmt in ("small", "large"):
        assert quiet(parse_deck, "\n".join(format_bulk(cards, fmt))).cards == cards
