"""Cmatrix-column contributions of the TPF variants (f_max 30 Hz model): they rebuild the
variance of `analyze`, the bypass is the sensor noise, and the command line reports them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from blocks.performance import analyze
from tpf_sci.analysis.contributions import (
    cmatrix_contributions,
    contributions_text,
    drivers_text,
    grouped_shares,
)
from tpf_sci.cli.main import main
from tpf_sci.design.vector import ConstantsVector
from tpf_sci.model.simulation import build_model

FAST = ConstantsVector(f_max_hz=30.0)


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return build_model(constants=FAST, cache_dir=tmp_path_factory.mktemp("fe"))


def test_contributions_rebuild_the_variance_and_the_noise_bypasses(model):
    name = "CL_ISO_ACS_SN_OC"
    split = cmatrix_contributions(model, name)
    ref = analyze(model.variant(name), model.grid, modal=False, check_stability=False)
    np.testing.assert_allclose(split.total, ref.variance, rtol=1e-9)
    quiet = analyze(model.variant("CL_ISO_ACS_OC"), model.grid, modal=False, check_stability=False)
    np.testing.assert_allclose(split.remainder, ref.variance - quiet.variance, rtol=1e-6)


def test_open_loop_shares_sum_to_one_without_bypass(model):
    split = cmatrix_contributions(model, "OL")
    for by in ("node", "axis", "column"):
        shares = grouped_shares(split, "OPD12", by)
        assert shares["bypass"] == 0.0
        assert sum(shares.values()) == pytest.approx(1.0, rel=1e-10)
    nodes = grouped_shares(split, "OPD12", "node")
    assert set(nodes) - {"bypass"} <= {n.split(":")[1] for n in split.input_names}
    assert "OPD12" in contributions_text(split, ["OPD12"], "axis")
    with pytest.raises(ValueError, match="by must be one of"):
        grouped_shares(split, "OPD12", "mode")


def test_command_line(tmp_path, capsys):
    design = tmp_path / "fast.toml"
    design.write_text("[constants]\nf_max_hz = 30.0\n")
    common = ["--design", str(design), "--cache", str(tmp_path / "fe"), "--quiet"]
    assert main(["contributions", "OL", "--by", "axis", "--json", *common]) == 0
    shares = json.loads(capsys.readouterr().out)
    assert any("oc_bandwidth_hz" in w for w in shares.pop("warnings"))  # f_max 30 Hz < 100 Hz
    assert set(shares) == {"OPD12", "DWTx12", "DBSx12"}
    assert sum(shares["OPD12"].values()) == pytest.approx(1.0, rel=1e-9)
    assert main(["contributions", "OL", "--outputs", "OPD12", *common]) == 0
    assert "Shares are signed" in capsys.readouterr().out
    assert main(["contributions", "OL", "--outputs", "OPD99", *common]) == 2
    assert "unknown outputs ['OPD99']" in capsys.readouterr().err
    variant = "CL_ISO_ACS_SN_OC"
    assert main(["contributions", variant, "--by", "source", "--json", *common]) == 0
    split = json.loads(capsys.readouterr().out)
    assert set(split["DBSx12"]) == {"rwa", "sn"}
    assert sum(s["share"] for s in split["DBSx12"].values()) == pytest.approx(1.0, rel=1e-12)
    total = sum(s["rms"] ** 2 for s in split["OPD12"].values()) ** 0.5
    assert main(["table", "--variants", variant, "--json", *common]) == 0
    table = json.loads(capsys.readouterr().out)
    assert total * 1e9 == pytest.approx(table["models"][variant]["OPD12"], rel=1e-12)


def test_report_section_lists_axes_and_nodes(model):
    text = drivers_text(model, "OL", ["OPD12"], top=2)
    lines = text.splitlines()
    assert lines[0].startswith("What drives OL")
    assert lines[2].startswith("OPD12") and lines[4].startswith("OPD12")
    axis_names = {n.split(":")[2] for n in cmatrix_contributions(model, "OL").input_names}
    assert lines[2].split(": ")[1].split()[0] in axis_names


def test_elasticities_command(tmp_path, capsys):
    design = tmp_path / "small.toml"
    design.write_text(
        "[design]\nn_bays = 8\nelement_radius = 0.01016\nframe_width = 1.0\n"
        "frame_height = 1.0\n[constants]\nmesh_res = 1\nf_max_hz = 20.0\n"
    )
    common = ["--design", str(design), "--cache", str(tmp_path / "fe"), "--quiet"]
    fields = ["--fields", "isolator_corner_hz", "truss_modulus"]
    assert main(["elasticities", "CL_ISO_ACS_SN_OC", *fields, "--json", *common]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["fields"] == ["isolator_corner_hz", "truss_modulus"]
    assert set(data["elasticities"]["OPD12"]) == set(data["fields"])
    assert data["elasticities"]["OPD12"]["isolator_corner_hz"] > 0  # lower corner, better
    assert main(["elasticities", "OL", "--fields", "no_such_field", *common]) == 2
    assert "no_such_field" in capsys.readouterr().err
