"""One frequency lattice for a whole study: graded grids and spectra shared between its points.

`blocks.freqgrid.frequency_grid` picks a regular log grid (limits, spacing from the lightest
damping) and keeps a graded subset of it. A study point changes the modes, so each point needs
its own graded subset; but when every point grades the same regular lattice (a `GridLattice`
of fixed limits and spacing, chosen once for the study), every point's grid is a subset of it,
bit for bit. Each point's grid is the lattice's graded subset inside the point's own band, plus
the band's two ends, so that a spectrum with power beyond the modes (the sensor noise) is
integrated over the same band as on the point's own grid. The source spectra are evaluated and
checked once on the lattice (`LatticeSpectrum`, per process) and each point reads its values by
index, instead of evaluating and checking ~10^4 PSD matrices per point.

`LatticeSpectrum` is exact: at frequencies off the lattice (the band ends) it evaluates (and
checks) the original spectrum. A source whose spectrum is a non-negative multiple of a tabulated
one (a sampled sensor-noise level) reads the table times the factor (`ScaledSpectrum`), with no
new evaluation or check.
"""

from __future__ import annotations

import copy
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from blocks import Diagram
from blocks.freqgrid import FrequencyGrid, frequency_grid, grid_limits
from blocks.spectra import Spectrum, check_frequencies, check_psd_matrices
from tpf_sci.design.vector import DesignError

__all__ = ["GridLattice", "LatticeSpectrum", "ScaledSpectrum", "lattice_of", "on_lattice"]

#: Lattice spectra of this process, by (lattice, id of the original spectrum), least recently
#: used first; each entry holds the original, so its id stays unique while the entry lives.
_TABLES: OrderedDict[tuple, tuple[Spectrum, LatticeSpectrum]] = OrderedDict()
_MAX_TABLES = 16


@dataclass(frozen=True)
class GridLattice:
    """Fixed limits and spacing of the graded grids of a study.

    Attributes
    ----------
    f_min, f_max : grid limits, Hz
    zeta_min : damping ratio setting the regular spacing ``2 zeta_min / points_per_bandwidth``
    points_per_bandwidth : points per half-power bandwidth
    """

    f_min: float
    f_max: float
    zeta_min: float
    points_per_bandwidth: float

    def __post_init__(self) -> None:
        if not (0 < self.f_min < self.f_max < np.inf):
            raise DesignError(
                f"lattice limits must be 0 < f_min < f_max, got {self.f_min}, {self.f_max}"
            )
        if not (self.zeta_min > 0 and self.points_per_bandwidth > 0):
            raise DesignError(
                f"lattice zeta_min ({self.zeta_min}) and points_per_bandwidth "
                f"({self.points_per_bandwidth}) must be > 0"
            )

    def grid(self, diagram: Diagram) -> FrequencyGrid:
        """The diagram's graded grid on this lattice, over the diagram's own band.

        The points are those of the lattice's graded grid inside the band of the diagram's own
        `frequency_grid` (`blocks.freqgrid.grid_limits`), plus the band's two ends.

        Raises
        ------
        DesignError
            The diagram's band is not inside the lattice.
        """
        lo, hi = grid_limits(diagram)
        if not (self.f_min <= lo and hi <= self.f_max):
            raise DesignError(
                f"grid band {lo:.6g}-{hi:.6g} Hz is outside the lattice "
                f"{self.f_min:.6g}-{self.f_max:.6g} Hz"
            )
        g = self.lattice(diagram, graded=True)
        inside = (g.f_hz > lo) & (g.f_hz < hi)
        f = np.concatenate([[lo], g.f_hz[inside], [hi]])
        keep = np.concatenate([[True], g.keep[inside], [True]])
        return FrequencyGrid(f, keep, g.zeta_min, g.relative_spacing, g.grading)

    def lattice(self, diagram: Diagram, graded: bool = False) -> FrequencyGrid:
        """The whole lattice (with the diagram's breakpoints), or its graded subset."""
        kwargs = {} if graded else {"grading": None}
        return frequency_grid(
            diagram,
            f_min=self.f_min,
            f_max=self.f_max,
            zeta_min=self.zeta_min,
            points_per_bandwidth=self.points_per_bandwidth,
            **kwargs,
        )


def lattice_of(
    grids: Sequence[FrequencyGrid], points_per_bandwidth: float, widening: float = 1.0
) -> GridLattice:
    """The lattice covering grids (e.g. those of a study's extreme points): their widest limits,
    each widened by the factor ``widening`` (>= 1), and their finest spacing."""
    if not widening >= 1:
        raise DesignError(f"lattice widening must be >= 1, got {widening}")
    return GridLattice(
        min(float(g.f_hz[0]) for g in grids) / widening,
        max(float(g.f_hz[-1]) for g in grids) * widening,
        min(float(g.zeta_min) for g in grids),
        float(points_per_bandwidth),
    )


