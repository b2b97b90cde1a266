"""Target measurement on the full-size synthetic block: speed, centre errors, identification,
the eccentricity of the disc images, and what plain OpenCV tools reach on the same images.

`python -m bench detect` prints this section. Block: build/synth_full (`make synth`) when it
is there, else images 0, 3 and 7 of configs/synth_full.yaml rendered into build/bench_detect.
Times are one process with cv2.setNumThreads(1), file reading excluded.
"""

import time
from pathlib import Path

import cv2
import numpy as np

from bench.bench_eccentricity import true_eccentricity_px
from bench.peers.detection import blob_detector
from pipeline import config, io
from pipeline.camera import nominal_camera
from pipeline.detect.detector import detect
from pipeline.detect.imageio import read_green
from pipeline.detect.population import too_small
from pipeline.match.identify import identify

ROOT = Path(__file__).resolve().parents[1]
FULL = ROOT / "build" / "synth_full"
CACHE = ROOT / "build" / "bench_detect"


def _block():
    if (FULL / "truth" / "camera.json").is_file() and any((FULL / "images").glob("img_*")):
        return FULL
    if not (CACHE / "truth" / "camera.json").is_file():
        from pipeline.synth import build_scene, load_synth_config, render_image
        from pipeline.synth.block import write_truth
        from pipeline.synth.sensor import image_path, write_image

        cfg = load_synth_config(ROOT / "configs" / "synth_full.yaml")
        scene = build_scene(cfg)
        write_truth(scene, CACHE)
        for k in (0, 3, 7):
            write_image(image_path(CACHE / "images", scene.image_names[k], cfg.render),
                        render_image(scene, k), cfg.render)
    return CACHE


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows])


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else float("nan")


def eccentricity_px(block, truth, scale=1.0):
    """Image of the disc rim's area centroid minus the projected disc centre, (N, 2) px, for
    every truth observation; `scale` multiplies the disc diameter."""
    d = config.load(block / "config.yaml").targets.dot_diameter_m * scale
    return true_eccentricity_px(block, truth, d)


