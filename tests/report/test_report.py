"""The HTML report: residuals recomputed from files, tables, figures, and a browser's view."""

import base64
import re
import shutil

import numpy as np
import pytest

from pipeline.report.html import write_report
from pipeline.report.residuals import compute_residuals
from pipeline.report.tables import comparison_markdown
from tests.report.block import make_block


def test_residuals_recover_the_injected_noise():
    results, obs = make_block(np.random.default_rng(1), noise_px=0.1)
    res = compute_residuals(results, obs)
    assert len(res.ids) == len(obs) - 1  # the listed outlier is left out
    per_axis = res.residual_px.std(axis=0)
    assert np.all((per_axis > 0.09) & (per_axis < 0.11))
    assert res.incidence_deg.max() > 60 and res.incidence_deg.min() >= 0


def test_comparison_markdown_lays_out_models_against_parameter_sets():
    rows = [
        {"adjustment": "bundle", "model": m, "parameter_set": s, "sigma0_px": k + j / 10,
         "rms_X_mm": 0.1, "rms_Y_mm": 0.1, "rms_Z_mm": 0.2, "converged": True}
        for k, m in enumerate(("equisolid", "equidistant")) for j, s in enumerate(("io", "+A"))
    ]
    text = comparison_markdown(rows)
    assert "| parameters | equidistant | equisolid |" in text
    assert "| +A | 1.1000 / 0.100, 0.100, 0.200 | 0.1000 / 0.100, 0.100, 0.200 |" in text


def _decoded_images(text):
    return [base64.b64decode(m) for m in re.findall(r'src="data:image/\w+;base64,([^"]+)"', text)]


def test_report_is_self_contained_with_decodable_figures(tmp_path):
    results, obs = make_block(np.random.default_rng(2))
    path = write_report(tmp_path / "report.html", results, obs)
    text = path.read_text(encoding="utf-8")
    images = _decoded_images(text)
    assert len(images) == 3 + len(results.images)
    assert all(img.startswith(b"\x89PNG") for img in images)
    assert "A1" in text and "-0.930" in text and "img_02" in text
    assert "http" not in text  # nothing fetched from elsewhere


CHROMIUM = shutil.which("chromium")
CHROMEDRIVER = shutil.which("chromedriver")


@pytest.mark.skipif(not (CHROMIUM and CHROMEDRIVER),
                    reason="needs Debian's chromium and chromium-driver (.ci/run installs them)")
def test_report_in_headless_chromium(tmp_path):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    results, obs = make_block(np.random.default_rng(3))
    path = write_report(tmp_path / "report.html", results, obs)
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync",
                 f"--user-data-dir={tmp_path / 'profile'}"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        driver.set_window_size(1200, 900)
        driver.get(path.as_uri())
        counts = driver.execute_script(
            "const imgs = [...document.images];"
            "return [imgs.length, imgs.filter(i => i.complete && i.naturalWidth > 0).length];")
        logs = [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
        driver.save_screenshot(str(tmp_path / "first_screen.png"))
    finally:
        driver.quit()
    assert counts[0] == 3 + len(results.images) and counts[1] == counts[0]
    assert logs == []
