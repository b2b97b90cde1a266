"""Calibration without a survey, side by side with the same images and their surveyed reference.

`python -m bench unsurveyed` prints this section. Method:

- Rendered room: the committed sample block (sample_images/: 10 images of 3000 x 2000 px,
  72 coded and 69 uncoded targets, the paper's equisolid lens) and, when `make bench` has
  rendered it, the full-size block (build/synth_full, 4500 x 3000 px), each run twice through
  `fisheye run` from the images with c_mm 20 % off the truth: with reference.csv, and without
  it but with one taped distance (the two coded targets farthest apart, sd 0.1 mm). Against
  the truth: every camera parameter in units of its std, the ray-grid error (bench/peers/
  accuracy.py: rays 0-85 deg through the fitted and the truth lens after the best rotation),
  wrong ids (an observation farther than 1 px from the truth projection of its id; a matched
  uncoded target whose rays belong to more than one truth target, or a truth target matched
  twice), uncoded targets identified, and the scale of the points (similarity fit to the truth).
- Bootstrap from the default start: observation-level room blocks (pipeline.adjust.simulate,
  a new target field per seed, noise 0.1 px, every target coded) over 20 seeds with c 20 %
  above and below the truth. Success: the unsurveyed run reaches the solution of the surveyed
  run on the same observations (every camera parameter within 0.01 std of it).
"""

import dataclasses
import tempfile
from pathlib import Path

import numpy as np
import yaml

from bench.peers.accuracy import grid_error, truth_lens
from bench.peers.tables import markdown, num
from pipeline import io
from pipeline.adjust import adjust
from pipeline.adjust.unsurveyed import adjust_unsurveyed
from pipeline.camera import PARAM_NAMES, Camera, parameter_vector
from pipeline.config import AdjustmentConfig, CameraConfig
from pipeline.orient.geometry import similarity_transform
from pipeline.workflow.run import run_config
from tests.blocks import (
    TRUTH_PARAMS,
    box_points,
    crowded_points,
    make_block,
    room_block,
    room_exteriors,
)

ROOT = Path(__file__).parents[1]
BLOCKS = {"sample block, 3000 x 2000 px": ROOT / "sample_images",
          "full-size block, 4500 x 3000 px": ROOT / "build" / "synth_full"}
ROOM = (4.0, 5.0, 3.0)
SEEDS = 20


def _configs(block, folder):
    """(surveyed, unsurveyed) run configs of a rendered block, c_mm 20 % off the truth."""
    cfg = yaml.safe_load((block / "config.yaml").read_text(encoding="utf-8"))
    truth = io.read_json(block / "truth" / "camera.json")
    cfg["camera"]["c_mm"] = round(1.2 * truth["parameters"]["c"], 3)
    cfg["input"] = {"images": str(block / "images"), "reference": str(block / "reference.csv")}
    cfg.setdefault("report", {})["compare"] = False
    ref = io.read_reference(block / "reference.csv")
    coded = np.array([int(p) < 1000 for p in ref.ids])
    xyz = ref.xyz_m[coded]
    length = np.linalg.norm(xyz[:, None] - xyz[None], axis=-1)
    i, j = np.unravel_index(np.argmax(length), length.shape)
    ids = np.array(ref.ids)[coded]
    (folder / "distances.csv").write_text(
        f"id1,id2,distance_m,sd_m\n{ids[i]},{ids[j]},{float(length[i, j])!r},0.0001\n",
        encoding="utf-8")
    paths = []
    for name, survey in (("surveyed", True), ("unsurveyed", False)):
        data = {**cfg, "input": dict(cfg["input"]), "output": {"dir": str(folder / name)}}
        if not survey:
            del data["input"]["reference"]
            data["input"]["distances"] = str(folder / "distances.csv")
        path = folder / f"{name}.yaml"
        path.write_text(yaml.safe_dump(data), encoding="utf-8")
        paths.append(path)
    return paths, float(length[i, j])


def _truth_index(block):
    truth = io.read_observations(block / "truth" / "observations.csv")
    by_image = {}
    for k, image in enumerate(truth.images):
        by_image.setdefault(image, []).append(k)
    return truth, {n: np.array(v) for n, v in by_image.items()}


def _nearest_truth(obs, truth, by_image):
    """Truth id of each observation (nearest truth projection in its image within 1 px)."""
    out = []
    for image, uv in zip(obs.images, obs.uv_px):
        rows = by_image.get(image, np.zeros(0, int))
        d = np.linalg.norm(truth.uv_px[rows] - uv, axis=1) if len(rows) else np.array([np.inf])
        k = int(np.argmin(d))
        out.append(truth.ids[rows[k]] if d[k] < 1.0 else None)
    return np.array(out, dtype=object)


