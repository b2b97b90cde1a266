"""Render a SynthConfig into a synthetic block folder (docs/conventions.md, Files).

    images/img_00.png ...    the rendered images (img_00: the central upward station)
    reference.csv            id,X,Y,Z,role of every target (no sX..sZ: control is fixed);
                             truth/reference.csv instead with survey.reference false
    distances.csv            with survey.distances: taped distances between coded targets
    config.yaml              a RunConfig for `fisheye run` on this folder
    truth/observations.csv   exact image points of visible disc centres (+ incidence_deg,
                             diameter_px, minor_px)
    truth/camera.json        truth camera and orientations (docs/conventions.md, Files)
    truth/targets.csv        per target: face, marker id, ring, normal
    truth/synth.yaml         the effective synth config (to reproduce the block)
"""

import time
from pathlib import Path

import numpy as np
import yaml

from pipeline.boards.table import write_boards
from pipeline.config import RunConfig, build, to_dict
from pipeline.io import atomic_write, write_csv, write_json, write_observations
from pipeline.synth.render import render_linear
from pipeline.synth.scene import build_scene
from pipeline.synth.sensor import expose, image_path, quantise, write_image
from pipeline.synth.truth import camera_truth, truth_observations

EXTRA_COLUMNS = ("incidence_deg", "diameter_px", "minor_px")


def image_rng(cfg, index):
    """The noise generator of image `index`: one stream per image, so any subset of the block
    renders to the same bytes."""
    return np.random.default_rng([cfg.seed, 2, index])


def render_image(scene, index, rng=None, *, window=None, jobs=None):
    """Image `index` of the scene as written to disk: (rows, cols, 3) RGB uint8 (sRGB) or
    uint16 (linear); window (col0, row0, n_cols, n_rows) renders a crop of the sensor."""
    rng = image_rng(scene.config, index) if rng is None else rng
    radiance = render_linear(scene, index, window=window, jobs=jobs)
    return quantise(expose(radiance, scene.config.render, rng), scene.config.render.bit_depth)


def run_config(scene):
    """The `fisheye run` config of the block as a plain mapping, checked against RunConfig."""
    cfg = scene.config
    nominal_c = max(0.5, round(float(scene.params[0]) * 2) / 2)
    data = {
        "camera": {"width_px": cfg.camera.width_px, "height_px": cfg.camera.height_px,
                   "pixel_size_mm": cfg.camera.pixel_size_mm, "model": cfg.camera.model,
                   "c_mm": nominal_c},
        "targets": to_dict(cfg.targets),
        "input": {"images": "images",
                  **({"reference": "reference.csv"} if cfg.survey.reference else {}),
                  **({"distances": "distances.csv"} if cfg.survey.distances else {}),
                  **({"boards": "boards.csv"} if cfg.survey.sheets else {})},
        "adjustment": {"mode": "bundle",
                       "interior": "per_image_io" if cfg.camera.drift else "common"},
        "output": {"dir": "out"},
    }
    build(RunConfig, data)  # fails here, not in `fisheye run`, if the schema moved on
    return data


def _write_yaml(path, data, header=""):
    atomic_write(path, lambda h: h.write(header + yaml.safe_dump(data, sort_keys=False)))


def taped_pairs(targets, count):
    """`count` pairs of coded targets on one face, longest first, no target twice: what a
    tape measure along a wall, floor or ceiling gives."""
    coded = np.flatnonzero(targets.coded)
    face = np.array(targets.face, dtype=object)[coded]
    xyz = targets.centre_m[coded]
    length = np.linalg.norm(xyz[:, None] - xyz[None], axis=-1)
    length[face[:, None] != face[None]] = 0.0
    pairs, used = [], np.zeros(len(coded), bool)
    for flat in np.argsort(-np.triu(length, 1), axis=None):
        i, j = np.unravel_index(flat, length.shape)
        if len(pairs) == count or length[i, j] <= 0:
            break
        if not (used[i] or used[j]):
            pairs.append((coded[i], coded[j]))
            used[[i, j]] = True
    return pairs


def write_truth(scene, out_dir):
    """Everything of the block except the images."""
    out, t, survey = Path(out_dir), scene.targets, scene.config.survey
    reference = out / "reference.csv" if survey.reference else out / "truth" / "reference.csv"
    (out / "reference.csv").unlink(missing_ok=True)  # a block without survey has none
    write_csv(reference, ["id", "X", "Y", "Z", "role"],
              ([t.ids[j], *t.centre_m[j], t.roles[j]] for j in range(len(t))))
    (out / "boards.csv").unlink(missing_ok=True)
    if scene.boards is not None:
        write_boards(out / "boards.csv", scene.boards)
    if survey.distances:
        write_csv(out / "distances.csv", ["id1", "id2", "distance_m", "sd_m"],
                  ([t.ids[i], t.ids[j], float(np.linalg.norm(t.centre_m[i] - t.centre_m[j])),
                    survey.distance_sd_m] for i, j in taped_pairs(t, survey.distances)))
    _write_yaml(out / "config.yaml", run_config(scene),
                "# Written by `fisheye synth`: run `fisheye run config.yaml` in this folder.\n")
    write_observations(out / "truth" / "observations.csv", truth_observations(scene),
                       EXTRA_COLUMNS)
    write_json(out / "truth" / "camera.json", camera_truth(scene))
    write_csv(out / "truth" / "targets.csv",
              ["id", "face", "marker_id", "ring_deg", "nX", "nY", "nZ"],
              ([t.ids[j], t.face[j], int(t.marker_id[j]), float(t.ring_deg[j]), *t.normal[j]]
               for j in range(len(t))))
    synth = {k: v for k, v in to_dict(scene.config).items() if k != "output"}
    _write_yaml(out / "truth" / "synth.yaml", synth,
                "# The effective synth config of this block: `fisheye synth` it to re-render.\n")


def write_block(cfg, out_dir, *, jobs=None, log=None):
    """Render the whole block of SynthConfig `cfg` into out_dir; returns the folder."""
    out = Path(out_dir)
    scene = build_scene(cfg)
    write_truth(scene, out)
    for index, name in enumerate(scene.image_names):
        start = time.perf_counter()
        image = render_image(scene, index, jobs=jobs)
        write_image(image_path(out / "images", name, cfg.render), image, cfg.render)
        if log:
            log(f"{name}: {image.shape[1]} x {image.shape[0]} px in "
                f"{time.perf_counter() - start:.1f} s")
    return out
