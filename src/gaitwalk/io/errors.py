"""The one error type readers and writers raise for bad input.

Every message names the file, the place in it (a line, a JSON pointer or a key) and what is wrong,
so the command line can print it as one line and exit with code 2.
"""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """Bad input: ``file``, ``where`` (``line 12``, ``/accessors/3``, ``knots[2]``...), ``problem``."""

    def __init__(self, file: str | Path | None, where: str | None, problem: str) -> None:
        self.file = str(file) if file is not None else None
        self.where = where
        self.problem = problem
        super().__init__(self.line())

    def line(self) -> str:
        head = ":".join(p for p in (self.file, self.where) if p)
        return f"{head}: {self.problem}" if head else self.problem
