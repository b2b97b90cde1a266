"""Synthetic calibration room with known truth (paper section 3.1; docs/conventions.md).

A box room with targets on rings of incidence angle around the central upward station, ten
stations (img_00 upward at the centre for spatial resection, img_01..img_09 convergent), a
ray-traced analytic renderer through the truth camera, and a sensor model.

Python API (everything takes or returns the units and frames of docs/conventions.md):

    synth_config(data=None, base_dir=".") -> SynthConfig
        A config from a nested mapping, e.g. a small fast one for tests:
        synth_config({"camera": {"width_px": 900, "height_px": 600, "pixel_size_mm": 0.04},
                      "render": {"noise": False}})
        (keep width_px * pixel_size_mm = 36 mm for the same lens geometry).
    load_synth_config(path) -> SynthConfig            a YAML file (configs/synth_*.yaml)
    build_scene(cfg) -> Scene
        scene.targets (ids, centre_m, u_axis, v_axis, normal, face, marker_id, roles ...),
        scene.stations[i] (name, position_m, angles_gon, exterior, rotation),
        scene.camera(i, channel="green") -> pipeline.camera.Camera (the truth of image i;
        red and blue have c scaled by 1 +/- render.chromatic_aberration).
    render_image(scene, index, rng=None, *, window=None, jobs=None) -> np.ndarray
        The image as written to disk: (rows, cols, 3) RGB, uint8 sRGB or uint16 linear.
        window=(col0, row0, n_cols, n_rows) renders only that crop of the full sensor (fast
        full-resolution patches); rng defaults to the per-image stream of cfg.seed.
    render_linear(scene, index, window=None, jobs=None) -> float32 linear radiance (no blur,
        noise or quantisation), for tests that need the ideal image.
    truth_observations(scene) -> pipeline.io.Observations of every visible disc centre,
        extra columns incidence_deg, diameter_px, minor_px.
    camera_truth(scene) -> dict                       the truth/camera.json mapping
    write_block(cfg, out_dir, *, jobs=None, log=None) -> Path   the whole block folder
    write_truth(scene, out_dir)       the block without images (reference, config, truth/)
    image_path(folder, name, render_cfg) -> Path; write_image(path, image, render_cfg)
        write one rendered image as the block does (deterministic encoder settings).
    to_linear(image) -> float intensities in [0, 1] of a rendered uint8 / uint16 image.

Command line: `fisheye synth CONFIG.yaml --out DIR` (pipeline.commands.synth).
"""

from pipeline.synth.block import render_image, write_block, write_truth
from pipeline.synth.config import SynthConfig, load_synth_config, synth_config
from pipeline.synth.render import render_linear
from pipeline.synth.scene import Scene, build_scene
from pipeline.synth.sensor import image_path, srgb_decode, srgb_encode, to_linear, write_image
from pipeline.synth.truth import camera_truth, truth_observations

__all__ = [
    "Scene", "SynthConfig", "build_scene", "camera_truth", "image_path", "load_synth_config",
    "render_image", "render_linear", "srgb_decode", "srgb_encode", "synth_config",
    "to_linear", "truth_observations", "write_block", "write_image", "write_truth",
]
