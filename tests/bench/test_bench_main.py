"""`python -m bench NAME` replaces only its own sections of bench/results.md."""

from bench.__main__ import _replace_sections

TEXT = ("# Benchmarks\n\n## A\n\nold a\n\n_bench_a: 1.0 s in all_\n"
        "\n## B\n\nold b\n\n_bench_b: 2.0 s in all_\n")


def test_named_sections_replaced_in_place_others_kept_new_ones_appended():
    out = _replace_sections(TEXT, ["bench_b", "bench_c"],
                            ["## B\n\nnew b\n\n_bench_b: 3.0 s in all_\n",
                             "## C\n\nc\n\n_bench_c: 4.0 s in all_\n"])
    assert out == ("# Benchmarks\n\n## A\n\nold a\n\n_bench_a: 1.0 s in all_\n"
                   "\n## B\n\nnew b\n\n_bench_b: 3.0 s in all_\n"
                   "\n## C\n\nc\n\n_bench_c: 4.0 s in all_\n")
    first = _replace_sections(TEXT, ["bench_a"], ["## A\n\nnew a\n\n_bench_a: 5.0 s in all_\n"])
    assert first.startswith("# Benchmarks\n\n## A\n\nnew a\n\n_bench_a: 5.0 s in all_\n\n## B")
