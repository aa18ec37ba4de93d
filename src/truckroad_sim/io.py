"""Files in and out: atomic writes, checked output folders and guarded ``.npz`` reads.

Writes go through a temporary file beside the target and a rename, so a crash never
leaves a half-written result behind. The temporary is named
``.<target name>.<pid>.<random>.tmp<target suffix>``; a write that is killed leaves it
behind, and the next write of the same target removes such leftovers once their
process is gone (or after a day).

Reads of ``.npz`` files (:func:`read_npz`) never unpickle, check that the arrays a
caller needs are there, and refuse archives whose arrays would decompress beyond the
memory limit (:mod:`truckroad_sim.limits`) before decompressing anything: every problem
is a :class:`FileFormatError` naming the file and what is wrong.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import tempfile
import time
import zipfile
import zlib
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.config import ConfigError
from truckroad_sim.limits import format_bytes, npz_bytes_limit

__all__ = [
    "FileFormatError",
    "OutputPathError",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_output_file",
    "clean_stale_temporaries",
    "ensure_output_dir",
    "file_sha256",
    "npz_json",
    "npz_names",
    "read_npz",
    "temp_beside",
]

#: A leftover temporary of a live process is kept this long at most [s].
STALE_AFTER = 86400.0
#: Temporaries in the naming of earlier versions (no process id) are removed after [s].
LEGACY_STALE_AFTER = 3600.0
#: An archive whose arrays inflate more than this ratio (and past 256 MB) is refused.
MAX_COMPRESSION_RATIO = 200.0


class FileFormatError(ConfigError):
    """A file cannot be read as what it should be; the message names the file and why."""


class OutputPathError(ValueError):
    """An output folder cannot be created or written to."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # exists (owned by someone else), or not a pid we can ask about
    return True


def _temp_patterns(p: Path) -> tuple[re.Pattern[str], re.Pattern[str], re.Pattern[str]]:
    name, stem, suffix = re.escape(p.name), re.escape(p.stem), re.escape(p.suffix)
    current = re.compile(rf"^\.{name}\.(\d+)\.[a-z0-9_]+\.tmp{suffix}$")
    legacy_bytes = re.compile(rf"^\.{name}\.[a-z0-9_]{{8}}\.tmp$")
    legacy_path = re.compile(rf"^\.{stem}\.[a-z0-9_]{{8}}{suffix}$")
    return current, legacy_bytes, legacy_path


def clean_stale_temporaries(path: str | Path) -> list[Path]:
    """Remove leftover temporaries of killed writes of ``path``; returns those removed.

    A temporary of this module's naming is stale when its process no longer exists or
    it is older than :data:`STALE_AFTER`; one of the older naming (no process id) when
    it is older than :data:`LEGACY_STALE_AFTER`. Temporaries of live writers are kept.
    """
    p = Path(path)
    current, legacy_bytes, legacy_path = _temp_patterns(p)
    removed = []
    now = time.time()
    try:
        entries = list(p.parent.iterdir())
    except OSError:
        return removed
    for q in entries:
        if not q.name.startswith("."):
            continue
        m = current.match(q.name)
        try:
            age = now - q.lstat().st_mtime
        except OSError:
            continue
        if m:
            stale = age > STALE_AFTER or (
                int(m.group(1)) != os.getpid() and not _alive(int(m.group(1)))
            )
        elif legacy_bytes.match(q.name) or legacy_path.match(q.name):
            stale = age > LEGACY_STALE_AFTER
        else:
            continue
        if stale:
            with contextlib.suppress(OSError):
                q.unlink()
                removed.append(q)
    return removed


