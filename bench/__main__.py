"""Run every benchmark module bench/bench_*.py (each has `main() -> str`, a markdown section),
print the sections and write them to bench/results.md; the end of docs/benchmarks.md (after
its marker line) is regenerated from results.md, so the docs quote only measured numbers.

`python -m bench NAME ...` runs only the named modules (e.g. `python -m bench synth`) and
replaces their sections in bench/results.md, keeping the others.
"""

import importlib
import pkgutil
import re
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent
HEADER = "# Benchmarks\n\n"
# Each section ends with its timing line, "_bench_NAME: 12.3 s in all_".
END = re.compile(r"^_(bench_\w+): .* in all_$", re.MULTILINE)


def _sections(text):
    """{module name: section text} of a results.md, in file order."""
    out, start = {}, len(HEADER) if text.startswith(HEADER) else 0
    for match in END.finditer(text):
        out[match.group(1)] = text[start:match.end()].strip("\n") + "\n"
        start = match.end()
    return out


DOCS = HERE.parent / "docs" / "benchmarks.md"
MARKER = "<!-- generated from bench/results.md by python -m bench: do not edit below -->"


def _write(sections):
    text = HEADER + "\n".join(sections.values())
    (HERE / "results.md").write_text(text, encoding="utf-8")
    write_docs(text)


def write_docs(results_text):
    """docs/benchmarks.md up to its marker, then results.md with headings one level down."""
    if not DOCS.exists() or MARKER not in DOCS.read_text(encoding="utf-8"):
        return
    head = DOCS.read_text(encoding="utf-8").split(MARKER)[0]
    body = re.sub(r"^(#+) ", r"#\1 ", results_text[len(HEADER):], flags=re.MULTILINE)
    DOCS.write_text(head + MARKER + "\n\n" + body, encoding="utf-8")


def main(argv):
    names = sorted(m.name for m in pkgutil.iter_modules([str(HERE)]) if m.name.startswith("bench_"))
    if argv:
        names = [n for n in names if n.removeprefix("bench_") in argv]
    path = HERE / "results.md"
    sections = _sections(path.read_text(encoding="utf-8")) if argv and path.exists() else {}
    for name in names:
        start = time.perf_counter()
        module = importlib.import_module(f"bench.{name}")
        text = module.main().rstrip()
        sections[name] = f"{text}\n\n_{name}: {time.perf_counter() - start:.1f} s in all_\n"
        print(sections[name], flush=True)
    _write(dict(sorted(sections.items())))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
