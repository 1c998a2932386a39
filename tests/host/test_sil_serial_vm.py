"""Acceptance of the serial arm's SIL: flexarm-serial built with each Bicchi config's joint
tables and the servo-and-statics plant node on vcan (one VM boot per config), all four
scenarios. The tests read the reports and recompute the main numbers from the records the node
kept (what it received and what it reported on the bus), not from the report's own verdict."""

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from flexarm import config
from flexarm import statics as S
from flexarm.paths import CONFIGS, ROOT
from flexarm.sil import serial

FLEXARM = (sys.executable, "-c", "import sys; from flexarm.cli import main; sys.exit(main(sys.argv[1:]))")
pytestmark = pytest.mark.vm


@pytest.fixture(scope="module", params=[3, 5], ids=["bicchi_3dof", "bicchi_5dof"])
def sil(request):
    path = CONFIGS / f"bicchi_{request.param}dof.toml"
    (ROOT / "build").mkdir(exist_ok=True)
    out = Path(tempfile.mkdtemp(prefix="sil-serial-test-", dir=ROOT / "build"))
    res = subprocess.run([*FLEXARM, "sil", str(path), "--out", str(out)], cwd=ROOT, capture_output=True,
                         text=True, timeout=1500)
    assert (out / "report.json").exists(), res.stdout[-3000:] + res.stderr[-3000:]
    top = json.loads((out / "report.json").read_text())
    recs = {r["scenario"]: json.loads((out / r["scenario"] / "records.json").read_text()) for r in top["runs"]}
    yield config.load(path), res, top, recs
    if top["all_pass"]:
        shutil.rmtree(out, ignore_errors=True)


def test_every_scenario_passes(sil):
    _cfg, res, top, _ = sil
    assert res.returncode == 0 and top["all_pass"], (res.stdout + res.stderr)[-3000:]
    assert [r["scenario"] for r in top["runs"]] == list(serial.SCENARIOS)


def _reported_error(cfg, rec):
    _, wd = serial.SerialPlant(cfg).load(rec["t"])
    return wd - np.array(rec["w_base"])


def test_corrected_stream_cancels_the_error_as_flexarm_correct_does(sil):
    cfg, _, _, recs = sil
    c = S.correct_config(cfg)  # the paper's case, which the schedule ends holding
    last = recs["corrected"][-1]
    assert np.allclose(last["q_set"], c.q_final.astype(np.float32), rtol=0, atol=0)
    e = _reported_error(cfg, last)
    load = float(np.max(np.abs(cfg.load.wrench)))
    assert np.max(np.abs(e - c.e_final)) <= 1e-6 * load


def test_nominal_stream_leaves_the_papers_uncorrected_error(sil):
    cfg, _, _, recs = sil
    c = S.correct_config(cfg)
    e = _reported_error(cfg, recs["nominal"][-1])
    load = float(np.max(np.abs(cfg.load.wrench)))
    assert np.max(np.abs(e - c.e_initial)) <= 1e-6 * load
    paper = serial.PAPER_UNCORRECTED[len(cfg.joint)]
    assert np.max(np.abs(e[[0, 1, 5]] - np.array(paper))) <= serial.PAPER_DIGITS


def test_stop_and_fault_hold_the_last_set_point(sil):
    _cfg, _, top, recs = sil
    for name, state in (("stop", "IDLE"), ("drop", "FAULT")):
        rs = recs[name]
        first = next(i for i, r in enumerate(rs) if serial.STATE[r["state"]] == state)
        for r in rs[first:]:
            assert r["q_set"] == rs[first - 1]["q_set"] and set(r["hold"]) == {1}
    drop = next(r for r in top["runs"] if r["scenario"] == "drop")
    assert drop["final_fault"] == "SENSOR_TIMEOUT"
