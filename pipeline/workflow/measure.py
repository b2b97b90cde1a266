"""Target measurement over a block: every image of input.images -> observations.

Per image (in parallel processes, config `jobs`): read the green channel, detect discs and
markers, identify (verified coded ids, matched uncoded discs) or, with input.approximate,
measure the listed targets near their positions. Without input.reference only coded targets are
identified (by their marker). Writes to the output folder:

- observations.csv: image,id,u,v,su,sv plus quality columns (kind, diameter_px, axis_ratio,
  contrast, fit_rms, blur_px);
- unidentified.csv (without input.reference): the discs no id was given, in the
  observations form with provisional ids ?K, for multi-image matching;
- detections.csv: one summary line per image (found, coded, uncoded, unmatched, rejected,
  status, message); an image that fails is a line with its reason, and the batch goes on;
- overlays/IMAGE.jpg: the diagnostic overlay of each image.

`detect_to_folder(cfg, folder)` does it all and returns a Measurement (typed per-image
results and the observations); `fisheye detect` and `fisheye run` call it. With an
ImageArchive (`fisheye run`'s detection cache) it keeps each finished image's result as it
arrives and skips the images the archive holds, so a killed run resumes.
"""

import contextlib
import dataclasses
import functools
import logging
import multiprocessing
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from pipeline import io
from pipeline.camera import nominal_camera
from pipeline.detect import overlay
from pipeline.detect.detector import detect
from pipeline.detect.imageio import read_green
from pipeline.errors import InputError, PipelineError
from pipeline.io import IMAGE_SUFFIXES
from pipeline.limits import (
    budget_bytes,
    check_detection,
    check_image_header,
    detection_bytes,
)
from pipeline.parallel import WorkerLost, map_items
from pipeline.workflow.progress import Progress

log = logging.getLogger(__name__)
UNIDENTIFIED = "unidentified.csv"
QUALITY_COLUMNS = ("kind", "diameter_px", "axis_ratio", "contrast", "fit_rms", "blur_px")
SUMMARY_COLUMNS = ("image", "status", "found", "coded", "uncoded", "unmatched", "rejected",
                   "markers_rejected", "seconds", "message")


def _natural_key(path):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", Path(path).name)]


def list_images(pattern):
    """Image files of a folder or glob, in natural order; none is an InputError."""
    if not pattern:
        raise InputError("config input.images is not set: give a folder or glob of images")
    path = Path(pattern)
    if path.is_dir():
        files = [p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES]
    else:
        anchor = Path(path.anchor) if path.is_absolute() else Path(".")
        rel = str(path.relative_to(anchor)) if path.is_absolute() else str(path)
        files = [p for p in anchor.glob(rel) if p.suffix.lower() in IMAGE_SUFFIXES]
    files = sorted((p for p in files if p.is_file()), key=_natural_key)
    if not files:
        raise InputError(f"input.images: no PNG, TIFF, JPEG or RAW images match {pattern!r}")
    names = [p.stem for p in files]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise InputError(f"input.images: several files share the name {dupes[0]!r}; image "
                         "names (file names without extension) must be unique")
    return files


@dataclass
class ImageResult:
    name: str
    rows: list = field(default_factory=list)      # observation rows
    unidentified: list = field(default_factory=list)  # rows of discs without id (no reference)
    summary: dict = field(default_factory=dict)
    error: str = ""


@dataclass(frozen=True)
class Job:
    """What a worker needs for one image (picklable)."""

    cfg: object
    reference: object | None
    approximate: dict | None          # image name -> (ids, uv (N, 2))
    overlay_dir: str | None


def process_image(path, job):
    """Detect and identify one image; failures become an ImageResult with `error`."""
    name = Path(path).stem
    if multiprocessing.parent_process() is not None:
        cv2.setNumThreads(1)  # one image per process: no oversubscription
    start = time.perf_counter()
    try:
        check_image_header(path, job.cfg.camera)  # before decoding: a huge image is refused
        green = read_green(path)
        result = _measure(name, green, job)
    except PipelineError as exc:
        result = ImageResult(name, error=str(exc))
    except Exception as exc:  # noqa: BLE001 - one odd image must not stop the batch
        first = (str(exc).splitlines() or [""])[0]
        result = ImageResult(name, error=f"{type(exc).__name__}: {first}")
    result.summary.setdefault("status", "failed" if result.error else "ok")
    result.summary["seconds"] = round(time.perf_counter() - start, 3)
    result.summary.setdefault("message", result.error)
    return result


