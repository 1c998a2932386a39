"""Full runs of `flexarm identify` (issue 11 item 5): IDENT logs of generated valid configs
(tests/host/hostile.py `valid_config`, its IDENT run cut to a few hundred steps) on generated
truth arms, each identified in-process: exit 0 with a finite report and an identified config
that loads as a config, or one line (exit 2; exit 3 when the fit does not converge) and nothing
written. The log is the run of the compiled firmware core (build/firmware/libflexarm-lockstep.so)
against the SIL's reference plant of the truth arm, as the `ident` SIL scenario records it on
the bus; every other example reads frames.log (the candump form), the rest signals.csv; every
10th one writes the Bode plot.
"""

from __future__ import annotations

import collections
import os
import shutil
import time

from hypothesis import assume, given

from flexarm import config

import full_runs

RUNS = 1000  # in `make test-deep`; `make test` runs full_runs.DEPTH of them


def _tables(cfg, tmp_path, hostile):
    """The design's tables, or None when `flexarm tables` refuses the config (in one line:
    then no IDENT run of it can exist)."""
    from flexarm.commands.tables import generate

    try:
        return generate(cfg)[0]
    except Exception:
        cfg_path = tmp_path / "refused.toml"
        cfg_path.write_text(cfg.path.read_text() if cfg.path else "")
        rc, _, err, _ = hostile.run_in_process(["tables", str(cfg_path), "--numeric-env", "native",
                                                "--out", str(tmp_path / "refused")])
        hostile.assert_one_line_naming_a_field(rc, err, (2, 3))
        return None


def test_identify_on_generated_arms_writes_a_finite_config_or_one_line(tmp_path, hostile, lockstep_lib):
    from flexarm.ident import excitation
    from flexarm.sil import lockstep
    from flexarm.sil.arm import SilArm

    seen: collections.Counter = collections.Counter()
    no_run: collections.Counter = collections.Counter()
    counter = iter(range(10**9))

    @hostile.examples(full_runs.depth(RUNS))
    @given(hostile.valid_config("rack_arm", mutations=(1, 6)), hostile.valid_truth_file())
    def prop(data, truth_text):
        hostile.assume_valid(data)
        k = next(counter)
        here = tmp_path / f"x{k}"
        here.mkdir()
        try:
            cfg_path = here / "design.toml"
            cfg_path.write_text(hostile.dump(data))
            cfg = config.load(cfg_path)
            encs = _tables(cfg, here, hostile)
            assume(encs is not None)
            (here / "truth.toml").write_text(truth_text)
            try:  # the arm the plant runs; a truth that makes no valid arm leaves the design's
                plant_cfg = config.truth_config(cfg, config.load_truth(here / "truth.toml"))
            except config.ConfigError:
                plant_cfg = cfg
            sched = excitation.schedule(cfg)
            try:
                run = lockstep.run(encs, cfg, "ident", sched.end_step + 20, plant=SilArm(plant_cfg))
            except (RuntimeError, ValueError) as exc:  # the core did not arm or start: no IDENT log
                no_run[type(exc).__name__] += 1
                assume(False)
            run.write(here / "log")
            log = here / "log" / ("frames.log" if k % 2 else "signals.csv")
            out = here / "id" / "identified.toml"
            out.parent.mkdir()
            argv = ["identify", str(log), "--config", str(cfg_path), "--out", str(out)]
            argv += [] if k % 10 == 0 else ["--no-plot"]
            t0 = time.perf_counter()
            rc, stdout, err, _ = hostile.run_in_process(argv)
            seen[rc] += 1
            if os.environ.get("FLEXARM_PROPERTY_VERBOSE"):
                print(k, rc, f"{time.perf_counter() - t0:.2f} s", sched.end_step, "steps", err.strip().splitlines()[-1:])
            written = sorted(p.name for p in out.parent.iterdir())
            if rc != 0:
                hostile.assert_one_line_naming_a_field(rc, err, (2, 3))
                assert written == [], written
                return
            assert "Traceback" not in err
            hostile.no_nonfinite_text(stdout, "identify stdout")
            hostile.strict_json(out.with_suffix(".json").read_text())
            assert written == sorted(["identified.toml", "identified.json"] + (["identified.png"] if k % 10 == 0 else []))
            config.load(out)  # the identified arm is a config every command takes
        finally:
            shutil.rmtree(here, ignore_errors=True)

    prop()
    print(f"identify: exit statuses {dict(seen)}; configs whose IDENT run did not start: {dict(no_run)}")
    assert sum(seen.values()) >= max(1, int(full_runs.depth(RUNS) * hostile.SCALE)) * 0.98, seen
    assert seen[0] >= sum(seen.values()) // 3, seen  # most logs identify
