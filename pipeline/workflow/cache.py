"""Stage outputs cached under a hash of their inputs and settings.

A folder is trusted only with its DONE marker; one without it is an interrupted run, which
`resume` continues (the detection keeps each finished image in an archive inside it).

A key covers the settings (as a canonical JSON text) and the input files by name, size and
content hash, so editing only adjustment settings leaves the detection cache valid. It covers
the code too (`code_digest` of the stage's modules), so an upgraded detector never serves the
measurements of the old one.
"""

import hashlib
import json
import shutil
from pathlib import Path

from pipeline.io import atomic_write


def file_digest(path, chunk=1 << 20):
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def code_digest(*modules):
    """A hex digest of the source of these modules and packages (every .py file below a
    package), in a stable order: part of a stage key."""
    digest = hashlib.sha256()
    for module in modules:
        root = Path(module.__file__)
        paths = sorted(root.parent.rglob("*.py")) if root.name == "__init__.py" else [root]
        for path in paths:
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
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

    def resume(self, stage, key):
        """The stage folder kept as an interrupted run left it: its complete per-item parts
        (an ImageArchive) are reused, its DONE marker is gone until it completes again."""
        folder = self.folder(stage, key)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "DONE").unlink(missing_ok=True)
        return folder

    def commit(self, folder):
        atomic_write(Path(folder) / "DONE", lambda handle: handle.write("ok\n"))
