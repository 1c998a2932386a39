"""The firmware's model of the rack arm (layout fixed by firmware/core/fa_tables.h), its
references, and a closed-loop pre-check of exactly that law against a many-mode plant.

firmware_model(cfg) -> dict with the fa_model_t field names as keys, numpy arrays of their true
shape (2n x 2n etc.; the code generator pads to the MAX sizes):
  ZOH discretisation of the N-mode model at loop.sample_period, input f (electromagnetic force on
  the carriage), loads w = [F_tip, M_tip] as the wrist force/torque sensor reads them (what the
  payload exerts on the beam tip; the model is therefore the bare beam on the carriage, see
  FIRMWARE_PAYLOAD); sensors z = [x_b, root surface strain]; steady-state
  Kalman gain L (current-estimator form); y'' = ay . x + by f + ew . w; PD gains from the
  configured poles; drive constants; divergence bounds; the IDENT run's hold, schedule and
  travel bound (flexarm.ident.excitation.model_fields).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg as sla

from .. import beam, loads
from ..ident.excitation import model_fields as ident_model_fields
from ..timegrid import loop_grid
from . import exact, friction, profiles, rack

__all__ = [
    "UnstableZeroDynamics",
    "zoh",
    "encoder_m_per_count",
    "measurement_noise",
    "kalman_gain",
    "pd_gains",
    "FIRMWARE_PAYLOAD",
    "LAMBDA0_PAYLOAD",
    "check_lambda",
    "firmware_model",
    "reduced_order_generator",
    "task_loads",
    "tip_profile",
    "firmware_references",
    "ModalPlant",
    "RigPlant",
    "plant_arm",
    "closed_loop_check",
    "both_mode_stability",
]


class UnstableZeroDynamics(ValueError):
    """The configured lambda is at or above lambda0 of the firmware's model."""


def zoh(A, B, dt):
    """Exact zero-order-hold discretisation: (Ad, Bd) with expm of the augmented matrix."""
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = sla.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def encoder_m_per_count(cfg):
    """Carriage travel per encoder count: 2 pi r1 / counts per revolution."""
    return 2 * np.pi * cfg.carriage.pinion_radius / cfg.sensors.encoder_cpr


def measurement_noise(cfg):
    """Covariance of z = [x_b, strain]: encoder quantisation and gauge noise plus its quantisation."""
    q = encoder_m_per_count(cfg)
    spc = cfg.loop.strain_per_count
    return np.diag([q**2 / 12, cfg.sensors.strain_noise**2 + spc**2 / 12])


def kalman_gain(Ad, Qd, C, Rm):
    """Steady-state Kalman gain of the current-estimator form (x^ = x- + L (z - C x-)) from the
    discrete Riccati equation for the a-priori covariance."""
    P = sla.solve_discrete_are(Ad.T, C.T, Qd, Rm)
    return P @ C.T @ np.linalg.inv(C @ P @ C.T + Rm), P


def pd_gains(cfg):
    """Kp = w^2, Kd = 2 zeta w of the configured closed-loop poles of e'' + Kd e' + Kp e = 0."""
    w, z = cfg.loop.pd_natural_frequency, cfg.loop.pd_damping_ratio
    return w**2, 2 * z * w


# The firmware model takes w from the wrist force/torque sensor, which reads what the payload
# exerts on the beam (F - M_p a_tip, M - J_p slope''): the model is the bare beam on the carriage
# with that wrench at the tip. The payload's inertia is in the closed loop all the same, so lambda0
# is that of the same N bare-beam modes with the payload lumped in.
FIRMWARE_PAYLOAD = "wrist"
LAMBDA0_PAYLOAD = "lumped"


def check_lambda(cfg, arm=None):
    """lambda0 of the firmware's N-mode model (payload in the loop); raises UnstableZeroDynamics
    when the zero dynamics at loop.lambda is unstable (lambda >= lambda0) unless loop.allow_unstable."""
    arm = arm or rack.rack_arm(cfg, payload=LAMBDA0_PAYLOAD)
    lam0 = rack.lambda0(arm)
    lam = cfg.loop["lambda"]
    if not rack.zero_dynamics_stable(arm, lam) and not cfg.loop.allow_unstable:
        raise UnstableZeroDynamics(
            f"loop.lambda = {lam:g} is not below lambda0 = {lam0:.4f} of the {cfg.loop.modes}-mode model "
            "(unstable zero dynamics); choose a smaller lambda or set loop.allow_unstable = true"
        )
    return lam0