class LatticeSpectrum(Spectrum):
    """A spectrum evaluated and checked once on a lattice; exact lookups, else the original.

    A spectrum that is diagonal at every lattice point (independent channels, e.g. sensor
    noise) is stored as its diagonal (``table`` (n, size) instead of (n, size, size)).

    Parameters
    ----------
    original : the spectrum
    f_hz : (n,) increasing lattice frequencies, Hz
    """

    def __init__(self, original: Spectrum, f_hz: np.ndarray) -> None:
        self.original = original
        self.size = original.size
        self.breakpoints = tuple(original.breakpoints)
        self.band = tuple(original.band)
        self.f_hz = np.asarray(f_hz, float)
        table = check_psd_matrices(original(self.f_hz), self.size, "lattice spectrum")
        diagonal = np.einsum("fii->fi", table)
        off = table.copy()
        np.einsum("fii->fi", off)[:] = 0
        self.diagonal = not np.any(off)
        self.table = diagonal.copy() if self.diagonal else table

    @property
    def checks_values(self) -> bool:
        """Every value returned is checked (the table once, off-lattice values per call)."""
        return True

    def auto_psd(self, f_hz: np.ndarray) -> np.ndarray:
        """The auto-spectra, read from the table's diagonal (a diagonal table: without forming
        the matrices); the original's off the lattice."""
        f = check_frequencies(f_hz)
        idx, found = self._indices(f)
        rows = self.table[idx]
        out = (rows if self.diagonal else np.einsum("fii->fi", rows)).real.copy()
        if not found.all():
            out[~found] = self.original.auto_psd(f[~found])
        return out

    def _indices(self, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest lattice indices of ``f`` and which of them are exact."""
        idx = np.minimum(np.searchsorted(self.f_hz, f), self.f_hz.size - 1)
        return idx, self.f_hz[idx] == f

    def _evaluate(self, f: np.ndarray) -> np.ndarray:
        idx, found = self._indices(f)
        if self.diagonal:
            out = np.zeros((f.size, self.size, self.size), dtype=complex)
            np.einsum("fii->fi", out)[:] = self.table[idx]
        else:
            out = self.table[idx]
        if not found.all():
            out[~found] = check_psd_matrices(self.original(f[~found]), self.size, "spectrum")
        return out


class ScaledSpectrum(Spectrum):
    """``factor`` times a spectrum, checked when the spectrum is (a non-negative multiple of a
    checked PSD is one).

    Parameters
    ----------
    original : the spectrum
    factor : the multiple, >= 0
    """

    def __init__(self, original: Spectrum, factor: float) -> None:
        if not factor >= 0:
            raise DesignError(f"spectrum scale factor must be >= 0, got {factor}")
        self.original, self.factor = original, float(factor)
        self.size = original.size
        self.breakpoints = tuple(original.breakpoints)
        self.band = tuple(original.band)

    @property
    def checks_values(self) -> bool:
        """As the original's."""
        return self.original.checks_values

    def auto_psd(self, f_hz: np.ndarray) -> np.ndarray:
        """The original's auto-spectra times the factor."""
        return self.factor * self.original.auto_psd(f_hz)

    def _evaluate(self, f: np.ndarray) -> np.ndarray:
        return self.factor * self.original(f)


def _tabulated(spectrum: Spectrum, lattice: GridLattice, f_hz: np.ndarray) -> LatticeSpectrum:
    key = (lattice, id(spectrum))
    if key in _TABLES:
        _TABLES.move_to_end(key)
    else:
        while len(_TABLES) >= _MAX_TABLES:
            _TABLES.popitem(last=False)
        _TABLES[key] = (spectrum, LatticeSpectrum(spectrum, f_hz))
    return _TABLES[key][1]


def on_lattice(
    diagram: Diagram,
    lattice: GridLattice,
    sources: Sequence[str],
    scaled: Mapping[str, tuple[Spectrum, float]] | None = None,
) -> Diagram:
    """A copy of ``diagram`` whose named sources read their spectra from lattice tables.

    The tables are built on first use in this process (one evaluation and check of each
    spectrum on the whole lattice) and reused while the source's spectrum object is the same.
    ``scaled`` maps a source name to ``(spectrum, factor)``: that source reads ``factor`` times
    the table of ``spectrum`` (its spectrum must be exactly that multiple, e.g. a sensor-noise
    level applied to the nominal noise).
    """
    out = diagram.copy()
    f_hz: np.ndarray | None = None
    tables = {name: (out.block(name).spectrum, None) for name in sources}
    tables.update(scaled or {})
    for name, (spectrum, factor) in tables.items():
        if (lattice, id(spectrum)) not in _TABLES and f_hz is None:
            f_hz = lattice.lattice(diagram).f_hz
        new = copy.copy(out.block(name))
        table = _tabulated(spectrum, lattice, f_hz)
        new.spectrum = table if factor is None else ScaledSpectrum(table, factor)
        out.replace(new)
    return out
