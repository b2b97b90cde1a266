"""Boards: rigid target carriers of known layout and unknown pose (docs/unsurveyed.md, Boards).

table.py reads boards.csv into a BoardLayout (the generic layout table: board -> ids -> xyz in
the board's own frame); start.py orients images on boards and chains the boards into one frame;
identify.py names a board's uncoded dots through its coded ones; block.py runs the whole
calibration; the adjustment treats every board but the datum board as a rigid body
(pipeline/adjust/rigid.py); sheet.py designs the printed board sheets.

Feeding another kind of board (a ChArUco board's corners, ids c<N>):

    layout = BoardLayout.from_rows(["charuco"] * n, ids, xyz_m)        # board frame, metres
    outcome = adjust_on_boards(observations, layout, camera_cfg, adjustment_cfg)
    outcome.results / outcome.points / outcome.result (the AdjustmentResult)

`layout.merged(other)` combines it with boards.csv. Observations carry the board's ids;
adjust_on_boards needs no reference. Lower level: board_start(observations, layout,
camera_cfg) gives the start Reference and the {id: board} map of the rigid boards, and
pipeline.adjust.engine.adjust(observations, start.reference, camera_cfg, settings with
datum control, boards=start.rigid) the bundle.
"""
