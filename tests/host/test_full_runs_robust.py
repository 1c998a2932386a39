"""Full runs of `flexarm robust` on generated valid configs with a cheap [robust] table
(tests/host/hostile.py `valid_config`, `valid_robust`), in-process against one Dask cluster of
one worker on 127.0.0.1 (--scheduler; a LocalCluster per run would cost seconds each): exit 0
with a finite robust.json and samples.csv, or one line naming a field and nothing written.
A campaign with its three plots takes 3-6 s, so these are fewer than the other commands' 1000
(100 in `make test-deep`, a fifth of them in `make test`); its checks before the work get 1000
hostile configs in test_no_traceback.py.
"""

from __future__ import annotations

import collections
import logging
import shutil

import pytest
from hypothesis import given


import full_runs

RUNS = 100  # in `make test-deep`; `make test` runs full_runs.DEPTH of them


@pytest.fixture(scope="module")
def scheduler():
    from distributed import LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=logging.ERROR)
    yield cluster.scheduler_address
    cluster.close()


def test_robust_on_generated_arms_writes_finite_results_or_one_line(tmp_path, hostile, scheduler):
    from hypothesis import strategies as st

    seen: collections.Counter = collections.Counter()
    counter = iter(range(10**9))

    @hostile.examples(full_runs.depth(RUNS))
    @given(hostile.valid_config("rack_arm", mutations=(1, 4)), hostile.valid_robust(),
           st.sampled_from(["ff,loop,both", "both", "ff,loop"]))
    def prop(data, robust, modes):
        data["robust"] = robust
        hostile.assume_valid(data)
        k = next(counter)
        cfg_path, out = tmp_path / f"c{k}.toml", tmp_path / f"out{k}"
        cfg_path.write_text(hostile.dump(data))
        try:
            argv = ["robust", str(cfg_path), "--modes", modes, "--scheduler", scheduler, "--out", str(out)]
            rc, stdout, err, _ = hostile.run_in_process(argv)
            seen[rc] += 1
            if rc != 0:
                hostile.assert_one_line_naming_a_field(rc, err, (2, 3))
                assert not out.exists()
                return
            hostile.no_nonfinite_text(err, "robust stderr")  # its summary lines are there
            hostile.check_outputs("robust", out, stdout)
            names = sorted(p.name for p in out.iterdir())
            assert names == ["campaign.json", "errors.png", "robust.json", "samples.csv", "sensitivity.png", "worst.png"], names
        finally:
            cfg_path.unlink()
            shutil.rmtree(out, ignore_errors=True)

    prop()
    print(f"robust: exit statuses {dict(seen)}")
    assert sum(seen.values()) >= max(1, int(full_runs.depth(RUNS) * hostile.SCALE)), seen
    assert seen[0] >= sum(seen.values()) // 3, seen
