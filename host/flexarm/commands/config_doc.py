"""`flexarm config-doc [--out FILE]`: the config field reference as a Markdown page.

The page is docs/config.md of the repository (`make docs` writes it; a test regenerates it and
requires equality). Without --out it goes to stdout.
"""

from __future__ import annotations

import sys

from .. import config
from ..outputs import write_atomic

HEAD = """\
# Config reference

Generated from the config schemas by `flexarm config-doc --out docs/config.md` (`make docs`);
do not edit it by hand. A test regenerates it and fails when it differs.

Configs are TOML, SI units. The first key, `kind`, picks the schema below. Every command
validates its config first: a bad one stops it with one line that names the field and the
problem, exit code 2, and nothing written. `flexarm check CONFIG` only validates and prints the
kind and the config hash (the SHA-256 of the canonical content, which the tables carry).

"""


def page() -> str:
    """The whole Markdown page: a short head, then the field tables of every kind."""
    return HEAD + config.markdown_reference()


def add_parser(sub):
    p = sub.add_parser("config-doc", help="print the config field reference as Markdown")
    p.add_argument("--out", metavar="FILE", help="write the page to FILE (atomically) instead of stdout")
    p.set_defaults(run=run)
    return p


def run(args) -> int:
    text = page()
    if args.out:
        write_atomic(args.out, text)
        print(f"config-doc: wrote {args.out}")
    else:
        sys.stdout.write(text)
    return 0
