"""The rendered blocks of the eccentricity bench: full-size sensor, d = 20, 40 and 60 mm.

The full-size camera of configs/synth_full.yaml (4500 x 3000 px, 8 um, the paper's lens), so
disc images and eccentricities have their real sizes in pixels; only images 0 (upward), 1, 4
and 7 (convergent, 120 degrees apart) are rendered to keep the time modest (about 50 s an
image on one core). One layout serves every size: 90 targets on rings 15 degrees apart with
a gap of 0.5 d, the densest that still places 60 mm targets. Rendered once into
build/bench_eccentricity/d<mm>; delete the folder to render again.
"""

from pathlib import Path

from pipeline.config import to_dict
from pipeline.synth import build_scene, image_path, load_synth_config, render_image, write_image
from pipeline.synth.block import write_truth
from pipeline.synth.config import synth_config

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "build" / "bench_eccentricity"
IMAGES = (0, 1, 4, 7)
DIAMETERS_M = (0.020, 0.040, 0.060)
LAYOUT = {"n_targets": 90, "ring_step_deg": 15.0, "gap": 0.5}


def block_config(diameter_m):
    data = to_dict(load_synth_config(ROOT / "configs" / "synth_full.yaml"))
    data.pop("output")
    data["targets"]["dot_diameter_m"] = diameter_m
    data["layout"].update(LAYOUT)
    data["jobs"] = 1
    return synth_config(data)


def block(diameter_m, log=print):
    """The folder of the block with discs of `diameter_m`, rendered if not there yet."""
    folder = CACHE / f"d{round(diameter_m * 1000):d}"
    cfg = block_config(diameter_m)
    scene = build_scene(cfg)
    names = [scene.image_names[k] for k in IMAGES]
    paths = [image_path(folder / "images", n, cfg.render) for n in names]
    if all(p.is_file() for p in paths) and (folder / "truth" / "camera.json").is_file():
        return folder
    write_truth(scene, folder)
    for k, path in zip(IMAGES, paths):
        if not path.is_file():
            log(f"rendering {path.relative_to(ROOT)}")
            write_image(path, render_image(scene, k, jobs=1), cfg.render)
    return folder


if __name__ == "__main__":
    for d in DIAMETERS_M:
        block(d)
