"""Friction in the identification and in the tables: the ramp's Coulomb friction and breakaway
against the rig's closed forms, the floor Coulomb friction sets for tables of the linear inverse
(closed form: the carriage falls short by F_c T_s / c_t), and the tables' Coulomb feed-forward
(flexarm.inversion.friction) that removes it.

The rig's plant (flexarm.rig.RigStepper, through SilArm) is the reference here: its stick-slip
scheme is tested against its own closed forms in test_rig.py."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from flexarm.commands.tables import generate
from flexarm.ident import excitation, fit, friction
from flexarm.ident.identify import config_of
from flexarm.ident.log import Samples
from flexarm.inversion import friction as friction_ff
from flexarm.sil import lockstep
from flexarm.sil.arm import SilArm
from flexarm.sil.harness import task_steps

F_C = 0.2  # N


def _rigid(cfg):
    """g = K_tau/(R r_1), the moving mass M_t and all the viscous damping c_t of the arm."""
    a = fit.arm_of(fit.design_values(cfg))
    return a.torque_constant / (a.resistance * a.pinion_radius), a.total_mass, a.mechanical_damping + a.emf_damping


@pytest.mark.parametrize("ratio", [1.0, 1.5])
def test_the_ramp_finds_the_rigs_coulomb_friction_and_breakaway_voltage(default_cfg, ratio):
    """The IDENT ramp alone (no hold, beam at rest) on the rig's plant: Coulomb friction from the
    sliding samples' balance, breakaway volts against R F_s r_1 / K_tau."""
    truth = config_of(default_cfg, {"rig.coulomb_friction": F_C, "rig.static_friction_ratio": ratio})
    arm = SilArm(truth)
    arm.clear_loads()
    sched = excitation.schedule(default_cfg)
    u = excitation.ramp(sched).astype(float)
    enc = np.empty(u.size)
    for k, v in enumerate(u):  # reading at the start of step k, then the step's volts held
        enc[k] = arm.sensors()["encoder_counts"] * arm.encoder_m_per_count
        arm.step(v)
    s = Samples(u, enc, np.zeros(u.size), np.zeros(u.size, int), "test", sched.dt)
    g, mass, c_t = _rigid(truth)
    fr = friction.estimate(s, np.ones(8), g, mass, c_t, 1e9, arm.encoder_m_per_count)  # the ramp alone
    # a clean ramp leaves the encoder's quantisation and the slides' ends: 0.05 % (ratio 1) and
    # 0.2 % (1.5) measured, against the acceptance's 20 %
    assert fr.coulomb_N == pytest.approx(F_C, rel=1e-2)
    assert fr.damping_Ns_per_m == pytest.approx(c_t, rel=1e-2)
    m = default_cfg.motor
    u_b = m.resistance * F_C * ratio * default_cfg.carriage.pinion_radius / m.torque_constant
    # never early (the volts of the step in which it moved passed u_b); late by at most the time
    # one count of travel takes under the ramp's growing excess force alone (the worst case: a
    # jump F_s - F_c makes it sooner), x(t) = (g r / c_t)(t^2/2 - tau t + tau^2 (1 - e^(-t/tau))),
    # tau = M_t / c_t, plus one step
    rate, tau = float(default_cfg.ident.ramp_rate), mass / c_t

    def travel(t):
        return g * rate / c_t * (t * t / 2 - tau * t + tau * tau * (1 - math.exp(-t / tau))) - arm.encoder_m_per_count

    late = rate * (brentq(travel, 1e-6, 1.0) + sched.dt)
    assert u_b - 1e-6 <= fr.breakaway_V <= u_b + late, (fr.breakaway_V, u_b, late)
    assert fr.breakaway_N == pytest.approx(g * fr.breakaway_V)


def test_the_feedforward_is_nothing_without_friction_and_the_coulomb_volts_where_the_carriage_moves(default_cfg):
    t = np.linspace(0.0, 3.0, 3001)
    w_b = 0.05 * (1 - np.cos(np.pi * np.clip(t - 0.5, 0, 1)))  # rests, moves 0.1 m in 1 s, rests
    u = np.sin(t)
    assert friction_ff.feedforward(default_cfg, t, w_b, u) is u  # no [rig]: the same array
    assert not friction_ff.volts(default_cfg, t, w_b).any()
    cfg = config_of(default_cfg, {"rig.coulomb_friction": F_C})
    uf = friction_ff.volts(cfg, t, w_b)
    m = cfg.motor
    full = m.resistance * cfg.carriage.pinion_radius * F_C / m.torque_constant  # 0.08 V on the default arm
    v = np.gradient(w_b, t)
    sliding = np.abs(v) >= friction_ff.BAND * np.abs(v).max()
    assert np.all(uf[~sliding] == 0) and (~sliding).sum() > 1000  # at rest: friction is a reaction
    assert np.allclose(uf[sliding], full * np.sign(v[sliding]), rtol=0, atol=1e-15)


def test_linear_tables_leave_the_coulomb_deficit_and_the_feedforward_removes_it(lockstep_lib, default_cfg,
                                                                                   default_tables):
    """ff mode on the design arm with F_c = 0.2 N: the design's tables (the linear inverse) leave
    the carriage short by the closed form F_c T_s / c_t (momentum: c_t times the travel is the
    impulse of the forces on the arm, and friction takes F_c over the slide's time T_s), whatever
    a table of that inverse does; the same arm's tables with the Coulomb feed-forward (the arm's
    own config: [rig] coulomb_friction) track as the linear arm does."""
    truth = config_of(default_cfg, {"rig.coulomb_friction": F_C})
    steps = task_steps(default_cfg)
    _, _, c_t = _rigid(default_cfg)

    def ff(encs, cfg, plant_cfg):
        r = lockstep.run(encs, cfg, "ff", steps, plant=SilArm(plant_cfg))
        e = r.signals["tip"] - r.signals["tip_desired"]
        return r, float(np.sqrt(np.mean(e * e)))

    linear, rms_linear = ff(default_tables, default_cfg, default_cfg)
    stuck, rms_stuck = ff(default_tables, default_cfg, truth)
    b = stuck.signals["base"]
    T = float(default_cfg.loop.sample_period)
    t_slide = np.count_nonzero(np.abs(np.diff(b)) > 1e-5 * T) * T  # faster than 10 um/s
    deficit = linear.signals["base"][-1] - b[-1]
    # measured 0.5 %: what the drive pushes against the stuck carriage (a reaction of friction,
    # not F_c) and the slide's ends below 10 um/s are left out of the closed form
    assert deficit == pytest.approx(F_C * t_slide / c_t, rel=1.5e-2)
    assert rms_stuck > 1000 * rms_linear  # 1.1e-2 m against 5.0e-6 m: the floor of linear tables
    encs, _ = generate(truth)
    u_ff = {e.table.name: e.table.data for e in encs}["u_ff"][:, 0]
    base = {e.table.name: e.table.data for e in default_tables}["u_ff"][:, 0]
    assert np.any(u_ff != base) and np.all(u_ff[:300] == base[:300])  # at rest before the move: unchanged
    _, rms_comp = ff(encs, truth, truth)
    assert rms_comp < 2 * rms_linear  # 6.1e-6 m: the friction carried, only its breakaway band left
