"""Run every benchmark module bench/bench_*.py (each has `main() -> str`, a markdown section),
print the sections and write them to bench/results.md.

`python -m bench NAME ...` runs only the named modules (e.g. `python -m bench synth`) and
replaces only their sections in bench/results.md (a section ends with its `_bench_NAME: ..._`
line), adding those not there yet.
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
    if not argv or not path.exists():
        path.write_text("# Benchmarks\n\n" + "\n".join(sections), encoding="utf-8")
    else:
        path.write_text(_replace_sections(path.read_text(encoding="utf-8"), names, sections),
                        encoding="utf-8")
    return 0


def _replace_sections(text, names, sections):
    """results.md with the sections of `names` replaced by `sections`, or appended."""
    trailer = re.compile(r"^_(bench_\w+): .* s in all_\n?", re.MULTILINE)
    new = dict(zip(names, sections))
    out, start = [], 0
    for match in trailer.finditer(text):
        chunk, start = text[start:match.end()], match.end()
        if match.group(1) in new:
            lead = chunk[:chunk.find("## ")] if "## " in chunk else ""  # the file's header
            chunk = lead + new.pop(match.group(1)).strip("\n") + "\n"
        out.append(chunk)
    out.append(text[start:])
    out += ["\n" + section.strip("\n") + "\n" for section in new.values()]
    return "".join(out)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
