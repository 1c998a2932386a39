"""flexarm robust: the [robust] table, the sampling, the in-process lockstep runner (the compiled
core against the C plant) and the campaign on Dask: outputs, resume, a worker killed mid-run,
bad input."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest
from scipy import stats

from flexarm import config, paths
from flexarm.commands.tables import generate
from flexarm.robust import runner
from flexarm.robust.sample import corner_points, lhs_points, mc_point, values_of
from flexarm.sil.arm import SilArm

DEFAULT = paths.DEFAULT_CONFIG
FLEXARM = [sys.executable, "-m", "flexarm.cli"]

# A small campaign: 6 Monte Carlo points, 2 of a hypercube, one refinement round from the worst.
SMALL = """
[robust]
samples = 6
seed = 3
corners = false
lhs = 2
refine = 1
refine_rounds = 1

[robust.vary]
"payload.mass" = { dist = "uniform", lo = 0.7, hi = 1.3, relative = true }
"motor.torque_constant" = { dist = "normal", lo = 0.9, hi = 1.1, sd = 0.05, relative = true }
"rig.coulomb_friction" = { dist = "uniform", lo = 0.0, hi = 0.3 }
"rig.latency_steps" = { dist = "uniform", lo = 0, hi = 1 }
"""


def _without_robust(text: str) -> str:
    return text[: text.index("\n[robust]")] + "\n"


@pytest.fixture(scope="module")
def lib(build_firmware):
    build_firmware("robust-lib")
    return runner.load_library()


@pytest.fixture(scope="module")
def tables(default_cfg):
    encs, _ = generate(default_cfg)
    return runner.TableSet(encs)


@pytest.fixture(scope="module")
def small_config(tmp_path_factory):
    p = tmp_path_factory.mktemp("robust-config") / "small.toml"
    p.write_text(_without_robust(DEFAULT.read_text()) + SMALL)
    return p


def _robust(table_text: str):
    data = tomllib.loads(_without_robust(DEFAULT.read_text()) + table_text)
    return config.validate(data)


# --- the [robust] table ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "entry, where, problem",
    [
        ('"payload.massx" = { dist = "uniform", lo = 0, hi = 1 }', "robust.vary.payload.massx", "unknown field"),
        ('"task.stroke" = { dist = "uniform", lo = 0, hi = 1 }', "robust.vary.task.stroke", "not a physical field"),
        ('"payload.mass" = { dist = "uniform", lo = 1.3, hi = 0.7, relative = true }', "robust.vary.payload.mass.lo", "lo > hi"),
        ('"payload.mass" = { dist = "normal", lo = 0.7, hi = 1.3, sd = 0.0 }', "robust.vary.payload.mass.sd", "must be > 0"),
        ('"payload.mass" = { dist = "normal", lo = 0.7, hi = 1.3, sd = -1.0 }', "robust.vary.payload.mass.sd", "must be > 0"),
        ('"payload.mass" = { dist = "normal", lo = 0.7, hi = 1.3 }', "robust.vary.payload.mass.sd", "missing field"),
        ('"beam.kelvin_voigt" = { dist = "loguniform", lo = 0.0, hi = 2.0 }', "robust.vary.beam.kelvin_voigt.lo", "lo > 0"),
        ('"payload.mass" = { dist = "cauchy", lo = 0, hi = 1 }', "robust.vary.payload.mass.dist", "must be one of"),
        ('"rig.latency_steps" = { dist = "uniform", lo = 0, hi = 1.5 }', "robust.vary.rig.latency_steps", "integers"),
        ('"rig.current_limited" = { dist = "uniform", lo = 0, hi = 1 }', "robust.vary.rig.current_limited", "cannot vary"),
        ('"payload.mass" = { dist = "uniform", lo = 0, hi = 1, spread = 2 }', "robust.vary.payload.mass.spread", "unknown field"),
    ],
)
def test_bad_distributions_name_the_field(entry, where, problem):
    with pytest.raises(config.ConfigError) as exc:
        _robust(f"[robust]\n[robust.vary]\n{entry}\n")
    assert exc.value.where == where and problem in exc.value.problem


def test_bounds_must_be_values_of_the_field(default_cfg):
    cfg = _robust('[robust]\n[robust.vary]\n"payload.mass" = { dist = "uniform", lo = -1.0, hi = 1.3, relative = true }\n')
    with pytest.raises(config.ConfigError) as exc:
        config.robust_vary(cfg)
    assert exc.value.where == "robust.vary.payload.mass.lo"
    # the field's own range rule, as validation of payload.mass = -0.05 words it
    data = config.load(DEFAULT).to_dict()
    data["payload"]["mass"] = -0.05
    with pytest.raises(config.ConfigError) as own:
        config.validate(data)
    assert own.value.where == "payload.mass" and exc.value.problem == own.value.problem


def test_robust_leaves_the_hash_and_the_tables_alone(default_cfg):
    bare = config.validate(tomllib.loads(_without_robust(DEFAULT.read_text())))
    assert "robust" in default_cfg and bare.hash == default_cfg.hash
    assert json.loads((paths.TABLES / "manifest.json").read_text())["config_hash"] == default_cfg.hash


def test_relative_bounds_are_multiples_of_the_design(default_cfg):
    v = config.robust_vary(default_cfg)
    assert v["payload.mass"]["lo"] == pytest.approx(0.7 * default_cfg.payload.mass, rel=1e-15)
    assert v["beam.kelvin_voigt"]["hi"] == pytest.approx(2.0 * default_cfg.beam.kelvin_voigt, rel=1e-15)
    assert v["rig.coulomb_friction"] == {"dist": "uniform", "type": "float", "lo": 0.0, "hi": 0.3}


# --- sampling ----------------------------------------------------------------------------------

VARY = {
    "a": {"dist": "uniform", "type": "float", "lo": 2.0, "hi": 5.0},
    "b": {"dist": "loguniform", "type": "float", "lo": 0.5, "hi": 8.0},
    "c": {"dist": "normal", "type": "float", "lo": -1.0, "hi": 3.0, "mean": 0.5, "sd": 1.5},
    "k": {"dist": "uniform", "type": "int", "lo": 0.0, "hi": 2.0},
}


def test_corners_are_the_bounds():
    seen = {tuple(values_of(VARY, u).values()) for u in corner_points(4)}
    assert len(seen) == 16
    for vals in seen:
        assert vals[0] in (2.0, 5.0) and vals[1] in (0.5, 8.0) and vals[2] in (-1.0, 3.0) and vals[3] in (0, 2)


def test_monte_carlo_follows_each_distribution():
    """Kolmogorov-Smirnov against scipy's own distributions (not our inverse CDFs): with 4000
    samples a true distribution gives p < 1e-4 once in 10^4 runs."""
    pts = [values_of(VARY, mc_point(11, i, 4)) for i in range(4000)]
    a, b, c, k = (np.array([p[n] for p in pts]) for n in "abck")
    assert stats.kstest(a, stats.uniform(2.0, 3.0).cdf).pvalue > 1e-4
    assert stats.kstest(b, stats.loguniform(0.5, 8.0).cdf).pvalue > 1e-4
    lo, hi = (-1.0 - 0.5) / 1.5, (3.0 - 0.5) / 1.5
    assert stats.kstest(c, stats.truncnorm(lo, hi, loc=0.5, scale=1.5).cdf).pvalue > 1e-4
    counts = np.bincount(k.astype(int), minlength=3)
    assert stats.chisquare(counts).pvalue > 1e-4 and set(np.unique(k)) == {0, 1, 2}


def test_a_sample_depends_on_its_seed_and_index_alone():
    assert np.array_equal(mc_point(5, 17, 4), mc_point(5, 17, 4))
    assert not np.array_equal(mc_point(5, 17, 4), mc_point(5, 18, 4))


def test_latin_hypercube_has_one_point_per_stratum():
    u = np.array(lhs_points(2, 10, 3))
    for j in range(3):
        assert sorted(np.floor(u[:, j] * 10).astype(int)) == list(range(10))


# --- the runner: the compiled core against the C plant ------------------------------------------


TRUTH = {"payload.mass": 0.06, "motor.torque_constant": 0.046, "rig.coulomb_friction": 0.2, "rig.latency_steps": 1}


def test_feed_forward_commands_the_table_whatever_the_arm(lib, default_cfg, tables):
    """FF is open loop: the COMMANDs are the u_ff table at mid-step (the command is held over
    the step, firmware/core/controller.c) through the drive's slew limit (loop.slew_rate) in
    the DBC's 1 mV codes, the same on any arm."""
    design = runner.run_arm(default_cfg, tables, SilArm(default_cfg), "ff", traces=True)
    truth = runner.run_arm(default_cfg, tables, SilArm(config.truth_config(default_cfg, TRUTH)), "ff", traces=True)
    u_ff = {e.table.name: e.table.data for e in tables.encs}["u_ff"][:, 0]
    assert design.steps == truth.steps == len(u_ff) - 1
    assert np.array_equal(design.volts, truth.volts)
    step = default_cfg.loop.slew_rate * default_cfg.loop.sample_period
    want = np.empty(design.steps)
    last = 0.0
    for k in range(design.steps):
        mid = 0.5 * (u_ff[k] + u_ff[min(k + 1, len(u_ff) - 1)])
        last += float(np.clip(mid - last, -step, step))
        want[k] = last
    # 1 mV codes with the rounding error carried to the next step (firmware/core/controller.c):
    # each code within 1 mV of the request, their running sum within half a code of the sum
    assert np.max(np.abs(design.volts - want)) <= 0.001 + 1e-6
    # + the float32 requests' own rounding, at most one ulp of the largest volts per step summed
    f32 = design.steps * float(np.spacing(np.float32(np.max(np.abs(want)))))
    assert np.max(np.abs(np.cumsum(design.volts - want))) <= 0.0005 + f32
    assert design.fault is None


