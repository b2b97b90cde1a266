"""Detection on a Dask cluster (executor: dask) gives exactly what local processes give."""

import pytest

from pipeline import config, io
from pipeline.workflow.measure import detect_to_folder
from tests.workflow.test_run import ROOT


def _config(tmp_path, **top):
    text = (f"camera: {{width_px: 3000, height_px: 2000, pixel_size_mm: 0.012}}\n"
            f"targets: {{dot_diameter_m: 0.03}}\n"
            f"input: {{images: '{ROOT}/sample_images/images/img_0[0-1].jpg', "
            f"reference: {ROOT}/sample_images/reference.csv}}\n")
    text += "".join(f"{k}: {v}\n" for k, v in top.items())
    path = tmp_path / f"{top.get('executor', 'local')}.yaml"
    path.write_text(text, encoding="utf-8")
    return config.load(path)


def test_dask_local_cluster_matches_local_processes(tmp_path):
    distributed = pytest.importorskip("distributed")
    detect_to_folder(_config(tmp_path, jobs=2), tmp_path / "local", progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        cfg = _config(tmp_path, executor="dask", scheduler=cluster.scheduler_address)
        detect_to_folder(cfg, tmp_path / "dask", progress=False)
    local = io.read_observations(tmp_path / "local" / "observations.csv")
    remote = io.read_observations(tmp_path / "dask" / "observations.csv")
    assert len(local) > 200 and set(local.image_names()) == {"img_00", "img_01"}
    assert (local.images, local.ids) == (remote.images, remote.ids)
    assert (local.uv_px == remote.uv_px).all()
