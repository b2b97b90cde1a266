"""The command line: help, registered subcommands, exit codes."""

from pipeline.cli import COMMANDS, build_parser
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
