"""Run every benchmark module bench/bench_*.py (each has `main() -> str`, a markdown section),
print the sections and write them to bench/results.md; the end of docs/benchmarks.md (after
its marker line) is regenerated from results.md, so the docs quote only measured numbers.

`python -m bench NAME ...` runs only the named modules (e.g. `python -m bench synth`) and
replaces their sections in results.md, keeping the others.
"""

import importlib
import pkgutil
import re
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent
RESULTS = HERE / "results.md"
DOCS = HERE.parent / "docs" / "benchmarks.md"
MARKER = "<!-- generated from bench/results.md by python -m bench: do not edit below -->"
FOOTER = re.compile(r"^_(bench_\w+): [\d.]+ s in all_$", re.M)


def read_sections(text):
    """{module name: its section text, footer included} of a results.md, in file order."""
    sections, start = {}, text.find("\n\n") + 2 if text.startswith("# ") else 0
    for match in FOOTER.finditer(text):
        sections[match.group(1)] = text[start:match.end()].strip("\n") + "\n"
        start = match.end()
    return sections


def write_docs(results_text):
    """docs/benchmarks.md up to its marker, then results.md with headings one level down."""
    if not DOCS.exists():
        return
    docs = DOCS.read_text(encoding="utf-8")
    if MARKER not in docs:
        return
    body = re.sub(r"^(#+) ", r"#\1 ", results_text.split("\n", 2)[2], flags=re.M)
    DOCS.write_text(docs.split(MARKER)[0] + MARKER + "\n\n" + body, encoding="utf-8")


def main(argv):
    names = sorted(m.name for m in pkgutil.iter_modules([str(HERE)]) if m.name.startswith("bench_"))
    if argv:
        names = [n for n in names if n.removeprefix("bench_") in argv]
    sections = read_sections(RESULTS.read_text(encoding="utf-8")) if RESULTS.exists() else {}
    for name in names:
        start = time.perf_counter()
        module = importlib.import_module(f"bench.{name}")
        text = module.main().rstrip()
        sections[name] = f"{text}\n\n_{name}: {time.perf_counter() - start:.1f} s in all_\n"
        print(sections[name], flush=True)
    ordered = [sections[n] for n in sorted(sections)]
    text = "# Benchmarks\n\n" + "\n".join(ordered)
    RESULTS.write_text(text, encoding="utf-8")
    write_docs(text)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
