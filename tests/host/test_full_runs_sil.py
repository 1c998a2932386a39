"""No traceback, ever, on `flexarm sil`: generated configs that pass validation (tests/host/hostile.py
`valid_sil_config`: physical fields over their whole ranges, the work-setting ones over cheap
sub-ranges, the [sil] fields inside theirs) run the main scenarios in process
(`sil CONFIG --bus lockstep --scenarios main`, docs/sil.md) to exit 0 (every check holds) or 1
(a check failed) with finite files and stdout, or end in one line naming the field (exit 2) with
nothing written. Every 10th example writes its plots, the others run with --no-plot.

EXAMPLES in `make test-deep`, full_runs.DEPTH of them in `make test` (tests/host/full_runs.py,
docs/testing.md); FLEXARM_PROPERTY_SCALE=k multiplies the count; FLEXARM_PROPERTY_RANDOM=1
draws new examples; FLEXARM_PROPERTY_VERBOSE=1 prints each one.
"""

from __future__ import annotations

import collections
import os
import statistics
import time

from hypothesis import given

from flexarm.sil import harness

import full_runs

EXAMPLES = 1000
RUNS = harness.MAIN_SCENARIOS
FILES = ("report.json", "signals.csv", "frames.log")


def test_sil_lockstep_runs_to_finite_reports_or_one_line(tmp_path, hostile, lockstep_lib):
    seen: collections.Counter = collections.Counter()
    counter = iter(range(10**9))
    cpu: list[float] = []  # CPU seconds per example's command (reported, not judged)

    @hostile.examples(full_runs.depth(EXAMPLES))
    @given(hostile.valid_sil_config())
    def prop(data):
        hostile.assume_valid(data)
        k = next(counter)
        cfg_path, out = tmp_path / f"c{k}.toml", tmp_path / f"out{k}"
        cfg_path.write_text(hostile.dump(data))
        plots = k % 10 == 0
        argv = ["sil", str(cfg_path), "--bus", "lockstep", "--scenarios", "main", "--out", str(out)]
        t0 = time.process_time()
        rc, stdout, err, caught = hostile.run_in_process(argv + ([] if plots else ["--no-plot"]))
        cpu.append(time.process_time() - t0)
        seen[rc] += 1
        if os.environ.get("FLEXARM_PROPERTY_VERBOSE"):
            print(
                rc,
                err.strip().splitlines()[-1:] if rc == 2 else "",
                hostile.changes(data),
            )
        if rc == 2:
            hostile.assert_one_line_naming_a_field(rc, err)
            assert not out.exists()
            return
        # 0: every check holds; 1: a check failed, and the reports say which (an error of the
        # run itself would be exit 1 with one line and nothing written: not allowed here)
        assert "Traceback" not in err, err
        assert rc in (0, 1) and out.is_dir(), (rc, err)
        hostile.check_outputs("sil", out, stdout)
        top = hostile.strict_json((out / "report.json").read_text())
        assert top["all_pass"] == (rc == 0)
        assert [r["scenario"] for r in top["runs"]] == list(RUNS)
        for name in RUNS:
            for f in FILES:
                assert (out / name / f).is_file(), (name, f)
            assert (out / name / "plot.png").is_file() == plots
            r = hostile.strict_json((out / name / "report.json").read_text())
            assert r["checks"] and all(isinstance(c["pass"], bool) for c in r["checks"])
            if rc == 0:
                assert all(c["pass"] for c in r["checks"]), name
        hostile.assert_no_numeric_warnings(caught)

    prop()
    print(
        f"sil --bus lockstep --scenarios main: exit statuses {dict(seen)}; CPU per example median "
        f"{statistics.median(cpu):.3f} s, total {sum(cpu):.1f} s over {len(cpu)}"
    )
    # every example ran the command (hypothesis counts only the ones that pass validation)
    assert sum(seen.values()) >= max(1, int(full_runs.depth(EXAMPLES) * hostile.SCALE)), seen
    # most of them run to the end (refusals after validation: the [sil] rules, lambda0, ...)
    assert seen[0] + seen[1] >= max(1, sum(seen.values()) // 3), seen
