"""`flexarm simulate`: both models, CSV/JSON/PNG staged into --out, refusal above lambda0."""

import csv
import json

import numpy as np
import pytest

from flexarm import cli
from flexarm import paths

CONFIGS = paths.ROOT / "host" / "configs"


def read_csv(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_spring_link_closed_loop_writes_csv_json_png(tmp_path):
    out = tmp_path / "sim"
    assert cli.main(["simulate", str(CONFIGS / "deluca_uniform.toml"), "--lambda", "0.3", "--out", str(out)]) == 0
    head, data = read_csv(out / "simulate.csv")
    assert head[:3] == ["t_s", "y_des_rad", "y_lambda_rad"]
    assert data.shape[0] == 1001
    col = {h: data[:, i] for i, h in enumerate(head)}
    assert np.max(np.abs(col["y_lambda_rad"] - col["y_des_rad"])) < 1e-5
    assert col["y_des_rad"][-1] == pytest.approx(0.36)
    summary = json.loads((out / "simulate.json").read_text())
    assert summary["lambda"] == 0.3 and summary["mode"] == "closed"
    assert (out / "simulate.png").stat().st_size > 10_000


def test_spring_link_open_loop_generators_agree_with_the_loop(tmp_path):
    outs = {}
    for extra in ([], ["--open-loop", "--generator", "full"], ["--open-loop", "--generator", "reduced"]):
        out = tmp_path / ("_".join(extra) or "closed")
        assert cli.main(["simulate", str(CONFIGS / "deluca_uniform.toml"), "--lambda", "0.6", *extra,
                         "--out", str(out)]) == 0
        outs[out.name] = read_csv(out / "simulate.csv")[1]
    ref = outs["closed"]
    for name, data in outs.items():
        assert np.max(np.abs(data[:, 5] - ref[:, 5])) < 1e-3 * np.max(np.abs(ref[:, 5])), name


def test_unstable_lambda_is_refused_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "nothing"
    assert cli.main(["simulate", str(CONFIGS / "deluca_uniform.toml"), "--lambda", "1.0", "--out", str(out)]) == 2
    assert "lambda0" in capsys.readouterr().err
    assert not out.exists()
    assert cli.main(["simulate", str(CONFIGS / "default.toml"), "--lambda", "0.6", "--out", str(out)]) == 2
    assert not out.exists()


def test_rack_arm_closed_loop(tmp_path):
    out = tmp_path / "rack"
    assert cli.main(["simulate", str(CONFIGS / "default.toml"), "--reference", "fft", "--out", str(out)]) == 0
    summary = json.loads((out / "simulate.json").read_text())
    assert summary["fault_at"] is None and summary["tip_rms_fraction"] < 0.005
    head, data = read_csv(out / "simulate.csv")
    col = {h: data[:, i] for i, h in enumerate(head)}
    assert np.abs(col["tip_m"][-1] - col["tip_des_m"][-1]) < 5e-4
    assert (out / "references.png").exists()


def test_rack_arm_against_a_truth_file(tmp_path, capsys):
    """--truth: the FE plant runs the file's arm; simulate.json names it and its effects; a
    truth the chosen plant cannot run, or a bad one, is one line, exit 2, nothing written."""
    truth = tmp_path / "truth.toml"
    truth.write_text('[truth]\n"payload.mass" = 0.06\n"rig.coulomb_friction" = 0.2\n')
    out = tmp_path / "sim"
    args = ["simulate", str(CONFIGS / "default.toml"), "--reference", "fft", "--plant", "fe"]
    assert cli.main([*args, "--truth", str(truth), "--out", str(out)]) == 0
    summary = json.loads((out / "simulate.json").read_text())
    assert summary["truth"] == {"payload.mass": 0.06, "rig.coulomb_friction": 0.2}
    assert summary["rig_effects"] == {"coulomb": 0.2, "static": 0.2}
    capsys.readouterr()
    for text, argv, phrase in [
        ('[truth]\n"rig.coulomb_friction" = 0.2\n', ["simulate", str(CONFIGS / "default.toml")],
         "--truth: the modal plant has none of the rig's effects"),
        ('[truth]\n"loop.lambda" = 0.2\n', args, "truth.loop.lambda: not a physical field"),
        ('[truth]\n"payload.mass" = 0.06\n', ["simulate", str(CONFIGS / "deluca_uniform.toml")],
         "--truth: only rack_arm configs"),
    ]:
        truth.write_text(text)
        bad = tmp_path / "bad"
        assert cli.main([*argv, "--truth", str(truth), "--out", str(bad)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and phrase in err[0], err
        assert not bad.exists()
