"""Shared fixtures of the host tests: configs, the statics example arms, the test doubles.

Test modules take what they share from here (pytest injects it by name); no test module
imports another one, and nothing edits sys.path. Markers are registered in tests/host/pytest.ini
(`--strict-markers`): `vm` marks the tests that boot the throwaway VM, so `pytest -m "not vm"`
is the fast loop.
"""

from __future__ import annotations

import fcntl
import math
import subprocess
import tomllib
from dataclasses import dataclass

import numpy as np
import pytest

from flexarm import config, paths
from flexarm import statics as S
from flexarm.paths import CONFIGS, DEFAULT_CONFIG


def firmware_make(*targets: str) -> None:
    """`make -C firmware TARGETS` into the shared build/firmware, one session at a time: the
    pytest-xdist workers (and a second pytest on the machine) would otherwise compile the same
    objects at once. Up-to-date targets cost make's check only."""
    paths.FIRMWARE_BUILD.mkdir(parents=True, exist_ok=True)
    with open(paths.FIRMWARE_BUILD / ".make.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        subprocess.run(
            ["make", "--no-print-directory", "-C", str(paths.FIRMWARE), *targets, f"BUILD={paths.FIRMWARE_BUILD}"],
            check=True,
            capture_output=True,
        )


@pytest.fixture(scope="session")
def build_firmware():
    """The locked shared-build `make` (firmware_make) for the test modules."""
    return firmware_make


@pytest.fixture(scope="session")
def default_cfg():
    """The default rack_arm config (host/configs/default.toml)."""
    return config.load(DEFAULT_CONFIG)


def _variant(**changes):
    """Default config with 'section__field=value' changes, validated."""
    data = tomllib.loads(DEFAULT_CONFIG.read_text())
    for key, value in changes.items():
        section, name = key.split("__")
        data[section][name] = value
    return config.validate(data)


@pytest.fixture(scope="session")
def variant():
    """variant(section__field=value, ...): the default config with those fields changed."""
    return _variant


def _limit_variant(**changes):
    """The same with the ranges and the rules between fields left out (types still checked)."""
    data = tomllib.loads(DEFAULT_CONFIG.read_text())
    for key, value in changes.items():
        section, name = key.split("__")
        data[section][name] = value
    return config.validate(data, ranges=False)


@pytest.fixture(scope="session")
def limit_variant():
    """limit_variant(section__field=value, ...): a default config changed beyond what any config may
    ask for, for tests of the mathematics in a limit (a rigid beam, a payload that pins the tip)."""
    return _limit_variant


def _bicchi(n: int):
    cfg = config.load(CONFIGS / f"bicchi_{n}dof.toml")
    return cfg, S.Arm.from_config(cfg)


@pytest.fixture(scope="session")
def bicchi():
    """bicchi(n) -> (config, Arm) of Bicchi & Melchiorri's 3- or 5-DOF example."""
    return _bicchi


@dataclass(frozen=True)
class SpatialCase:
    """A spatial arm (twists, offsets, a prismatic joint, unequal bending stiffnesses), a set-point
    and a tip wrench."""
    arm: S.Arm
    q: np.ndarray
    w: np.ndarray


@pytest.fixture(scope="session")
def spatial():
    J = S.Joint
    arm = S.Arm((
        J("revolute", a=0.4, alpha=math.pi / 2, d=0.30, theta=0.2, compliance=2e-3,
          EA=2e7, EJy=600.0, EJz=900.0, GJo=500.0),
        J("prismatic", a=0.6, alpha=-0.6, d=0.15, theta=-0.4, compliance=1e-6,
          EA=1.5e7, EJy=400.0, EJz=250.0, GJo=300.0),
        J("revolute", a=0.5, alpha=0.9, d=-0.10, theta=0.3, compliance=5e-3,
          EA=1e7, EJy=200.0, EJz=350.0, GJo=150.0),
        J("revolute", a=0.3, alpha=0.0, d=0.05, theta=0.0, compliance=1e-3,
          EA=8e6, EJy=120.0, EJz=90.0, GJo=70.0),
    ))
    return SpatialCase(arm, np.array([0.3, 0.12, -0.8, 0.5]), np.array([3.0, -2.0, 5.0, 0.4, -0.7, 0.2]))


@pytest.fixture(scope="session")
def standin():
    """The firmware's Python test double for the SIL harness (tests/host/sil_standin.py)."""
    from sil_standin import StandIn
    return StandIn


@pytest.fixture(scope="session")
def hostile():
    """Generators of hostile and careless configs over the schema, and the helpers that run a
    command in-process and judge its output (tests/host/hostile.py)."""
    import hostile

    return hostile


@pytest.fixture(scope="session")
def reference_modes():
    """Our own clamped-free modes (tests/host/reference_modes.py), the cross-check of flexarm.modes."""
    from reference_modes import Modes
    return Modes


# --- the IDENT run on the fast lockstep path (flexarm.sil.lockstep), shared by the tests of
# lockstep and identify: the core's shared library, the default config's tables, one run on the
# design arm and one on a perturbed truth arm (about 20 s each) ---------------------------------

# A truth arm the identification does not know: the design's fields times these.
IDENT_TRUTH = {
    "payload.mass": 1.22,
    "beam.youngs_modulus": 0.95,
    "beam.kelvin_voigt": 1.5,
    "motor.torque_constant": 1.07,
    "carriage.mass": 1.04,
}


@pytest.fixture(scope="session")
def lockstep_lib():
    """build/firmware/libflexarm-lockstep.so, built here (make -C firmware lib)."""
    firmware_make("lib")
    from flexarm.sil import lockstep

    return lockstep.load_library()


@pytest.fixture(scope="session")
def default_tables(default_cfg):
    """The default config's tables, encoded (the bytes `flexarm tables` writes; native numerics)."""
    from flexarm.commands.tables import generate

    encs, _ = generate(default_cfg)
    return encs


@pytest.fixture(scope="session")
def ident_truth(default_cfg):
    """The truth arm of the identify tests: IDENT_TRUTH applied to the default config."""
    from flexarm.ident.identify import config_of

    over = {}
    for name, f in IDENT_TRUTH.items():
        sec, key = name.split(".")
        over[name] = float(default_cfg[sec][key]) * f
    return over, config_of(default_cfg, over)


def _ident_run(tmp_path_factory, cfg, encs, plant_cfg, name):
    from flexarm.ident import excitation
    from flexarm.sil import lockstep
    from flexarm.sil.arm import SilArm

    sched = excitation.schedule(cfg)
    run = lockstep.run(encs, cfg, "ident", sched.end_step + 20, plant=SilArm(plant_cfg))
    out = tmp_path_factory.mktemp(name)
    run.write(out)
    return run, out


@pytest.fixture(scope="session")
def ident_run_design(tmp_path_factory, lockstep_lib, default_cfg, default_tables):
    """(LockstepRun, folder with frames.log and signals.csv) of IDENT on the design arm."""
    return _ident_run(tmp_path_factory, default_cfg, default_tables, default_cfg, "ident-design")


@pytest.fixture(scope="session")
def ident_run_truth(tmp_path_factory, lockstep_lib, default_cfg, default_tables, ident_truth):
    """The same on the truth arm (the design's tables, the truth's plant)."""
    return _ident_run(tmp_path_factory, default_cfg, default_tables, ident_truth[1], "ident-truth")