def firmware_model(cfg):
    """The MODEL table's content (see module doc). SI units."""
    lam0 = check_lambda(cfg)
    arm = rack.rack_arm(cfg, payload=FIRMWARE_PAYLOAD)
    n = arm.n
    dt = cfg.loop.sample_period
    A, B, E = arm.state_space()
    BE = np.c_[B, E]
    # process noise enters as a force on the carriage and generalised forces on the modes
    Minv = np.linalg.inv(arm.M)
    Bn = np.r_[np.zeros((n, n)), Minv]
    Ad, BEd = zoh(A, np.c_[BE, Bn], dt)
    Bd, Ed, Bnd = BEd[:, :1], BEd[:, 1:3], BEd[:, 3:]
    sig = np.r_[cfg.loop.kalman_force_noise, np.full(n - 1, cfg.loop.kalman_modal_noise)]
    Qd = Bnd @ np.diag(sig**2) @ Bnd.T
    C = np.zeros((2, 2 * n))
    C[0, 0] = 1.0
    C[1, :n] = arm.strain
    Rm = measurement_noise(cfg)
    L, _ = kalman_gain(Ad, Qd, C, Rm)
    # continuous-time y'' = cy M^-1 (G f + Gw w - K q - D q')
    cyM = arm.cy @ Minv
    ay = np.r_[-cyM @ arm.K, -cyM @ arm.D]
    by = float(cyM @ arm.G[:, 0])
    ew = cyM @ arm.Gw
    Kp, Kd = pd_gains(cfg)
    m, c = cfg.motor, cfg.carriage
    lp = cfg.loop
    return {
        "n": n,
        "period_s": dt,
        "A": Ad,
        "B": Bd[:, 0],
        "E": Ed,
        "C": C,
        "L": L,
        "ay": ay,
        "by": by,
        "ew": ew,
        "cy": arm.cy.copy(),
        "Kp": Kp,
        "Kd": Kd,
        "R": m.resistance,
        "K_tau": m.torque_constant,
        "K_b": m.back_emf_constant,
        "r1": c.pinion_radius,
        "supply_V": m.supply_voltage,
        "slew_V_per_s": lp.slew_rate,
        "y_err_max": lp.y_err_max,
        "state_max": np.r_[np.full(n, lp.position_max), np.full(n, lp.velocity_max)],
        "encoder_m_per_count": encoder_m_per_count(cfg),
        "strain_per_unit": lp.strain_per_count,
        "lambda": float(lp["lambda"]),
        "lambda0": float(lam0),
        **ident_model_fields(cfg),
    }


# ---------------------------------------------------------------------------------------------
# References.


def _exact_reference(cfg, lam, t, source="beam"):
    """y, y', y'' at r = lam l of the exact inverse: beam.inverse_dynamics (source "beam"), or the
    FFT solution of flexarm.inversion.exact (any other source)."""
    if source == "beam":
        res = beam.inverse_dynamics(cfg, lambdas=(lam,))
        y, yd, ydd = (np.interp(t, res.t, v) for v in res.outputs[lam])
        u = friction.feedforward(cfg, res.t, res.w_b, res.u)  # the tables' u_ff (pipeline)
        return y, yd, ydd, "beam.inverse_dynamics", np.interp(t, res.t, u)
    y, yd, ydd = exact.lambda_reference(cfg, [lam], t)
    return y[0], yd[0], ydd[0], "inversion.exact.lambda_reference", None


def reduced_order_generator(cfg, y, yd, ydd, t, n_modes=None):
    """Eq. 5 on the N-mode model: integrate the modal coordinates with x_b = y - phi^T q under the
    task's tip loads; returns q (T x n), q' and the force f that the inversion needs.

    The model is linear, so eq. 5 reads (M_q - b phi^T) q'' + D_q q' + K_q q = -b y'' + Gw_q w;
    it is stepped exactly (ZOH on y'' and w, which are piecewise constant at the loop rate).
    """
    arm = rack.rack_arm(cfg, n_modes)
    Mz, Dz, Kz = rack.zero_dynamics_matrices(arm, arm.lam)
    N = Kz.shape[0]
    Mzi = np.linalg.inv(Mz)
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-Mzi @ Kz, -Mzi @ Dz]])
    b = arm.M[1:, 0]
    Bin = np.r_[np.zeros((N, 3)), Mzi @ np.c_[-b, arm.Gw[1:]]]
    dt = t[1] - t[0]
    Ad, Bd = zoh(A, Bin, dt)
    w = task_loads(cfg, t)
    x = np.zeros(2 * N)
    X = np.full((t.size, 2 * N), np.nan)
    for k in range(t.size):
        X[k] = x
        if not np.all(np.abs(x) < 1e6):  # unstable zero dynamics (lambda >= lambda0): stop, NaN after
            break
        x = Ad @ x + Bd @ np.r_[ydd[k], w[k]]
    qm, qmd = X[:, :N], X[:, N:]
    phi = arm.cy[1:]
    q = np.c_[y - qm @ phi, qm]
    qd = np.c_[yd - qmd @ phi, qmd]
    qdd_m = (-(Kz @ qm.T) - Dz @ qmd.T + np.c_[-b, arm.Gw[1:]] @ np.c_[ydd, w].T).T @ Mzi.T
    qdd = np.c_[ydd - qdd_m @ phi, qdd_m]
    f = (arm.M @ qdd.T + arm.D @ qd.T + arm.K @ q.T - arm.Gw @ w.T)[0]
    return q, qd, f


