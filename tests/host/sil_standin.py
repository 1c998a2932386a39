"""TEST DOUBLE of the firmware for the SIL harness tests: NOT the flexarm firmware.

A deliberately small Python controller that speaks the DBC like the firmware does (SYNC-driven
lockstep or its own clock, CONTROL requests, COMMAND/STATUS every step, HEARTBEAT, rejected
frames counted by kind, sensor timeout after 5 steps, divergence bound, a wall-clock watchdog on
missing steps in lockstep), so that the plant
node and the harness can be tested on python-can's in-process virtual bus where the kernel has
no CAN. Its law is a PD on the carriage encoder around the task's bang-bang move, nothing more.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from flexarm import beam
from flexarm.sil import bus as sbus
from flexarm import protocol
from flexarm.sil.codec import load_db
from flexarm.sil.run import ARMED, DONE, FAULT, IDLE, RUNNING

SENSOR_TIMEOUT, DIVERGENCE, WATCHDOG = (protocol.code("STATUS", "fault", n)
                                       for n in ("SENSOR_TIMEOUT", "DIVERGENCE", "WATCHDOG"))
# The double's watchdog runs on the wall clock of a Python thread that shares the GIL and, in a
# loaded test run, two cores with other work: 100 ms (flexarm-linux's lockstep bound) can pass
# between two SYNCs without anything being wrong. So it waits 1 s unless a test asks for the
# firmware's bound (the nosync test, which judges the reaction against that bound).
WATCHDOG_S = 1.0


class StandIn:
    """Start with `start(iface, timing, log_path)` like harness.Firmware; `stop()` -> 0."""

    def __init__(self, cfg, m_per_count: float, config_hash: str, kp=400.0, kd=40.0, y_err_max=0.02,
                 mute_after: int | None = None, watchdog_s: float = WATCHDOG_S):
        self.watchdog_s = watchdog_s
        self.mute_after = mute_after   # silent from this running step on, watchdog included (a hung process)
        self.cfg, self.m_per_count = cfg, m_per_count
        self.hash2 = bytes.fromhex(config_hash)[0] | bytes.fromhex(config_hash)[1] << 8
        self.kp, self.kd, self.y_err_max = kp, kd, y_err_max
        self.db = load_db()
        self.by_id = {m.frame_id: m for m in self.db.messages}
        self.T = cfg.loop.sample_period
        self.end_step = int(round(cfg.task.end_time / self.T))
        self.rejected = {"rejected_dlc": 0, "rejected_id": 0, "rejected_stale": 0, "rejected_state": 0}

    # harness.Firmware interface
    def start(self, iface, timing, log_path):
        self.bus = sbus.open_bus(iface)
        self.lockstep = timing == "lockstep"
        self.state, self.fault, self.mode = 0, 0, 3
        self.step_no = self.run_step = 0
        self.sync = None
        self.sensor = None
        self.fresh = False
        self.missed = 0
        self.seq = 0
        self.last_x = 0.0
        self.volts = 0.0
        self.last_step_t = time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._main, daemon=True)
        self._thread.start()
        return self

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5)
        self.bus.shutdown()
        return 0

    # frames
    def _on(self, msg) -> bool:
        spec = self.by_id.get(msg.arbitration_id)
        if spec is None or msg.is_extended_id:
            self.rejected["rejected_id"] += 1
            return False
        if msg.dlc != spec.length:
            self.rejected["rejected_dlc"] += 1
            return False
        sig = spec.decode(bytes(msg.data), decode_choices=False)
        if spec.name == "SYNC":
            if self.sync is not None and sig["sync_step"] <= self.sync:
                self.rejected["rejected_stale"] += 1
                return False
            self.sync = sig["sync_step"]
            return True
        if spec.name == "SENSORS":
            self.sensor, self.fresh = sig, True
        elif spec.name == "CONTROL":
            req = sig["request"]
            ok = ((req == 5 and self.state in (IDLE, ARMED)) or (req == 1 and self.state == IDLE and self.sensor)
                  or (req == 2 and self.state == ARMED) or (req == 3 and self.state in (ARMED, RUNNING, DONE)))
            if not ok:
                self.rejected["rejected_state"] += 1
            elif req == 5:
                self.mode = sig["control_mode"] or self.mode
            elif req == 1:
                self.state = ARMED
            elif req == 2:
                self.state, self.run_step = RUNNING, 0
            elif req == 3:
                self.state = IDLE
        return False

    def _send(self, name, values):
        import can
        m = self.db.get_message_by_name(name)
        self.bus.send(can.Message(arbitration_id=m.frame_id, is_extended_id=False, data=m.encode(values)))

    def _step(self):
        if self.mute_after is not None and self.state == RUNNING and self.run_step >= self.mute_after:
            return
        if self.state == 0:
            self.state = IDLE
        if self.state in (ARMED, RUNNING, DONE):
            self.missed = 0 if self.fresh else self.missed + 1
            if self.missed >= 5 and self.state != FAULT:
                self.state, self.fault = FAULT, SENSOR_TIMEOUT
        self.fresh = False
        volts = 0.0
        if self.state == RUNNING:
            task = self.cfg.task
            t = self.run_step * self.T
            xd, vd, _ = beam.tip_move(task, np.array(t))
            x = self.sensor["encoder_counts"] * self.m_per_count
            v = (x - self.last_x) / self.T
            self.last_x = x
            volts = float(np.clip(self.kp * (xd - x) + self.kd * (vd - v), -24.0, 24.0))
            if abs(xd - x) > self.y_err_max:
                self.state, self.fault, volts = FAULT, DIVERGENCE, 0.0
            self.run_step += 1
            if self.run_step > self.end_step:
                self.state = DONE
        self.step_no += 1
        self.last_step_t = time.monotonic()
        self._report(volts)

    def _watchdog(self):
        """No step for watchdog_s while running or done: fault, 0 V and STATUS at once."""
        if self.mute_after is not None:      # a hung process: its watchdog hangs with it
            return
        if self.state in (RUNNING, DONE) and time.monotonic() - self.last_step_t > self.watchdog_s:
            self.state, self.fault = FAULT, WATCHDOG
            self._report(0.0)

    def _report(self, volts):
        self.seq = (self.seq + 1) % 256
        self._send("COMMAND", {"armature_voltage": round(volts, 3), "command_seq": self.seq,
                               "sensor_seq_used": self.sensor["sensor_seq"] if self.sensor else 0,
                               "command_step": self.step_no})
        self._send("STATUS", {"state": self.state, "mode": self.mode, "fault": self.fault,
                              "status_step": self.step_no % 65536, "deadline_misses": 0, "send_failures": 0,
                              **{k: v % 64 for k, v in self.rejected.items()}})
        if self.step_no % 100 == 1:
            self._send("HEARTBEAT", {"hb_state": self.state, "hb_counter": (self.step_no // 100) % 256,
                                     "hb_lambda": 0.3, "hb_lambda0": 0.0, "hb_config_hash": self.hash2})

    def _main(self):
        next_t = time.monotonic()
        while not self._stop.is_set():
            if self.lockstep:
                msg = self.bus.recv(timeout=0.005)
                if msg is not None and self._on(msg):
                    self._step()
                elif msg is None:
                    self._watchdog()
            else:
                while (msg := self.bus.recv(timeout=0.0)) is not None:
                    self._on(msg)
                self._step()
                next_t += self.T
                time.sleep(max(0.0, next_t - time.monotonic()))
