"""Reading input files within a size limit, checked before anything is allocated."""

from __future__ import annotations

import os
from pathlib import Path

from gaitwalk.io.errors import InputError


def _size(n: int) -> str:
    return f"{n} bytes" if n < 2**20 else f"{n / 2**20:.0f} MB"


def too_big(path: str | Path, size: int, limit: int, where: str | None = None) -> InputError:
    """The one way every reader refuses an oversized file."""
    return InputError(path, where, f"file is {_size(size)}; the limit is {_size(limit)}")


def check_size(path: str | Path, limit: int) -> None:
    """Refuse ``path`` when it is unreadable or larger than ``limit`` bytes (for streaming readers)."""
    try:
        size = Path(path).stat().st_size
    except OSError as exc:
        raise InputError(path, None, f"cannot read: {exc.strerror or exc}") from None
    if size > limit:
        raise too_big(path, size, limit)


def read_limited(path: str | Path, limit: int) -> bytes:
    """The bytes of ``path``, refused when unreadable or larger than ``limit`` bytes.

    A regular file says its size, so an oversized one is refused unread; a pipe or a device does
    not, so it is read one byte past the limit and no further.
    """
    try:
        with Path(path).open("rb") as handle:
            size = os.fstat(handle.fileno()).st_size
            data = handle.read(limit + 1) if size <= limit else b""
    except OSError as exc:
        raise InputError(path, None, f"cannot read: {exc.strerror or exc}") from None
    if max(size, len(data)) > limit:
        raise too_big(path, max(size, len(data)), limit)
    return data
