"""The `fisheye` command line (SPEC section 5).

The parser lives here; each subcommand's work lives in its stage, imported only when that
subcommand runs, as `module:function(args) -> int`. Errors become one line on stderr and the
SPEC exit status (2 bad input, 1 no convergence); `--debug` shows the traceback.
"""

import argparse
import importlib
import signal
import sys
import threading
import traceback

from pipeline import __version__
from pipeline.errors import NotImplementedYet, PipelineError


def _config_args(parser, many=False):
    if many:
        parser.add_argument("configs", nargs="+", metavar="CONFIG.yaml")
    else:
        parser.add_argument("config", metavar="CONFIG.yaml")
    parser.add_argument("--out", metavar="DIR", help="output folder (overrides output.dir)")


def _run_args(parser):
    _config_args(parser, many=True)
    parser.add_argument("--force", action="store_true", help="ignore cached stage outputs")


def _rectify_args(parser):
    parser.add_argument("results", metavar="RESULTS.json")
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="images or folders")
    parser.add_argument("--view", required=True,
                        choices=("perspective", "cylindrical", "equirectangular"))
    parser.add_argument("--out", metavar="DIR")
    from pipeline.use.options import add_rectify_options  # docs/using.md

    add_rectify_options(parser)


def _export_args(parser):
    parser.add_argument("results", metavar="RESULTS.json")
    parser.add_argument("--to", required=True, dest="format",
                        choices=("opencv-fisheye", "opencv", "colmap", "json"))
    parser.add_argument("--out", required=True, metavar="PATH")
    from pipeline.use.options import add_export_options

    add_export_options(parser)


def _targets_args(parser):
    _config_args(parser)
    from pipeline.use.options import add_targets_options

    add_targets_options(parser)


# name: (implementation "module:function", help, argument builder)
COMMANDS = {
    "run": ("pipeline.workflow.run_command:main",
            "the whole pipeline: detect, match, adjust, report", _run_args),
    "detect": ("pipeline.workflow.detect_command:main",
               "detection and identification only -> observations.csv", _config_args),
    "adjust": ("pipeline.adjust.command:main",
               "adjustment from input.observations -> results.json", _config_args),
    "compare": ("pipeline.workflow.compare_command:main",
                "every model x parameter set (paper Tables 1, 3, 4)", _config_args),
    "synth": ("pipeline.synth.command:main",
              "render a synthetic calibration block with its truth", _config_args),
    "rectify": ("pipeline.use.rectify_command:main",
                "perspective / panoramic views", _rectify_args),
    "export": ("pipeline.use.export_command:main",
               "opencv-fisheye, opencv, colmap, json", _export_args),
    "targets": ("pipeline.use.targets_command:main",
                "printable target sheets (PDF, PNG)", _targets_args),
}


def build_parser():
    parser = argparse.ArgumentParser(
        prog="fisheye",
        description="Self-calibrating fisheye camera calibration (Schneider et al. 2009).")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (_, help_text, add_args) in COMMANDS.items():
        command = sub.add_parser(name, help=help_text, description=help_text)
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="show tracebacks on errors")
        add_args(command)
    return parser


def _implementation(name):
    target = COMMANDS[name][0]
    module_name, func_name = target.split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            raise NotImplementedYet("not implemented yet") from exc
        raise
    return getattr(module, func_name)


# Subcommands whose CONFIG is a run config: checked before the stage runs, so a bad key is
# reported as such even by a stage that is not built yet.
RUN_CONFIG_COMMANDS = ("detect", "adjust", "compare", "targets")  # run reports per config


def _preflight(args):
    from pipeline import config

    for path in getattr(args, "configs", None) or [getattr(args, "config", None)]:
        if path is not None and args.command in RUN_CONFIG_COMMANDS:
            config.load(path)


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
    parser = build_parser()
    args = parser.parse_args(argv)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        return _run(args)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run(args):
    try:
        _preflight(args)
        return int(_implementation(args.command)(args) or 0)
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