def _ids(out_dir, block, surveyed):
    """(wrong ids, uncoded targets identified, uncoded targets in >= 3 truth images)."""
    truth, by_image = _truth_index(block)
    obs = io.read_observations(out_dir / "observations.csv")
    nearest = _nearest_truth(obs, truth, by_image)
    ids = np.array(obs.ids, dtype=object)
    matched = np.array([not (surveyed or p.isdigit()) for p in ids])  # u<N>: multi-image match
    wrong = int(((nearest != ids) & ~matched).sum())
    found = set()
    for pid in set(ids[matched]):
        members = set(nearest[ids == pid])
        if len(members) != 1 or None in members or next(iter(members)) in found:
            wrong += 1
        else:
            found |= members
    if surveyed:
        found = {p for p, q in zip(ids, nearest) if p == q and int(p) >= 1000}
    counts = dict(zip(*np.unique(np.array(truth.ids), return_counts=True)))
    visible = {p for p, c in counts.items() if int(p) >= 1000 and c >= 3}
    return wrong, len(found & visible), len(visible)


def _camera(results, truth):
    params = parameter_vector({n: results["interior"]["common"][n]["value"] for n in PARAM_NAMES})
    return Camera(truth.model, truth.width_px, truth.height_px, truth.pixel_size_mm, params)


def _scale(results, block):
    ref = io.read_reference(block / "reference.csv")
    index = ref.index()
    ids = [p for p in results["points"] if p in index]
    xyz = np.array([[results["points"][p][a]["value"] for a in "XYZ"] for p in ids])
    fit = similarity_transform(xyz, ref.xyz_m[[index[p] for p in ids]])
    return abs(fit[0] - 1.0)


def _rendered(label, block, rows_cam, rows_sum):
    truth_json = io.read_json(block / "truth" / "camera.json")
    truth = Camera(truth_json["model"], truth_json["width_px"], truth_json["height_px"],
                   truth_json["pixel_size_mm"], parameter_vector(truth_json["parameters"]))
    with tempfile.TemporaryDirectory() as tmp:
        (surveyed, unsurveyed), tape_m = _configs(block, Path(tmp))
        results = {}
        for name, path in (("surveyed", surveyed), ("unsurveyed", unsurveyed)):
            summary = run_config(path)
            if summary.status != "ok":
                rows_sum.append((label, name, summary.message, *["-"] * 7))
                continue
            out = Path(summary.out_dir)
            res = io.read_json(out / "results.json")
            results[name] = res
            grid = grid_error(truth_lens(_camera(res, truth)), truth, 85.0)
            wrong, found, visible = _ids(out, block, name == "surveyed")
            z = [abs(res["interior"]["common"][n]["value"] - truth_json["parameters"][n])
                 / res["interior"]["common"][n]["std"] for n in PARAM_NAMES]
            scale = "reference" if name == "surveyed" else \
                f"{num(_scale(res, block))} (one {tape_m:.2f} m tape)"
            rows_sum.append((label, name, len(res["points"]), num(res["sigma0_px"]),
                             num(max(z)), num(grid.rms_px), num(grid.max_px), wrong,
                             f"{found} / {visible} ({100 * found / max(visible, 1):.0f} %)",
                             scale))
    if len(results) == 2:
        for n in PARAM_NAMES:
            t = truth_json["parameters"][n]
            cells = []
            for name in ("surveyed", "unsurveyed"):
                e = results[name]["interior"]["common"][n]
                cells += [num(e["value"], 6), num(e["std"]), num((e["value"] - t) / e["std"])]
            rows_cam.append((label, n, num(t, 6), *cells))


def _seeds():
    rows = []
    settings = AdjustmentConfig()
    for factor in (1.2, 0.8):
        success, worst_z, worst_same = 0, 0.0, 0.0
        for seed in range(SEEDS):
            block = room_block(np.random.default_rng(1000 + seed), noise_px=0.1)
            camera = dataclasses.replace(block.camera, c_mm=float(block.params[0, 0]) * factor)
            try:
                free = adjust_unsurveyed(block.observations, camera, settings).results.to_json()
            except Exception:  # noqa: BLE001 - a failure is a counted outcome here
                continue
            ref = adjust(block.observations, block.reference, camera, settings).to_json()
            a, b = free["interior"]["common"], ref["interior"]["common"]
            same = max(abs(a[n]["value"] - b[n]["value"]) / b[n]["std"] for n in PARAM_NAMES)
            z = max(abs(a[n]["value"] - block.params[0, k]) / a[n]["std"]
                    for k, n in enumerate(PARAM_NAMES))
            success += bool(free["converged"] and same < 0.01)
            worst_same, worst_z = max(worst_same, same), max(worst_z, z)
        rows.append((f"{factor:.1f} x truth", SEEDS, f"{success} / {SEEDS}", num(worst_same),
                     num(worst_z)))
    return rows


