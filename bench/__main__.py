"""Run every benchmark module bench/bench_*.py (each has `main() -> str`, a markdown section),
print the sections and write them to bench/results.md.

`python -m bench NAME ...` runs only the named modules (e.g. `python -m bench synth`).
"""

import importlib
import pkgutil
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
    if not argv:
        (HERE / "results.md").write_text("# Benchmarks\n\n" + "\n".join(sections), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
