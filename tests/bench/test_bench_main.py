"""`python -m bench NAME` replaces only its own section of bench/results.md."""

from bench.__main__ import _merged

OLD = ("# Benchmarks\n\n## A\n\nold a\n\n_bench_a: 1.0 s in all_\n\n"
       "## C\n\nc\n\n_bench_c: 2.0 s in all_\n")


def test_named_section_replaced_others_kept_in_module_order():
    new = ["## A\n\nnew a\n\n_bench_a: 3.0 s in all_\n", "## B\n\nb\n\n_bench_b: 4.0 s in all_\n"]
    merged = _merged(OLD, new)
    assert merged == [new[0], new[1], "## C\n\nc\n\n_bench_c: 2.0 s in all_\n"]
