"""Atomic file output: a run that fails or is interrupted never leaves a partial file behind and
never replaces an existing output with a broken one."""

from __future__ import annotations

import contextlib
import glob
import os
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


def _temporary_prefix(target: Path) -> str:
    return f".{target.stem}."


def remove_temporaries(target: str | Path) -> list[Path]:
    """Remove the temporary files :func:`atomic_path` left beside ``target`` when its process was
    killed mid-write (nothing can unwind then); returns what was removed."""
    target = Path(target)
    prefix = _temporary_prefix(target)
    if not target.parent.is_dir():
        return []
    # mkstemp's names are the prefix, 8 random characters and the suffix.
    stale = [p for p in target.parent.glob(f"{glob.escape(prefix)}????????{glob.escape(target.suffix)}") if p.is_file()]
    for p in stale:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
    return stale


def write_bytes_atomic(target: str | Path, data: bytes) -> None:
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)


def write_text_atomic(target: str | Path, text: str) -> None:
    write_bytes_atomic(target, text.encode("utf-8"))