def task_loads(cfg, t):
    """w(t) = [F_tip, M_tip]: the task's ramps."""
    F, M = loads.task_loads(cfg.task, t)
    return np.c_[F, M]


def tip_profile(cfg, t):
    k = cfg.task
    return profiles.bang_bang(t, k.move_start, k.move_duration, 4 * k.stroke / k.move_duration**2)


def firmware_references(cfg, source="beam"):
    """The lambda-output reference on the loop grid, for the tip move of the task.

    t, y, yd, ydd: the exact inverse's absolute displacement at r = lambda l (the same solution
    that gives the feed-forward voltage); y_reduced, yd_reduced, ydd_reduced: De Luca's way, the
    task's tip profile imposed on the lambda-point, with tip_reduced, the tip motion the N-mode
    reduced-order generator (eq. 5) then predicts; rms_difference = RMS(y - y_reduced);
    u_ff: the same inverse's armature voltage on the grid (None from the FFT source).
    """
    t = loop_grid(cfg)
    lam = float(cfg.loop["lambda"])
    y, yd, ydd, source, u_ff = _exact_reference(cfg, lam, t, source)
    yr, ydr, yddr = tip_profile(cfg, t)
    q, _, _ = reduced_order_generator(cfg, yr, ydr, yddr, t)
    arm = rack.rack_arm(cfg)
    tip_r = q @ arm.point(1.0)
    return {
        "t": t,
        "y": y,
        "yd": yd,
        "ydd": ydd,
        "y_reduced": yr,
        "yd_reduced": ydr,
        "ydd_reduced": yddr,
        "tip_reduced": tip_r,
        "rms_difference": float(np.sqrt(np.mean((y - yr) ** 2))),
        "source": source,
        "lambda": lam,
        "u_ff": u_ff,
    }


# ---------------------------------------------------------------------------------------------
# Closed-loop pre-check of the firmware's law.


class ModalPlant:
    """Many-mode plant for the pre-check: rack_arm with `modes` exact modes, the drive's back-EMF
    as damping, volts held over each step (exact ZOH). Sensor values like flexarm.plant's:
    base, root_strain, wrist_force/moment = what the payload exerts on the beam (F - M_p a_tip,
    M - J_p slope''), tip and point."""

    def __init__(self, cfg, modes, dt):
        self.arm = arm = rack.rack_arm(cfg, modes)
        A, B, E = arm.state_space(with_drive=True)
        self.A, self.B, self.E = A, B[:, 0], E
        self.Ad, BEd = zoh(A, np.c_[B, E], dt)
        self.Bd, self.Ed = BEd[:, 0], BEd[:, 1:]
        n = arm.n
        z = np.zeros(n)
        self.rows = {
            "tip": np.r_[arm.point(1.0), z],
            "point": np.r_[arm.point(arm.lam), z],
            "base": np.r_[1.0, np.zeros(2 * n - 1)],
            "root_strain": np.r_[arm.strain, z],
        }
        self.tip_acc = np.r_[arm.point(1.0)]
        self.slope_acc = np.r_[0.0, arm.modes.phi(1.0, 1) / arm.length]
        self.Mp, self.Jp = cfg.payload.mass, cfg.payload.inertia
        self.x = np.zeros(2 * n)
        self.modes = modes

    def _out(self, u, w):
        n = self.arm.n
        qdd = (self.A @ self.x + self.B * u + self.E @ w)[n:]
        out = {k: float(r @ self.x) for k, r in self.rows.items()}
        out["wrist_force"] = float(w[0] - self.Mp * self.tip_acc @ qdd)
        out["wrist_moment"] = float(w[1] - self.Jp * self.slope_acc @ qdd)
        return out

    def outputs(self):
        return self._out(0.0, np.zeros(2))

    def step(self, u, F, M):
        w = np.array([F, M])
        self.x = self.Ad @ self.x + self.Bd * u + self.Ed @ w
        return self._out(u, w)


