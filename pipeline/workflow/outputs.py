"""A run folder's calibration outputs as one unit: present together from one run, or absent.

results.json, report.html, the comparison files, points.csv (the coordinates a run without a
survey determined) and any export written into the folder all show one calibration. A rerun
removes the previous set before it starts, and a rerun that fails removes what it had
written, so a folder never shows an old converged calibration beside a failed new one.
Exports made later by `fisheye export` into the folder are listed in its manifest (MANIFEST)
so that the next run removes them with the rest.
"""

import os
import shutil
from pathlib import Path

CALIBRATION_OUTPUTS = ("results.json", "report.html", "comparison.csv", "comparison.md",
                       "compare", "points.csv")
MANIFEST = ".outputs"  # one file name per line, relative to the run folder


def _listed(folder):
    try:
        lines = (Path(folder) / MANIFEST).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        return []
    # Only plain names inside the folder: a manifest must never make a run delete elsewhere.
    return [n for n in lines if n and Path(n).name == n and n not in (".", "..")]


def remove_outputs(folder, also=(), keep=()):
    """Remove the folder's calibration outputs, the exports its manifest lists and `also`,
    but never a file of `keep` (a config may read an earlier run's points.csv as input)."""
    folder = Path(folder)
    kept = {Path(p).resolve() for p in keep if p}
    for name in (*CALIBRATION_OUTPUTS, *_listed(folder), *also):
        path = folder / name
        if path.resolve() in kept:
            continue
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    (folder / MANIFEST).unlink(missing_ok=True)


def register_export(results_path, written):
    """Note an export of `results_path` in its run folder's manifest, when it was written
    into that folder (an export elsewhere is the user's to manage)."""
    folder = Path(results_path).resolve().parent
    written = Path(written).resolve()
    if written.parent != folder or written.name in CALIBRATION_OUTPUTS:
        return
    names = _listed(folder)
    if written.name not in names:
        with open(folder / MANIFEST, "a", encoding="utf-8") as handle:
            handle.write(written.name + "\n")
            handle.flush()
            os.fsync(handle.fileno())
