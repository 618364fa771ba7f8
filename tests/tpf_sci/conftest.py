"""Shared fixtures: one nominal spacecraft and its low modes, and one cache directory for the
small-model FE solutions and bases, built once per session (per worker)."""

from __future__ import annotations

import pytest

from models.structure import solve_modes
from tpf_sci.design.vector import ConstantsVector, DesignVector
from tpf_sci.structure.spacecraft import Spacecraft, build_spacecraft

#: Cutoff of the shared modal solution, Hz: enough for thesis Table 7.1 (modes 7-12) and fast;
#: the full 278 Hz solution is exercised by benchmarks/bench_fe_tpf.py and the slow tests.
LOW_MODES_HZ = 12.0


@pytest.fixture(scope="session")
def nominal_spacecraft() -> Spacecraft:
    """The nominal spacecraft (default design, constants and options)."""
    return build_spacecraft(DesignVector(), ConstantsVector())


@pytest.fixture(scope="session")
def nominal_modes(nominal_spacecraft: Spacecraft):
    """Free-free modes of the nominal spacecraft up to `LOW_MODES_HZ`."""
    return solve_modes(nominal_spacecraft.model, LOW_MODES_HZ)


@pytest.fixture(scope="session")
def cache(tmp_path_factory):
    """The FE solution and reanalysis-basis cache of the small-model tests (it shadows pytest's
    own ``cache``). Entries are content-keyed and written atomically, so the modules share it:
    each small-model solution is computed once per worker, not once per module."""
    return tmp_path_factory.mktemp("fe_cache")
