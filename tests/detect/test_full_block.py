"""The issue's targets on the full-size block (build/synth_full, `make synth`); slow."""

from pathlib import Path

import numpy as np
import pytest

from pipeline import config, io
from pipeline.camera import nominal_camera
from pipeline.detect.detector import detect
from pipeline.detect.imageio import read_green
from pipeline.match.identify import identify

BLOCK = Path(__file__).resolve().parents[2] / "build" / "synth_full"


@pytest.mark.slow
@pytest.mark.skipif(not (BLOCK / "truth" / "observations.csv").is_file(),
                    reason="needs the full-size block: make synth")
def test_full_size_block_targets():
    cfg = config.load(BLOCK / "config.yaml")
    ref = io.read_reference(BLOCK / "reference.csv")
    truth = io.read_observations(BLOCK / "truth" / "observations.csv")
    errors, incidence, visible, found = [], [], 0, 0
    for path in sorted((BLOCK / "images").glob("img_*"))[:4]:
        tr = truth.subset([i == path.stem for i in truth.images])
        det = detect(read_green(path), cfg.targets)
        ident = identify(det.uv_px, det.marker_ids, ref, nominal_camera(cfg.camera),
                         cfg.targets, rng=np.random.default_rng(0))
        assert ident.ok, ident.message
        where = {pid: k for k, pid in enumerate(tr.ids)}
        inc = np.array(tr.extra["incidence_deg"], float)
        for d, pid in zip(det.accepted, ident.ids):
            if pid is not None:
                assert pid in where, f"{path.stem}: id {pid} is not visible there"
                errors.append(np.hypot(*(d.uv_px - tr.uv_px[where[pid]])))
                incidence.append(inc[where[pid]])
        got = {pid for pid in ident.ids if pid is not None}
        visible += int((inc < 85).sum())
        found += sum(pid in got for pid, a in zip(tr.ids, inc) if a < 85)
    e, a = np.array(errors), np.array(incidence)
    assert e.max() < 0.15                      # no wrong id, no outlier
    assert np.sqrt(np.mean(e[a < 60] ** 2)) <= 0.025
    assert np.sqrt(np.mean(e**2)) <= 0.035
    assert found / visible >= 0.98
