"""The SIL plant: `flexarm.plant`'s finite-element arm and sensor models, as the plant node uses it.

One object holds the exact-ZOH stepper (sub-steps inside each control step), the seeded sensor
models and the environment's tip force and moment of the task. Readings and true positions are
the plant's outputs at the present sample instant (with the previous input held), which is what
a sensor samples just before the next command.
"""

from __future__ import annotations

import numpy as np

from .. import plant as fe
from .. import pipeline


class SilArm:
    """Plant of a rack_arm config for the plant node; `lam` picks the lambda-output point."""

    def __init__(self, cfg, lam: float | None = None):
        lam = cfg.loop["lambda"] if lam is None else float(lam)
        self.lam = lam
        self.period = cfg.loop.sample_period
        self.model = fe.Plant.from_config(cfg, input="voltage", fraction=lam)
        self.stepper = self.model.stepper(self.period)
        self.sensor_model = fe.Sensors(cfg)
        self.strain_per_unit = float(cfg.loop.strain_per_count)
        self.encoder_m_per_count = float(self.sensor_model.count_length)
        task = cfg.task
        self._load = lambda t: (float(pipeline.ramp(t, task.force_amplitude, task.force_onset, task.force_rise)),
                                float(pipeline.ramp(t, task.moment_amplitude, task.moment_onset, task.moment_rise)))
        self.k = 0
        x = self.stepper.x
        y = self.model.C @ x                     # at rest, no input: the D-term is zero
        self.out = {name: float(y[i]) for i, name in enumerate(self.model._names)}
        self.last_reading: dict | None = None

    @property
    def t(self) -> float:
        return self.k * self.period

    def loads(self) -> tuple[float, float]:
        """Tip force (N) and moment (N m) the environment applies during the present step."""
        return self._load(self.t)

    def sensors(self) -> dict:
        """One reading (new noise draw): encoder counts, root strain, wrist force and moment."""
        r = self.sensor_model.read(self.out)
        self.last_reading = {"encoder_counts": r["encoder_counts"], "root_strain": r["root_strain"],
                             "tip_force": r["wrist_force"], "tip_moment": r["wrist_moment"]}
        return self.last_reading

    def step(self, volts: float) -> None:
        F, M = self.loads()
        self.out = self.stepper.step(float(volts), F, M)
        self.k += 1

    def tip(self) -> float:
        return self.out["tip"]

    def base(self) -> float:
        return self.out["base"]

    def point(self, lam: float) -> float:
        if abs(lam - self.lam) > 1e-12:
            raise ValueError(f"this plant reports the point at lambda = {self.lam}, not {lam}")
        return self.out["point"]

    def strain(self) -> float:
        return self.out["root_strain"]


def desired_tip(cfg, t) -> np.ndarray:
    """The task's desired tip path (Sasaki's bang-bang move) on the times t (s)."""
    task = cfg.task
    return pipeline.bang_bang(np.asarray(t, float), task.move_start, task.move_duration, task.stroke)[0]
