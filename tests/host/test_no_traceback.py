"""No traceback, ever: every command on every config kind either succeeds with finite outputs or
prints one line naming the field (or option) and exits 2.

Two layers, so that the suite stays fast and still means something (the generators and the
helpers are tests/host/hostile.py, from the `hostile` fixture):

* prepare level, >= 1000 generated configs per command (hypothesis, `hostile.hostile_config`):
  `cli.main(..., prepare_only=True)` runs everything a command checks before it computes
  (config, kind, ranges, rules between fields, grid and work bounds, --out) in-process;
* full runs in-process on the `hostile.valid_config` configs that pass validation (physical
  fields over their whole ranges, the work-setting ones over cheap sub-ranges): exit 0 with
  finite files and stdout, or one line naming the field (test_no_traceback_runs.py, a file of
  its own so that the two layers run on two workers).

Real `flexarm` processes on hostile configs are in test_hostile_inputs. FLEXARM_PROPERTY_SCALE=k
multiplies every example count (k = 10 for a deep run); FLEXARM_PROPERTY_RANDOM=1 draws new
examples instead of the fixed (derandomized) ones; FLEXARM_PROPERTY_VERBOSE=1 prints each one.
"""

from __future__ import annotations

import collections

import pytest
from hypothesis import given

from flexarm import config

# the commands of hostile.COMMANDS (their arguments are there)
COMMAND_NAMES = [
    "check",
    "correct",
    "identify",
    "invert",
    "invert --fastest",
    "lambda",
    "robust",
    "sil",
    "sil --truth",
    "simulate",
    "simulate --truth",
    "tables",
]


# ---------------------------------------------------------------------------------------------
# Prepare level: >= 1000 hostile configs per command.


@pytest.mark.parametrize("command", COMMAND_NAMES)
def test_every_check_before_the_work_names_a_field_never_a_traceback(command, tmp_path, hostile):
    assert sorted(hostile.COMMANDS) == COMMAND_NAMES
    seen: collections.Counter = collections.Counter()
    cfg_path, out, truth_path = tmp_path / "c.toml", tmp_path / "out", tmp_path / "truth.toml"
    with_truth = "TRUTH" in hostile.COMMANDS[command]
    configs = hostile.hostile_config(tuple(config.SCHEMAS)) | hostile.hostile_config(hostile.KINDS[command])
    if with_truth:  # the truth file is the hostile input here: a third of the configs are committed ones
        configs = configs | hostile.base_config(hostile.KINDS[command])

    @hostile.examples(1000)
    @given(configs, hostile.hostile_truth_file())
    def prop(data, truth):
        cfg_path.write_text(hostile.dump(data))
        if with_truth:
            truth_path.write_text(truth)
        argv = hostile.argv_for(command, cfg_path, out, truth=truth_path)
        rc, _, err, _ = hostile.run_in_process(argv, prepare_only=True)
        seen[rc] += 1
        if rc != 0:
            hostile.assert_one_line_naming_a_field(rc, err)
        assert not out.exists()

    prop()
    print(f"{command}: exit statuses {dict(seen)}")
    n = sum(seen.values())
    assert n >= int(1000 * hostile.SCALE) - 5
    # both outcomes are exercised: refusals, and configs that reach the end of the checks
    assert seen[2] >= n // 5 and seen[0] >= n // 50, seen


def test_the_toml_writer_of_the_generated_configs_loses_nothing(hostile):
    @hostile.examples(300)
    @given(hostile.hostile_config())
    def prop(data):
        hostile.dump(data, verify=True)

    prop()
