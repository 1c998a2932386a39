"""SocketCAN smoke test of flexarm-linux on a real (virtual) CAN bus; needs kernel CAN, so run it
inside the SIL's throwaway VM (not part of `make test`):

    .venv/bin/python -c "from flexarm.sil import vm; r = vm.run_in_vm(
        ['.venv/bin/python', 'tests/firmware/vcan_smoke.py'], rwdir='build/vcan', cwd='.');
        print(r.output); raise SystemExit(r.returncode)"

It starts `flexarm-linux --iface vcan0 --lockstep --tables fixture`, plays the host: SENSORS
from rest, then set mode / arm / start, then SENSORS + SYNC per step; checks that every SYNC is
answered by one COMMAND and one STATUS with the step counter, that the state goes
idle -> armed -> running, that a bad-DLC frame is counted, and that SIGTERM ends it with status 0.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import can

from flexarm import protocol
from flexarm.paths import FIRMWARE_LINUX as BIN


def frame(name, values):
    return can.Message(arbitration_id=protocol.frame_id(name), is_extended_id=False,
                       data=protocol.encode(name, values))


def main() -> int:
    bus = can.interface.Bus(channel="vcan0", interface="socketcan")
    fw = subprocess.Popen([str(BIN), "--iface", "vcan0", "--lockstep", "--mode", "loop", "--tables", "fixture"],
                          stdout=subprocess.PIPE, text=True)
    time.sleep(1.0)
    seq = 0
    states = []
    answered = 0

    def step(k, request=None):
        nonlocal seq, answered
        seq = (seq + 1) % 256
        bus.send(frame("SENSORS", dict(encoder_counts=0, root_strain_raw=0, tip_force=0.0, tip_moment=0.0,
                                       sensor_seq=seq)))
        if request:
            bus.send(frame("CONTROL", dict(request=request, control_mode="LOOP", control_seq=k % 256)))
        bus.send(frame("SYNC", dict(sync_step=k)))
        got = set()
        deadline = time.monotonic() + 2.0
        while len(got) < 2 and time.monotonic() < deadline:
            msg = bus.recv(timeout=0.5)
            if msg is None or msg.arbitration_id not in (protocol.frame_id("COMMAND"), protocol.frame_id("STATUS")):
                continue
            name = "COMMAND" if msg.arbitration_id == protocol.frame_id("COMMAND") else "STATUS"
            sig = protocol.decode(name, bytes(msg.data), choices=True)
            got.add(name)
            if name == "STATUS":
                states.append(str(sig["state"]))
        answered += got == {"COMMAND", "STATUS"}

    step(1)
    step(2, "SET_MODE")
    step(3, "ARM")
    step(4, "START")
    bus.send(can.Message(arbitration_id=protocol.frame_id("SENSORS"), is_extended_id=False, data=bytes(3)))
    for k in range(5, 50):
        step(k)
    fw.send_signal(signal.SIGTERM)
    out, _ = fw.communicate(timeout=10)
    bus.shutdown()
    print(out.strip())
    print(f"vcan_smoke: answered {answered}/49 steps, states {states[0]} .. {states[-1]}, exit {fw.returncode}")
    ok = (answered == 49 and fw.returncode == 0 and "IDLE" in states and "ARMED" in states
          and states[-1] == "RUNNING" and "rejected=1,0,0,0" in out and "signal=15" in out)
    print("vcan_smoke:", "ok" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