def check_output_file(path: str | Path, option: str = "") -> Path:
    """Check that ``path`` can be written as a file, creating its folder if need be.

    Call it before any long computation (a bad ``--json`` must fail in a second, not
    after the simulation); the atomic writers of this module call it too, so the error
    names the file asked for, not the temporary beside it.

    Parameters
    ----------
    path : str or Path
        The file to be written.
    option : str
        The command-line option that gave it (``"--json"``), named in the message.

    Raises
    ------
    OutputPathError
        If ``path`` is a folder, one of its parents is a file, or its folder cannot be
        created or written to; the message names ``path`` and what is wrong.
    """
    p = Path(path)
    w = f"{option} {p}" if option else str(p)
    if p.is_dir():
        raise OutputPathError(f"{w}: is a folder, not a file name; give a file path")
    for anc in p.parents:
        if anc.exists() or anc.is_symlink():
            if not anc.is_dir():
                raise OutputPathError(
                    f"{w}: cannot write it, {anc} is a file, not a folder; choose another path"
                )
            break
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(
            f"{w}: cannot create its folder {p.parent}: {exc.strerror or exc}; choose another path"
        ) from None
    if not os.access(p.parent, os.W_OK | os.X_OK):
        raise OutputPathError(
            f"{w}: cannot write it, its folder {p.parent} is not writable; choose another path"
        )
    return p


def _mkstemp(p: Path) -> tuple[int, str]:
    check_output_file(p)
    clean_stale_temporaries(p)
    try:
        # The target's suffix stays last, for writers that dispatch on it.
        return tempfile.mkstemp(
            prefix=f".{p.name}.{os.getpid()}.", suffix=f".tmp{p.suffix}", dir=p.parent
        )
    except OSError as exc:  # e.g. a read-only file system, which os.access does not see
        raise OutputPathError(
            f"{p}: cannot write in {p.parent}: {exc.strerror or exc}; choose another path"
        ) from None


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    The rename is atomic on POSIX, so readers see either the old file or the whole
    new one. Parent folders are created; leftovers of killed earlier writes of the
    same target are removed.
    """
    p = Path(path)
    fd, tmp = _mkstemp(p)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give what open() would
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise _named(exc, p) from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def _named(exc: OSError, p: Path) -> OSError:
    """``exc`` naming the file being written: a full disk or a failing device raises
    while writing the temporary, and the OS's error names no file (or the temporary).
    The previous file at ``p``, if any, is untouched."""
    if exc.filename == str(p) or exc.errno is None:
        return exc
    return type(exc)(exc.errno, f"{exc.strerror} (writing it; any earlier file kept)", str(p))


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Atomic :func:`atomic_write_bytes` of UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """Atomic JSON file, indented, with a trailing newline."""
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def temp_beside(path: str | Path) -> Path:
    """A new empty temporary file beside ``path`` for a writer that renames it itself.

    Same folder and suffix, the writer's process id in its name (so
    :func:`clean_stale_temporaries` can tell a leftover of a killed write), the
    permissions ``open`` would give; stale temporaries of ``path`` are removed first.
    """
    fd, tmp = _mkstemp(Path(path))
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600
    return Path(tmp)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` for a third-party writer; renamed onto ``path`` on
    success, removed on failure.

    For writers that insist on a file name (python-can loggers, PyOpenCRG): the
    temporary keeps the suffix, so writers that dispatch on it still work.

    Examples
    --------
    >>> with atomic_path("out/drive.blf") as tmp:  # doctest: +SKIP
    ...     write_with_some_library(tmp)
    """
    p = Path(path)
    fd, tmp = _mkstemp(p)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, p)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise _named(exc, p) from exc
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def ensure_output_dir(path: str | Path, what: str = "output folder") -> Path:
    """Create the folder ``path`` (with parents) and check that files can be written in it.

    Call it before any long computation, so a bad ``-o`` fails in a second, not after
    the simulation.

    Raises
    ------
    OutputPathError
        If ``path`` or one of its parents is a file, or the folder cannot be created or
        written to; the message names the offending path.
    """
    p = Path(path)
    for anc in (p, *p.parents):
        if anc.exists() or anc.is_symlink():
            if not anc.is_dir():
                raise OutputPathError(
                    f"{what} {p}: {anc} is a file, not a folder; choose another -o/--output"
                )
            break
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(f"{what} {p}: cannot create it: {exc.strerror or exc}") from None
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputPathError(f"{what} {p}: not writable; choose another -o/--output")
    return p


def _npz_directory(p: Path, what: str) -> dict[str, zipfile.ZipInfo]:
    """Array name -> zip entry of an ``.npz`` (the directory only, nothing inflated)."""
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such file (expected a {what})")
    try:
        with zipfile.ZipFile(p) as zf:
            return {
                (i.filename[:-4] if i.filename.endswith(".npy") else i.filename): i
                for i in zf.infolist()
            }
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, ValueError) as exc:
        raise FileFormatError(
            f"{p}: not a readable .npz ({what}): {exc}; the file is truncated, corrupt or of "
            "another type"
        ) from None


