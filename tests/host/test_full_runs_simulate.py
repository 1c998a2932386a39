"""Full runs of `flexarm simulate` on generated valid configs: finite results or one line (tests/host/full_runs.py)."""

import pytest

import full_runs

ROWS, IDS = full_runs.of("simulate")


@pytest.mark.parametrize("kind, template, n", ROWS, ids=IDS)
def test_valid_configs_run_to_finite_results_or_one_line(kind, template, n, tmp_path, hostile):
    full_runs.check_full_runs(kind, template, n, tmp_path, hostile)
