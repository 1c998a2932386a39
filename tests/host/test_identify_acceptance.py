"""Acceptance of the identification in the loop: truth arms drawn from the
fixed seed with the robustness campaign's default uncertainty (Coulomb friction 0-0.3 N and 0-1 steps of sensor
latency among it: the plant sticks and slips), IDENT run by the compiled firmware core on the
fast lockstep path against each truth's plant, identified, tables made from the identified
config: the first two natural frequencies within 0.5 %, payload mass within 5 %, K_tau/R within
3 %, Coulomb friction within 20 %, and the identified tables (with their Coulomb feed-forward)
cut the ff-mode RMS tip error on the truth arm at least 5-fold (flexarm.ident.acceptance, whose
printout `make identify` shows for its built-in truth)."""

import pytest

from flexarm.ident import acceptance

# of the seeded draws, 20-35 s each (the IDENT run's 70,000 steps of the stick-slip plant are
# most of it); four, because they span the friction's range (0.023, 0.086, 0.155 and 0.294 N)
# and the heaviest friction leaves the least margin (K_tau/R, the ff cut: docs/identify.md)
ARMS = 4


@pytest.mark.parametrize("arm", range(ARMS))
def test_truth_arm_is_identified_and_its_tables_cut_the_ff_error(tmp_path, lockstep_lib, default_cfg,
                                                                 default_tables, arm):
    truth = acceptance.draw(default_cfg, ARMS)[arm]
    case = acceptance.run_case(default_cfg, truth, tmp_path, default_tables, progress=lambda m: None)
    acceptance.print_case(arm, case)
    for name, (value, bound, ok) in case.checks.items():
        assert ok, f"{name}: {value:.4g} against {bound:g}"
    assert set(case.checks) >= {"mode 1 frequency", "mode 2 frequency", "payload mass", "K_tau/R",
                                "Coulomb friction", "ff RMS tip error cut"}
    assert truth["rig.coulomb_friction"] > 0


def test_the_draws_are_the_seeds_and_spread_over_the_uncertainty(default_cfg):
    a = acceptance.draw(default_cfg, 20)
    assert a == acceptance.draw(default_cfg, 20) and a != acceptance.draw(default_cfg, 20, seed=14)
    for name, (kind, lo, hi) in acceptance.UNCERTAINTY.items():
        assert all(name in d for d in a), name  # every field of the uncertainty is in the schema
        if kind == "steps":  # an integer from lo to hi, each drawn
            assert {d[name] for d in a} == set(range(lo, hi + 1)) and all(isinstance(d[name], int) for d in a)
            continue
        sec, key = name.split(".")
        base = 1.0 if kind == "value" else float(default_cfg[sec][key])
        ratios = [d[name] / base for d in a]
        assert lo <= min(ratios) and max(ratios) <= hi
        assert max(ratios) - min(ratios) > 0.5 * (hi - lo)  # 20 draws fill most of the range
