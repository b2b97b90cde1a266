"""Synthetic block rendering speed: full-size 4500 x 3000 images of configs/synth_full.yaml.

Budget (issue 3): one full-size image in under 60 s on the 2-core machine, sensor model and
file writing included.
"""

import os
import tempfile
import time
from pathlib import Path

from pipeline.synth import build_scene, load_synth_config, render_image
from pipeline.synth.render import resolve_jobs
from pipeline.synth.sensor import image_path, write_image

ROOT = Path(__file__).resolve().parents[1]
CASES = (("synth_full", 0), ("synth_full", 3), ("synth_default", 0))


def _time_image(config_name, index, folder):
    cfg = load_synth_config(ROOT / "configs" / f"{config_name}.yaml")
    start = time.perf_counter()
    scene = build_scene(cfg)
    image = render_image(scene, index)
    rendered = time.perf_counter()
    path = write_image(image_path(folder, f"{config_name}_{index}", cfg.render), image,
                       cfg.render)
    done = time.perf_counter()
    return (cfg.camera.width_px, cfg.camera.height_px, cfg.render.format, rendered - start,
            done - rendered, os.path.getsize(path) / 1e6)


def main():
    lines = ["## Synthetic rendering (pipeline/synth)", "",
             f"{resolve_jobs(0)} render processes; load average before: "
             f"{os.getloadavg()[0]:.1f} (other jobs on the machine slow every figure).", "",
             "| config | image | size px | format | render s | write s | total s | MB |",
             "|---|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as folder:
        for name, index in CASES:
            w, h, fmt, render_s, write_s, mb = _time_image(name, index, folder)
            lines.append(f"| {name} | img_{index:02d} | {w} x {h} | {fmt} | {render_s:.1f} | "
                         f"{write_s:.1f} | {render_s + write_s:.1f} | {mb:.1f} |")
    lines += ["", "Budget: a full-size 4500 x 3000 image in < 60 s (render includes the scene, "
              "ray tracing, anti-aliasing, blur, noise and quantisation)."]
    return "\n".join(lines)


if __name__ == "__main__":
    print(main())
