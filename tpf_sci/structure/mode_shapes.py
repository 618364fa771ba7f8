"""Names of the TPF SCI spacecraft's mode shapes (thesis Table 7.1): `describe_mode` classifies one
mode of a `tpf_sci.structure.spacecraft.Spacecraft` (global bending, torsion or axial mode of the
truss, or mirror-local motion), `mode_table` lists the first flexible modes like the thesis's
table."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tpf_sci.structure.spacecraft import Spacecraft

__all__ = [
    "COUPLING_FRACTION",
    "MIRROR_LOCAL_FRACTION",
    "MIRROR_MOTION_FRACTION",
    "RIGID_BODY_HZ",
    "describe_mode",
    "mode_table",
]

#: Modes below this frequency are called rigid-body, Hz.
RIGID_BODY_HZ = 1e-3
#: Fraction of the kinetic energy in collector motion relative to the truss mount above which a
#: mode is "mirror-local".
MIRROR_LOCAL_FRACTION = 0.5
#: Fraction above which a global mode's description adds the dominant mirror motion.
MIRROR_MOTION_FRACTION = 0.05
#: Fraction of the section energy above which a global mode's second type is named too.
COUPLING_FRACTION = 0.25
_GLOBAL_TYPES = ("bending about y-axis", "bending about z-axis", "torsion mode", "axial mode")
_COUPLED_NAMES = ("bending about y", "bending about z", "torsion", "axial motion")
_RIGID_MOTIONS = ("lateral x", "lateral y", "piston", "tilt about x", "tilt about y", "clocking")
_AXES = np.eye(3)


@dataclass(frozen=True)
class _ModeClass:
    """Classification of one mode: kind (a `_GLOBAL_TYPES` entry or "mirror-local") + detail."""

    kind: str
    detail: str
    suffix: str


def describe_mode(spacecraft: Spacecraft, modes: object, k: int) -> str:
    """A short description of the shape of mode ``k`` (0-based column of ``modes.shapes``).

    Kinetic-energy weights are the lumped `Spacecraft.node_masses` times squared translations.
    Every truss frame's displacement is fitted (least squares) by a rigid section motion about its
    centre (x_j, 0, 0); every collector's mount nodes likewise about (x_mount, 0, 0). What the
    collector does beyond its mount's rigid motion is "relative" energy; if it exceeds
    `MIRROR_LOCAL_FRACTION` of the total, the mode is mirror-local, described by the dominant
    rigid motion of the most active part relative to the mount ("deformation" if rigid motions
    explain less than half). Otherwise each node's motion is attributed to its owner's section
    motion split into bending about y (z translation and y rotation), bending about z (y
    translation, z rotation), torsion (x rotation) and axial (x translation); the largest
    energy names the mode. Its order is its rank among the flexible modes of the same kind
    (so "2nd bending about z-axis" is the second mode classified so). Torsion modes also list
    which apertures twist in phase; a second type holding more than `COUPLING_FRACTION` of the
    section energy adds ", coupled with <type>" (torsion about the truss axis tilts the mirrors
    about x: the thesis's "with mirror tilt"); a global mode with more than
    `MIRROR_MOTION_FRACTION` relative collector energy adds " with <part> <motion>".

    Parameters
    ----------
    spacecraft : Spacecraft
    modes : object
        Has ``frequencies_hz``, ``shapes`` (6 n_nodes, n_modes) and ``node_ids``
        (e.g. `models.structure.Modes`).
    k : int
        Mode index, 0-based (thesis mode number k + 1).
    """
    f = np.asarray(modes.frequencies_hz)
    if abs(f[k]) < RIGID_BODY_HZ:
        return "rigid-body mode"
    context = _Context(spacecraft)
    this = context.classify(modes, k)
    if this.kind == "mirror-local":
        return f"mirror-local: {this.detail}"
    rank = 1 + sum(
        context.classify(modes, j).kind == this.kind for j in range(k) if abs(f[j]) >= RIGID_BODY_HZ
    )
    return f"{_ordinal(rank)} {this.kind}{this.detail}{this.suffix}"


def mode_table(spacecraft: Spacecraft, modes: object, ks: range = range(6, 12)) -> list[tuple]:
    """Rows (thesis mode number, frequency Hz, description) like thesis Table 7.1."""
    f = np.asarray(modes.frequencies_hz)
    context = _Context(spacecraft)
    kinds: list[str] = []
    rows = []
    for k in range(max(ks) + 1 if len(ks) else 0):
        if k >= f.size:
            break
        if abs(f[k]) < RIGID_BODY_HZ:
            text = "rigid-body mode"
        else:
            this = context.classify(modes, k)
            kinds.append(this.kind)
            if this.kind == "mirror-local":
                text = f"mirror-local: {this.detail}"
            else:
                rank = kinds.count(this.kind)
                text = f"{_ordinal(rank)} {this.kind}{this.detail}{this.suffix}"
        if k in ks:
            rows.append((k + 1, float(f[k]), text))
    return rows


class _Context:
    """Index arrays for classifying the modes of one spacecraft."""

    def __init__(self, sc: Spacecraft):
        self.sc = sc
        self.xyz = sc.model.coordinates
        self.m = sc.node_masses
        index = {n: i for i, n in enumerate(sc.model.node_ids)}
        self.frames = np.array([index[n] for n in sc.node_groups["truss"]]).reshape(-1, 4)
        self.centre = [index[n] for n in sc.node_groups["centre"]]
        self.apertures = range(1, sc.constants.n_apertures + 1)
        self.mounts = {i: [index[n] for n in sc.node_groups[f"mount{i}"]] for i in self.apertures}
        self.parts = {
            i: {
                part: [index[n] for n in sc.node_groups.get(f"{part}{i}", ())]
                for part in ("primary", "secondary", "struts")
            }
            for i in self.apertures
        }
        self.vertex = {
            i: {p: self.xyz[index[sc.critical_nodes[f"{p}{i}"]]] for p in ("primary", "secondary")}
            for i in self.apertures
        }
        self._cache: dict[tuple[int, int], _ModeClass] = {}

    def classify(self, modes: object, k: int) -> _ModeClass:
        key = (id(modes), k)
        if key not in self._cache:
            self._cache[key] = self._classify(_translations(self.sc, modes, k))
        return self._cache[key]

    def _classify(self, u: np.ndarray) -> _ModeClass:
        total = float(np.sum(self.m * np.sum(u**2, axis=1)))
        energy = np.zeros(4)
        relative: dict[int, dict[str, tuple[float, str]]] = {}
        twist_at = []
        for rows in self.frames:
            energy += self._section_energy(rows, rows, u)
        centre_frame = self.frames[len(self.frames) // 2]
        energy += self._section_energy(centre_frame, self.centre, u)
        for i in self.apertures:
            fit = self._fit(self.mounts[i], u)
            twist_at.append(fit[1][0])
            relative[i] = {}
            for part, rows in self.parts[i].items():
                if not rows:
                    continue
                energy += self._section_energy(self.mounts[i], rows, u, fit)
                rel = u[rows] - _rigid_field(fit, self.xyz[rows] - fit[2])
                e_rel = float(np.sum(self.m[rows] * np.sum(rel**2, axis=1)))
                vertex = self.vertex[i].get(part, self.xyz[rows].mean(axis=0))
                motion = _dominant_rigid_motion(self.xyz[rows], rel, self.m[rows], vertex)
                relative[i][part] = (e_rel, motion)
        rel_total = sum(e for parts in relative.values() for e, _ in parts.values())
        if rel_total > MIRROR_LOCAL_FRACTION * total:
            return _ModeClass("mirror-local", _describe_local(relative), "")
        order = np.argsort(energy)[::-1]
        kind = _GLOBAL_TYPES[order[0]]
        detail = ". " + _phase_groups(np.array(twist_at)) if kind == "torsion mode" else ""
        suffix = ""
        if energy[order[1]] > COUPLING_FRACTION * energy.sum():
            suffix += f", coupled with {_COUPLED_NAMES[order[1]]}"
        if rel_total > MIRROR_MOTION_FRACTION * total:
            i = max(relative, key=lambda a: sum(e for e, _ in relative[a].values()))
            part = max(relative[i], key=lambda p: relative[i][p][0])
            suffix = f" with {part} {relative[i][part][1]}"
        return _ModeClass(kind, detail, suffix)

    def _fit(self, rows: list[int], u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        origin = np.array([self.xyz[rows, 0].mean(), 0.0, 0.0])
        t, theta = _rigid_fit(self.xyz[rows], u[rows], origin)
        return t, theta, origin

    def _section_energy(self, fit_rows, rows, u, fit=None) -> np.ndarray:
        """Energy of the nodes ``rows`` moving with the section fitted on ``fit_rows``."""
        t, theta, origin = fit if fit is not None else self._fit(list(fit_rows), u)
        r = self.xyz[rows] - origin
        m = self.m[rows]
        fields = (
            t[2] * _AXES[2] + np.cross(theta[1] * _AXES[1], r),
            t[1] * _AXES[1] + np.cross(theta[2] * _AXES[2], r),
            np.cross(theta[0] * _AXES[0], r),
            np.broadcast_to(t[0] * _AXES[0], r.shape),
        )
        return np.array([np.sum(m * np.sum(np.atleast_2d(f) ** 2, axis=1)) for f in fields])


def _translations(spacecraft: Spacecraft, modes: object, k: int) -> np.ndarray:
    index = {int(n): i for i, n in enumerate(modes.node_ids)}
    rows = np.array([index[n] for n in spacecraft.model.node_ids])
    return np.asarray(modes.shapes)[:, k].reshape(-1, 6)[rows, :3]


def _rigid_field(fit: tuple, r: np.ndarray) -> np.ndarray:
    return fit[0] + np.cross(fit[1], r)


def _rigid_fit(points: np.ndarray, u: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, ...]:
    """Least-squares translation t and small rotation theta with u = t + theta x (p - origin)."""
    r = points - origin
    a = np.zeros((3 * len(r), 6))
    for n, (x, y, z) in enumerate(r):
        a[3 * n : 3 * n + 3, :3] = np.eye(3)
        a[3 * n : 3 * n + 3, 3:] = [[0.0, z, -y], [-z, 0.0, x], [y, -x, 0.0]]
    sol = np.linalg.lstsq(a, u.reshape(-1), rcond=None)[0]
    return sol[:3], sol[3:]


def _dominant_rigid_motion(points, rel, m, vertex) -> str:
    """Largest rigid motion (about the vertex) in a relative displacement, or "deformation"."""
    t, theta = _rigid_fit(points, rel, vertex)
    r = points - vertex
    energies = [float(np.sum(m)) * t[c] ** 2 for c in range(3)]
    energies += [
        float(np.sum(m * np.sum(np.cross(theta[c] * _AXES[c], r) ** 2, axis=1))) for c in range(3)
    ]
    if sum(energies) < 0.5 * float(np.sum(m * np.sum(rel**2, axis=1))):
        return "deformation"
    return _RIGID_MOTIONS[int(np.argmax(energies))]


def _describe_local(relative: dict[int, dict[str, tuple[float, str]]]) -> str:
    energy = {i: sum(e for e, _ in parts.values()) for i, parts in relative.items()}
    peak = max(energy.values())
    active = [i for i in sorted(energy) if energy[i] > 0.2 * peak]
    lead = max(energy, key=energy.get)
    part = max(relative[lead], key=lambda p: relative[lead][p][0])
    who = "aperture" if len(active) == 1 else "apertures"
    return f"{part} {relative[lead][part][1]}, {who} " + "&".join(map(str, active))


def _phase_groups(values: np.ndarray) -> str:
    lead = np.sign(values[0])
    groups = [[i + 1 for i, v in enumerate(values) if np.sign(v) == s] for s in (lead, -lead)]
    groups = [g for g in groups if g]
    if len(groups) == 1:
        return "All apertures in phase"
    return "Apertures " + ", ".join("&".join(map(str, g)) + " in phase" for g in groups)


def _ordinal(n: int) -> str:
    suffix = {1: "st", 2: "nd", 3: "rd"}.get(n if n < 20 else n % 10, "th")
    return f"{n}{suffix}"
