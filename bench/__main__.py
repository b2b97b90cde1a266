"""Run every benchmark module bench/bench_*.py (each has `main() -> str`, a markdown section),
print the sections and write them to bench/results.md.

`python -m bench NAME ...` runs only the named modules (e.g. `python -m bench synth`) and
replaces (or adds) just their sections in bench/results.md.
"""

import importlib
import pkgutil
import re
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent


def main(argv):
    names = sorted(m.name for m in pkgutil.iter_modules([str(HERE)]) if m.name.startswith("bench_"))
    if argv:
        names = [n for n in names if n.removeprefix("bench_") in argv]
    sections = []
    for name in names:
        start = time.perf_counter()
        module = importlib.import_module(f"bench.{name}")
        text = module.main().rstrip()
        sections.append(f"{text}\n\n_{name}: {time.perf_counter() - start:.1f} s in all_\n")
        print(sections[-1], flush=True)
    path = HERE / "results.md"
    if argv and path.exists():
        sections = _merged(path.read_text(encoding="utf-8"), sections)
    path.write_text("# Benchmarks\n\n" + "\n".join(sections), encoding="utf-8")
    return 0


END = re.compile(r"^_(bench_\w+): [\d.]+ s in all_\n", re.M)


def _merged(text, new_sections):
    """The sections of an existing results.md with those of new_sections replaced or added,
    in module order; a section ends with its `_bench_NAME: ... s in all_` line."""
    body = text.removeprefix("# Benchmarks\n\n")
    chunks, start = {}, 0
    for match in END.finditer(body):
        chunks[match.group(1)] = body[start:match.end()].strip("\n") + "\n"
        start = match.end()
    for section in new_sections:
        chunks[END.search(section).group(1)] = section
    return [chunks[name] for name in sorted(chunks)]


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
