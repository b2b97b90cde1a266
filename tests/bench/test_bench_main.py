"""`python -m bench NAME` keeps the other sections of bench/results.md."""

from bench.__main__ import HEADER, _sections


def test_sections_split_at_their_timing_lines_and_join_back():
    text = (HEADER + "## A\n\ntable a\n\n_bench_a: 1.0 s in all_\n\n"
            "## B\n\n_not a timing line_\n\n_bench_b: 22.5 s in all_\n")
    sections = _sections(text)
    assert list(sections) == ["bench_a", "bench_b"]
    assert sections["bench_b"].startswith("## B") and "_not a timing line_" in sections["bench_b"]
    assert HEADER + "\n".join(sections.values()) == text


def test_docs_regenerated_below_the_marker(tmp_path, monkeypatch):
    from bench import __main__ as runner

    text = HEADER + "## A\n\nrow 1\n\n_bench_a: 1.0 s in all_\n"
    docs = tmp_path / "benchmarks.md"
    docs.write_text(f"# Benchmarks\n\nhand text\n\n{runner.MARKER}\n\nold numbers\n")
    monkeypatch.setattr(runner, "DOCS", docs)
    runner.write_docs(text)
    out = docs.read_text()
    assert out.startswith("# Benchmarks\n\nhand text\n\n" + runner.MARKER)
    assert "old numbers" not in out and "### A\n\nrow 1" in out