def test_the_loop_answers_the_arm(lib, default_cfg, tables):
    truth = SilArm(config.truth_config(default_cfg, TRUTH))
    a = runner.run_arm(default_cfg, tables, SilArm(default_cfg), "both", traces=True)
    b = runner.run_arm(default_cfg, tables, truth, "both", traces=True)
    assert np.max(np.abs(a.volts - b.volts)) > 0.01  # the feedback acts on the other arm


@pytest.mark.parametrize("mode", ["ff", "both"])
def test_the_plant_in_the_runner_is_the_reference_plant(lib, default_cfg, tables, mode):
    """The runner's truth (tip, base, lambda-point before each step) against SilArm, the SIL's
    Python reference plant, stepped with the runner's own volts on a truth arm with friction and
    latency: the C stepper is tied to it within 1.6e-12 relative per step (docs/rig.md); over
    3000 steps under the same volts the difference stays within 1e-10 m of a 0.1 m stroke."""
    cfg = config.truth_config(default_cfg, TRUTH)
    run = runner.run_arm(default_cfg, tables, SilArm(cfg), mode, traces=True)
    ref = SilArm(cfg)
    tip, base = [], []
    for v in run.volts:
        tip.append(ref.tip())
        base.append(ref.base())
        ref.sensors()
        ref.step(float(v))
    assert np.max(np.abs(np.array(tip) - run.tip)) < 1e-10
    assert np.max(np.abs(np.array(base) - run.base)) < 1e-10


