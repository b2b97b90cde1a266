"""Double sphere and EUCM exports (Kalibr camchain): fitted past 180 degrees with an honest
fit error, read back by `fisheye diff`, and their equations self-consistent."""

import json

import numpy as np
import pytest
import yaml

from pipeline.camera import Camera, incidence_angle, parameter_vector
from pipeline.cli import main as cli_main
from pipeline.quality.diff import projection_diff
from pipeline.use.kalibr import read_camchain
from pipeline.use.unified import UnifiedCamera, fit_unified

# An ideal equisolid lens on a sensor that holds a 190-degree circle: ds and eucm fit it well.
LENS = Camera("equisolid", 1600, 1200, 0.005, parameter_vector(c=2.6, x0=0.01, y0=-0.02))


@pytest.mark.parametrize("model, extra", [("ds", (-0.2, 0.6)), ("eucm", (0.65, 1.1))])
def test_unproject_inverts_project_past_90_degrees(model, extra):
    camera = UnifiedCamera(model, 1600, 1200, extra, (400.0, 401.0, 800.0, 600.0))
    rng = np.random.default_rng(0)
    uv = rng.uniform([0, 0], [1599, 1199], (500, 2))
    rays, ok = camera.unproject_px(uv)
    assert ok.mean() > 0.5
    back, seen = camera.project_px(rays[ok])
    assert seen.all() and np.allclose(back, uv[ok], atol=1e-6)
    assert np.degrees(incidence_angle(rays[ok])).max() > 90.0


# Double sphere nearly holds an equisolid lens; EUCM (one sphere, an ellipsoid) less so.
@pytest.mark.parametrize("model, rms_px, max_px", [("ds", 0.1, 0.5), ("eucm", 0.5, 1.5)])
def test_fit_holds_a_190_degree_field(model, rms_px, max_px):
    fit = fit_unified(LENS, model, 95.0)
    assert fit.max_incidence_deg == 95.0 and fit.n_rays > 1000
    assert fit.fit_rms_px < rms_px and fit.fit_max_px < max_px
    dmap = projection_diff(LENS, fit, 95.0, 40)
    assert dmap.rms_px == pytest.approx(fit.fit_rms_px, rel=0.3, abs=0.005)


def _results(tmp_path):
    from tests.use.scenes import write_results

    path = tmp_path / "results.json"
    write_results(path, LENS)
    data = json.loads(path.read_text())
    data["max_incidence_deg"] = 95.0
    path.write_text(json.dumps(data))
    return path


def test_camchain_export_and_diff_back(tmp_path, capsys):
    results = _results(tmp_path)
    out = tmp_path / "camchain.yaml"
    assert cli_main(["export", str(results), "--to", "ds", "--out", str(out)]) == 0
    cam = yaml.safe_load(out.read_text())["cam0"]
    assert cam["camera_model"] == "ds" and len(cam["intrinsics"]) == 6
    assert cam["resolution"] == [1600, 1200] and cam["distortion_model"] == "none"
    assert cam["fov_deg"] == pytest.approx(190.0)
    back = read_camchain(out)
    assert back.model == "ds" and back.max_incidence_deg == pytest.approx(95.0)
    assert cli_main(["diff", str(results), str(out), "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "diff.json").read_text())
    assert summary["max_incidence_deg"] > 90.0
    assert summary["rms_px"] == pytest.approx(cam["fit_rms_px"], rel=0.3, abs=0.005)


def test_fit_beyond_tolerance_is_refused(tmp_path, capsys):
    results = _results(tmp_path)
    assert cli_main(["export", str(results), "--to", "eucm", "--out", str(tmp_path / "e.yaml"),
                     "--tolerance-px", "1e-6"]) == 1
    err = capsys.readouterr().err.strip()
    assert "misses our model" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "e.yaml").exists()


def test_bad_camchain_exit_2(tmp_path, capsys):
    results = _results(tmp_path)
    bad = tmp_path / "bad.yaml"
    bad.write_text("cam0: {camera_model: omni, intrinsics: [1, 2, 3, 4, 5]}\n")
    assert cli_main(["diff", str(results), str(bad)]) == 2
    assert "camera_model 'omni' is not supported" in capsys.readouterr().err
