"""`flexarm config-doc`: print the config field reference (Markdown) or check a config."""

from __future__ import annotations

from .. import config


def add_parser(sub):
    p = sub.add_parser("config-doc", help="print the config field reference as Markdown")
    p.set_defaults(run=run)
    return p


def run(args) -> int:
    print(config.markdown_reference())
    return 0
