"""Truss generator: topology, mass by hand, mirror symmetry, rigidity, input errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.structure.truss import DIAGONAL_PATTERNS, MEMBER_KINDS, build_truss_geometry

C = ConstantsVector()


def _uniform_design(n_bays: int) -> DesignVector:
    return DesignVector(n_bays=n_bays, element_radius=0.01016, frame_width=1.0, frame_height=1.0)


def _hand_mass(design: DesignVector, constants: ConstantsVector) -> float:
    """Member lengths x area x density, summed bay by bay and frame by frame."""
    n = design.n_bays
    L = constants.baseline / n
    w, h, r = design.frame_width, design.frame_height, design.element_radius
    total = 0.0
    for j in range(n + 1):
        r_frame = r[0] if j == 0 else r[-1] if j == n else 0.5 * (r[j - 1] + r[j])
        frame = 2 * w[j] + 2 * h[j] + math.hypot(w[j], h[j])
        total += frame * math.pi * r_frame**2
    for j in range(n):
        dw, dh = 0.5 * (w[j + 1] - w[j]), 0.5 * (h[j + 1] - h[j])
        longeron = math.sqrt(L**2 + dw**2 + dh**2)
        # bottom/top diagonals span the mean width plus the taper, sides the mean height
        diag_wy = math.sqrt(L**2 + (0.5 * (w[j] + w[j + 1])) ** 2 + dh**2)
        diag_hz = math.sqrt(L**2 + dw**2 + (0.5 * (h[j] + h[j + 1])) ** 2)
        total += (4 * longeron + 2 * diag_wy + 2 * diag_hz) * math.pi * r[j] ** 2
    return total * design.truss_density


@pytest.mark.parametrize("pattern", sorted(DIAGONAL_PATTERNS))
def test_member_counts_8_unique_and_5_shared_per_bay(pattern):
    d = DesignVector()
    t = build_truss_geometry(d, C, pattern)
    n = d.n_bays
    assert t.nodes.shape == (4 * (n + 1), 3)
    assert t.members.shape == (8 * n + 5 * (n + 1), 2)
    kinds = np.array(MEMBER_KINDS)[t.kind]
    for j in range(n):
        in_bay = np.isin(kinds, ["longeron", "side_diagonal"]) & (t.bay == j)
        assert np.count_nonzero(in_bay) == 8
    for j in range(n + 1):
        in_frame = np.isin(kinds, ["batten", "frame_diagonal"]) & (t.bay == j)
        assert np.count_nonzero(in_frame) == 5
    pairs = {tuple(sorted(m)) for m in t.members.tolist()}
    assert len(pairs) == len(t.members)  # no duplicate members


def test_nominal_truss_mass_by_hand_and_vs_thesis():
    d = DesignVector()
    t = build_truss_geometry(d, C)
    mass = t.member_masses(d.truss_density).sum()
    # 40 bays of 1 m cubes: 160 m longerons, 164 m battens, 160 sqrt2 side + 41 sqrt2 frame
    hand = (160 + 164 + 201 * math.sqrt(2)) * math.pi * 0.01016**2 * 2800
    assert mass == pytest.approx(hand, rel=1e-12)
    assert mass == pytest.approx(_hand_mass(d, C), rel=1e-12)
    assert mass == pytest.approx(585.0, rel=0.10)  # thesis Table 7.2 (ours 552 kg, see report)


def test_tapered_truss_mass_by_hand():
    d = DesignVector.tapered(0.3, n_bays=10)
    radius = tuple(0.01 + 0.002 * min(j, 9 - j) for j in range(10))
    d = d.replace(element_radius=radius)
    t = build_truss_geometry(d, C)
    assert t.member_masses(d.truss_density).sum() == pytest.approx(_hand_mass(d, C), rel=1e-12)
    # centre frame 1.3 m square, end frames 0.7 m (thesis 7.2.2)
    centre = t.nodes[4 * 5 : 4 * 6]
    assert np.ptp(centre[:, 1]) == pytest.approx(1.3)
    assert np.ptp(t.nodes[:4, 2]) == pytest.approx(0.7)


@pytest.mark.parametrize("pattern", sorted(DIAGONAL_PATTERNS))
def test_truss_is_mirror_symmetric_about_x0(pattern):
    radius = tuple(0.01 + 0.001 * min(j, 11 - j) for j in range(12))
    d = DesignVector.tapered(0.2, n_bays=12).replace(element_radius=radius)
    t = build_truss_geometry(d, C, pattern)
    mirror = np.array([-1.0, 1.0, 1.0])

    def segments(nodes):
        ends = nodes[t.members]
        keys = set()
        for (a, b), r in zip(ends, t.radius, strict=True):
            pa, pb = tuple(np.round(a, 9)), tuple(np.round(b, 9))
            keys.add((min(pa, pb), max(pa, pb), round(r, 12)))
        return keys

    assert segments(t.nodes) == segments(t.nodes * mirror)
    # the diagonals alone are not symmetric about y = 0 or z = 0: the check is not vacuous
    assert segments(t.nodes) != segments(t.nodes * np.array([1.0, -1.0, 1.0]))


@pytest.mark.parametrize("pattern", sorted(DIAGONAL_PATTERNS))
def test_pin_jointed_truss_is_rigid(pattern):
    """Axial-only members: rank of the compatibility matrix is 3 n_nodes - 6 (no mechanism)."""
    t = build_truss_geometry(_uniform_design(6), C, pattern)
    n = t.nodes.shape[0]
    B = np.zeros((len(t.members), 3 * n))
    for e, (a, b) in enumerate(t.members):
        u = t.nodes[b] - t.nodes[a]
        u /= np.linalg.norm(u)
        B[e, 3 * a : 3 * a + 3] = -u
        B[e, 3 * b : 3 * b + 3] = u
    assert np.linalg.matrix_rank(B) == 3 * n - 6
    # without the frame diagonals the box bays are mechanisms
    keep = t.kind != MEMBER_KINDS.index("frame_diagonal")
    assert np.linalg.matrix_rank(B[keep]) < 3 * n - 6


def test_frame_geometry_matches_design():
    d = DesignVector()
    t = build_truss_geometry(d, C)
    x = t.nodes.reshape(-1, 4, 3)[:, 0, 0]
    assert np.allclose(x, np.linspace(-20.0, 20.0, 41), atol=1e-12)
    assert np.allclose(np.diff(x), d.bay_length)
    corners = t.nodes[:4]
    assert np.allclose(corners[:, 1:], [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"element_radius": -0.01}, "element_radius"),
        ({"element_radius": (0.01,) * 39}, "element_radius"),
        ({"n_bays": 0}, "n_bays"),
        ({"frame_width": 0.0}, "frame_width"),
        ({"frame_height": (1.0,) * 40}, "frame_height"),
    ],
)
def test_bad_design_names_the_field(kwargs, field):
    with pytest.raises(DesignError, match=field):
        DesignVector(**kwargs)


def test_taper_to_zero_width_is_rejected():
    with pytest.raises(DesignError, match="taper"):
        DesignVector.tapered(1.0)


def test_unknown_diagonal_pattern_is_rejected():
    with pytest.raises(DesignError, match="diagonal_pattern"):
        build_truss_geometry(DesignVector(), C, "zigzag")