def _crowded():
    """Room blocks of 140 coded targets and a crowded uncoded field (250 targets, 80 of them
    with a neighbour 10-20 mm away), noise 0.1 px, c 20 % off: the unsurveyed adjustment of
    the coded targets, then the uncoded discs matched over its oriented images."""
    rows = []
    for seed in range(3):
        rng = np.random.default_rng(50 + seed)
        points = np.vstack([box_points(rng, 140, ROOM),
                            crowded_points(rng, 250, ROOM, 80, (0.01, 0.02))])
        camera = CameraConfig(4500, 3000, 0.008, "equisolid", 1.2 * TRUTH_PARAMS[0])
        block = make_block(rng, points, room_exteriors(ROOM), TRUTH_PARAMS, camera, 0.1)
        obs = block.observations
        is_coded = np.array([int(p[1:]) < 140 for p in obs.ids])
        discs = obs.subset(~is_coded)
        provisional = tuple(f"?{k}" for k in range(len(discs)))
        unidentified = io.Observations(discs.images, provisional, discs.uv_px, discs.sigma_px,
                                       {})
        out = adjust_unsurveyed(obs.subset(is_coded), camera, AdjustmentConfig(),
                                unidentified=unidentified)
        truth_of = {(i, tuple(uv)): p for i, uv, p in zip(discs.images, discs.uv_px, discs.ids)}
        groups = {}
        merged = out.observations
        for image, pid, uv in zip(merged.images, merged.ids, merged.uv_px):
            if pid.startswith("u"):
                groups.setdefault(pid, set()).add(truth_of[(image, tuple(uv))])
        found = [next(iter(g)) for g in groups.values() if len(g) == 1]
        wrong = sum(len(g) != 1 for g in groups.values()) + len(found) - len(set(found))
        views = dict(zip(*np.unique(np.array(discs.ids), return_counts=True)))
        seen3 = {p for p, c in views.items() if c >= 3}
        hit = len(set(found) & seen3)
        rows.append((seed, 330, len(seen3), f"{hit} ({100 * hit / len(seen3):.1f} %)", wrong,
                     out.results.survey["uncoded"]["ambiguous_rejected"]))
    return rows


def main():
    rows_cam, rows_sum = [], []
    for label, block in BLOCKS.items():
        if (block / "config.yaml").exists():
            _rendered(label, block, rows_cam, rows_sum)
    lines = ["## Calibration without a survey", "",
             "Rendered blocks, run from the images with c_mm 20 % off, with the surveyed "
             "reference and without it (coded targets bootstrap the block, uncoded ones are "
             "matched over the oriented images, one taped distance gives the scale):", "",
             markdown(("block", "run", "points", "sigma0 [px]", "max abs(param - truth) / std",
                       "ray grid RMS [px]", "ray grid max [px]", "wrong ids",
                       "uncoded identified (of those in >= 3 images)", "scale error"), rows_sum),
             "", "Camera parameters (value, std, (value - truth) / std):", "",
             markdown(("block", "parameter", "truth", "surveyed", "std", "z", "unsurveyed",
                       "std", "z"), rows_cam),
             "", f"Bootstrap from the default start over {SEEDS} seeds (observation-level "
             "room blocks, 10 images, 140 coded targets, noise 0.1 px):", "",
             markdown(("start c", "seeds", "success", "max diff. to surveyed run [std]",
                       "max abs(param - truth) / std"), _seeds()),
             "", "Uncoded targets among near-ambiguous neighbours (observation level, 10 "
             "images, 140 coded targets orient the block, then 330 uncoded ones, 80 of them "
             "10-20 mm (2-5 px) from another, are matched over >= 3 images):", "",
             markdown(("seed", "uncoded targets", "in >= 3 images", "identified",
                       "wrong ids", "ambiguous hypotheses rejected"), _crowded())]
    return "\n".join(lines)


if __name__ == "__main__":
    print(main())
