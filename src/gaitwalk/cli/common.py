"""What every command shares: one-line errors with exit code 2, and the rich consoles.

Commands import heavy modules (numpy, usd-core, ...) inside their functions so that
``gaitwalk --help`` starts quickly.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import ParamSpec, TypeVar

import typer
from rich.console import Console

P = ParamSpec("P")
R = TypeVar("R")

console = Console(highlight=False)
err_console = Console(stderr=True, highlight=False)

EXIT_BAD_INPUT = 2


def fail(message: str, code: int = EXIT_BAD_INPUT) -> typer.Exit:
    """Print ``message`` as one line on stderr and return the Exit to raise."""
    err_console.print(f"[bold red]error:[/] {message}", soft_wrap=True)
    return typer.Exit(code)


def guarded(fn: Callable[P, R]) -> Callable[P, R]:
    """Turn bad input into one clear line and exit code 2 instead of a traceback."""

    @functools.wraps(fn)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        from gaitwalk.io.errors import InputError

        try:
            return fn(*args, **kwargs)
        except InputError as exc:
            raise fail(exc.line()) from None
        except KeyboardInterrupt:
            raise fail("interrupted; no output was written", code=130) from None

    return wrapper
