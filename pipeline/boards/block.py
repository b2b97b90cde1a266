"""Calibration on boards (input.boards, no reference): start, rigid-board bundle, dots, scale.

coded targets (identified by their markers) on boards of known layout -> pipeline.boards.start
(images resected on boards, boards chained into the datum board's frame) -> the bundle with
every other board a rigid body of unknown pose (pipeline/adjust/rigid.py) -> with discs that
carry no id, each board's uncoded dots named through the adjusted block
(pipeline.boards.identify) and the bundle again with them. The layouts are in metres, so the
block is: results.json says "scale": "boards". Targets on no board (loose coded targets) are
tie points.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from pipeline.adjust import eccentricity, flex
from pipeline.adjust.engine import adjust
from pipeline.adjust.unsurveyed import RMS_FLOOR_PX, points_table
from pipeline.boards.identify import board_poses, name_dots, placed, with_named
from pipeline.boards.start import board_start
from pipeline.errors import InputError
from pipeline.io import Reference
from pipeline.results import Results


@dataclass(frozen=True)
class OnBoards:
    results: Results       # with survey: "scale" "boards", "boards" (docs/unsurveyed.md)
    points: Reference      # points.csv
    result: object         # the final AdjustmentResult
    start: object          # the pipeline.boards.start.BoardStart
    observations: object   # the input plus the named uncoded dots (observations.csv)
    adjusted: object       # those observations as adjusted (eccentricity-corrected if it was)


def _settings(settings):
    if settings.mode != "bundle":
        raise InputError("adjustment.mode resection needs input.reference; with input.boards "
                         "use mode bundle")
    # The datum is the datum board (its layout fixed); adjustment.datum does not apply.
    return dataclasses.replace(settings, datum="control")


def _flexed(layout, settings):
    """The table of the boards whose flex the bundle estimates (adjustment.board_flex)."""
    return layout if settings.board_flex == "paraboloid" else None


def _reference(layout, poses, datum):
    ids, xyz = placed(layout, poses)
    board = {p: b for p, b in zip(layout.ids, layout.board)}
    roles = tuple("control" if board[p] == datum else "tie" for p in ids)
    return Reference(ids, xyz, np.full((len(ids), 3), np.nan), roles)


def _summary(start, result, poses, layout, named):
    used = set(result.point_ids)
    bends = flex.estimates(result.layout, result.state, result.cov)
    boards = {}
    for name in layout.names:
        ids, _ = layout.of(name)
        entry = {"images": len(start.images.get(name, ())),
                 "targets_adjusted": sum(p in used for p in ids), "targets": len(ids)}
        if name in poses:
            entry["rotation"] = [[float(x) for x in row] for row in poses[name][0]]
            entry["translation_m"] = [float(x) for x in poses[name][1]]
        if name in bends:
            entry["flex_m"] = bends[name]
        boards[name] = entry
    out = {"datum": start.datum, "boards": boards, "left_out": list(start.left_out)}
    if named is not None:
        out["dots_named"] = named
    return out


def start_values(result, layout, poses, datum):
    """Start values for another bundle: every target of a posed board at its layout placed
    by the pose (exactly rigid, as rigid.attach needs), the other adjusted points as they
    are."""
    placed = _reference(layout, poses, datum)
    on = set(placed.ids)
    loose = [k for k, p in enumerate(result.point_ids) if p not in on]
    return Reference(placed.ids + tuple(result.point_ids[k] for k in loose),
                     np.vstack([placed.xyz_m, result.points_m[loose]]),
                     np.full((len(on) + len(loose), 3), np.nan),
                     placed.roles + ("tie",) * len(loose))


def _poses(result, layout, start):
    """board_poses, but the datum board's pose is the frame itself: not fitted, since with
    adjustment.board_flex its adjusted targets are its layout bent, not placed."""
    return {**board_poses(result, layout), start.datum: start.poses[start.datum]}


def rigid_of(layout, poses, datum):
    """{id: board} of every board with a pose but the datum board."""
    return {p: b for p, b in zip(layout.ids, layout.board) if b in poses and b != datum}


def adjust_on_boards(observations, layout, camera_cfg, settings, unidentified=None,
                     match_gate=4.0, rng=None, targets=None):
    """OnBoards of io.Observations on a boards.table.BoardLayout with the nominal
    config.CameraConfig and config.AdjustmentConfig; `unidentified` (observations form,
    provisional ids) are discs without id, named through the boards after the first bundle
    with a gate of match_gate x its residual RMS (at least RMS_FLOOR_PX). With
    config.TargetsConfig `targets` the final bundle corrects the eccentricity of the discs
    (targets.eccentricity auto; the layouts are in metres, so d means what it says)."""
    settings = _settings(settings)
    start = board_start(observations, layout, camera_cfg, rng=rng)
    bend = _flexed(layout, settings)
    dots = unidentified is not None and len(unidentified) > 0
    # With dots to name, the first bundle has a board's coded targets alone (a dozen on a
    # sheet): too few for its flex (std of mm), which then crawls; the boards bend after.
    result = adjust(observations, start.reference, camera_cfg, settings, boards=start.rigid,
                    flex=None if dots else bend)
    poses, named = _poses(result, layout, start), None
    if dots:
        rms = float(np.sqrt(np.mean(np.sum(result.residuals_px**2, axis=1))))
        gate = match_gate * max(rms, RMS_FLOOR_PX)
        known = set(zip(observations.images, observations.ids))
        found = name_dots(result, layout, poses, unidentified, known, camera_cfg, gate)
        named = {"discs": len(unidentified), "named": len(found.ids),
                 "ambiguous_left": found.n_ambiguous, "gate_px": gate}
        if len(found.ids):
            observations = with_named(observations, unidentified, found)
            reference = start_values(result, layout, poses, start.datum)
            # Every board with a pose now, also one that no image resected on but whose
            # coded targets the first bundle intersected as tie points.
            result = adjust(observations, reference, camera_cfg, settings, initial=result,
                            boards=rigid_of(layout, poses, start.datum), flex=bend)
            poses = _poses(result, layout, start)
    if bend is not None and result.layout.flex is None:  # no dot named: bend them now
        result = adjust(observations, start_values(result, layout, poses, start.datum),
                        camera_cfg, settings, initial=result,
                        boards=rigid_of(layout, poses, start.datum), flex=bend)
        poses = _poses(result, layout, start)
    correction, adjusted = None, observations
    if targets is not None and eccentricity.enabled(targets, settings):
        reference = start_values(result, layout, poses, start.datum)
        result, correction = eccentricity.adjust_with_eccentricity(
            observations, reference, camera_cfg, settings, targets.dot_diameter_m, first=result,
            boards=rigid_of(layout, poses, start.datum), flex=bend)
        adjusted = eccentricity.corrected_observations(observations, correction.offsets_px)
    typed = eccentricity.with_eccentricity(result, correction)
    data = typed.to_json()
    data.pop("check_points", None)  # the datum board's layout is no independent check
    data["scale"] = "boards"
    data["boards"] = _summary(start, result, poses, layout, named)
    results = dataclasses.replace(Results.from_json(data, "board results"),
                                  residual_table=typed.residual_table)
    return OnBoards(results, points_table(data), result, start, observations, adjusted)
