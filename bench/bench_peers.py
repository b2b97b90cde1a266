"""Calibrators side by side on the same synthetic room observations: ours, cv2.fisheye,
cv2.omnidir and a hand-written scipy least_squares fit (bench/peers/compare.py).

Runs in a child process with one BLAS / OpenCV thread (bench/peers/single_thread.py).
Method: docs/benchmarks.md.
"""

from bench.peers.single_thread import run_module


def main() -> str:
    return run_module("bench.peers.compare")
