"""Helpers of the scaling sweep and the tables: block sizes, ray caps, slopes, error text."""

import numpy as np
import pytest

from bench.peers.planar import opencv_error
from bench.peers.scaling import hall_block, measure
from bench.peers.tables import loglog_slope, markdown, num


def test_hall_block_sizes_and_ray_cap():
    obs, ref, truth = hall_block(6, 300, seed=1)
    counts = np.unique(obs.ids, return_counts=True)[1]
    assert counts.min() >= 2 and len(counts) == len(ref.ids) > 200
    assert set(obs.ids) == set(ref.ids)
    capped, _, _ = hall_block(6, 300, seed=1, rays=3)
    capped_counts = np.unique(capped.ids, return_counts=True)[1]
    assert capped_counts.max() == 3 and len(capped) < len(obs)
    assert np.all((obs.uv_px >= -0.5) & (obs.uv_px <= [truth.width_px, truth.height_px]))


def test_measure_small_case_converges():
    m = measure(5, 150)
    assert m["converged"] and m["iterations"] >= 1
    assert 0.07 < m["sigma0_px"] < 0.13 and m["peak_rss_mb"] > 0 and m["cpu_s"] > 0
    assert 0 < m["pair_fill"] <= 1 and m["adjust_peak_mb"] >= m["adjust_rss_mb"] >= 0


def test_loglog_slope_recovers_a_power_law():
    x = np.array([10, 20, 50, 100, 200.0])
    assert loglog_slope(x, 3.0 * x**1.7) == pytest.approx(1.7)
    assert np.isnan(loglog_slope([1.0], [2.0]))


def test_table_formatting():
    assert markdown(("a", "b"), [[1, 2]]).splitlines() == ["| a | b |", "|---|---|", "| 1 | 2 |"]
    assert num(float("nan")) == "-" and num(0.012345) == "0.0123" and num(2.5e-5) == "2.50e-05"


def test_opencv_error_is_short_and_names_the_function():
    text = ("OpenCV(5.1.0) /io/x.cpp:1: error: (-2:Unspecified error) in function "
            "'bool cv::internal::InitExtrinsics(const cv::Mat&, const cv::Mat&)'\n")
    assert opencv_error(text) == "InitExtrinsics: Unspecified error"


def test_peak_memory_is_the_fresh_process_own():
    """A child of a parent holding 300 MB reports its own peak, not the parent's (getrusage
    maxrss after fork + exec carried the parent's)."""
    import json

    from bench.peers.single_thread import run_module

    ballast = np.ones(300 * 2**20 // 8)  # 300 MB resident in this process
    out = json.loads(run_module("bench.peers.scaling", "5", "150").strip().splitlines()[-1])
    assert ballast.sum() > 0
    assert 0 < out["peak_rss_mb"] < 250 and out["adjust_rss_mb"] < 100