class _Sensors:
    """Encoder counts, gauge with Gaussian noise, wrist F/T with noise (the SIL's sensor models)
    of the plant's arm `cfg`; the firmware reads the counts with the design's scale `count`."""

    def __init__(self, cfg, seed, count=None):
        s = cfg.sensors
        self.plant_count = encoder_m_per_count(cfg)
        self.count = self.plant_count if count is None else count
        self.noise = np.array([s.strain_noise, s.force_noise, s.moment_noise])
        self.rng = np.random.default_rng(s.seed if seed is None else seed)

    def read(self, out, noise=True):
        g = self.rng.standard_normal(3) * self.noise if noise else np.zeros(3)
        return (
            np.rint(out["base"] / self.plant_count) * self.count,
            out["root_strain"] + g[0],
            np.array([out["wrist_force"] + g[1], out["wrist_moment"] + g[2]]),
        )


class RigPlant:
    """The finite-element plant of the pre-check: `flexarm.rig`'s stepper of the arm `arm`
    (the design or its truth) with the rig's effects, outputs named as ModalPlant's, and its
    own sensors (the rig's errors and latency) read as the firmware reads them: encoder counts
    times the design's scale `count`, the gauge and the wrist sensor as they come."""

    def __init__(self, arm, dt, count, seed=None):
        from .. import rig

        self.stepper = rig.RigStepper(arm, period=dt)
        if seed is not None:
            self.stepper.rng = np.random.default_rng(seed)
        self.count = count
        self.elements = self.stepper.model.elements

    def outputs(self):
        y = self.stepper.y
        return {
            "tip": y[0],
            "base": y[1],
            "point": y[2],
            "root_strain": y[3],
            "wrist_force": y[4],
            "wrist_moment": y[5],
        }

    def step(self, u, F, M):
        self.stepper.step(u, F, M)
        return self.outputs()

    def read(self, noise=True):
        r = self.stepper.sensors(noise)
        return r["encoder_counts"] * self.count, r["root_strain"], np.array([r["tip_force"], r["tip_moment"]])


def plant_arm(cfg, truth=None, plant="fe"):
    """The arm the pre-check's plant runs: the design `cfg` with its [truth] table and `truth`
    applied (config.truth_config). The modal plant has none of the rig's effects: it refuses a
    truth that brings some (a design's own [drive] compliance it leaves out, as before)."""
    from .. import config, rig

    arm = config.truth_config(cfg, truth)
    if plant != "fe" and rig.effects(arm) != rig.effects(cfg):
        raise ValueError(
            "the modal plant has none of the rig's effects (friction, drive, sensor errors, latency): "
            "run the truth on the finite-element plant (--plant fe)"
        )
    return arm


