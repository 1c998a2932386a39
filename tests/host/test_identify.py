"""flexarm identify: the fit against an independent model, the identifiability analysis, the
identified config, and every bad log (one line, exit 2, nothing written).

The fit's model is the exact Laplace-domain one (flexarm.beam); the finite-element plant
(flexarm.plant) is independent of it, so fitting the exact model to the plant's own frequency
response recovers the plant's parameters up to what the two models disagree on -- and that
disagreement, pushed through the fit's Jacobian, says how far.
"""

import math
import tomllib

import numpy as np
import pytest

from flexarm import cli, config, plant
from flexarm.ident import excitation, fit, frf, identify, output

CLI_FILES = ("id.toml", "id.json", "id.png")


def _run_cli(args, capsys):
    code = cli.main(["identify", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


# --- the fit against the finite-element plant -------------------------------------------------


def _fe_frf(cfg, freq, dt):
    """H_d of the finite-element plant of `cfg` (its frequency response at the hold's images)."""
    p = plant.Plant.from_config(cfg, input="voltage")
    w = 2 * np.pi * freq
    ws = 2 * np.pi / dt
    out = {"encoder": 0, "strain": 0}
    for m in range(-fit.IMAGES, fit.IMAGES + 1):
        wm = w + m * ws
        H = p.frequency_response(1j * wm)  # output -> (n, inputs)
        hold = np.sinc(wm * dt / (2 * np.pi)) * np.exp(-1j * wm * dt / 2)
        out["encoder"] = out["encoder"] + H["base"][:, 0] * hold
        out["strain"] = out["strain"] + H["root_strain"][:, 0] * hold
    return out


def test_fit_recovers_the_finite_element_plants_parameters(default_cfg, ident_truth):
    """The truth's FE response at the default lines, 1e-3 relative weights: the fit starts at the
    design and lands on the truth within 3x the linearised shift that the FE-vs-exact mismatch
    alone causes (J+ r at the truth), plus 1e-6."""
    over, truth = ident_truth
    ms = excitation.multisine(default_cfg)
    dt = default_cfg.loop.sample_period
    H = _fe_frf(truth, ms.frequencies, dt)
    n = ms.frequencies.size
    data = frf.FRF(
        freq=ms.frequencies,
        harmonics=ms.harmonics,
        H=H,
        sigma={ch: 1e-3 * np.abs(H[ch]) for ch in frf.CHANNELS},
        coherence={ch: np.ones(n) for ch in frf.CHANNELS},
        floor={ch: np.zeros(n) for ch in frf.CHANNELS},
        used={ch: np.ones(n, bool) for ch in frf.CHANNELS},
        segments=4,
        min_coherence=0.9,
    )
    res = fit.fit(default_cfg, data, dt)
    assert res.status > 0
    truth_values = fit.design_values(truth)
    # the linearised shift: r at the truth through the solution's Jacobian (log parameters)
    residual = fit._residuals(data, dt)
    r = residual(truth_values, 0.0)
    shift = -np.linalg.lstsq(res.jacobian, r, rcond=None)[0]
    for i, name in enumerate(fit.FITTED):
        err = math.log(res.values[name] / truth_values[name])
        assert abs(err) <= 3 * abs(shift[i]) + 1e-6, (name, err, shift[i])
    # and the mismatch itself is small: the fitted values are the truth's to 1e-3
    for name in over:
        assert res.values[name] == pytest.approx(truth_values[name], rel=1e-3)


def test_identifiability_names_the_fields_the_data_cannot_tell_apart(default_cfg, ident_run_truth):
    """R, K_b, the reflected inertias, the frictions, the density and the width only move the
    responses as a combination of the fitted fields do (their Jacobian columns lie in the fitted
    ones' span to 1e-4); the thickness and the length do not (the strain gauge reads h/2 W'')."""
    _, folder = ident_run_truth
    res = identify.identify(folder / "frames.log", default_cfg)
    by = {d["field"]: d for d in res.identifiability}
    for name in ("motor.resistance", "motor.back_emf_constant", "motor.rotor_inertia", "motor.shaft_inertia",
                 "motor.rotor_friction", "motor.shaft_friction", "beam.density", "beam.width"):
        assert by[name]["unexplained"] < 1e-4, by[name]
    for name in ("beam.thickness", "beam.length"):
        assert by[name]["unexplained"] > 1e-3, by[name]
    assert by["motor.rotor_inertia"]["aliases"] == "carriage.mass"
    assert by["motor.resistance"]["aliases"] == "motor.torque_constant"
    assert by["motor.inductance"]["note"] == "0 in the design"


# --- the command on a truth arm's log ---------------------------------------------------------


def test_identify_writes_a_config_where_only_the_fitted_fields_changed(tmp_path, capsys, default_cfg,
                                                                      ident_truth, ident_run_truth):
    over, truth = ident_truth
    _, folder = ident_run_truth
    out = tmp_path / "id.toml"
    code, text, err = _run_cli([folder / "frames.log", "--out", out], capsys)
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(CLI_FILES)
    design = tomllib.loads((default_cfg.path).read_text())
    ident = tomllib.loads(out.read_text())
    changed = {f"{s}.{k}" for s in design for k in (design[s] if isinstance(design[s], dict) else {})
               if isinstance(design[s], dict) and ident[s][k] != design[s][k]}
    assert changed <= set(fit.FITTED) and set(over) <= changed | {"carriage.mass"}
    assert ident.keys() == design.keys() | {"rig"}  # the Coulomb friction's section, which the design leaves out
    # a friction-free truth: the ramp's Coulomb friction is the encoder's noise (7.1e-5 +/- 1.3e-5 N measured)
    assert 0 <= ident["rig"]["coulomb_friction"] < 1e-3 and ident["rig"].keys() == {"coulomb_friction"}
    for line in out.read_text().splitlines():
        if "# identified" in line:
            assert "+/-" in line and ("(1 sigma); design" in line or "(1 sigma); default" in line)
    cfg = config.load(out)  # a valid config of its own
    for name, value in over.items():
        sec, key = name.split(".")
        assert cfg[sec][key] == pytest.approx(value, rel=2e-3), name
    assert "not identifiable apart from the fitted fields" in text and "motor.resistance" in text


def test_low_coherence_is_reported_per_band_and_left_out(tmp_path, capsys, lockstep_lib, default_cfg, default_tables):
    """A noisy strain gauge (1e-5, 100 times the default) drowns the strain's low band, where the
    root barely bends: those lines fall below the coherence bound, are named per octave and are
    left out; the encoder's are all kept."""
    from flexarm.ident.identify import config_of
    from flexarm.sil import lockstep
    from flexarm.sil.arm import SilArm

    noisy = config_of(default_cfg, {"sensors.strain_noise": 1e-5})
    sched = excitation.schedule(default_cfg)
    run = lockstep.run(default_tables, default_cfg, "ident", sched.excite_steps, plant=SilArm(noisy))
    run.write(tmp_path / "noisy")
    code, text, err = _run_cli([tmp_path / "noisy" / "signals.csv", "--out", tmp_path / "id.toml"], capsys)
    assert code == 0, err
    bands = [line for line in text.splitlines() if line.startswith("low coherence: strain")]
    assert bands and not [line for line in text.splitlines() if line.startswith("low coherence: encoder")]
    import json

    rep = json.loads((tmp_path / "id.json").read_text())
    left = sum(b["excluded"] for b in rep["bands"] if b["channel"] == "strain")
    assert 0 < left < rep["lines"]
    assert all(b["excluded"] == 0 for b in rep["bands"] if b["channel"] == "encoder")
    assert "friction: the log ends before the ramp" in text  # the run stopped at the multisine's end


# --- bad logs ---------------------------------------------------------------------------------


def _bad(tmp_path, capsys, log_path, phrase, *extra, before_work=False):
    out = tmp_path / "out" / "id.toml"
    code, _, err = _run_cli([log_path, "--out", out, *extra], capsys)
    lines = err.strip().splitlines()
    assert code == 2, err
    # the progress line, then the one error (refused before the log is read: the error alone)
    assert len(lines) == (1 if before_work else 2) and phrase in lines[-1], lines
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_a_log_without_an_ident_segment_is_refused(tmp_path, capsys, lockstep_lib, default_cfg, default_tables):
    from flexarm.sil import lockstep

    run = lockstep.run(default_tables, default_cfg, "ff", 200)
    run.write(tmp_path / "ff")
    _bad(tmp_path, capsys, tmp_path / "ff" / "frames.log", "no IDENT segment")
    _bad(tmp_path, capsys, tmp_path / "ff" / "signals.csv", "no IDENT segment")


def test_a_log_too_short_for_the_lowest_band_is_refused(tmp_path, capsys, ident_run_design):
    _, folder = ident_run_design
    lines = (folder / "frames.log").read_text().splitlines()
    cut = tmp_path / "cut.log"
    cut.write_text("\n".join(lines[: len(lines) // 3]) + "\n")  # about 23 s: 1.3 measured periods
    _bad(tmp_path, capsys, cut, "too short for the lowest band")


def test_clipped_voltage_is_refused(tmp_path, capsys, ident_run_design, default_cfg):
    _, folder = ident_run_design
    rows = (folder / "signals.csv").read_text().splitlines()
    head = rows[0].split(",")
    i = [h.split(" [")[0] for h in head].index("volts")
    for k in (20001, 20002):  # two steps of the measured periods at the supply
        cells = rows[k].split(",")
        cells[i] = f"{default_cfg.motor.supply_voltage:g}"
        rows[k] = ",".join(cells)
    clipped = tmp_path / "clipped.csv"
    clipped.write_text("\n".join(rows) + "\n")
    _bad(tmp_path, capsys, clipped, "clipped voltage: 2 steps")


@pytest.mark.parametrize("frame, phrase", [("120", "COMMAND frames missing"), ("110", "SENSORS frames missing")])
def test_dropped_frames_are_refused(tmp_path, capsys, ident_run_design, frame, phrase):
    _, folder = ident_run_design
    lines = (folder / "frames.log").read_text().splitlines()
    hits = [k for k, line in enumerate(lines) if line.split()[2].startswith(frame + "#")]
    drop = set(hits[len(hits) // 2 : len(hits) // 2 + 3])
    holes = tmp_path / "holes.log"
    holes.write_text("\n".join(line for k, line in enumerate(lines) if k not in drop) + "\n")
    _bad(tmp_path, capsys, holes, "dropped frames")
    _bad(tmp_path, capsys, holes, phrase)


def test_dropped_rows_of_signals_are_refused(tmp_path, capsys, ident_run_design):
    _, folder = ident_run_design
    rows = (folder / "signals.csv").read_text().splitlines()
    holes = tmp_path / "holes.csv"
    holes.write_text("\n".join(rows[:30000] + rows[30002:]) + "\n")
    _bad(tmp_path, capsys, holes, "dropped frames")


def test_another_configs_log_and_other_junk_are_refused(tmp_path, capsys, ident_run_design, default_cfg):
    _, folder = ident_run_design
    data = tomllib.loads(default_cfg.path.read_text())
    data["payload"]["mass"] = 0.06
    other = tmp_path / "other.toml"
    other.write_text(default_cfg.path.read_text().replace("mass = 0.05", "mass = 0.06", 1))
    _bad(tmp_path, capsys, folder / "frames.log", "tables are of another config", "--config", other)
    junk = tmp_path / "junk.log"
    junk.write_text("hello\n")
    _bad(tmp_path, capsys, junk, "not a candump frame line")
    _bad(tmp_path, capsys, tmp_path / "missing.log", "no such file", before_work=True)


def test_bad_arguments_exit_2_before_any_work(tmp_path, capsys, ident_run_design):
    _, folder = ident_run_design
    code, _, err = _run_cli([folder / "frames.log", "--out", tmp_path / "id.txt"], capsys)
    assert code == 2 and "is a .toml file" in err
    with pytest.raises(SystemExit) as exc:
        cli.main(["identify", str(folder / "frames.log"), "--min-coherence", "1.5"])
    assert exc.value.code == 2


# --- the config writer --------------------------------------------------------------------


def test_a_field_the_design_left_at_its_default_is_added_to_its_section(default_cfg):
    text = default_cfg.path.read_text()
    cut = "\n".join(line for line in text.splitlines() if not line.startswith("pd_damping_ratio"))
    assert "pd_damping_ratio" not in cut
    out = output.identified_text(cut, {"loop.pd_damping_ratio": (0.7, 0.01, 0.8)}, ["test"])
    assert tomllib.loads(out)["loop"]["pd_damping_ratio"] == 0.7
    assert out.startswith("# test\n") and "# identified: +/- 0.01 (1 sigma); default 0.8" in out
    # a section the design left out altogether comes back at the end, with the field
    lines, skip = [], False
    for line in text.splitlines():
        if line.startswith("["):
            skip = line.startswith("[ident]")
        if not skip:
            lines.append(line)
    out = output.identified_text("\n".join(lines), {"ident.amplitude": (1.2, 0.1, 1.5)}, [])
    assert tomllib.loads(out)["ident"] == {"amplitude": 1.2}
    with pytest.raises(config.ConfigError):  # never a config the schema refuses
        output.identified_text(text, {"payload.mass": (-1.0, 0.1, 0.05)}, [])
