"""The `flexarm` command line. Subcommands live in `flexarm.commands`, one module each."""

from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__
from .config import ConfigError

# Subcommand modules (flexarm.commands.NAME), in the order `flexarm --help` lists them. A name
# without its module is an error at start-up, not a silently missing subcommand.
COMMANDS = (
    "invert",
    "correct",
    "lambda_",
    "simulate",
    "tables",
    "sil",
    "identify",
    "robust",
    "check",
    "config_doc",
)

EXIT_USAGE = 2  # bad config or arguments (argparse also uses 2)
EXIT_STUCK = 3  # a solver stopped without a solution (reported, not returned)


class UserError(Exception):
    """An error in what the user asked for: printed as one line, exit code `code`."""

    def __init__(self, message: str, code: int = EXIT_USAGE):
        super().__init__(message)
        self.code = code


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="flexarm", description=__doc__)
    parser.add_argument("--version", action="version", version=f"flexarm {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMANDS:
        importlib.import_module(f"flexarm.commands.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for a command that re-runs itself
    try:
        return int(args.run(args) or 0)
    except ConfigError as exc:
        print(f"flexarm: config error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except UserError as exc:
        print(f"flexarm: {exc}", file=sys.stderr)
        return exc.code
    except KeyboardInterrupt:
        print("flexarm: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    # `python -m flexarm.cli` runs this file as __main__: dispatch through the imported module so
    # that its UserError is the one the subcommands raise.
    from flexarm.cli import main as _main

    sys.exit(_main())
