"""Test helper (not a test module): the default config with a few fields changed."""

import tomllib
from pathlib import Path

from flexarm import config

DEFAULT = Path(__file__).resolve().parents[2] / "host" / "configs" / "default.toml"


def variant(**changes):
    """Default config with 'section__field=value' changes, validated."""
    data = tomllib.loads(DEFAULT.read_text())
    for key, value in changes.items():
        section, name = key.split("__")
        data[section][name] = value
    return config.validate(data)
