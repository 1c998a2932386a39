"""flexarm.cli: every name in COMMANDS is a subcommand; a name without its module fails loudly."""

import pytest

from flexarm import cli


def test_every_command_module_is_a_subcommand():
    sub = next(a for a in cli.build_parser()._actions if a.dest == "command")
    assert list(sub.choices) == [name.rstrip("_").replace("_", "-") for name in cli.COMMANDS]


def test_a_typo_in_commands_fails_at_start_up(monkeypatch):
    monkeypatch.setattr(cli, "COMMANDS", (*cli.COMMANDS, "simualte"))
    with pytest.raises(ModuleNotFoundError, match="flexarm.commands.simualte"):
        cli.build_parser()
