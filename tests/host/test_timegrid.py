"""flexarm.timegrid: the one rounding rule, and that it changed no grid of the shipped configs.

Before the grids had one home, the inverse's, the loop's and the SIL's step counts rounded
span / period to the nearest integer, while the quasi-static correction and the schedule of a
dh_arm config took floor(span / period + 1e-9). The two agree exactly when every span is a
whole number of periods; this test checks that for every config in host/configs (so that the
move to one rule left every grid, and so the tables, as they were) and that the grids equal
the old formulas bit for bit.
"""

import math

import numpy as np
import pytest

from flexarm import config, timegrid
from flexarm.paths import CONFIGS

CONFIG_FILES = sorted(CONFIGS.glob("*.toml"))


def _spans(cfg):
    """(what, start, end, period) of every grid the host code builds from this config."""
    out = []
    if cfg.kind == "rack_arm":
        out.append(("inverse", 0.0, cfg.task.end_time, cfg.inverse.sample_period))
        out.append(("loop", 0.0, cfg.task.end_time, cfg.loop.sample_period))
    if cfg.kind == "dh_arm" and "schedule" in cfg:
        tw = [w.time for w in cfg.waypoint]
        out.append(("schedule", tw[0], tw[-1], cfg.schedule.sample_period))
    return out


def test_every_kind_of_grid_is_covered():
    kinds = {what for p in CONFIG_FILES for what, *_ in _spans(config.load(p))}
    assert kinds == {"inverse", "loop", "schedule"}


@pytest.mark.parametrize("path", CONFIG_FILES, ids=[p.name for p in CONFIG_FILES])
def test_round_and_floor_rules_give_the_same_grids(path):
    cfg = config.load(path)
    for what, start, end, period in _spans(cfg):
        floor_rule = int(math.floor((end - start) / period + 1e-9))
        assert timegrid.steps(end - start, period) == floor_rule, what
        old = start + period * np.arange(floor_rule + 1)
        new = timegrid.time_grid(end, period, start=start)
        assert new.tobytes() == old.tobytes(), what


def test_rounding_rule_and_ends():
    assert timegrid.steps(0.3, 0.1) == 3             # 0.3 / 0.1 = 2.9999999999999996
    assert timegrid.steps(0.26, 0.1) == 3            # to the nearest, not down
    t = timegrid.time_grid(2.0, 0.5, start=1.0)
    assert t.tolist() == [1.0, 1.5, 2.0]
    assert timegrid.time_grid(1.0, 0.25).tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]