def _measure(name, green, job):
    cfg = job.cfg
    cam = cfg.camera
    if green.shape != (cam.height_px, cam.width_px):
        raise InputError(f"image {name} is {green.shape[1]} x {green.shape[0]} px but "
                         f"camera.width_px x height_px is {cam.width_px} x {cam.height_px}")
    if cfg.targets.charuco is not None:  # ChArUco corners instead of discs
        from pipeline.workflow.charuco_run import measure_corners

        rows, summary, corners = measure_corners(name, green, cfg, nominal_camera(cam))
        if job.overlay_dir:
            from pipeline.detect.charuco_overlay import draw_corners

            overlay.write(Path(job.overlay_dir) / f"{name}.jpg", draw_corners(green.data, corners))
        return ImageResult(name, [r + [""] * (len(QUALITY_COLUMNS) - 1) for r in rows],
                           summary=summary)
    det = detect(green, cfg.targets)
    result = ImageResult(name)
    message = ""
    if job.approximate is not None:
        from pipeline.match.guided import guide

        ids_in, uv_in = job.approximate.get(name, ((), np.zeros((0, 2))))
        guided = guide(det, ids_in, uv_in, green.data, green.valid, cfg.targets)
        pairs = guided.found
        # Every listed target not measured, with its reason (detections.csv).
        message = "; ".join(f"{pid} {why}" for pid, why in guided.missing)
        ids = [None] * len(det.accepted)
        status = ["not listed"] * len(det.accepted)
        index = {id(d): k for k, d in enumerate(det.accepted)}
        for pid, d in pairs:
            if id(d) in index:
                ids[index[id(d)]], status[index[id(d)]] = pid, "guided"
        ok = True
    elif job.reference is None:  # no survey: coded targets by their marker alone
        ids, status, ok, message = _coded_only(det.marker_ids, cfg.targets.min_coded)
        pairs = [(pid, d) for pid, d in zip(ids, det.accepted) if pid is not None]
    else:
        from pipeline.match.identify import identify

        ident = identify(det.uv_px, det.marker_ids, job.reference, nominal_camera(cam),
                         cfg.targets, rng=np.random.default_rng(0))
        ids, status, ok, message = ident.ids, ident.status, ident.ok, ident.message
        pairs = [(pid, d) for pid, d in zip(ids, det.accepted) if pid is not None]
    for pid, d in pairs:
        kind = "coded" if d.marker_id is not None and str(d.marker_id) == pid else "uncoded"
        result.rows.append([name, pid, *d.uv_px, *d.std_px, kind, d.diameter_px, d.axis_ratio,
                            d.contrast, d.fit_rms, d.blur_px])
    if job.reference is None and job.approximate is None:
        # Provisional ids ?K (K the disc's index) keep the observations form; the run matches
        # these discs over the oriented images (pipeline.match.multiview).
        result.unidentified = [[name, f"?{k}", *d.uv_px, *d.std_px, "uncoded", d.diameter_px,
                                d.axis_ratio, d.contrast, d.fit_rms, d.blur_px]
                               for k, (pid, d) in enumerate(zip(ids, det.accepted))
                               if pid is None]
    counts = det.summary()
    result.summary = {
        "status": "ok" if ok else "not identified", "found": counts["found"],
        "coded": sum(r[6] == "coded" for r in result.rows),
        "uncoded": sum(r[6] == "uncoded" for r in result.rows),
        "unmatched": counts["found"] - len(result.rows), "rejected": counts["rejected"],
        "markers_rejected": counts["markers_rejected"], "message": message}
    if job.overlay_dir:
        overlay.write(Path(job.overlay_dir) / f"{name}.jpg",
                      overlay.draw(green.data, det, ids, status))
    return result


def _coded_only(marker_ids, min_coded):
    """Ids of the detections of an image without reference coordinates: the marker ids.
    They are verified later, by the bootstrap's RANSAC and the bundle's data snooping."""
    ids = [None if m is None else str(m) for m in marker_ids]
    status = ["coded" if i is not None else "uncoded, no reference" for i in ids]
    n = sum(i is not None for i in ids)
    ok = n >= min_coded
    return ids, status, ok, "" if ok else f"{n} coded targets, fewer than targets.min_coded"


