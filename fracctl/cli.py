"""The ``fracctl`` command line: ``main(argv) -> int``.

Each sub-command lives in its own module under :mod:`fracctl.commands` and provides

* ``HELP``: one line for ``fracctl --help``;
* ``add_arguments(parser)``: its options;
* ``run(args) -> int``: the work, returning the exit code.

Exit codes: 0 success, 1 a negative answer (not stable, nothing feasible), 2 bad input or
configuration, 3 a run that failed (diverged, worker lost beyond retries), 130 interrupted
(Ctrl-C), 143 terminated (SIGTERM).
A :class:`~fracctl.errors.FracctlError` is printed as one line on stderr, never a traceback.
A warning is one line too (``fracctl CMD: warning: ...``); numpy's floating-point
RuntimeWarnings are not shown (what they signal reaches the user as a failed or rejected
candidate, a diverged run, with its reason).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from collections.abc import Sequence

from . import __version__
from ._support import interrupt
from .errors import FracctlError

#: Sub-commands in the order ``--help`` lists them (module names in fracctl.commands).
COMMANDS: tuple[str, ...] = ("stability", "simulate", "tune", "check", "robust", "identify",
                              "export")

EPILOG = """examples:
  fracctl stability "70s^1.8+1400s+2000"
  fracctl stability "90s^1.6+1000s+2000" --json
"""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line and exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """Return the top-level parser with every sub-command registered.

    With ``only`` (the command of this call, or "" for none) the other sub-commands are listed
    without their options, so that one command does not import what another needs to describe
    its options (``fracctl simulate`` would load the tuner for ``tune --budget``'s default)."""
    parser = _Parser(
        prog="fracctl",
        description="Design robust fractional-order controllers.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"fracctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        module = importlib.import_module(f"fracctl.commands.{name}")
        p = sub.add_parser(
            name,
            help=module.HELP,
            description=getattr(module, "DESCRIPTION", module.HELP),
            epilog=getattr(module, "EPILOG", None),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        if only is None or name == only:
            module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code (see the module docstring)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    first = next((a for a in argv if not a.startswith("-")), None)
    # no command (``fracctl --help``, a typo): list the commands, register no options
    parser = build_parser(first if first in COMMANDS else "")
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        with interrupt.handling(), warnings.catch_warnings():  # Ctrl-C: exit 130 always
            _one_line_warnings(args.command)
            code = int(args._run(args))
        sys.stdout.flush()
        return code
    except FracctlError as err:
        return _fail(args, str(err), err.exit_code)
    except KeyboardInterrupt as stop:
        hint = getattr(args, "_resume_hint", None)
        what, code = getattr(stop, "what", "interrupted"), getattr(stop, "exit_code", 130)
        return _fail(args, what + (f"; continue with: {hint}" if hint else ""), code)
    except BrokenPipeError:
        # the reader went away (e.g. `fracctl stability ... | head`): not an error of ours
        _silence_stdout()
        return 0
    except OSError as err:  # e.g. stdout on a full disk or /dev/full
        _silence_stdout()
        where = f" {err.filename}" if err.filename else " (output)"
        return _fail(args, f"cannot write{where}: {err.strerror or err}", 2)
    except MemoryError:
        return _fail(args, "out of memory; reduce the size of the job (see fracctl.limits)", 3)


def _one_line_warnings(command: str) -> None:
    """Warnings as ``fracctl CMD: warning: message`` (one line); numpy's RuntimeWarnings off."""
    warnings.simplefilter("ignore", RuntimeWarning)

    def show(message, category, filename, lineno, file=None, line=None):  # noqa: ARG001
        text = " ".join(str(message).split())
        try:
            print(f"fracctl {command}: warning: {text}", file=file or sys.stderr)
        except OSError:
            pass

    warnings.showwarning = show


def _fail(args: argparse.Namespace, message: str, code: int) -> int:
    """Print ``fracctl CMD: error: message`` as one line on stderr; return ``code``."""
    text = " ".join(message.split())
    label = "" if code in (130, 143) else "error: "
    try:
        print(f"fracctl {args.command}: {label}{text}", file=sys.stderr)
    except OSError:
        pass
    return code


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's last flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - lives until exit
    except (OSError, ValueError):  # stdout is not a file (captured in-process)
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
