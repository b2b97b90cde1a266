"""Atomic file writes: a temporary file in the same folder, renamed into place, and the
sweeping of temporaries that killed writers left behind."""

import os
import tempfile
from pathlib import Path

from pipeline.errors import InputError


def hostname():
    """socket.gethostname(), from os.uname where there is one (importing socket costs 3 ms
    of every command)."""
    if hasattr(os, "uname"):
        return os.uname().nodename
    import socket  # Windows

    return socket.gethostname()


_HOST = hostname().replace("-", "_")[:40] or "host"


def temp_prefix(path, pid=None):
    """Temporary files of `path` are .<name>.tmp-<host>-<pid>-<random>: a later writer of the
    same file removes those of dead processes on this host (a run killed with -9, or a lost
    disk, never gets to clean up; a live writer's, or another host's, are left alone)."""
    path = Path(path)
    return f".{path.name}.tmp-{_HOST}-{os.getpid() if pid is None else pid}-"


def _pid_alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def remove_stale_temps(path):
    """Remove the leftover temporary files whose writing process has died: those of file
    `path`, or of every file in `path` when it is a folder."""
    path = Path(path)
    folder, name = (path, None) if path.is_dir() else (path.parent, path.name)
    marker = f".tmp-{_HOST}-"
    try:
        candidates = [p for p in folder.iterdir() if p.name.startswith(".")
                      and marker in p.name and (name is None or p.name.startswith(f".{name}."))]
    except OSError:
        return
    for leftover in candidates:
        pid = leftover.name.rsplit(marker, 1)[1].split("-", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _pid_alive(int(pid)):
            leftover.unlink(missing_ok=True)


def check_output_file(path, inputs=(), option="--out"):
    """Refuse, before any work, an output path that is a folder, one of the inputs, or in a
    folder that cannot be written, with what to give instead."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{option} {path} is a folder; give a file path, e.g. "
                         f"{path / 'camera.yaml'}")
    for given in inputs:
        if path.exists() and Path(given).exists() and path.resolve() == Path(given).resolve():
            raise InputError(f"{option} {path} is the input {given}; give another file name")
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{option} {path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: the folder {parent} is not writable; choose "
                         "another place")


def atomic_write(path, write_body, newline=None, clean=True):
    """Write through a temporary file in the same folder and rename, so no half file remains.
    clean: first remove the leftovers of dead writers of this file (a writer of many files in
    one folder sweeps the folder once instead)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if clean:
        remove_stale_temps(path)
    fd, tmp = tempfile.mkstemp(prefix=temp_prefix(path), dir=path.parent)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; results are for sharing
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline=newline) as handle:
            write_body(handle)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
