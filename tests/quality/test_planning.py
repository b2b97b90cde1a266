"""docs/uncertainty.md's planning advice, tested: images that put the target field at the edge
of the image circle shrink the uncertainty there."""

from bench.bench_uncertainty import RINGS, planning_rings


def test_edge_images_shrink_the_outer_ring():
    _, field_before, before = planning_rings(edge_images=False)
    _, field_after, after = planning_rings(edge_images=True)
    outer = RINGS.index((80, 95))
    assert field_before < 80 < field_after  # the face-on block never saw the outer ring
    assert after[outer] < 0.5 * before[outer]
    assert all(a < b for a, b in zip(after, before))  # and the whole map shrinks
