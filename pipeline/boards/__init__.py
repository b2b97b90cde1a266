"""Boards: rigid target carriers of known layout and unknown pose (docs/unsurveyed.md, Boards).

table.py reads boards.csv into a BoardLayout (the generic layout table: board -> ids -> xyz in
the board's own frame); start.py orients images on boards and chains the boards into one frame;
identify.py names a board's uncoded dots through its coded ones; the adjustment treats every
board but the datum board as a rigid body (pipeline/adjust/rigid.py).
"""
