"""The SIL plant: `flexarm.plant`'s finite-element arm and sensor models, as the plant node uses it.

One object holds the exact-ZOH stepper (sub-steps inside each control step), the seeded sensor
models and the environment's tip force and moment of the task. Readings and true positions are
the plant's outputs at the present sample instant (with the previous input held), which is what
a sensor samples just before the next command.
"""

from __future__ import annotations

import numpy as np

from .. import beam
from .. import plant as fe
from ..timegrid import steps

__all__ = ["SilArm", "desired_tip"]


class SilArm:
    """Plant of a rack_arm config for the plant node; `lam` picks the lambda-output point.

    Steps with the exact ZOH matrices of `flexarm.plant`'s stepper, but evaluates only the six
    outputs the node needs (tip, base, point, root strain, wrist force and moment) and keeps the
    inputs in SI through one precomputed input map: per step that is the whole cost of the
    plant on the VM's emulated CPU. `tests/host/test_sil_arm.py` checks it against
    `plant.Stepper` and `plant.Sensors` step by step.
    """

    OUTPUTS = ("tip", "base", "point", "root_strain", "wrist_force", "wrist_moment")

    def __init__(self, cfg, lam: float | None = None):
        lam = cfg.loop["lambda"] if lam is None else float(lam)
        self._cfg = cfg
        self.lam = lam
        self.period = cfg.loop.sample_period
        self.model = fe.Plant.from_config(cfg, input="voltage", fraction=lam)
        self.stepper = self.model.stepper(self.period)
        self.sensor_model = fe.Sensors(cfg)
        self.strain_per_unit = float(cfg.loop.strain_per_count)
        self.encoder_m_per_count = float(self.sensor_model.count_length)
        names = tuple(self.model.output_names)
        rows = [names.index(k) for k in self.OUTPUTS]
        self._C, self._D = self.model.C[rows], self.model.D[rows]
        # SI inputs (volts, N, N m) -> the plant's nondimensional inputs: linear, by columns
        self._S = np.column_stack([self.model._scale_inputs(*e) for e in np.eye(3)])
        self._Bd = self.stepper.Bd @ self._S
        self._Ds = self._D @ self._S
        self._Ad = self.stepper.Ad
        self._supply = self.model.drive.supply if self.model.saturate else np.inf
        task = cfg.task
        t = np.arange(steps(task.end_time, self.period) + 200) * self.period  # the loads, once
        self._F = beam.ramp(task.force_amplitude, task.force_onset, task.force_rise, t).tolist()
        self._M = beam.ramp(task.moment_amplitude, task.moment_onset, task.moment_rise, t).tolist()
        self.reset()

    def reset(self) -> None:
        """At rest, undeformed, t = 0, the sensor noise generator re-seeded."""
        self.x = self.model.initial_state()
        self.k = 0
        self.y = self._C @ self.x  # no input held yet: the D-term is zero
        self.sensor_model = fe.Sensors(self._cfg)
        self.last_reading: dict | None = None

    @property
    def t(self) -> float:
        return self.k * self.period

    def loads(self) -> tuple[float, float]:
        """Tip force (N) and moment (N m) the environment applies during the present step."""
        k = min(self.k, len(self._F) - 1)  # the ramps are constant after the task
        return self._F[k], self._M[k]

    def sensors(self) -> dict:
        """One reading (a new noise draw, in the order of plant.Sensors.read): encoder counts,
        root strain, wrist force and moment."""
        sm = self.sensor_model
        y = self.y
        g = sm.rng.standard_normal(3)
        self.last_reading = {
            "encoder_counts": int(np.rint(y[1] / sm.count_length)),
            "root_strain": float(y[3] + sm.strain_noise * g[0]),
            "tip_force": float(y[4] + sm.force_noise * g[1]),
            "tip_moment": float(y[5] + sm.moment_noise * g[2]),
        }
        return self.last_reading

    def step(self, volts: float) -> None:
        """One control period with `volts` held (clipped at the supply, as the drive does)."""
        F, M = self.loads()
        w = np.array([min(max(float(volts), -self._supply), self._supply), F, M])
        self.x = self._Ad @ self.x + self._Bd @ w
        self.y = self._C @ self.x + self._Ds @ w
        self.k += 1

    def tip(self) -> float:
        return float(self.y[0])

    def base(self) -> float:
        return float(self.y[1])

    def point(self, lam: float) -> float:
        if abs(lam - self.lam) > 1e-12:
            raise ValueError(f"this plant reports the point at lambda = {self.lam}, not {lam}")
        return float(self.y[2])

    def modes_hz(self, count: int) -> list[float]:
        """The FE plant's first `count` natural frequencies (Hz), rigid-body mode left out."""
        return (self.model.natural_frequencies()[:count] / (2 * np.pi)).tolist()

    def strain(self) -> float:
        return float(self.y[3])


def desired_tip(cfg, t) -> np.ndarray:
    """The task's desired tip path (Sasaki's bang-bang move, not band-limited) at times t (s)."""
    return beam.tip_move(cfg.task, np.asarray(t, float))[0]
