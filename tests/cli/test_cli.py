"""The command line: help, registered subcommands, exit codes."""

import subprocess
import sys

from pipeline.cli import COMMANDS, build_parser, chosen_command
from tests.cli.runner import fisheye as run


def test_help_lists_every_spec_subcommand():
    proc = run("--help")
    assert proc.returncode == 0
    for name in ("run", "detect", "adjust", "compare", "synth", "rectify", "export", "targets",
                 "uncertainty", "diff"):
        assert name in proc.stdout
    assert set(COMMANDS) == {"run", "detect", "adjust", "compare", "synth", "rectify", "export",
                             "targets", "uncertainty", "diff"}


def test_parser_accepts_the_spec_forms():
    parser = build_parser()
    args = parser.parse_args(["run", "a.yaml", "b.yaml", "--out", "d"])
    assert args.configs == ["a.yaml", "b.yaml"]
    args = parser.parse_args(["export", "r.json", "--to", "opencv-fisheye", "--out", "k.yaml"])
    assert (args.format, args.out) == ("opencv-fisheye", "k.yaml")
    assert parser.parse_args(["adjust", "c.yaml", "--debug"]).debug


def test_unknown_subcommand_exits_2():
    assert run("calibrate").returncode == 2


def test_output_path_that_is_a_file_is_one_line_exit_2(tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("x", encoding="utf-8")
    config = tmp_path / "c.yaml"
    config.write_text("targets: {}\n", encoding="utf-8")
    proc = run("targets", str(config), "--out", str(blocker / "sheets"))
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


def _full_parser_help(args, capsys):
    try:
        build_parser().parse_args(args)
    except SystemExit:
        pass
    return capsys.readouterr().out


def test_each_command_help_is_the_full_parsers(capsys):
    # main() builds the arguments of the named command only; what a user sees is the same.
    for args in [["--help"]] + [[name, "--help"] for name in COMMANDS]:
        proc = run(*args)
        assert proc.returncode == 0, proc.stderr
        assert proc.stdout == _full_parser_help(args, capsys), args


def test_a_command_imports_its_own_module_only():
    code = ("import sys; from pipeline.cli import main; main(['--debug', 'adjust', 'none.yaml']);"
            "print(sorted(m for m in sys.modules if m.startswith('pipeline.commands.')))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.stdout.strip() == "['pipeline.commands.adjust']", proc.stderr


def test_chosen_command_skips_the_top_level_options():
    assert chosen_command(["--debug", "adjust", "c.yaml"]) == "adjust"
    assert chosen_command(["--help"]) is None
    assert chosen_command(["calibrate", "c.yaml"]) is None


def test_only_the_program_freezes_the_collector_for_its_exit():
    # main() as the program freezes the objects alive at its end (the exit's collections
    # skip them); called with arguments, in a caller that goes on, it leaves them alone.
    code = ("import gc, sys; from pipeline.cli import main; main(['adjust', 'none.yaml']);"
            "print(gc.get_freeze_count()); sys.argv = ['fisheye', 'adjust', 'none.yaml'];"
            "main(); print(gc.get_freeze_count() > 0)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.stdout.split() == ["0", "True"], proc.stderr
