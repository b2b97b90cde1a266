"""Stage outputs cached under a hash of their inputs and settings.

A key covers the settings (as a canonical JSON text) and the input files by name, size and
content hash, so editing only adjustment settings leaves the detection cache valid.
"""

import hashlib
import json
import shutil
from pathlib import Path


def file_digest(path, chunk=1 << 20):
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def stage_key(stage, settings, files=()):
    """A short hex key for a stage run with these settings and input files."""
    digest = hashlib.sha256(stage.encode())
    digest.update(json.dumps(settings, sort_keys=True, default=str).encode())
    for path in sorted(str(p) for p in files):
        digest.update(Path(path).name.encode())
        digest.update(file_digest(path).encode())
    return digest.hexdigest()[:16]


class StageCache:
    """A folder per stage run: out/.cache/<stage>-<key>/, complete only with its DONE marker."""

    def __init__(self, root):
        self.root = Path(root)

    def folder(self, stage, key):
        return self.root / f"{stage}-{key}"

    def lookup(self, stage, key):
        folder = self.folder(stage, key)
        return folder if (folder / "DONE").exists() else None

    def begin(self, stage, key):
        folder = self.folder(stage, key)
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        return folder

    def commit(self, folder):
        (Path(folder) / "DONE").write_text("ok\n", encoding="utf-8")
