"""Degenerate structures and grids, restated in field names (`tpf_sci.design.diagnose`).

The validity ranges (`tpf_sci.design.validity`) refuse these designs at the command line; trade
studies and the library call the model directly, where the eigen solver and the grid builder must
still stop at once and the message must name the fields to change, never the solver's options
(``n_rigid``, ``zeta_min``, ``max_points``).
"""

from __future__ import annotations

import time

import pytest

from blocks.freqgrid import GridSizeError
from models.structure import DegenerateSpectrumError
from tpf_sci.cli.main import main
from tpf_sci.design.diagnose import far_from_nominal
from tpf_sci.design.vector import ConstantsVector, DesignError, DesignVector
from tpf_sci.model.presets import small_model
from tpf_sci.model.simulation import build_model
from tpf_sci.structure.fe_cache import solve_spacecraft

INTERNAL = ("n_rigid", "zeta_min", "max_points", "rigid_tol", "sigma", "window_modes")


def _refused(design: DesignVector, constants: ConstantsVector) -> DesignError:
    start = time.process_time()
    with pytest.raises(DesignError) as info:
        solve_spacecraft(design, constants)
    assert time.process_time() - start < 10.0
    message = str(info.value)
    assert not any(word in message for word in INTERNAL), message
    assert isinstance(info.value.__cause__, DegenerateSpectrumError | type(None))
    return info.value


@pytest.mark.parametrize(
    ("changes", "kind", "named"),
    [
        ({"truss_modulus": 1e-300}, "collapsed", "truss_modulus = 1e-300"),
        ({"truss_modulus": 1e300}, "stiffness_scale", "truss_modulus = 1e+300"),
        ({"combiner_mass": 1e30}, "mass_range", "combiner_mass = 1e+30"),
        ({"f_max_hz": 1e-6}, "band", "f_max_hz = 1e-06"),
    ],
)
def test_issue_cases_name_the_field(changes, kind, named):
    design, constants = DesignVector(), ConstantsVector()
    if "truss_modulus" in changes:
        design = design.replace(**changes)
    else:
        constants = constants.replace(**changes)
    err = _refused(design, constants)
    assert err.__cause__.kind == kind
    assert named in str(err)


def test_no_flexible_mode_in_the_band():
    """f_max_hz = 1 Hz, below the first flexible mode (1.21 Hz): only rigid-body modes."""
    design, constants = small_model()
    err = _refused(design, constants.replace(f_max_hz=1.0))
    assert "no flexible mode below f_max_hz = 1 Hz" in str(err)


def test_far_fields_listed_farthest_first():
    design = DesignVector(truss_modulus=7.2e5, truss_density=28.0, support_modulus=2e11)
    far = far_from_nominal(design, ConstantsVector(), ("truss_density", "truss_modulus"))
    assert far == ["truss_modulus = 720000 (nominal 7.2e+10)", "truss_density = 28 (nominal 2800)"]


def test_grid_too_large_names_the_damping(tmp_path):
    """modal_damping = 2e-6 is meaningful (a warning) but the grid would need ~10^7 points."""
    design, constants = small_model()
    constants = constants.replace(modal_damping=2e-6)
    with pytest.raises(DesignError, match=r"raise modal_damping \(now 2e-06\)") as info:
        build_model(design, constants, cache_dir=tmp_path)
    assert isinstance(info.value.__cause__, GridSizeError)
    assert not any(word in str(info.value) for word in INTERNAL)


def test_uncertainty_sample_names_its_damping(tmp_path):
    """A Monte Carlo sample of modal_damping that needs a grid too large: the sampled value."""
    from tpf_sci.studies.uncertainty import TPFUncertaintyModel

    model = build_model(*small_model(), cache_dir=tmp_path)
    with pytest.raises(DesignError, match=r"raise modal_damping \(now 3e-07\)"):
        TPFUncertaintyModel().evaluate({"modal_damping": 3e-7}, model)


def test_cli_reports_the_grid_in_field_names(tmp_path, capsys):
    path = tmp_path / "design.toml"
    path.write_text(
        "[design]\nn_bays = 8\n[constants]\nmesh_res = 1\nf_max_hz = 20.0\nmodal_damping = 2e-6\n"
    )
    assert main(["table", "--design", str(path), "--cache", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.splitlines()[-1].startswith("tpf-sci: error: the frequency grid")
    assert "modal_damping" in err.splitlines()[-1]
