"""What each finished image measured, kept as it finishes, so a killed detection resumes.

An archive is a folder of one JSON record per image (<image name>.json) inside the detection
cache folder, whose key already covers the images' contents and the settings. Each record is
written atomically (temporary file, then rename) by the one process that collects results, so
a record is either whole or absent: a run killed at any moment (kill -9, a full disk, a lost
Dask worker) leaves only whole records, which the rerun trusts, and temporary files of dead
writers, which it removes. Images whose worker was lost are not recorded: the rerun retries
them.
"""

import json
from pathlib import Path

import numpy as np

from pipeline import io
from pipeline.atomic import remove_stale_temps


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot archive a {type(value).__name__}")


class ImageArchive:
    def __init__(self, folder):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        remove_stale_temps(self.folder)  # of runs killed while writing a record

    def _path(self, name):
        return self.folder / f"{name}.json"

    def load(self, name):
        """The record of image `name`, or None when it has none (or an unreadable one)."""
        try:
            record = json.loads(self._path(name).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return record if isinstance(record, dict) and record.get("name") == name else None

    def store(self, name, record):
        text = json.dumps({**record, "name": name}, default=_plain, allow_nan=True)
        io.atomic_write(self._path(name), lambda handle: handle.write(text), clean=False)

    def names(self):
        return sorted(p.stem for p in self.folder.glob("*.json"))