@pytest.mark.parametrize("mode", ["ff", "loop", "both"])
def test_the_runner_is_the_fast_lockstep_path_frame_for_frame(lib, lockstep_lib, default_cfg, default_tables, tables, mode):
    """One ctypes call per run (core and C plant in C) against flexarm.sil.lockstep (the same
    core through one ctypes call per frame, the SIL's Python reference plant), on a truth arm
    with friction and latency: the same COMMANDs, bit for bit, and the same tip to the C
    plant's rounding (within 1e-12 m)."""
    from flexarm.sil import lockstep

    cfg = config.truth_config(default_cfg, TRUTH)
    ref = lockstep.run(default_tables, default_cfg, mode, 3000, plant=SilArm(cfg))
    run = runner.run_arm(default_cfg, tables, SilArm(cfg), mode, traces=True)
    assert run.steps == len(ref.signals) == 3000
    assert np.array_equal(run.volts, ref.signals["volts"])
    assert np.max(np.abs(run.tip - ref.signals["tip"])) < 1e-12
    assert run.fault == ref.fault


def test_the_measure_is_the_sil_checks(lib, default_cfg, tables):
    from flexarm.sil import report as rep
    from flexarm.sil.arm import desired_tip

    run = runner.run_arm(default_cfg, tables, SilArm(default_cfg), "loop", traces=True)
    err = run.tip - desired_tip(default_cfg, run.t)
    assert run.rms_tip_error_m == pytest.approx(rep.rms(err), rel=1e-15)
    assert run.max_tip_error_m == np.max(np.abs(err)) and run.peak_voltage_V == np.max(np.abs(run.volts))
    assert run.steps == len(run.t) and run.t[1] - run.t[0] == pytest.approx(default_cfg.loop.sample_period)


