"""`fisheye run`: load -> detect -> match -> adjust -> report into one output folder.

The folder holds observations.csv, results.json, report.html, config.effective.yaml, run.log
and, with report.compare, comparison.csv / comparison.md. Without input.reference the block
is bootstrapped from its coded targets (pipeline.adjust.unsurveyed) and points.csv holds the
coordinates it determined. The calibration outputs are one unit (pipeline.workflow.outputs):
an earlier run's are removed first, and a run that fails removes what it wrote, so no folder
shows an old calibration beside a new failure. One config's failure, whatever its kind, is
its summary line: the batch goes on.
"""

import dataclasses
import logging
import time
from pathlib import Path

from pipeline import config, io
from pipeline import results as results_file
from pipeline.errors import InputError, PipelineError
from pipeline.limits import check_adjustment
from pipeline.report.html import write_report
from pipeline.workflow import charuco_run, stages
from pipeline.workflow.compare import without_outliers
from pipeline.workflow.compare_output import write_comparison
from pipeline.workflow.outputs import remove_outputs
from pipeline.workflow.quality_maps import report_diff_maps, run_uncertainty

log = logging.getLogger("pipeline")


@dataclasses.dataclass
class RunSummary:
    config: str
    status: str = "failed"          # ok | failed | not converged
    message: str = ""
    out_dir: str = ""
    images: int = 0
    observations: int = 0
    sigma0_px: float | None = None
    report: str = ""
    seconds: float = 0.0
    exit_code: int = 0
    image_failures: list = dataclasses.field(default_factory=list)


def adjust_results(observations, reference, camera_cfg, settings):
    """The adjustment's Results (the engine's result object stays inside)."""
    from pipeline.adjust import adjust

    return adjust(observations, reference, camera_cfg, settings).results()


def adjust_run(observations, reference, cfg):
    """(Results, the observations adjusted: eccentricity-corrected where it was)."""
    from pipeline.adjust.eccentricity import adjust_block, with_eccentricity

    result, correction, adjusted = adjust_block(observations, reference, cfg.camera,
                                                cfg.adjustment, cfg.targets)
    return with_eccentricity(result, correction), adjusted


class _LogToFile:
    """Attach a run.log handler to the package logger for the duration of one run."""

    def __init__(self, path):
        self.handler = logging.FileHandler(path, mode="w", encoding="utf-8")
        self.handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: "
                                                    "%(message)s"))

    def __enter__(self):
        log.propagate = False  # the run's messages go to run.log; the CLI prints its summary
        log.addHandler(self.handler)
        log.setLevel(logging.INFO)
        return self

    def __exit__(self, *exc):
        log.removeHandler(self.handler)
        log.propagate = True
        self.handler.close()


def output_dir(cfg, out):
    return Path(out) if out else Path(cfg.output.dir)