def npz_names(path: str | Path, *, what: str = "NPZ file") -> list[str]:
    """The array names of an ``.npz`` file, from its zip directory (nothing is inflated).

    For files whose arrays are named at write time (a sidecar holds one per Drive field and
    ECU signal): pass them as ``optional`` to :func:`read_npz`, which then checks sizes.

    Raises
    ------
    FileNotFoundError, FileFormatError
        As :func:`read_npz`.
    """
    return list(_npz_directory(Path(path), what))


def read_npz(
    path: str | Path,
    required: Sequence[str],
    optional: Sequence[str] = (),
    *,
    what: str = "NPZ file",
) -> dict[str, np.ndarray]:
    """The arrays ``required`` (and those of ``optional`` present) of an ``.npz`` file.

    Only those arrays are decompressed, after their uncompressed sizes (from the zip
    directory) have been checked against the memory limit and a compression ratio of
    :data:`MAX_COMPRESSION_RATIO`: a zip bomb is refused before it inflates. Nothing is
    unpickled.

    Parameters
    ----------
    path : str or Path
        The file.
    required, optional : sequence of str
        Array names that must be there, and names read when they are.
    what : str
        What the file should be, for messages (``"road profile"``, ``"Drive"``).

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    FileFormatError
        Truncated or corrupt archive, missing array, object (pickled) array, or arrays
        too large; the message names the file.
    """
    p = Path(path)
    infos = _npz_directory(p, what)
    missing = [k for k in required if k not in infos]
    if missing:
        raise FileFormatError(
            f"{p}: not a {what}: missing array(s) {', '.join(missing)}; the file holds "
            f"{', '.join(sorted(infos)) or 'no arrays'}"
        )
    names = [k for k in (*required, *optional) if k in infos]
    inflated = sum(infos[k].file_size for k in names)
    packed = sum(infos[k].compress_size for k in names)
    limit = npz_bytes_limit()
    if inflated > limit:
        raise FileFormatError(
            f"{p}: its arrays would take {format_bytes(inflated)} of memory, more than the "
            f"limit of {format_bytes(limit)} (TRUCKROAD_MAX_MEMORY_GB); refused before reading"
        )
    if inflated > 256e6 and inflated > MAX_COMPRESSION_RATIO * max(packed, 1):
        raise FileFormatError(
            f"{p}: {format_bytes(packed)} of compressed data claim to inflate to "
            f"{format_bytes(inflated)} (ratio {inflated / max(packed, 1):.0f}:1, no {what} "
            "compresses like that); refused as a likely zip bomb"
        )
    out: dict[str, np.ndarray] = {}
    key = ""
    try:
        with np.load(p, allow_pickle=False) as z:
            for key in names:
                out[key] = z[key]
    except ValueError as exc:
        if "pickle" in str(exc).lower():
            raise FileFormatError(
                f"{p}: array {key!r} holds Python objects; they are never unpickled (a "
                f"pickle can run code); a {what} holds plain numeric arrays"
            ) from None
        raise FileFormatError(f"{p}: array {key!r} is corrupt: {exc}") from None
    except (zipfile.BadZipFile, OSError, EOFError, zlib.error, NotImplementedError) as exc:
        raise FileFormatError(
            f"{p}: array {key!r} cannot be read ({type(exc).__name__}: {exc}); the file is "
            "truncated or corrupt"
        ) from None
    return out


def npz_json(arrays: dict[str, np.ndarray], key: str, path: str | Path) -> Any:
    """The JSON document stored as a 0-d string array ``arrays[key]`` of ``path``."""
    a = arrays[key]
    if a.ndim != 0 or a.dtype.kind != "U":
        raise FileFormatError(
            f"{path}: array {key!r} should be one JSON string, got dtype {a.dtype} shape {a.shape}"
        )
    try:
        return json.loads(str(a[()]))
    except (ValueError, RecursionError) as exc:
        raise FileFormatError(f"{path}: array {key!r} is not valid JSON: {exc}") from None
