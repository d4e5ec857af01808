"""The ``rrins-mj`` command line: one module per command, each with ``register(sub)``.

Every command has ``--help``. Exit status: 0 success; 1 the run completed but a result is not
to be trusted (the output says which and why), or an internal error; 2 a user error, one line
``rrins-mj: error: ...`` naming what is wrong and what is allowed, never a traceback; 130
interrupted (143 terminated: SIGTERM unwinds like Ctrl-C, so that work in progress is kept
and locks are released). ``RRINS_MJ_DEBUG=1`` shows the traceback of an internal error.
Warnings print as one line ``rrins-mj: warning: ...`` on stderr.

To add a command: write ``rrins_mj/cli/<name>.py`` with ``register(sub)`` (which adds the
sub-parser and sets ``func``), and add its name to :data:`COMMANDS`.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Sequence

from rrins_mj.cli.common import (
    Terminated,
    earth_from_args,
    fail,
    memory_hint,
    one_line,
    one_line_warnings,
    sigterm_unwinds,
)
from rrins_mj.cli.formatting import ArgumentParser, HelpFormatter
from rrins_mj.core.exceptions import (
    ConfigurationError,
    RrinsError,
    SettlingError,
    UnobservableScheduleError,
)
from rrins_mj.io.resources import package_version

#: The commands, in the order ``--help`` lists them (module names under rrins_mj.cli).
COMMANDS = ("reproduce", "simulate", "render", "estimate", "align", "calibrate", "detect",
            "fdi_study",
            "examples", "montecarlo", "study", "regress", "optimize", "navigate", "docs")


def build_parser() -> ArgumentParser:
    """The argument parser of every command."""
    p = ArgumentParser(
        prog="rrins-mj", formatter_class=HelpFormatter,
        description="Redundant rotating INS on a MuJoCo gimbal: simulate the sensors through a "
                    "schedule of stops, estimate the zero biases, align.",
        epilog="Scenario files are TOML; `rrins-mj docs scenario` prints every table and key "
               "(`rrins-mj examples --copy DIR`: example files, every key commented). The "
               "method the messages cite as docs/method.md §N ships with the package: "
               "`rrins-mj docs` prints where it is, `rrins-mj docs method 11.3` prints its "
               "§11.3.")
    p.add_argument("--version", action="version", version=f"rrins-mj {package_version()}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f".{name}", __name__).register(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (see the module docstring)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    with one_line_warnings(), sigterm_unwinds():
        return _run(args)


def _run(args) -> int:
    """``args.func(args)`` with the exit policy of the module docstring."""
    try:
        if hasattr(args, "earth"):   # the site options are checked before any file is read
            earth_from_args(args)
        return int(args.func(args) or 0)
    # a user error; settling: the scenario's limits; an unobservable schedule: the user's stops
    except (ConfigurationError, SettlingError, UnobservableScheduleError) as exc:
        fail(one_line(exc), 2)
    except RrinsError as exc:
        fail(one_line(exc), 1)
    except Terminated:
        fail("terminated", 143)
    except KeyboardInterrupt:
        fail("interrupted", 130)
    except BrokenPipeError:          # `rrins-mj ... | head`: the reader went away
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except OSError:
            pass
        return 0
    except MemoryError:
        fail(f"not enough memory for this run: {memory_hint(args)}", 2)
    except OSError as exc:           # the file system said no (permissions, full disk, ...)
        where = f": {exc.filename}" if getattr(exc, "filename", None) else ""
        fail(f"{exc.strerror or exc}{where}", 2)
    except Exception as exc:         # noqa: BLE001 - a bug: say so in one line
        if os.environ.get("RRINS_MJ_DEBUG"):
            raise
        fail(f"internal error ({type(exc).__name__}: {one_line(exc)}); this is a bug in "
             "rrins-mj: rerun with RRINS_MJ_DEBUG=1 for the traceback and report it", 1)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