def make_output_dir(out_dir):
    """The output folder, created; one that is an existing file is bad input."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"output.dir {out_dir} is an existing file, not a folder; give a "
                         "folder path (or --out DIR)")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"output.dir {out_dir}: cannot create it ({exc.strerror or exc})") \
            from exc
    return out_dir


def _os_error(exc):
    """An OSError met while running (a read-only or full disk, a vanished folder) as bad input
    with the file it concerns."""
    where = f"{exc.filename}: " if exc.filename else ""
    return InputError(f"{where}{exc.strerror or exc}")


def run_config(path, out=None, force=False, compare=None):
    """Run one config; never raises for bad input, failed adjustments or a bug: see the
    summary (a bug is exit 1 with its one line, the traceback in run.log)."""
    summary = RunSummary(config=str(path))
    start = time.perf_counter()
    try:
        cfg = config.load(path)
        out_dir = make_output_dir(output_dir(cfg, out))
        summary.out_dir = str(out_dir)
        with _LogToFile(out_dir / "run.log"):
            try:
                _run(cfg, out_dir, force, summary,
                     cfg.report.compare if compare is None else compare)
            except BaseException as exc:
                remove_outputs(out_dir, keep=_inputs(cfg))  # none of this run's outputs survive
                if isinstance(exc, OSError):
                    raise _os_error(exc) from exc
                if isinstance(exc, PipelineError):
                    log.error("%s", exc)  # into run.log; the caller prints the reason
                elif isinstance(exc, Exception):
                    log.exception("internal error")
                raise
    except PipelineError as exc:
        _failed(summary, path, str(exc), exc.exit_code)
    except OSError as exc:  # run.log itself cannot be written
        _failed(summary, path, str(_os_error(exc)), 2)
    except Exception as exc:  # noqa: BLE001 - one config's bug must not stop the batch
        first = (str(exc).splitlines() or [""])[0][:200]
        _failed(summary, path, f"internal error ({type(exc).__name__}: {first}); see run.log "
                "and report it", 1, status="failed")
    summary.seconds = time.perf_counter() - start
    return summary


def _inputs(cfg):
    """The files this config reads (an earlier run's outputs may be among them)."""
    return [getattr(cfg.input, f.name) for f in dataclasses.fields(cfg.input)]


def _failed(summary, path, text, code, status=None):
    summary.message = text if text.startswith(str(path)) else f"{path}: {text}"
    summary.exit_code = code
    summary.status = status or ("not converged" if code == 1 else "failed")


def _charuco_refound(cfg, obs, results, out_dir):
    """The board's corners re-found through the calibrated camera (observations.csv)."""
    from pipeline.workflow.measure import list_images

    again = charuco_run.remeasure(cfg, list_images(cfg.input.images), obs, results)
    log.info("charuco: %d corners after re-finding through the calibrated camera (%d before)",
             len(again), len(obs))
    io.write_observations(out_dir / "observations.csv", again, ("kind",))
    return again


def _charuco_again(cfg, obs, results, reference, out_dir):
    """Corners re-found through the calibrated camera, and the block adjusted again."""
    again = _charuco_refound(cfg, obs, results, out_dir)
    results, adjusted = adjust_run(again, reference, cfg)
    return again, results, adjusted


def _charuco_on_boards(cfg, outcome, boards, out_dir):
    """_charuco_again for a ChArUco board in the board machinery (charuco_run.flexed)."""
    again = _charuco_refound(cfg, outcome.observations, outcome.results, out_dir)
    return stages.adjust_on_boards(again, boards, cfg, out_dir)


def _run(cfg, out_dir, force, summary, compare):
    # The earlier run's outputs, as one unit, its observations too; none that this run reads.
    remove_outputs(out_dir, also=("observations.csv",), keep=_inputs(cfg))
    config.dump(cfg, out_dir / "config.effective.yaml")
    reference = stages.read_reference(cfg, required=False)
    if cfg.targets.charuco is not None:  # the board's layout is the reference
        cfg, reference = charuco_run.board_setup(cfg, reference)
    boards = stages.read_boards(cfg, reference)  # bad boards.csv fails before detection
    if charuco_run.flexed(cfg, reference):  # the board in the board machinery: it can flex
        boards = charuco_run.board_layout(cfg, boards)
    if boards is None:
        stages.read_distances(cfg, reference)  # bad distances.csv fails before detection
    measured = stages.measure(cfg, out_dir, force, reference)
    summary.image_failures = [row for row in measured.summary if row.get("status") != "ok"]
    for row in summary.image_failures:
        log.warning("image %s: %s (%s)", row.get("image"), row.get("status"), row.get("message"))
    obs = measured.observations
    summary.images, summary.observations = len(obs.image_names()), len(obs)
    log.info("%d observations in %d images%s", len(obs), summary.images,
             " (detection cached)" if measured.cached else "")
    check_adjustment(len(obs), cfg.memory_gb)
    if boards is not None:  # boards: rigid layouts of unknown pose; writes points.csv
        outcome = stages.adjust_on_boards(obs, boards, cfg, out_dir, measured.unidentified)
        if cfg.targets.charuco is not None and cfg.targets.charuco.refind and cfg.input.images:
            outcome = _charuco_on_boards(cfg, outcome, boards, out_dir)
        results, reference = outcome.results, outcome.points
        obs, adjusted_obs = outcome.observations, outcome.adjusted
        summary.observations = len(obs)
    elif reference is None:  # no survey: bootstrap, free network, scale; writes points.csv
        outcome = stages.adjust_unsurveyed(obs, cfg, out_dir, measured.unidentified)
        results, reference = outcome.results, outcome.points
        obs, adjusted_obs = outcome.observations, outcome.adjusted
        summary.observations = len(obs)
    else:
        results, adjusted_obs = adjust_run(obs, reference, cfg)
        if cfg.targets.charuco is not None and cfg.targets.charuco.refind and cfg.input.images:
            obs, results, adjusted_obs = _charuco_again(cfg, obs, results, reference, out_dir)
            summary.observations = len(obs)
    results_file.write(out_dir / "results.json", results)
    summary.sigma0_px = results.sigma0_px
    log.info("adjustment: sigma0 %.4f px, %s", results.sigma0_px,
             "converged" if results.converged else "NOT converged")
    if results.eccentricity:
        ecc = results.eccentricity
        log.info("eccentricity: %d corrections, RMS %.4f px, max %.4f px, %d more adjustments",
                 ecc["n"], ecc["rms_px"], ecc["max_px"], ecc["rounds"])
    comparison_rows = comparison_results = None
    diff_maps = []
    if compare:
        outcome = write_comparison(cfg, without_outliers(adjusted_obs, results), reference,
                                   out_dir, adjust_results)
        comparison_rows = outcome.rows
        comparison_results = {m: r for (a, m, p), r in outcome.results.items()
                              if a == "bundle" and p == "+A"}
        diff_maps = report_diff_maps(outcome)
    report = write_report(out_dir / "report.html", results, adjusted_obs,
                          comparison_rows=comparison_rows, comparison_results=comparison_results,
                          overlays=measured.overlays if cfg.report.overlays else (),
                          truth=io.read_json(cfg.input.truth) if cfg.input.truth else None,
                          title=f"Fisheye calibration: {Path(summary.config).name}",
                          uncertainty=run_uncertainty(results), diff_maps=diff_maps)
    summary.report = str(report)
    summary.status = "ok" if results.converged else "not converged"
