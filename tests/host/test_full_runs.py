"""No traceback, ever (issue 11 item 5): at least 1000 full runs of every command on every
config kind it takes in `make test-deep` (`make test` runs a fifth of them). The runs are
test_full_runs_COMMAND.py (tests/host/full_runs.py)."""

import collections

import test_full_runs_identify
import test_full_runs_sil
from full_runs import FULL_RUNS


def test_every_command_and_kind_gets_1000_full_runs(hostile):
    per = collections.Counter()
    for kind, template, n in FULL_RUNS:
        per[(kind, template[0])] += n
    per[("rack_arm", "identify")] += test_full_runs_identify.RUNS
    per[("rack_arm", "sil")] += test_full_runs_sil.EXAMPLES
    # every command a kind takes (hostile.KINDS) but sil on a dh_arm (its in-process SIL takes
    # about 7 s a config: test_sil_lockstep_bus runs the committed serial arms) and robust
    # (test_full_runs_robust: 100, a campaign takes seconds)
    expected = {(k, c.split()[0]) for c, kinds in hostile.KINDS.items() for k in kinds} - {
        ("dh_arm", "sil"),
        ("rack_arm", "robust"),
    }
    assert set(per) == expected, set(per) ^ expected
    assert min(per.values()) >= 1000, per