def _peers(gray8, diameter_range_px):
    """Centres found by cv2.SimpleBlobDetector (the settings of bench/peers/detection.py,
    tuned to the block's disc sizes: its best) and by cv2.fitEllipse on contours."""
    start = time.perf_counter()
    found = blob_detector(diameter_range_px).detect(gray8)
    blobs = np.array([k.pt for k in found], float).reshape(-1, 2)
    t_blob = time.perf_counter() - start
    start = time.perf_counter()
    thr = cv2.adaptiveThreshold(gray8, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY, 51, -20)
    contours, _ = cv2.findContours(thr, cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    ell = np.array([cv2.fitEllipse(c)[0] for c in contours if len(c) >= 5])
    t_ell = time.perf_counter() - start
    return [("cv2.SimpleBlobDetector", blobs, t_blob), ("cv2.fitEllipse on contours", ell, t_ell)]


def size_ratios(det, min_ratio):
    """Major axis of every accepted disc over the median of its 8 nearest discs' after the
    rounds of population.too_small at `min_ratio` (the prediction the size test uses)."""
    major = np.array([d.diameter_px / np.sqrt(d.axis_ratio) for d in det.accepted])
    coded = np.array([d.marker_id is not None for d in det.accepted], bool)
    _, pred = too_small(det.uv_px, major, coded, min_ratio)
    return major / pred


def _nearest_errors(found, truth_uv, gate=2.0):
    if not len(found):
        return np.zeros(0)
    d = np.hypot(*(found[None] - truth_uv[:, None]).transpose(2, 0, 1)).min(1)
    return d[d < gate]


def main():
    block = _block()
    cv2.setNumThreads(1)
    cfg = config.load(block / "config.yaml")
    ref = io.read_reference(block / "reference.csv")
    truth_all = io.read_observations(block / "truth" / "observations.csv")
    images = sorted((block / "images").glob("img_*"))
    rows, errs, incs, peers, aruco = [], [], [], {}, []
    global_index = {key: k for k, key in enumerate(zip(truth_all.images, truth_all.ids))}
    vectors, vector_rows = [], []
    n_vis = n_found = n_wrong = n_small = 0
    target_ratio = []
    times = []
    for path in images:
        name = path.stem
        tr = truth_all.subset([i == name for i in truth_all.images])
        inc = np.array(tr.extra["incidence_deg"], float)
        green = read_green(path)
        start = time.perf_counter()
        det = detect(green, cfg.targets)
        t_det = time.perf_counter() - start
        ident = identify(det.uv_px, det.marker_ids, ref, nominal_camera(cfg.camera), cfg.targets,
                         rng=np.random.default_rng(0))
        t_id = time.perf_counter() - start - t_det
        times.append(t_det + t_id)
        where = {pid: k for k, pid in enumerate(tr.ids)}
        e_img, i_img, wrong = [], [], 0
        for d, pid in zip(det.accepted, ident.ids):
            if pid is None:
                continue
            k = where.get(pid)
            e = np.inf if k is None else np.hypot(*(d.uv_px - tr.uv_px[k]))
            if e > 0.5:
                wrong += 1
                continue
            e_img.append(e)
            i_img.append(inc[k])
            vectors.append(d.uv_px - tr.uv_px[k])
            vector_rows.append(global_index[(name, pid)])
        found = {pid for pid in ident.ids if pid is not None}
        ratio = size_ratios(det, cfg.targets.min_relative_diameter)
        target_ratio += [r for r, pid in zip(ratio, ident.ids) if pid in where]
        small = np.array([r.centre for r in det.rejected if "much smaller" in r.reason])
        n_small += int(sum(np.hypot(*(small - p).T).min() < 1.0 for p in tr.uv_px[inc < 85])
                       if len(small) else 0)
        vis = inc < 85
        n_vis += int(vis.sum())
        n_found += sum(pid in found for pid, v in zip(tr.ids, vis) if v)
        n_wrong += wrong
        e_img, i_img = np.array(e_img), np.array(i_img)
        errs.append(e_img)
        incs.append(i_img)
        rows.append([name, f"{sum(p in found for p, v in zip(tr.ids, vis) if v)}/{vis.sum()}",
                     sum(d.marker_id is not None for d in det.accepted), wrong,
                     f"{_rms(e_img[i_img < 60]):.4f}", f"{_rms(e_img):.4f}",
                     f"{e_img.max():.3f}", f"{t_det:.2f}", f"{t_id:.2f}"])
        # The peers on every image of the block, as ours, with the disc sizes it holds.
        diameters = np.array(tr.extra["diameter_px"], float)
        size = (float(diameters.min()) * 0.7, float(diameters.max()) * 1.3)
        for label, uv, t in _peers(green.encoded8(), size):
            peers.setdefault(label, []).append((_nearest_errors(uv, tr.uv_px), t))
        start = time.perf_counter()
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, cfg.targets.dictionary))
        default = cv2.aruco.ArucoDetector(dictionary).detectMarkers(green.encoded8())
        aruco.append((0 if default[1] is None else len(default[1]),
                      time.perf_counter() - start, len(det.markers)))
    e, i = np.concatenate(errs), np.concatenate(incs)
    out = ["## Target measurement (pipeline/detect, pipeline/match)", "",
           f"Block {block.relative_to(ROOT)}: {len(images)} images of 4500 x 3000 px, "
           "errors against truth/observations.csv (identified targets).", "",
           _table(["image", "found/visible <85 deg", "coded read", "wrong ids", "RMS <60 deg px",
                   "RMS all px", "max px", "detect s", "identify s"], rows), "",
           f"All: found and identified {n_found}/{n_vis} = {n_found / max(n_vis, 1):.3f} of the "
           f"targets under 85 deg, wrong ids {n_wrong}; centre RMS {_rms(e[i < 60]):.4f} px "
           f"under 60 deg, {_rms(e):.4f} px over all, max {e.max():.3f} px; "
           f"time per image {np.mean(times):.2f} s (max {np.max(times):.2f} s). "
           "Targets: <= 0.025 / 0.035 px RMS, max <= 0.15 px, >= 98 % found, 0 wrong, "
           "<= 1.5 s. Size test against the neighbouring discs (min_relative_diameter "
           f"{cfg.targets.min_relative_diameter:g}): every identified target's major axis is at "
           f"least {min(target_ratio):.2f} of the median of its 8 nearest discs'; targets it "
           f"rejected: {n_small}.", ""]
    ecc_rows, residual = [], None
    for scale in (1.0, 2.0):
        ecc_vec = eccentricity_px(block, truth_all, scale)
        if residual is None:
            residual = np.hypot(*(np.array(vectors) - ecc_vec[vector_rows]).T)
        ecc = np.hypot(*ecc_vec.T)
        inc_all = np.array(truth_all.extra["incidence_deg"], float)
        ecc_rows.append([f"{20 * scale:.0f} mm", f"{_rms(ecc):.4f}", f"{ecc.max():.4f}",
                         f"{_rms(ecc[inc_all < 60]):.4f}", f"{_rms(ecc[inc_all >= 60]):.4f}"])
    out += ["Eccentricity (geometry, not the detector): image of the disc area's centroid minus "
            "the projected disc centre, truth camera, every visible target of the block:", "",
            _table(["disc d", "RMS px", "max px", "RMS <60 deg", "RMS >=60 deg"], ecc_rows),
            "", "The detector leaves it in its centres; `targets.eccentricity: auto` removes it "
            "after the bundle (section Eccentricity correction). With the eccentricity of the "
            f"20 mm discs removed, the centre RMS here is {_rms(residual):.4f} px instead of "
            f"{_rms(e):.4f} px.", ""]
    peer_rows = [["this detector", len(e), f"{_rms(e):.4f}", f"{e.max():.3f}",
                  int((e > 0.15).sum()), f"{np.mean(times):.2f}"]]
    for label, items in peers.items():
        pe = np.concatenate([x for x, _ in items])
        peer_rows.append([label, len(pe), f"{_rms(pe):.4f}", f"{pe.max():.3f}",
                          int((pe > 0.15).sum()), f"{np.mean([t for _, t in items]):.2f}"])
    out += ["Peers on the same images (centres matched to the nearest truth within 2 px, so "
            "their identification is not even asked for):", "",
            _table(["method", "n", "RMS px", "max px", "> 0.15 px", "s / image"], peer_rows), "",
            _table(["ArUco", "markers read per image", "s / image"],
                   [["cv2.aruco default DetectorParameters",
                     f"{np.mean([a[0] for a in aruco]):.1f}",
                     f"{np.mean([a[1] for a in aruco]):.2f}"],
                    ["tuned (pipeline/detect/coded.py), with their disc",
                     f"{np.mean([a[2] for a in aruco]):.1f}", "(in detect s)"]])]
    return "\n".join(out)


if __name__ == "__main__":
    print(main())
