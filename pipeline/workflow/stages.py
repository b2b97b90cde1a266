"""The stages of a run, each reading and writing the run folder, with caching.

detect (cached under a hash of images, reference and target settings) -> observations.csv;
adjust -> results.json; report -> report.html.
"""

import csv
import dataclasses
import logging
import shutil
from pathlib import Path

from pipeline import config, io
from pipeline.errors import InputError
from pipeline.limits import check_observation_file
from pipeline.workflow.archive import ImageArchive
from pipeline.workflow.cache import StageCache, code_digest, stage_key

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class Measured:
    observations: io.Observations
    path: Path                    # observations.csv in the run folder
    overlays: tuple = ()          # detection overlay images
    summary: tuple = ()           # per-image summary rows (name, status, counts...)
    cached: bool = False
    unidentified: io.Observations | None = None   # discs without id (run without reference)


def read_reference(cfg, required=True):
    """input.reference; None when it is not set and not `required` (the block is then
    bootstrapped from its coded targets, pipeline.adjust.unsurveyed)."""
    if not cfg.input.reference:
        if not required:
            return None
        raise InputError("config input.reference is not set: give the reference.csv of the "
                         "object points")
    if cfg.adjustment.board_flex != "off":
        log.warning("adjustment.board_flex not used: with input.reference the targets are "
                    "surveyed points, not boards")
    return io.read_reference(cfg.input.reference)


def read_distances(cfg, reference):
    """input.distances (None when not set); with a reference they are not used, which says so."""
    if not cfg.input.distances:
        return None
    if reference is not None:
        log.warning("input.distances not used: input.reference gives the scale")
        return None
    return io.read_distances(cfg.input.distances)


def adjust_unsurveyed(observations, cfg, out_dir, unidentified=None):
    """The unsurveyed adjustment (its Results in .results); writes points.csv into
    out_dir and, when uncoded discs were matched, their observations into observations.csv."""
    from pipeline.adjust.unsurveyed import adjust_unsurveyed as solve

    outcome = solve(observations, cfg.camera, cfg.adjustment, read_distances(cfg, None),
                    unidentified=unidentified, match_gate=cfg.targets.match_gate,
                    targets=cfg.targets)
    if outcome.observations is not observations:
        io.write_observations(Path(out_dir) / "observations.csv", outcome.observations)
    io.write_reference(Path(out_dir) / "points.csv", outcome.points)
    log.info("no reference: bootstrapped from %s and %s, c %.3f mm; scale %s; points.csv "
             "with %d points", *outcome.bootstrap.pair, outcome.bootstrap.c_mm,
             outcome.results.survey["scale"], len(outcome.points.ids))
    return outcome


def read_boards(cfg, reference):
    """input.boards as a BoardLayout (None when not set); with a reference it is not used."""
    if not cfg.input.boards:
        return None
    if reference is not None:
        log.warning("input.boards not used: input.reference gives the target coordinates")
        return None
    from pipeline.boards.table import read_boards as read

    return read(cfg.input.boards)


def adjust_on_boards(observations, boards, cfg, out_dir, unidentified=None):
    """The adjustment on boards (its Results in .results); writes points.csv and, when
    uncoded dots were named, their observations into observations.csv."""
    from pipeline.boards.block import adjust_on_boards as solve

    if cfg.input.distances:
        log.warning("input.distances not used: the boards give the scale")
    outcome = solve(observations, boards, cfg.camera, cfg.adjustment, unidentified=unidentified,
                    match_gate=cfg.targets.match_gate, targets=cfg.targets)
    if outcome.observations is not observations:
        io.write_observations(Path(out_dir) / "observations.csv", outcome.observations)
    io.write_reference(Path(out_dir) / "points.csv", outcome.points)
    log.info("boards: %d boards in the frame of board %s; points.csv with %d points",
             len(outcome.start.poses), outcome.start.datum, len(outcome.points.ids))
    return outcome


def measure(cfg, out_dir, force=False, reference=None):
    """Observations of the run: from input.observations, else by detection (cached).
    `reference`: input.reference already read by the caller (detection identifies with it;
    without one, coded targets by their marker and the other discs kept as unidentified)."""
    out_dir = Path(out_dir)
    target = out_dir / "observations.csv"
    if cfg.input.observations and not cfg.input.images:
        check_observation_file(cfg.input.observations, cfg.memory_gb)  # before reading it
        observations = io.read_observations(cfg.input.observations)
        if Path(cfg.input.observations).resolve() != target.resolve():
            shutil.copyfile(cfg.input.observations, target)
        return Measured(observations, target)
    if not cfg.input.images:
        raise InputError("config input: set images (a folder or glob) or observations (a csv)")
    from pipeline.workflow import measure as measurement

    cache = StageCache(out_dir / ".cache")
    key = detection_key(cfg)
    folder = None if force else cache.lookup("detect", key)
    cached = folder is not None
    if not cached:
        folder = cache.resume("detect", key)
        if force:
            shutil.rmtree(folder / "images", ignore_errors=True)
        measured = measurement.detect_to_folder(cfg, folder, reference=reference,
                                                archive=ImageArchive(folder / "images"))
        lost = [r.name for r in measured.images if r.summary.get("status") == measurement.LOST]
        if lost:  # not the images' fault: the next run retries them
            log.warning("detection: %d images lost their worker (first %s); rerun to retry "
                        "them", len(lost), lost[0])
        else:
            cache.commit(folder)
        observations, summary = measured.observations, measured.summary()
    else:
        log.info("detection: cached in %s", folder)
        observations, summary = io.read_observations(folder / "observations.csv"), \
            _image_summary(folder)
    shutil.copyfile(folder / "observations.csv", target)
    overlays = tuple(sorted((folder / "overlays").glob("*")))
    unidentified = None
    if (folder / measurement.UNIDENTIFIED).exists():
        shutil.copyfile(folder / measurement.UNIDENTIFIED, out_dir / measurement.UNIDENTIFIED)
        unidentified = io.read_observations(out_dir / measurement.UNIDENTIFIED)
    if not len(observations):
        reasons = "; ".join(f"{r.get('image')}: {r.get('message') or r.get('status')}"
                            for r in summary[:3])
        raise InputError(f"no target was identified in any image of input.images ({reasons}); "
                         f"see {folder / 'detections.csv'}")
    return Measured(observations, target, overlays, summary, cached, unidentified)


def detection_key(cfg):
    """The detection cache key: camera and target settings, the images, reference and
    approximate files, and the detection code."""
    from pipeline.workflow import measure as measurement

    images = measurement.list_images(cfg.input.images)
    files = [*images, *(p for p in (cfg.input.reference, cfg.input.approximate) if p)]
    targets = config.to_dict(cfg.targets)
    targets.pop("eccentricity")  # an adjustment setting: changing it keeps the detection
    settings = {"camera": config.to_dict(cfg.camera), "targets": targets,
                "code": _detection_code()}
    return stage_key("detect", settings, files)


def _detection_code():
    """The detection stage's code, so that a changed detector or matcher measures again."""
    import pipeline.detect
    import pipeline.match
    from pipeline import csv_table
    from pipeline.workflow import charuco_run
    from pipeline.workflow import measure as measurement

    return code_digest(pipeline.detect, pipeline.match, measurement, charuco_run, io,
                       csv_table)  # the readers of reference.csv and observations.csv


def _image_summary(folder):
    """Per-image rows of the detection's detections.csv (status, counts, message)."""
    path = Path(folder) / "detections.csv"
    if not path.exists():
        return ()
    with open(path, newline="", encoding="utf-8") as handle:
        return tuple(csv.DictReader(handle))
