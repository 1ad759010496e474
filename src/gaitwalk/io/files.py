"""Reading input files within a size limit, checked before anything is allocated."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TextIO, TypeVar

from gaitwalk.io.errors import InputError

T = TypeVar("T")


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


def parse_text_lines(path: str | Path, parse: Callable[[Iterator[str], str], T], *, max_bytes: int, max_line: int, kind: str) -> T:
    """``parse(lines, source)`` over the lines of a text file (a CSV), within a size limit.

    A line longer than ``max_line`` characters is refused before it is read whole (``/dev/zero`` or
    a binary file passed as text is one endless line); a byte-order mark, as spreadsheets write, is
    dropped.
    """
    check_size(path, max_bytes)
    source = str(path)

    def lines(handle: TextIO) -> Iterator[str]:
        number = 0
        while line := handle.readline(max_line + 1):
            number += 1
            if len(line) > max_line:
                raise InputError(source, f"line {number}", f"longer than {max_line} characters: not {kind}")
            yield line

    try:
        with Path(path).open(encoding="utf-8-sig", newline="") as handle:
            return parse(lines(handle), source)
    except UnicodeDecodeError as exc:
        raise InputError(path, None, f"cannot read as UTF-8 text: {exc.reason} at byte {exc.start}") from None
    except OSError as exc:
        raise InputError(path, None, f"cannot read: {exc.strerror or exc}") from None