def closed_loop_check(
    cfg, refs=None, plant="modal", plant_modes=None, seed=None, noise=True, mode="loop", correction=None, truth=None
):
    """Run the firmware's LOOP law (fa_tables.h) at the loop rate against a high-order plant.

    The firmware (model, gains, references) is the design `cfg`'s; the plant is the arm of its
    [truth] table with `truth` (overrides, as from a --truth file) applied (`plant_arm`).
    plant "modal": the rack arm with `plant_modes` (default loop.plant_modes) exact modes;
    plant "fe": flexarm.rig's finite-element plant (cfg.plant) with the rig's effects, the
    SIL's own plant and sensor models.
    Sensors: encoder counts, strain gauge (noise, then the gauge's counts), wrist F/T with noise
    (seeded from [sensors]); the wrist reads what the payload exerts on the beam, as in the SIL.
    Firmware: Kalman observer of the N-mode model, the lambda-output law, drive() with back-EMF
    compensation, supply clamp and slew limit, the divergence fault (0 V after it).
    mode "loop": the LOOP law; "both": volts = u_ff + (R r1/K_tau) PD / by (needs refs["u_ff"]).
    correction: None, or the base set-point correction on the loop grid, added to y_d in the PD
    as the firmware does with its CORRECTION table.
    Returns the time histories and summary numbers.
    """
    m = firmware_model(cfg)
    refs = refs if refs is not None else firmware_references(cfg)
    t = refs["t"]
    corr = np.zeros(t.size) if correction is None else np.asarray(correction, dtype=float)
    if mode == "both" and refs.get("u_ff") is None:
        raise ValueError("mode 'both' needs the feed-forward voltage (references from beam.inverse_dynamics)")
    dt = t[1] - t[0]
    n = int(m["n"])
    arm = plant_arm(cfg, truth, plant)
    pl: Any
    if plant == "fe":
        pl = RigPlant(arm, dt, m["encoder_m_per_count"], seed)
        plant_desc = f"FE plant, {pl.elements} elements"
        read = pl.read
    else:
        pl = ModalPlant(arm, plant_modes or cfg.loop.plant_modes, dt)
        plant_desc = f"{pl.modes}-mode plant"
        sensors = _Sensors(arm, seed, m["encoder_m_per_count"])

        def read(noise):
            return sensors.read(o, noise)

    spc = m["strain_per_unit"]
    w_true = task_loads(cfg, t)
    A, B, E, C, L = m["A"], m["B"], m["E"], m["C"], m["L"]
    ay, by, ew, cy = m["ay"], m["by"], m["ew"], m["cy"]
    gain = m["R"] * m["r1"] / m["K_tau"]
    emf = m["K_b"] / m["r1"]
    xh = np.zeros(2 * n)
    f_prev, w_prev, volts_prev = 0.0, np.zeros(2), 0.0
    T = t.size
    out: dict[str, Any] = {k: np.zeros(T) for k in ("volts", "y_hat", "y_true", "tip", "x_b", "x_b_hat")}
    fault_at = None
    o = pl.outputs()
    for k in range(T):
        xb_m, strain_m, wm = read(noise)
        zn = np.array([xb_m, np.rint(strain_m / spc) * spc])
        # observer (current-estimator form)
        xm = A @ xh + B * f_prev + E @ w_prev
        xh = xm + L @ (zn - C @ xm)
        yh, ydh = cy @ xh[:n], cy @ xh[n:]
        if fault_at is None and (abs(refs["y"][k] - yh) > m["y_err_max"] or np.any(np.abs(xh) > m["state_max"])):
            fault_at = float(t[k])
        if fault_at is None:
            pd = m["Kd"] * (refs["yd"][k] - ydh) + m["Kp"] * (refs["y"][k] + corr[k] - yh)
            if mode == "both":
                volts = refs["u_ff"][k] + gain * pd / by
            else:
                f = (refs["ydd"][k] + pd - ay @ xh - ew @ wm) / by
                volts = gain * f + emf * xh[n]
            volts = np.clip(volts, -m["supply_V"], m["supply_V"])
            step = m["slew_V_per_s"] * dt
            volts = float(np.clip(volts, volts_prev - step, volts_prev + step))
        else:
            volts = 0.0
        f_prev = (volts - emf * xh[n]) / gain
        w_prev, volts_prev = wm, volts
        out["volts"][k], out["y_hat"][k], out["x_b_hat"][k] = volts, yh, xh[0]
        out["y_true"][k], out["tip"][k], out["x_b"][k] = o["point"], o["tip"], o["base"]
        o = pl.step(volts, w_true[k, 0], w_true[k, 1])
    tip_des = tip_profile(cfg, t)[0]
    stroke = abs(cfg.task.stroke) or 1.0
    err = out["tip"] - tip_des
    out.update(
        t=t,
        y_des=refs["y"],
        tip_des=tip_des,
        fault_at=fault_at,
        plant=plant_desc,
        tip_rms=float(np.sqrt(np.mean(err**2))),
        tip_rms_fraction=float(np.sqrt(np.mean(err**2)) / stroke),
        y_rms=float(np.sqrt(np.mean((out["y_true"] - refs["y"]) ** 2))),
        tip_final_error=float(err[-1]),
        peak_volts=float(np.max(np.abs(out["volts"]))),
        plant_modes=int(pl.modes) if plant != "fe" else None,
        model_modes=int(n - 1),
        truth=dict(arm.overrides),
    )
    return out


def both_mode_stability(cfg, plant_modes=None):
    """Largest real part (1/s) of the eigenvalues of the plant (`plant_modes` exact modes, drive
    with back-EMF) under the BOTH law's feedback alone, volts = u_ff + (R r1/K_tau) PD(y) / by,
    with the true state: there is no inversion of the modes in that law, so a PD on a
    non-collocated point can destabilise them. Positive: the BOTH mode diverges."""
    m = firmware_model(cfg)
    pl = rack.rack_arm(cfg, plant_modes or cfg.loop.plant_modes)
    A, B, _ = pl.state_space(with_drive=True)
    row = pl.point(cfg.loop["lambda"])
    K = m["R"] * m["r1"] / m["K_tau"] * np.r_[m["Kp"] * row, m["Kd"] * row] / m["by"]
    ev = np.linalg.eigvals(A - np.outer(B[:, 0], K))
    return float(np.max(ev.real))