def _read_approximate(path):
    obs = io.read_observations(path)
    out = {}
    for name in obs.image_names():
        pick = np.array([im == name for im in obs.images])
        out[name] = (tuple(i for i, p in zip(obs.ids, pick) if p), obs.uv_px[pick])
    return out


LOST = "worker lost"  # the summary status of an image whose process died: retried by a rerun


@dataclass(frozen=True)
class Measurement:
    """The measured block: per-image results (in the images' order) and their observations,
    as written to observations.csv and detections.csv."""

    images: tuple                 # ImageResult per image
    observations: io.Observations

    def summary(self):
        """detections.csv rows as {column: text}, the same as reading the file back."""
        return tuple({"image": res.name, **{c: io.format_value(res.summary.get(c, ""))
                                            for c in SUMMARY_COLUMNS[1:]}}
                     for res in self.images)


def _observations(results):
    """io.Observations of the rows, exactly as read_observations reads observations.csv."""
    rows = [r for res in results for r in res.rows]
    uv_sigma = np.array([r[2:6] for r in rows], float).reshape(-1, 4)
    extra = {c: [io.format_value(r[6 + k]) for r in rows] for k, c in enumerate(QUALITY_COLUMNS)}
    return io.Observations(tuple(r[0] for r in rows), tuple(r[1] for r in rows),
                           uv_sigma[:, :2].copy(), uv_sigma[:, 2:].copy(), extra)


def detect_to_folder(cfg, folder, progress=True, reference=None, archive=None):
    """Run detection over all images of cfg.input.images into `folder`; returns the
    Measurement. Per-image failures are recorded in detections.csv, not raised.
    `reference`: input.reference when the caller has read it already. `archive`: an
    ImageArchive whose images are not measured again and which keeps each new result."""
    folder = Path(folder)
    check_detection(cfg.camera, cfg.memory_gb)
    images = list_images(cfg.input.images)
    approximate = _read_approximate(cfg.input.approximate) if cfg.input.approximate else None
    if approximate is not None:
        reference = None
    elif cfg.input.reference:
        reference = reference or io.read_reference(cfg.input.reference)
    overlays = folder / "overlays"
    overlays.mkdir(parents=True, exist_ok=True)
    job = Job(cfg, reference, approximate, str(overlays))
    # Local processes by default, or a Dask cluster (executor: dask); completion order,
    # then back to the images' order for the files.
    outcomes = _archived(archive, images)
    work = functools.partial(process_image, job=job)
    bar = Progress(len(images) - len(outcomes), "detect") if progress else None
    todo = [path for path in images if path not in outcomes]
    mapped = map_items(work, todo, cfg.executor, cfg.jobs, cfg.scheduler,
                       memory_per_item=detection_bytes(cfg.camera),
                       budget=budget_bytes(cfg.memory_gb))
    with contextlib.closing(mapped):  # an interrupt stops the workers here, not at exit
        for path, res in mapped:
            if isinstance(res, Exception):  # a worker that died outright, not a bad image
                status = LOST if isinstance(res, WorkerLost) else "failed"
                res = ImageResult(Path(path).stem, error=f"{type(res).__name__}: {res}",
                                  summary={"status": status})
            elif archive is not None:
                archive.store(res.name, dataclasses.asdict(res))
            outcomes[path] = res
            if bar is not None:
                bar.step(res.name)
    results = [outcomes[path] for path in images]
    rows = [r for res in results for r in res.rows]
    io.write_csv(folder / "observations.csv",
                 ["image", "id", "u", "v", "su", "sv", *QUALITY_COLUMNS], rows)
    if reference is None and approximate is None:
        io.write_csv(folder / UNIDENTIFIED, ["image", "id", "u", "v", "su", "sv",
                                             *QUALITY_COLUMNS],
                     [r for res in results for r in res.unidentified])
    io.write_csv(folder / "detections.csv", SUMMARY_COLUMNS,
                 ([res.name, *[res.summary.get(c, "") for c in SUMMARY_COLUMNS[1:]]]
                  for res in results))
    return Measurement(tuple(results), _observations(results))


def _archived(archive, images):
    """The archive's results of these images (path -> ImageResult)."""
    if archive is None:
        return {}
    found = {}
    for path in images:
        record = archive.load(Path(path).stem)
        if record is not None:
            found[path] = ImageResult(**{f.name: record[f.name]
                                         for f in dataclasses.fields(ImageResult)})
    if found:
        log.info("detection: %d of %d images resumed from %s", len(found), len(images),
                 archive.folder)
    return found
