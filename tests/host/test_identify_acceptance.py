"""Acceptance of the identification in the loop (issue 13 item 3): truth arms drawn from the
fixed seed with issue 12's default uncertainty, IDENT run by the compiled firmware core on the
fast lockstep path against each truth's plant, identified, tables made from the identified
config: the first two natural frequencies within 0.5 %, payload mass within 5 %, K_tau/R within
3 %, Coulomb friction within 20 % (when the truth has it), and the identified tables cut the
ff-mode RMS tip error on the truth arm at least 5-fold (flexarm.ident.acceptance, whose
printout `make identify` shows for its built-in truth)."""

import pytest

from flexarm.ident import acceptance

ARMS = 4  # of the seeded draws: about 15 s each


@pytest.mark.parametrize("arm", range(ARMS))
def test_truth_arm_is_identified_and_its_tables_cut_the_ff_error(tmp_path, lockstep_lib, default_cfg,
                                                                 default_tables, arm):
    truth = acceptance.draw(default_cfg, ARMS)[arm]
    case = acceptance.run_case(default_cfg, truth, tmp_path, default_tables, progress=lambda m: None)
    acceptance.print_case(arm, case)
    for name, (value, bound, ok) in case.checks.items():
        assert ok, f"{name}: {value:.4g} against {bound:g}"
    assert set(case.checks) >= {"mode 1 frequency", "mode 2 frequency", "payload mass", "K_tau/R",
                                "ff RMS tip error cut"}


def test_the_draws_are_the_seeds_and_spread_over_the_uncertainty(default_cfg):
    a = acceptance.draw(default_cfg, 20)
    assert a == acceptance.draw(default_cfg, 20) and a != acceptance.draw(default_cfg, 20, seed=14)
    for name, (kind, lo, hi) in acceptance.UNCERTAINTY.items():
        if name not in a[0]:
            continue
        sec, key = name.split(".")
        base = 1.0 if kind == "value" else float(default_cfg[sec][key])
        ratios = [d[name] / base for d in a]
        assert lo <= min(ratios) and max(ratios) <= hi
        assert max(ratios) - min(ratios) > 0.5 * (hi - lo)  # 20 draws fill most of the range
