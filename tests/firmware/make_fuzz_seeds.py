"""The seed corpus of tests/firmware/fuzz_core.c: one short script per path the fuzzer should
start from, committed as tests/firmware/fuzz_seeds.txt (one seed per line: name, hex bytes).

    python3 tests/firmware/make_fuzz_seeds.py               write fuzz_seeds.txt (deterministic)
    python3 tests/firmware/make_fuzz_seeds.py --expand DIR  one file per seed into DIR (make fuzz)
"""

import struct
import sys
from pathlib import Path

TEXT = Path(__file__).resolve().parent / "fuzz_seeds.txt"
REAL, FIX1, FIX2, CORRUPT, LOCKSTEP, Q15 = 0, 1, 2, 3, 4, 8
SERIAL = 16                      # the serial-arm controller (fuzz_sarm.h); sets 0..3 are its own
SERIAL8, SERIAL_Q15, SERIAL_CORRUPT = 1, 2, 3
FF, LOOP, BOTH, IDENT = 1, 2, 3, 4


def start(mode):                 # op 10: sensors, set mode, arm, start
    return bytes([10, mode])


def run(n, drop=0):              # op 7: 8 n periods with sensors (every drop-th dropped)
    return bytes([7, n, drop])


def watchdog(half_periods):      # op 6
    return bytes([6, half_periods])


def late_step(units, ms=True):   # op 3
    return bytes([3, units, 1 if ms else 0])


def sync_far(delta):             # op 5 with a 32-bit jump
    return bytes([5, 0x80]) + struct.pack("<I", delta & 0xFFFFFFFF)


def control(req, mode=0):        # op 2
    return bytes([2, req, mode])


def corrupt(table, what, value, flags, index=None):  # header for table set 3
    """what: 0..10 header fields, 11 data pointer, 12 a data value at index; flags: 1 take the
    CRC again, 2 rows set (not moved), 4 data value set (not flipped)."""
    head = bytes([CORRUPT, table, what, flags]) + struct.pack("<I", value)
    return head + (struct.pack("<H", index) if what == 12 else b"")


SUPPLY_INDEX = 196   # fa_model_t: n, period_s, A[100], B[10], E[20], C[20], L[20], ay[10], by,
                     # ew[2], cy[5], Kp, Kd, R, K_tau, K_b, r1, then supply_V


def f32(x):
    return struct.unpack("<I", struct.pack("<f", x))[0]


SEEDS = {
    "real_loop_clock": bytes([REAL]) + start(LOOP) + run(255) + run(160) + watchdog(30),
    "real_both_lockstep_far_sync": bytes([REAL | LOCKSTEP]) + start(BOTH) + run(90)
        + sync_far(0x7FFFFFF0) + run(10) + watchdog(25),
    "real_ff_clock_late_steps": bytes([REAL]) + start(FF) + run(70) + late_step(5) * 5 + run(2),
    "fixture1_loop_sensor_drop": bytes([FIX1]) + start(LOOP) + run(80, drop=2) + control(4) + start(LOOP) + run(5),
    "fixture2_lockstep_stop_silence": bytes([FIX2 | LOCKSTEP]) + start(LOOP) + run(90) + control(3)
        + watchdog(30) + control(4),
    "corrupt_period_recrc": corrupt(4, 6, f32(5e-4), 1) + start(LOOP) + run(4),
    "corrupt_supply_48V": corrupt(4, 12, f32(48.0), 5, SUPPLY_INDEX) + start(FF) + run(4),
    "corrupt_rows_huge": corrupt(2, 4, 1 << 22, 2) + start(LOOP) + run(2),
    "corrupt_uff_40V_recrc": corrupt(0, 12, f32(40.0), 5, 3) + start(FF) + run(20),
    "corrupt_data_pointer": corrupt(1, 11, 0xFFFF, 0) + start(LOOP) + run(2),
    "raw_frames_and_poll": bytes([REAL]) + bytes([0, 1, 8] + [0] * 8) + bytes([0, 201, 0x10, 0x01, 0, 0, 3] + [1] * 8)
        + bytes([4, 8, 9]) + bytes([0, 2, 3, 1, 2, 1, 0, 0, 0, 0, 0]) * 8 + start(LOOP) + run(3),
    "fixture1_q15_both": bytes([FIX1 | Q15]) + start(BOTH) + run(60),
    "real_ident_lockstep": bytes([REAL | LOCKSTEP]) + start(IDENT) + run(255) + run(255) + watchdog(25),
    "fixture1_ident_to_done_then_stop": bytes([FIX1]) + start(IDENT) + run(255) + run(40) + control(3),
    "fixture2_ident_jolt": bytes([FIX2]) + start(IDENT) + run(20) + bytes([1, 0x7F, 0x80, 0]) + run(2),
    "halt_mode_time_jump": bytes([FIX1]) + start(BOTH) + run(20) + bytes([8]) + bytes([9, 2])
        + bytes([11, 0xFF, 0xFF, 0xFF, 0x7F, 20]) + start(LOOP) + run(2) + watchdog(40),
    # serial arm: op 10 arms and starts, op 7 runs 4 n steps with the servos (every drop-th step
    # without joint drop % 8), op 9 picks the stream, op 1 one joint state
    "serial3_run_done_stop": bytes([SERIAL, 10, 7, 15, 0, 2, 3, 0, 7, 2, 0, 10, 7, 1, 0]),
    "serial8_lockstep_t0_watchdog": bytes([SERIAL | SERIAL8 | LOCKSTEP, 10, 7, 12, 0, 6, 30, 7, 1, 0]),
    "serial3_joint_dropped": bytes([SERIAL, 10, 7, 6, 3]),
    "serial_q15_nominal": bytes([SERIAL | SERIAL_Q15, 9, 1, 10, 7, 12, 0, 8, 2, 4, 0]),
    "serial_nan_encoder_clear": bytes([SERIAL, 10, 7, 2, 0, 1, 1, 0, 0x0E, 2, 4, 0, 7, 1, 0, 2, 4, 0]),
    "serial_divergence": bytes([SERIAL, 10, 7, 2, 0, 1, 0, 100, 0x01, 3, 0, 0, 7, 1, 0]),
    "serial_corrupt_jump_recrc": bytes([SERIAL | SERIAL_CORRUPT, 0, 11, 1]) + struct.pack("<I", f32(0.5)) + bytes([10, 7, 2, 0]),
    "serial_corrupt_units": bytes([SERIAL | SERIAL_CORRUPT, 2, 8, 1]) + struct.pack("<I", 0x6401) + bytes([10, 7, 2, 0]),
}


def main(argv):
    if argv[:1] == ["--expand"] and len(argv) == 2:
        out = Path(argv[1])
        out.mkdir(parents=True, exist_ok=True)
        lines = [ln.split() for ln in TEXT.read_text().splitlines() if ln and not ln.startswith("#")]
        for name, hexdata in lines:
            (out / name).write_bytes(bytes.fromhex(hexdata))
        return 0
    if argv:
        print(__doc__, file=sys.stderr)
        return 2
    text = "# seeds of tests/firmware/fuzz_core.c, written by make_fuzz_seeds.py: name, hex bytes\n"
    text += "".join(f"{name} {data.hex()}\n" for name, data in SEEDS.items())
    TEXT.write_text(text)
    print(f"{len(SEEDS)} seeds in {TEXT}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
