"""Run-folder files that cannot lie: atomic writes that never follow a symlink, and a manifest.

Every file of a run folder is written to a fresh temporary name in the same directory (created
with ``O_EXCL | O_NOFOLLOW``, so a planted file or symlink there is never written through) and
then renamed onto its final name; ``os.replace`` replaces a directory entry, so a symlink at
the final name is replaced, not followed. A directory on the way that is a symlink is refused.

``manifest.json`` lists the SHA-256 and size of every file of a folder (except the manifest
itself; documentation ``*.md``, which no loader reads; ``tb/`` TensorBoard logs, which their
writer may still append to; and ``checkpoints/``, each of which carries its own manifest).
:func:`verify_manifest` checks it on load and names the first missing or changed file, after
refusing any symlink inside the folder. The manifest is a checksum, not a signature: anyone
who can edit a folder can regenerate it, so loaders also validate every file
(:mod:`baselines.learning.model_schema`; ``docs/design.md`` has the threat model).
:func:`read_json` reads JSON with bounds on size and nesting, and :class:`RunLock` is the
lock a run holds on its folder.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

__all__ = ["RunFileError", "atomic_write_bytes", "atomic_write_json", "atomic_write_with",
           "safe_dir", "sha256_file", "write_manifest", "verify_manifest", "read_json", "MANIFEST",
           "MANIFEST_FORMAT", "MAX_JSON_BYTES", "MAX_JSON_DEPTH", "RunLock", "LOCK", "TEMP_PATTERN",
           "refuse_symlinks"]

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


#: the names :func:`atomic_write_with` gives its temporary files
TEMP_PATTERN = re.compile(r"^\.[^/]+\.tmp-\d+-[0-9a-f]{8}$")
#: the lock file of a run folder (:class:`RunLock`)
LOCK = ".lock"


class RunLock:
    """An exclusive OS lock (``fcntl.flock``) on ``FOLDER/.lock``, held for the life of a run.

    The kernel drops the lock when the holder exits, however it exits (a kill -9 too), so a
    stale lock file never blocks a later run. The holder writes its pid into the file; a
    second run into the same folder fails with a :class:`RunFileError` naming that pid. The
    lock file is never deleted (deleting it would let two runs lock two different files).
    On a system without ``fcntl`` the lock is a no-op.
    """

    def __init__(self, folder: Path) -> None:
        self.folder, self.fd = Path(folder), None

    def acquire(self) -> RunLock:
        try:
            import fcntl
        except ImportError:  # not a POSIX system: no lock
            return self
        path = self.folder / LOCK
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = _holder(fd)
            os.close(fd)
            raise RunFileError(f"{self.folder} is in use by another run (pid {holder} holds {path}); "
                               "wait for it to finish, or stop it (SIGINT saves a checkpoint) and "
                               "then --resume") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self.fd = fd
        return self

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)  # closing the descriptor releases the flock
            self.fd = None

    def __enter__(self) -> RunLock:
        return self if self.fd is not None else self.acquire()

    def __exit__(self, *exc: Any) -> None:
        self.release()


def _holder(fd: int) -> str:
    """The pid written into a lock file by its holder (it writes it just after locking)."""
    for _ in range(20):
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 64).decode(errors="replace").strip()
        if text:
            return text
        time.sleep(0.05)
    return "unknown"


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


#: Largest JSON file a loader reads (bytes), and the deepest nesting it accepts.
MAX_JSON_BYTES = 64 * 2**20
MAX_JSON_DEPTH = 64


def _depth(obj: Any, limit: int) -> int:
    """Nesting depth of parsed JSON, stopping once past ``limit``."""
    deepest, stack = 0, [(obj, 1)]
    while stack:
        value, d = stack.pop()
        deepest = max(deepest, d)
        if deepest > limit:
            return deepest
        if isinstance(value, dict):
            stack.extend((v, d + 1) for v in value.values())
        elif isinstance(value, list):
            stack.extend((v, d + 1) for v in value)
    return deepest


def read_json(path: Path, max_bytes: int = MAX_JSON_BYTES, max_depth: int = MAX_JSON_DEPTH) -> Any:
    """The JSON document at ``path``; a missing, oversized, unreadable, invalid or too deeply
    nested file raises :class:`RunFileError` naming it (never RecursionError or MemoryError)."""
    path = Path(path)
    if path.is_symlink():
        raise RunFileError(f"{path} is a symlink: run files are read only from plain files")
    try:
        size = path.stat().st_size
        if size > max_bytes:
            raise OverflowError(size)
        data = json.loads(path.read_text())
    except OverflowError:
        raise RunFileError(f"{path}: {size} bytes, expected at most {max_bytes}") from None
    except FileNotFoundError:
        raise RunFileError(f"{path} is missing") from None
    except RecursionError:
        raise RunFileError(f"{path}: nested deeper than {max_depth} levels") from None
    except (ValueError, UnicodeDecodeError) as e:
        raise RunFileError(f"{path}: not valid JSON ({e})") from None
    except OSError as e:
        raise RunFileError(f"{path}: cannot be read ({e.strerror})") from None
    if _depth(data, max_depth) > max_depth:
        raise RunFileError(f"{path}: nested deeper than {max_depth} levels")
    return data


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
                or p.suffix == ".md" or p.is_symlink() or not p.is_file():
            continue
        yield p


def refuse_symlinks(folder: Path) -> None:
    """Raise :class:`RunFileError` naming the first symlink inside ``folder`` (at any depth,
    ``tb/`` logs excluded): a model folder is read only from its own plain files, so that no
    manifest entry can hash, and no loader can read, a file outside it."""
    folder = Path(folder)
    if folder.is_symlink():
        raise RunFileError(f"{folder} is a symlink: a model folder is read only from plain files")
    for root, dirs, files in os.walk(folder, followlinks=False):
        rel = Path(root).relative_to(folder)
        if rel.parts and rel.parts[0] == "tb":
            continue
        for name in sorted(dirs + files):
            if (Path(root) / name).is_symlink():
                raise RunFileError(f"{Path(root) / name} is a symlink: a model folder is read only "
                                   "from its own plain files (copy the file in instead)")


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
    refuse_symlinks(folder)
    manifest = read_json(path, max_bytes=16 * 2**20, max_depth=4)
    files = manifest.get("files") if isinstance(manifest, dict) else None
    if not isinstance(manifest, dict) or manifest.get("format") != MANIFEST_FORMAT \
            or not isinstance(files, dict):
        raise RunFileError(f"{path}: not a {MANIFEST_FORMAT} manifest")
    for name in required:
        if name not in files:
            raise RunFileError(f"{folder / name}: required but not listed in {path}")
    for name, entry in files.items():
        p = folder / name
        if Path(name).is_absolute() or ".." in Path(name).parts or not name:
            raise RunFileError(f"{path}: entry {name!r} points outside the folder")
        if not isinstance(entry, dict) or not isinstance(entry.get("sha256"), str) \
                or not isinstance(entry.get("bytes"), int) or isinstance(entry.get("bytes"), bool):
            raise RunFileError(f"{path}: entry {name!r}: expected {{\"sha256\": hex, \"bytes\": int}}")
        if not p.is_file():
            raise RunFileError(f"{p} is missing (listed in {path})")
        if p.stat().st_size != entry.get("bytes") or sha256_file(p) != entry.get("sha256"):
            raise RunFileError(f"{p} was changed after the run wrote it (SHA-256 differs from {path})")
    return manifest
