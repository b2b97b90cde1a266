"""The results.json codec: what the adjustment writes reads back unchanged, strictly."""

import json
from dataclasses import replace

import numpy as np
import pytest

from pipeline import results
from pipeline.adjust import adjust
from pipeline.config import AdjustmentConfig
from pipeline.errors import InputError
from pipeline.report.residuals import compute_residuals
from tests.blocks import room_block

FAST = AdjustmentConfig(max_iterations=30)


@pytest.fixture(scope="module")
def adjusted():
    block = room_block(np.random.default_rng(5), noise_px=0.2)
    return (adjust(block.observations, block.reference, block.camera, FAST).results(),
            block.observations)


def test_written_results_read_back_to_the_same_bytes(adjusted, tmp_path):
    res, _ = adjusted
    path = tmp_path / "results.json"
    results.write(path, res)
    again = results.read(path)
    assert again == res  # every field, the residual table aside (it is not in the file)
    results.write(tmp_path / "again.json", again)
    assert (tmp_path / "again.json").read_bytes() == path.read_bytes()


def test_written_points_are_the_json_encoders_text(adjusted, tmp_path):
    """results.write formats the points table itself: the text json.dumps would write, for
    ids and roles that need escaping too, and the same error for a non-finite value."""
    res, _ = adjusted
    ids = list(res.points)
    odd = {ids[0]: 'say "hi", \\ \u00e9\u4e2d', ids[1]: "tab\there"}
    table = res.points
    renamed = type(table)([odd.get(i, i) for i in ids], table.xyz_m, table.std_m,
                          ["check" if k == 1 else r for k, r in enumerate(table.roles)])
    res = replace(res, points=renamed)
    results.write(tmp_path / "results.json", res)
    text = (tmp_path / "results.json").read_text(encoding="utf-8")
    assert text == json.dumps(res.to_json(), allow_nan=False, separators=(",", ":"))
    assert json.loads(text)["points"][odd[ids[0]]]["role"] == table.roles[0]
    xyz = table.xyz_m.copy()
    xyz[2, 1] = np.nan
    bad = replace(res, points=type(table)(table.ids, xyz, table.std_m, table.roles))
    with pytest.raises(ValueError, match="JSON compliant"):
        results.write(tmp_path / "bad.json", bad)


def test_the_files_residuals_are_the_adjustments(adjusted, tmp_path):
    res, obs = adjusted
    results.write(tmp_path / "results.json", res)
    held, recomputed = compute_residuals(res, obs), compute_residuals(
        results.read(tmp_path / "results.json"), obs)
    assert list(held.ids) == list(recomputed.ids)
    # 1e-8 px: the room block has stations at the omega-phi-kappa gimbal lock, where the
    # angles in the file carry the rotation to ~2e-12 rad only (~2e-9 px at c = 1000 px).
    np.testing.assert_allclose(held.residual_px, recomputed.residual_px, atol=1e-8)
    assert 0.15 < held.rms_px() / np.sqrt(2) < 0.25  # the injected 0.2 px per axis


def _first(mapping):
    return next(iter(mapping.values()))


@pytest.mark.parametrize("key, holder", [
    ("sigma0_px", lambda d: d), ("per_image", lambda d: d["interior"]),
    ("model", lambda d: d["camera"]), ("role", lambda d: _first(d["points"])),
    ("kappa", lambda d: _first(d["images"])), ("std", lambda d: d["interior"]["common"]["c"]),
])
def test_a_missing_key_names_the_file_and_the_key(adjusted, tmp_path, key, holder):
    data = adjusted[0].to_json()
    del holder(data)[key]
    file = tmp_path / "results.json"
    file.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(InputError, match=rf"^{file}: .*'{key}'"):
        results.read(file)


def test_the_point_table_is_the_mapping_of_object_points(adjusted):
    res, _ = adjusted
    table = res.points
    assert isinstance(table, results.PointTable)
    pid = table.ids[7]
    point = table[pid]
    assert isinstance(point, results.ObjectPoint) and point.role == table.roles[7]
    assert [e.value for e in point.xyz] == table.xyz_m[7].tolist()
    as_dict = {p: table[p] for p in table}
    assert results.PointTable.from_points(as_dict) == table
    assert table.to_json() == {p: o.to_json() for p, o in as_dict.items()}


@pytest.mark.parametrize("bad, match", [
    (lambda p: p["X"].update(value="1.0"), r"X\.value: expected a finite number"),
    (lambda p: p["Y"].update(std=True), r"Y\.std: expected a finite number"),
    (lambda p: p.pop("Z"), r"missing key 'Z'"),
])
def test_a_bad_point_entry_names_the_point_and_the_value(adjusted, tmp_path, bad, match):
    data = adjusted[0].to_json()
    pid = list(data["points"])[3]
    bad(data["points"][pid])
    file = tmp_path / "results.json"
    file.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(InputError, match=rf"^{file}: points\.{pid}.*{match}"):
        results.read(file)


def test_check_point_offsets_are_a_mapping_written_as_the_encoders_text(adjusted):
    res, _ = adjusted
    offsets = res.check_points["points"]
    assert isinstance(offsets, results.PointOffsets) and len(offsets) == res.check_points["n"]
    pid = offsets.ids[3]
    assert offsets[pid] == dict(zip(("dX", "dY", "dZ"), offsets.d_mm[3].tolist()))
    odd = results.PointOffsets(['a"b', "c,d\u00e9"], [[1.0, -2.5, 1e-300], [0.1, 0.2, 3e20]])
    assert odd.json_text() == json.dumps(odd.to_json(), separators=(",", ":"))
    assert json.loads(json.dumps(res.to_json()))["check_points"]["points"][pid]["dZ"] \
        == offsets.d_mm[3, 2]
    with pytest.raises(ValueError, match="JSON compliant"):
        results.PointOffsets(["a"], [[1.0, np.inf, 0.0]]).json_text()


def test_a_value_that_is_no_json_is_the_encoders_error(adjusted, tmp_path):
    res, _ = adjusted
    with pytest.raises(TypeError, match="ndarray is not JSON serializable"):
        results.write(tmp_path / "bad.json", replace(res, warnings=(np.zeros(2),)))
