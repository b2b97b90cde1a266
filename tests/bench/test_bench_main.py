"""bench/__main__.py: results.md sections replaced one module at a time, docs regenerated."""

from bench import __main__ as runner


def test_sections_round_trip_and_replace(tmp_path, monkeypatch):
    text = ("# Benchmarks\n\n## A\n\nrow 1\n\n_bench_a: 1.0 s in all_\n\n## B\n\nrow 2\n\n"
            "_bench_b: 2.5 s in all_\n")
    sections = runner.read_sections(text)
    assert list(sections) == ["bench_a", "bench_b"]
    assert "# Benchmarks\n\n" + "\n".join(sections.values()) == text
    docs = tmp_path / "benchmarks.md"
    docs.write_text(f"# Benchmarks\n\nhand text\n\n{runner.MARKER}\n\nold numbers\n")
    monkeypatch.setattr(runner, "DOCS", docs)
    runner.write_docs(text)
    out = docs.read_text()
    assert out.startswith("# Benchmarks\n\nhand text\n\n" + runner.MARKER)
    assert "old numbers" not in out and "### A\n\nrow 1" in out and "### B" in out