def test_a_plan_that_has_run_is_refused(lib, default_cfg, tables):
    arm = SilArm(default_cfg)
    arm.sensors()
    arm.step(0.0)
    with pytest.raises(RuntimeError, match="fresh plant"):
        runner.run_arm(default_cfg, tables, arm, "ff")


# --- the campaign --------------------------------------------------------------------------------


def _rows(out):
    with open(out / "samples.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {(r["sample"], r["mode"]): {k: v for k, v in r.items() if k != "cpu_s"} for r in rows}, rows


def _cli(*args, **kw):
    return subprocess.run([*FLEXARM, "robust", *map(str, args)], capture_output=True, text=True, **kw)


@pytest.fixture(scope="module")
def campaign(lib, small_config, tmp_path_factory):
    out = tmp_path_factory.mktemp("robust") / "c"
    r = _cli(small_config, "--modes", "ff,both", "--workers", "2", "--out", out)
    assert r.returncode == 0, r.stderr
    return out, r


def test_campaign_outputs(campaign, default_cfg):
    out, r = campaign
    for name in ("robust.json", "samples.csv", "campaign.json", "errors.png", "sensitivity.png", "worst.png"):
        assert (out / name).stat().st_size > 0
    by_key, rows = _rows(out)
    assert len(by_key) == len(rows)  # every (point, mode) once
    mc = sorted({k[0] for k in by_key if k[0].startswith("mc-")})
    assert mc == sorted(f"mc-{i}" for i in range(6)) and {m for _, m in by_key} == {"ff", "both"}
    assert {k[0] for k in by_key if k[0].startswith("lhs-")} == {"lhs-0", "lhs-1"}
    assert any(k[0].startswith("refine-0-0-") for k in by_key)
    rep = json.loads((out / "robust.json").read_text())
    bound = default_cfg.sil.tip_rms_bound * abs(default_cfg.task.stroke)
    assert rep["bound_m"] == bound
    for mode in ("ff", "both"):
        mine = [r for r in rows if r["mode"] == mode and r["phase"] == "mc"]
        rms = np.array([float(r["rms_tip_error_m"]) for r in mine])
        ok = sum(1 for r, e in zip(mine, rms) if not r["fault"] and e <= bound)
        s = rep["modes"][mode]
        assert s["samples"] == 6 and s["within_bound"] == ok and s["rms_tip_error_m"]["p50"] == np.median(rms)
        allr = [float(r["rms_tip_error_m"]) for r in rows if r["mode"] == mode and not r["fault"]]
        if not any(r["fault"] for r in rows if r["mode"] == mode):
            assert s["worst"]["rms_tip_error_m"] == max(allr)
    assert "monte carlo" in r.stderr and "robust: both:" in r.stderr


def test_the_campaign_reproduces_a_sample_in_process(campaign, small_config, tables, lib):
    """A row of samples.csv is the runner's result for that point's values, run here."""
    out, _ = campaign
    by_key, _ = _rows(out)
    cfg = config.load(small_config)
    row = by_key[("mc-4", "both")]
    values = {n: (int(float(row[n])) if n == "rig.latency_steps" else float(row[n])) for n in config.robust_vary(cfg)}
    run = runner.run_arm(cfg, tables, SilArm(config.truth_config(cfg, values)), "both")
    assert float(row["rms_tip_error_m"]) == pytest.approx(run.rms_tip_error_m, rel=1e-12)


def test_same_command_again_resumes_with_nothing_to_do(campaign, small_config):
    out, _ = campaign
    before = (out / "samples.csv").read_text()
    r = _cli(small_config, "--modes", "ff,both", "--workers", "1", "--out", out)
    assert r.returncode == 0, r.stderr
    assert (out / "samples.csv").read_text() == before
    rep = json.loads((out / "robust.json").read_text())
    assert rep["this_run"]["points_run"] == 0 and rep["this_run"]["points_resumed"] == len(before.splitlines()[1:]) // 2


def test_a_killed_campaign_resumes_without_redoing_points(campaign, small_config, tmp_path):
    """Kill the whole campaign (client and its LocalCluster) once a few points are on disk, cut
    the last row short as a kill mid-write would, run the same command: the points on disk are
    kept, the rest are run, and the result is the uninterrupted campaign's, row for row."""
    ref, _ = _rows(campaign[0])
    out = tmp_path / "c"
    p = subprocess.Popen(
        [*FLEXARM, "robust", str(small_config), "--modes", "ff,both", "--workers", "1", "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        f = out / "samples.csv"
        if f.exists() and len(f.read_text().splitlines()) >= 1 + 2 * 4:
            break
        time.sleep(0.05)
    assert p.poll() is None  # mid-campaign
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    text = (out / "samples.csv").read_text()
    kept = len(text.splitlines()) - 1
    assert kept >= 8 and not (out / "robust.json").exists()
    (out / "samples.csv").write_text(text + "mc-5,mc,ff,0.05")  # a row cut short
    r = _cli(small_config, "--modes", "ff,both", "--workers", "1", "--out", out)
    assert r.returncode == 0, r.stderr
    assert "resuming" in r.stderr
    got, rows = _rows(out)
    assert len(rows) == len(got) and set(got) == set(ref)
    for key, row in got.items():
        assert row == ref[key], key
    rep = json.loads((out / "robust.json").read_text())
    assert rep["this_run"]["points_resumed"] >= kept // 2 and rep["this_run"]["points_run"] + rep["this_run"][
        "points_resumed"
    ] == len(ref) // 2


def test_a_worker_killed_mid_campaign_loses_and_doubles_nothing(campaign, small_config, tmp_path):
    """A cluster of a scheduler and two workers on 127.0.0.1; the campaign on it through
    --scheduler; one worker process killed (SIGKILL) once points are coming in: its tasks are
    re-run, and every point is in samples.csv once, equal to the uninterrupted campaign's."""
    from distributed import Client, LocalCluster

    ref, _ = _rows(campaign[0])
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None)
    client = Client(cluster)
    try:
        pids = client.run(os.getpid)
        out = tmp_path / "c"
        p = subprocess.Popen(
            [*FLEXARM, "robust", str(small_config), "--modes", "ff,both", "--scheduler", cluster.scheduler_address,
             "--out", str(out)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            f = out / "samples.csv"
            if f.exists() and len(f.read_text().splitlines()) >= 1 + 2 * 2:
                break
            time.sleep(0.02)
        victim = sorted(pids.values())[0]
        assert p.poll() is None  # mid-campaign
        os.kill(victim, signal.SIGKILL)
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        got, rows = _rows(out)
        assert len(rows) == len(got) and set(got) == set(ref)
        for key, row in got.items():
            assert row == ref[key], key
        after = client.run(os.getpid)
        assert victim not in after.values()  # the worker did die (the nanny started another)
    finally:
        client.close()
        cluster.close()


# --- bad input: one line, exit 2, nothing written --------------------------------------------------


@pytest.mark.parametrize(
    "extra, args, says",
    [
        ('"payload.massx" = { dist = "uniform", lo = 0, hi = 1 }', [], "robust.vary.payload.massx: unknown field"),
        ('"payload.mass" = { dist = "uniform", lo = 1.3, hi = 0.7, relative = true }', [], "lo > hi"),
        ('"payload.mass" = { dist = "normal", lo = 0.7, hi = 1.3, sd = 0 }', [], "sd: must be > 0"),
        ('"payload.mass" = { dist = "uniform", lo = 0.7, hi = 1.3 }', ["--samples", "0"], "--samples: must be > 0"),
        ('"payload.mass" = { dist = "uniform", lo = 0.7, hi = 1.3 }', ["--samples", "-3"], "--samples: must be > 0"),
        ('"payload.mass" = { dist = "uniform", lo = 0.7, hi = 1.3 }', ["--modes", "ff,fast"], "--modes"),
        ('"payload.mass" = { dist = "uniform", lo = 0.7, hi = 1.3 }', ["--scheduler", "tcp://127.0.0.1:9"], "cannot reach"),
    ],
)
def test_bad_input_one_line_exit_2_nothing_written(lib, tmp_path, extra, args, says):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(_without_robust(DEFAULT.read_text()) + "[robust]\n[robust.vary]\n" + extra + "\n")
    out = tmp_path / "out"
    r = _cli(cfg, *args, "--out", out)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], r.stderr
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_another_campaign_in_the_same_folder_is_refused(campaign, small_config):
    out, _ = campaign
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    r = _cli(small_config, "--modes", "both", "--out", out)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "other settings" in r.stderr
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before


def test_lawsearch_scores_each_setting_on_the_same_points(lib, monkeypatch, tmp_path, default_cfg, tables):
    """A one-setting grid per stage on 2 points: the config's own law comes first with ff beside
    it, and its median equals the runner's on those two truth arms, run here."""
    from flexarm.robust import lawsearch

    monkeypatch.setattr(lawsearch, "STAGE1", {"lambda": (0.1,), "pd_natural_frequency": (40.0,)})
    monkeypatch.setattr(
        lawsearch, "STAGE2", {"pd_damping_ratio": (0.8,), "kalman_force_noise": (0.05,), "kalman_modal_noise": (0.01,)}
    )
    out = tmp_path / "search.json"
    assert lawsearch.main([str(DEFAULT), "--samples", "2", "--workers", "1", "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [r["stage"] for r in rows] == [0, 1, 2] and "ff" in rows[0] and "ff" not in rows[1]
    assert rows[0]["loop"]["lambda"] == default_cfg.loop["lambda"] and rows[1]["loop"]["lambda"] == 0.1
    vary = config.robust_vary(default_cfg)
    rms = []
    for i in range(2):
        values = values_of(vary, mc_point(int(default_cfg.robust.seed), i, len(vary)))
        arm = SilArm(config.truth_config(default_cfg, values))
        rms.append(runner.run_arm(default_cfg, tables, arm, "both").rms_tip_error_m)
    assert rows[0]["both"]["median_m"] == pytest.approx(float(np.median(rms)), rel=1e-12)


@pytest.mark.parametrize(
    "change, says",
    [
        (("stroke = 0.1", "stroke = 0.0"), "robust: task.stroke = 0"),  # the bound is a fraction of it
        (("lambda = 0.15 ", "lambda = 0.9 "), "is not below lambda0"),  # as `flexarm tables` refuses it
    ],
)
def test_a_design_without_tables_or_bound_is_refused_before_the_cluster(lib, tmp_path, change, says):
    """Found by the full runs of test_full_runs_robust.py (they were tracebacks)."""
    cfg = tmp_path / "bad.toml"
    cfg.write_text(DEFAULT.read_text().replace(*change, 1))
    out = tmp_path / "out"
    r = _cli(cfg, "--samples", "2", "--out", out)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], r.stderr
    assert not out.exists()


def test_a_config_without_a_sil_section_takes_its_defaults(default_cfg):
    """[sil] is optional: the campaign's bound and search mode are then its defaults (this was an
    AttributeError, found by test_no_traceback.py)."""
    from flexarm.robust.campaign import Settings
    from flexarm.sil.harness import sil_settings

    data = default_cfg.to_dict()
    data.pop("sil")
    cfg = config.validate(data)
    s = Settings.of(cfg, 4, ["ff", "both"])
    d = sil_settings(cfg)
    assert s.tip_rms_bound == d["tip_rms_bound"] and s.bound_m == d["tip_rms_bound"] * 0.1
    assert s.search_mode == (d["mode"] if d["mode"] in ("ff", "both") else "ff")
