"""The rung selection of the laplace benchmark: which Talbot precision counts as 'equal or better
accuracy' and which flexarm variant is timed against it (synthetic numbers)."""

from flexarm.bench.bench_laplace import _rungs

# dps -> (error, time per point)
LADDER = {5: (1e-8, 1000e-6), 6: (1e-9, 1100e-6), 7: (2e-11, 1300e-6), 8: (float("nan"), 1e-3)}
PLAIN, CORR = (1e-10, 1e-6), (1e-12, 2e-6)


def test_rung_below_is_the_most_accurate_one_the_default_beats():
    below, above = _rungs(PLAIN[0], (PLAIN, CORR), LADDER)
    assert below[:2] == (6, 1e-9) and abs(below[3] - 1100) < 1e-9      # plain is fast enough
    assert above[:2] == (7, 2e-11) and abs(above[3] - 650) < 1e-9       # only corrected is
    # nan rungs are skipped


def test_no_variant_accurate_enough_gives_no_ratio():
    below, above = _rungs(PLAIN[0], (PLAIN,), LADDER)
    assert above[3] is None
    below, above = _rungs(1e-7, (PLAIN,), {7: (2e-11, 1e-3)})
    assert below is None and above[0] == 7
