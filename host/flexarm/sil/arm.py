"""The SIL plant: `flexarm.rig`'s finite-element arm with the rig's effects, as the plant node uses it.

One object holds the stepper (exact ZOH, sub-steps inside each control step when a nonlinear
effect is on), the seeded sensor models and the environment's tip force and moment of the task.
Readings and true positions are the plant's outputs at the present sample instant (with the
previous input held), which is what a sensor samples just before the next command.

Build it from the arm the plant runs: the design config, or its truth (`config.truth_config`).
"""

from __future__ import annotations

import numpy as np

from .. import beam, rig
from ..timegrid import steps

__all__ = ["SilArm", "desired_tip"]


class SilArm:
    """Plant of a rack_arm config for the plant node; `lam` picks the lambda-output point.

    Steps with `rig.RigStepper` (without effects: the exact ZOH matrices of `flexarm.plant`'s
    stepper, the six outputs the node needs and the inputs in SI through one precomputed map: per
    step that is the whole cost of the plant on the VM's emulated CPU). `tests/host/test_sil_arm.py`
    checks it against `plant.Stepper` and `plant.Sensors` step by step.
    """

    OUTPUTS = rig.OUTPUTS

    def __init__(self, cfg, lam: float | None = None):
        lam = cfg.loop["lambda"] if lam is None else float(lam)
        self._cfg = self.cfg = cfg  # the arm this plant is (a design, or its truth)
        self.lam = lam
        self.period = cfg.loop.sample_period
        self.stepper = rig.RigStepper(cfg, lam, self.period)
        self.effects = self.stepper.effects
        self.model = self.stepper.model
        self.strain_per_unit = float(cfg.loop.strain_per_count)
        self.encoder_m_per_count = float(self.stepper.count_length)
        task = cfg.task
        t = np.arange(steps(task.end_time, self.period) + 200) * self.period  # the loads, once
        self._F = beam.ramp(task.force_amplitude, task.force_onset, task.force_rise, t).tolist()
        self._M = beam.ramp(task.moment_amplitude, task.moment_onset, task.moment_rise, t).tolist()
        self.reset()

    def reset(self) -> None:
        """At rest, undeformed, t = 0, the sensor noise generator re-seeded."""
        self.stepper.reset()
        self.k = 0
        self.last_reading: dict | None = None
        # real-time runs: the SENSORS frames' delays, a generator of their own (the readings'
        # noise does not depend on the timing)
        self._jitter = np.random.default_rng([self._cfg.sensors.seed, 0x6A17])

    @property
    def x(self) -> np.ndarray:
        return self.stepper.x

    @property
    def y(self) -> np.ndarray:
        return self.stepper.y

    @property
    def t(self) -> float:
        return self.k * self.period

    def clear_loads(self) -> None:
        """No tip force or moment from here on (the IDENT run has the tip free)."""
        self._F = [0.0] * len(self._F)
        self._M = [0.0] * len(self._M)

    def loads(self) -> tuple[float, float]:
        """Tip force (N) and moment (N m) the environment applies during the present step."""
        k = min(self.k, len(self._F) - 1)  # the ramps are constant after the task
        return self._F[k], self._M[k]

    def sensors(self) -> dict:
        """One reading (a new noise draw, in the order of plant.Sensors.read): encoder counts,
        root strain, wrist force and moment, with the rig's errors and latency."""
        self.last_reading = self.stepper.sensors()
        return self.last_reading

    def frame_delay(self) -> float:
        """Real-time runs: how late this step's SENSORS frame leaves (s): uniform in [0, jitter)."""
        j = self.effects.jitter
        return float(self._jitter.uniform(0.0, j)) if j > 0 else 0.0

    def step(self, volts: float) -> None:
        """One control period with `volts` held (clipped at the supply, as the drive does)."""
        F, M = self.loads()
        self.stepper.step(volts, F, M)
        self.k += 1

    def plan(self, readings: int) -> bytes:
        """The plant part of the C node's plan as the plant stands, with `readings` noise draws
        from a copy of its generator (the plant's own generator is not advanced)."""
        import copy

        noise = copy.deepcopy(self.stepper.rng).standard_normal((readings, 3))
        return self.stepper.plan(self._F, self._M, self.k, noise)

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
