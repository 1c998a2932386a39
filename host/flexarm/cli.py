"""The `flexarm` command line. Subcommands live in `flexarm.commands`, one module each.

Error contract: every command either succeeds or prints one line on stderr and exits with a
non-zero status, never a traceback: 2 for a bad config or bad arguments (the line names the
field or option), 3 when a solver stopped without a solution, 130 on Ctrl-C and 143 on SIGTERM
(the staging folder of the output is removed in both cases, nothing is half written), 1 for an
internal error (a bug: the line names the exception; FLEXARM_TRACEBACK=1 shows the traceback).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
import os
import signal
import sys
import traceback

from . import __version__
from .config import ConfigError
from .outputs import OutputError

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

EXIT_INTERNAL = 1  # a bug: one line naming the exception (FLEXARM_TRACEBACK=1 for the rest)
EXIT_USAGE = 2  # bad config or arguments (argparse also uses 2)
EXIT_STUCK = 3  # a solver stopped without a solution (reported, not returned)
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 128 + signal.SIGTERM
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE


class UserError(Exception):
    """An error in what the user asked for: printed as one line, exit code `code`."""

    def __init__(self, message: str, code: int = EXIT_USAGE):
        super().__init__(message)
        self.code = code


class Terminated(BaseException):
    """SIGTERM, raised in the main thread like KeyboardInterrupt so that every `finally` (the
    staging folders of flexarm.outputs) runs before the process ends."""


def build_parser() -> argparse.ArgumentParser:
    """The parser of COMMANDS (built once per process and list of commands: parse_args does not
    change it, and the property tests call main() thousands of times)."""
    return _parser_of(COMMANDS)


@functools.cache
def _parser_of(commands: tuple[str, ...]) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="flexarm",
        description=__doc__.split("\n\n")[0],
        epilog="exit status: 0 done, 2 bad config or arguments (one line "
        "naming the field), 3 a solver stopped without a solution, "
        "130/143 interrupted or terminated",
    )
    parser.add_argument("--version", action="version", version=f"flexarm {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in commands:
        importlib.import_module(f"flexarm.commands.{name}").add_parser(sub)
    return parser


def _one_line(text: object) -> str:
    """Messages are printed as one line whatever they hold (solver texts may span several)."""
    return " ".join(str(text).split())


@contextlib.contextmanager
def _sigterm_raises():
    """SIGTERM raises Terminated in the main thread while the command runs (the previous
    handler is restored afterwards, so in-process callers such as the tests are unaffected)."""

    def handler(signum, frame):
        raise Terminated()

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: list[str] | None = None, *, prepare_only: bool = False) -> int:
    """Run one command; returns the exit status (see the module doc).

    prepare_only: run only the command's `prepare` step, every check it makes before any
    computation (config, kind, ranges, grid sizes, --out), and return 0 when all pass. The
    property tests use it to cover thousands of configs per command in seconds."""
    args = build_parser().parse_args(argv)  # argparse: SystemExit(2) on a usage error
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for a command that re-runs itself
    with _sigterm_raises():
        try:
            if prepare_only:
                prepare = getattr(args, "prepare", None)
                if prepare is not None:
                    prepare(args)
                return 0
            return int(args.run(args) or 0)
        except ConfigError as exc:
            print(f"flexarm: config error: {_one_line(exc)}", file=sys.stderr)
            return EXIT_USAGE
        except OutputError as exc:
            print(f"flexarm: {_one_line(exc)}", file=sys.stderr)
            return EXIT_USAGE
        except UserError as exc:
            print(f"flexarm: {_one_line(exc)}", file=sys.stderr)
            return exc.code
        except KeyboardInterrupt:
            print("flexarm: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        except Terminated:
            print("flexarm: terminated", file=sys.stderr)
            return EXIT_TERMINATED
        except BrokenPipeError:  # stdout closed by the reader (`| head`): stop quietly
            with contextlib.suppress(OSError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return EXIT_BROKEN_PIPE
        except Exception as exc:  # a bug: one line here, the traceback on request
            if os.environ.get("FLEXARM_TRACEBACK"):
                traceback.print_exc()
            print(
                f"flexarm: internal error: {type(exc).__name__}: {_one_line(exc)} "
                "(please report it; FLEXARM_TRACEBACK=1 shows where)",
                file=sys.stderr,
            )
            return EXIT_INTERNAL


if __name__ == "__main__":
    # `python -m flexarm.cli` runs this file as __main__: dispatch through the imported module so
    # that its UserError is the one the subcommands raise.
    from flexarm.cli import main as _main

    sys.exit(_main())
