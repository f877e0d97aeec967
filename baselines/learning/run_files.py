"""Run-folder files that cannot lie: atomic writes that never follow a symlink, and a manifest.

Every file of a run folder is written to a fresh temporary name in the same directory (created
with ``O_EXCL | O_NOFOLLOW``, so a planted file or symlink there is never written through) and
then renamed onto its final name; ``os.replace`` replaces a directory entry, so a symlink at
the final name is replaced, not followed. A directory on the way that is a symlink is refused.

``manifest.json`` lists the SHA-256 and size of every file of a folder (except the manifest
itself; documentation ``*.md``, which no loader reads; ``tb/`` TensorBoard logs, which their
writer may still append to; and ``checkpoints/``, each of which carries its own manifest).
:func:`verify_manifest` checks it on load and names the first missing or changed file.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

__all__ = ["RunFileError", "atomic_write_bytes", "atomic_write_json", "atomic_write_with",
           "safe_dir", "sha256_file", "write_manifest", "verify_manifest", "MANIFEST",
           "MANIFEST_FORMAT"]

MANIFEST = "manifest.json"
MANIFEST_FORMAT = "uuv-env-manifest/1"
_SKIP_DIRS = ("tb", "checkpoints")


class RunFileError(ValueError):
    """A run folder that is incomplete, changed, or unsafe to write into."""


def safe_dir(path: Path) -> Path:
    """Create ``path`` (and parents) and return it; refuse if it or an existing parent below
    the first existing ancestor is a symlink, or if it is not a directory."""
    path = Path(path)
    for p in (path, *path.parents):
        if p.is_symlink():
            raise RunFileError(f"{p} is a symlink: refusing to write run files through it")
        if p.exists():
            break
    path.mkdir(parents=True, exist_ok=True)
    if path.is_symlink() or not path.is_dir():
        raise RunFileError(f"{path} is not a plain directory")
    return path


def _temp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}-{os.urandom(4).hex()}")


def atomic_write_with(path: Path, writer: Any) -> Path:
    """Write ``path`` atomically: ``writer(temp_path)`` fills a fresh temporary file (created
    exclusively, never through a symlink), which is then fsynced and renamed onto ``path``."""
    path = Path(path)
    safe_dir(path.parent)
    tmp = _temp_name(path)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0), 0o644)
    os.close(fd)
    try:
        writer(tmp)
        os.chmod(tmp, 0o644)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def atomic_write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write_with`)."""
    return atomic_write_with(path, lambda tmp: Path(tmp).write_bytes(data))


def atomic_write_json(path: Path, obj: Any) -> Path:
    """``obj`` as indented JSON (trailing newline), written atomically."""
    return atomic_write_bytes(path, (json.dumps(obj, indent=2, default=str) + "\n").encode())


def sha256_file(path: Path) -> str:
    """Hex SHA-256 of the file at ``path`` (read in 1 MiB blocks)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _listed_files(folder: Path) -> Iterable[Path]:
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder)
        if rel.parts[0] in _SKIP_DIRS or rel.as_posix() == MANIFEST or p.name.startswith(".") \
                or p.suffix == ".md" or not p.is_file():
            continue
        yield p


def write_manifest(folder: Path) -> dict[str, Any]:
    """Hash every file of ``folder`` (see the module docstring) into ``folder/manifest.json``."""
    folder = Path(folder)
    files = {p.relative_to(folder).as_posix(): {"sha256": sha256_file(p), "bytes": p.stat().st_size}
             for p in _listed_files(folder)}
    manifest = {"format": MANIFEST_FORMAT, "files": files}
    atomic_write_json(folder / MANIFEST, manifest)
    return manifest


def verify_manifest(folder: Path, required: Iterable[str] = ()) -> dict[str, Any]:
    """Check ``folder/manifest.json``: every listed file present with its SHA-256, and every
    ``required`` name listed. Raises :class:`RunFileError` naming the first bad file."""
    folder = Path(folder)
    path = folder / MANIFEST
    if not path.is_file():
        raise RunFileError(f"{path} is missing: the run did not finish (or was not written by "
                           "baselines.learning.train); load one of its checkpoints/step_* folders instead")
    try:
        manifest = json.loads(path.read_text())
        files = manifest["files"]
        if manifest.get("format") != MANIFEST_FORMAT or not isinstance(files, dict):
            raise KeyError("format")
    except (ValueError, KeyError, TypeError):
        raise RunFileError(f"{path}: not a {MANIFEST_FORMAT} manifest") from None
    for name in required:
        if name not in files:
            raise RunFileError(f"{folder / name}: required but not listed in {path}")
    for name, entry in files.items():
        p = folder / name
        if Path(name).is_absolute() or ".." in Path(name).parts:
            raise RunFileError(f"{path}: entry {name!r} points outside the folder")
        if not p.is_file():
            raise RunFileError(f"{p} is missing (listed in {path})")
        if p.stat().st_size != entry.get("bytes") or sha256_file(p) != entry.get("sha256"):
            raise RunFileError(f"{p} was changed after the run wrote it (SHA-256 differs from {path})")
    return manifest
