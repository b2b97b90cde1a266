"""The `fisheye` command line (docs/conventions.md, README).

The parser lives here, each subcommand in pipeline.commands (its arguments and main), each
stage's work in its package, imported only when that subcommand runs. Errors become one line
on stderr and the exit status (2 bad input, 1 no convergence); `--debug` shows the traceback.
"""

import argparse
import gc
import importlib
import signal
import sys
import threading
import traceback

from pipeline import __version__
from pipeline.errors import PipelineError

# name: help; the command is pipeline.commands.<name> (add_arguments, main).
COMMANDS = {
    "run": "the whole pipeline: detect, match, adjust, report",
    "detect": "detection and identification only -> observations.csv",
    "adjust": "adjustment from input.observations -> results.json, points.csv",
    "compare": "every model x parameter set (paper Tables 1, 3, 4)",
    "synth": "render a synthetic calibration block with its truth",
    "rectify": "perspective / panoramic views",
    "export": "opencv-fisheye, opencv, colmap, json, ds, eucm (Kalibr camchain)",
    "targets": "printable target sheets (PDF, PNG)",
    "uncertainty": "projection uncertainty map",
    "diff": "difference of two calibrations",
}


def _command(name):
    """The command module; each imports its stage only when it runs."""
    return importlib.import_module(f"pipeline.commands.{name}")


def chosen_command(argv):
    """The subcommand that argv names (its first word that is not an option: the top-level
    options take no value), or None."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in COMMANDS else None


def build_parser(commands=None):
    """The parser with the arguments of every subcommand, or of those named in `commands`
    only (the others are listed with their help): a run imports one command module, not all
    ten (~0.2 s of imports)."""
    parser = argparse.ArgumentParser(
        prog="fisheye",
        description="Self-calibrating fisheye camera calibration (Schneider et al. 2009).")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, help_text in COMMANDS.items():
        command = sub.add_parser(name, help=help_text, description=help_text)
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="show tracebacks on errors")
        if commands is None or name in commands:
            _command(name).add_arguments(command)
    return parser


def _fail(args, message, code):
    if getattr(args, "debug", False):
        traceback.print_exc()
    first = (message.splitlines() or [""])[0]
    print(f"fisheye {args.command}: error: {first}", file=sys.stderr)
    return code


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that the same cleanup runs (workers stopped, temporary
    files removed, partial outputs not left behind)."""


def _raise_terminated(signum, frame):
    raise Terminated(signum)


def main(argv=None):
    """Run the command of argv (default: the program's arguments) -> exit status."""
    program = argv is None  # the console script or python -m pipeline: the process ends next
    argv = sys.argv[1:] if program else list(argv)
    # Only the named command's arguments: `fisheye --help` lists the commands from COMMANDS,
    # `fisheye adjust ...` imports pipeline.commands.adjust alone.
    name = chosen_command(argv)
    args = build_parser([name] if name else []).parse_args(argv)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        return _run(args)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
        if program:
            # The exit's garbage collections traverse every object still alive (0.08 s after
            # adjusting 25,000 points); frozen ones are skipped. Everything is written and
            # closed by now, and atexit handlers still run.
            gc.freeze()


def _run(args):
    try:
        return int(_command(args.command).main(args) or 0)
    except PipelineError as exc:
        return _fail(args, str(exc), exc.exit_code)
    except OSError as exc:  # an output folder that is a file, a read-only disk, ...
        where = f"{exc.filename}: " if exc.filename else ""
        return _fail(args, f"{where}{exc.strerror or exc}", 2)
    except Exception as exc:  # noqa: BLE001 - a bug still gets one line, not a traceback
        first = (str(exc).splitlines() or [""])[0][:200]
        return _fail(args, f"internal error ({type(exc).__name__}: {first}); rerun with "
                     "--debug and report it", 1)
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, Terminated)
        print(f"fisheye {args.command}: {'terminated' if terminated else 'interrupted'}",
              file=sys.stderr)
        return 128 + (signal.SIGTERM if terminated else signal.SIGINT)


if __name__ == "__main__":
    sys.exit(main())
