"""flexarm.sil.run: the firmware's state, fault and mode codes come from the DBC's value tables."""

import pytest

from flexarm import protocol
from flexarm.sil import checks, run


def test_names_are_the_dbc_value_tables():
    assert run.STATE_NAMES == protocol.choices("STATUS", "state")
    assert run.STATE_NAMES[run.RUNNING] == "RUNNING" and run.STATE_NAMES[run.FAULT] == "FAULT"
    assert run.STATE_NAMES[run.IDLE] == "IDLE" and run.STATE_NAMES[run.ARMED] == "ARMED"
    assert {v for v in run.FAULT_NAMES.values() if v} == set(protocol.choices("STATUS", "fault").values()) - {"NONE"}
    control = protocol.choices("CONTROL", "control_mode")
    assert {control[code] for code in run.MODE_IDS.values()} == set(run.MODE_NAMES.values())
    # the firmware reports the mode it runs in with the same codes
    status = protocol.choices("STATUS", "mode")
    assert all(status[code] == control[code] for code in run.MODE_IDS.values())
    assert checks.DIVERGENCE in run.FAULT_NAMES.values() and checks.SENSOR_TIMEOUT in run.FAULT_NAMES.values()


def test_a_name_the_dbc_lacks_fails_loudly():
    with pytest.raises(KeyError, match="STATUS.fault has no value 'WATCHDOG_BITE'"):
        run.fault_name("WATCHDOG_BITE")
    with pytest.raises(KeyError, match="CONTROL.control_mode"):
        protocol.code("CONTROL", "control_mode", "TURBO")


def test_every_kind_of_scenario_has_its_checks():
    from flexarm import config
    from flexarm.paths import DEFAULT_CONFIG
    from flexarm.sil import harness
    kinds = {sc.expect for sc in harness.scenarios(config.load(DEFAULT_CONFIG)).values()}
    assert kinds <= set(checks.EXPECT)
