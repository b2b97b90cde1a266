"""The estimates of pipeline/limits.py against measured peaks, and what fits a budget, for
`python -m bench faults`."""


import numpy as np

from bench.faults_harness import SAMPLE, fisheye, image_config, write_yaml


def _write_block(folder, block, name):
    from pipeline import io

    io.write_observations(folder / f"{name}_obs.csv", block.observations)
    io.write_reference(folder / f"{name}_ref.csv", block.reference)
    camera = block.camera
    data = {"camera": {"width_px": camera.width_px, "height_px": camera.height_px,
                       "pixel_size_mm": camera.pixel_size_mm, "model": camera.model},
            "input": {"observations": str(folder / f"{name}_obs.csv"),
                      "reference": str(folder / f"{name}_ref.csv")},
            "adjustment": {"mode": "resection" if len(block.image_names) == 1 else "bundle",
                           "outlier_rejection": False},
            "output": {"dir": str(folder / name)}}
    return write_yaml(folder / f"{name}.yaml", data), len(block.observations)


def _scale_block():
    """The 1,000-image, 1.2 million observation block of bench_scaling_target (the largest
    an estimate has to hold for), in the form _write_block takes."""
    from types import SimpleNamespace

    from bench.peers.scaling import hall_block

    obs, ref, truth = hall_block(1000, 200_000, rays=6)
    return SimpleNamespace(observations=obs, reference=ref, camera=truth,
                           image_names=obs.image_names())


def estimates_against_peaks(tmp):
    """Each estimate of pipeline/limits.py beside the measured peak of the same work."""
    import cv2

    from pipeline import limits
    from tests.blocks import (
        TRUTH_PARAMS,
        box_points,
        hall_block,
        make_block,
        room_block,
        room_exteriors,
    )

    base = limits.WORKER_BASE_BYTES
    rows = []
    for scale in (1, 2):
        folder = tmp / f"detect_x{scale}"
        (folder / "images").mkdir(parents=True)
        image = cv2.imread(str(SAMPLE / "images" / "img_03.jpg"))
        if scale != 1:
            image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
        cv2.imwrite(str(folder / "images" / "img_03.png"), image)
        height, width = image.shape[:2]
        camera = {"width_px": width, "height_px": height, "pixel_size_mm": 0.012 / scale}
        config = image_config(folder, folder / "out", images=folder / "images", jobs=1,
                              camera=camera, targets={"dot_diameter_m": 0.03})
        outcome = fisheye(["detect", config])
        need = limits.DETECT_BYTES_PER_PX * width * height + base
        rows.append([f"detect one {width} x {height} px image", need / 2**20,
                     outcome.peak_mb, outcome.seconds, outcome.code])
    rng = np.random.default_rng(1)
    room = room_block(rng)
    one = make_block(rng, box_points(rng, 100_000, (4.0, 5.0, 3.0)), room_exteriors()[:1],
                     TRUTH_PARAMS, room.camera, 0.1, min_rays=1)
    for name, block in (("resection", one), ("bundle", hall_block(rng)),
                        ("bundle", _scale_block())):
        config, n = _write_block(tmp, block, name)
        outcome = fisheye(["adjust", config])
        need = limits.ADJUST_BYTES_PER_OBSERVATION * n + base
        rows.append([f"{name} of {n} observations ({len(block.image_names)} images)",
                     need / 2**20, outcome.peak_mb, outcome.seconds, outcome.code])
    from tests.use.scenes import write_results
    from tests.use.test_export import NARROW

    results = write_results(tmp / "narrow.json", NARROW)
    image = tmp / "narrow.png"
    cv2.imwrite(str(image), np.full((NARROW.height_px, NARROW.width_px, 3), 128, np.uint8))
    side = 6000
    outcome = fisheye(["rectify", results, image, "--view", "perspective", "--size", side, side,
                       "--out", tmp / "views"])
    need = limits.RECTIFY_BYTES_PER_PX * side * side + base
    rows.append([f"rectify a {side} x {side} px view", need / 2**20, outcome.peak_mb,
                 outcome.seconds, outcome.code])
    return [[what, f"{need:.0f}", f"{peak:.0f}", f"{seconds:.1f}", code]
            for what, need, peak, seconds, code in rows]


def largest_within(budgets_gb=(4, 16)):
    """What fits a budget by the estimates of pipeline/limits.py."""
    from pipeline import limits

    rows = []
    for gb in budgets_gb:
        free = gb * 2**30 - limits.WORKER_BASE_BYTES
        image_px = free / limits.DETECT_BYTES_PER_PX
        view_px = free / limits.RECTIFY_BYTES_PER_PX
        rows.append([f"{gb} GB", f"{image_px / 1e6:.0f} Mpx ({image_px ** 0.5:.0f} px square)",
                     f"{free / limits.ADJUST_BYTES_PER_OBSERVATION:,.0f}",
                     f"{min(view_px ** 0.5, 30000):.0f} px square"])
    return rows
