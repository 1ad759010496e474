"""Atomic file output: a run that fails or is interrupted never leaves a partial file behind and
never replaces an existing output with a broken one."""

from __future__ import annotations

import contextlib
import glob
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; on success it replaces ``target`` in one rename.

    Writers that need a real file name (usd-core picks its format from the extension) write to the
    yielded path, which keeps the target's suffix.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=_temporary_prefix(target), suffix=target.suffix, dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp makes the file private; outputs get the permissions a plain open() would give.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()


_STAGING_SUFFIX = ".staging"


@contextlib.contextmanager
def staged_path(target: str | Path, keep_identical: bool = False) -> Iterator[Path]:
    """Yield ``target``'s own file name inside a hidden folder beside it; when the block succeeds,
    the file replaces ``target`` in one rename. For outputs that are written, then read back and
    checked before anyone may see them, by writers that put the file's name inside the file
    (usd-core names a .usdz package's layer after it). ``keep_identical``: a ``target`` that
    already holds the same bytes is left as it is (not written again)."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(prefix=_temporary_prefix(target), suffix=_STAGING_SUFFIX, dir=target.parent))
    try:
        staged = folder / target.name
        yield staged
        if not (keep_identical and _same_bytes(staged, target)):
            os.replace(staged, target)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _same_bytes(a: Path, b: Path) -> bool:
    try:
        return a.stat().st_size == b.stat().st_size and a.read_bytes() == b.read_bytes()
    except OSError:
        return False


def _temporary_prefix(target: Path) -> str:
    return f".{target.stem}."


def remove_temporaries(target: str | Path) -> list[Path]:
    """Remove the temporary files :func:`atomic_path` (and folders :func:`staged_path`) left beside
    ``target`` when its process was killed mid-write (nothing can unwind then); returns what was removed."""
    target = Path(target)
    prefix = _temporary_prefix(target)
    if not target.parent.is_dir():
        return []
    # mkstemp's and mkdtemp's names are the prefix, 8 random characters and the suffix.
    stale = [p for p in target.parent.glob(f"{glob.escape(prefix)}????????{glob.escape(target.suffix)}") if p.is_file()]
    for p in stale:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
    folders = [p for p in target.parent.glob(f"{glob.escape(prefix)}????????{_STAGING_SUFFIX}") if p.is_dir()]
    for p in folders:
        shutil.rmtree(p, ignore_errors=True)
    return stale + folders


def write_bytes_atomic(target: str | Path, data: bytes) -> None:
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(target: str | Path, text: str) -> None:
    write_bytes_atomic(target, text.encode("utf-8"))
