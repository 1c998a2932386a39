"""`flexarm lambda`: JSON report of both models, consistent with the library; plot; errors."""

import json

import pytest

from flexarm import cli, config
from flexarm.inversion import rack
from flexarm import paths

CONFIGS = paths.ROOT / "host" / "configs"


def run_json(capsys, *argv):
    assert cli.main(["lambda", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_rack_arm_report(capsys):
    rep = run_json(capsys, str(CONFIGS / "default.toml"))
    cfg = config.load(CONFIGS / "default.toml")
    for key in ("lambda0", "model", "lambda", "zero_dynamics_eigenvalues", "stable"):
        assert key in rep
    assert rep["lambda"] == cfg.loop["lambda"]
    assert rep["lambda0"] == pytest.approx(rack.lambda0(rack.rack_arm(cfg, payload="lumped")))
    assert rep["stable"] is (rep["lambda"] < rep["lambda0"])
    for key in ("lambda0_by_modes", "lambda0_firmware_basis_by_modes"):
        by_n = [rep[key][str(n)] for n in (1, 2, 3, 4)]
        assert all(a > b for a, b in zip(by_n, by_n[1:]))
    assert rep["lambda0_by_modes"]["1"] == pytest.approx(rack.lambda0(rack.rack_arm(cfg, 1)))
    assert len(rep["zero_dynamics_eigenvalues"]) == 2 * cfg.loop.modes
    # along the locus the zero dynamics turns unstable (a real positive eigenvalue) past lambda0
    for entry in rep["zero_dynamics_locus"]:
        unstable = max(re for re, _ in entry["eigenvalues"]) > 0
        assert unstable == (entry["lambda"] > rep["lambda0"]), entry["lambda"]
    assert all(re < 0 for re, _ in rep["zero_dynamics_eigenvalues"])
    # the exact beam has a real zero at every lambda listed from 0.15 on
    zs = rep["exact"]["first_real_zero_per_s"]
    assert all(z is not None and z > 0 for lam, z in zip(rep["exact"]["lambda"], zs) if lam >= 0.15)


def test_spring_link_report_and_lambda_override(capsys):
    rep = run_json(capsys, str(CONFIGS / "deluca_uniform.toml"))
    assert rep["lambda0"] == pytest.approx(2 / 3) and rep["stable"] is True
    rep = run_json(capsys, str(CONFIGS / "deluca_uniform.toml"), "--lambda", "0.9")
    assert rep["lambda"] == 0.9 and rep["stable"] is False
    assert max(re for re, _ in rep["zero_dynamics_eigenvalues"]) > 0


def test_plot_is_written(tmp_path, capsys):
    out = tmp_path / "lam"
    assert cli.main(["lambda", str(CONFIGS / "deluca_uniform.toml"), "--plot", "--out", str(out)]) == 0
    assert (out / "zero_dynamics_locus.png").stat().st_size > 5000
    assert json.loads((out / "lambda.json").read_text())["model"] == "spring_link"
    assert "lambda0 = 0.6667" in capsys.readouterr().out


def test_bad_lambda_and_bad_config_exit_2(tmp_path, capsys):
    assert cli.main(["lambda", str(CONFIGS / "default.toml"), "--lambda", "1.5"]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text((CONFIGS / "deluca_uniform.toml").read_text().replace("l1 = 0.5", "l1 = -0.5"))
    assert cli.main(["lambda", str(bad)]) == 2
    assert "link.l1" in capsys.readouterr().err
