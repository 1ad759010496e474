"""Multi-agent trajectory files: the common export of crowd simulators, one row per agent sample.

CSV (``.csv``)
--------------
A header line names the columns, then one row per sample::

    # a comment line (a line whose first non-blank character is '#'); blank lines are skipped
    agent, t, x, z        # agent id, time (s), ground position (m); an optional y is read and ignored

Columns may come in any order, in any case, padded with spaces; fields may be quoted the CSV way
(an agent id with a comma in it). Agent ids are any non-empty strings; rows of different agents may
interleave and one agent's rows may come in any order: each agent's samples are sorted by time.
Each agent needs at least two samples at distinct times; implied speeds above the trajectory
files' :data:`~gaitwalk.io.trajectory_file.MAX_SPEED` are refused as a teleport or a unit mistake,
naming the line. Agents are listed in the order they first appear.
"""

from __future__ import annotations

import csv
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitwalk.gaitlib.trajectory import MAX_DURATION, Trajectory
from gaitwalk.io.errors import InputError
from gaitwalk.io.files import parse_text_lines
from gaitwalk.io.trajectory_file import MAX_CSV_BYTES, MAX_LINE_CHARS, MAX_ROWS, MAX_SPEED

_REQUIRED = ("agent", "t", "x", "z")
_OPTIONAL = ("y",)


@dataclass(frozen=True)
class Agent:
    """One agent: its id as the file spells it and its ground path."""

    name: str
    trajectory: Trajectory


def load_agents(path: str | Path) -> list[Agent]:
    """Read a multi-agent CSV (see the module docstring); ``InputError`` on bad input."""
    path = Path(path)
    if path.suffix.lower() != ".csv":
        raise InputError(path, None, f"unknown agents file type {path.suffix!r} (expected .csv with columns agent,t,x,z)")
    return parse_text_lines(path, parse_agents, max_bytes=MAX_CSV_BYTES, max_line=MAX_LINE_CHARS, kind="an agents CSV")


def parse_agents(lines: Iterator[str] | list[str], source: str = "<string>") -> list[Agent]:
    """Agents from CSV text lines (see the module docstring)."""
    columns: dict[str, int] | None = None
    width = 0
    header_line = 0
    rows: dict[str, list[tuple[float, float, float, int]]] = {}
    count = 0
    for number, raw in enumerate(lines, start=1):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        try:
            fields = [f.strip() for f in next(csv.reader([raw], skipinitialspace=True))]
        except csv.Error as exc:
            raise InputError(source, f"line {number}", f"not a CSV row: {exc}") from None
        if columns is None:
            columns, width, header_line = _header(fields, source, number), len(fields), number
            continue
        count += 1
        if count > MAX_ROWS:
            raise InputError(source, f"line {number}", f"more than {MAX_ROWS} rows: too many for an agents file")
        if len(fields) != width:
            raise InputError(source, f"line {number}", f"expected {width} values (agent, t, x, z...), got {len(fields)}")
        name = fields[columns["agent"]]
        if not name:
            raise InputError(source, f"line {number}", "empty agent id")
        t, x, z = (_number(source, number, key, fields[columns[key]]) for key in ("t", "x", "z"))
        rows.setdefault(name, []).append((t, x, z, number))
    if columns is None:
        raise InputError(source, None, "empty file: expected a header line naming the columns agent,t,x,z")
    if not rows:
        raise InputError(source, f"line {header_line}", "no agent rows after the header")
    return [_agent(source, name, samples) for name, samples in rows.items()]


def _header(fields: list[str], source: str, number: int) -> dict[str, int]:
    names = [f.lower() for f in fields]
    where = f"line {number}"
    for name in names:
        if name not in _REQUIRED + _OPTIONAL:
            raise InputError(source, where, f"unknown column {name!r} (expected agent,t,x,z with an optional y)")
        if names.count(name) > 1:
            raise InputError(source, where, f"column {name!r} appears twice")
    for name in _REQUIRED:
        if name not in names:
            raise InputError(source, where, f"missing column {name!r} (expected agent,t,x,z with an optional y)")
    return {name: names.index(name) for name in _REQUIRED}


def _number(source: str, number: int, column: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(source, f"line {number}", f"column {column!r}: {text!r} is not a number") from None
    if not np.isfinite(value):
        raise InputError(source, f"line {number}", f"column {column!r}: {text!r} is not a finite number")
    return value


def _agent(source: str, name: str, samples: list[tuple[float, float, float, int]]) -> Agent:
    if len(samples) < 2:
        raise InputError(source, f"line {samples[0][3]}", f"agent {name!r} has only 1 sample; a path needs at least 2")
    samples.sort(key=lambda s: s[0])
    data = np.array([s[:3] for s in samples])
    lines = [s[3] for s in samples]
    steps = np.diff(data[:, 0])
    if np.any(steps <= 0.0):
        i = int(np.argmax(steps <= 0.0)) + 1
        raise InputError(source, f"line {lines[i]}", f"agent {name!r} has two samples at time {data[i, 0]:g} (also line {lines[i - 1]})")
    if data[-1, 0] - data[0, 0] > MAX_DURATION:
        raise InputError(
            source,
            f"line {lines[-1]}",
            f"agent {name!r}'s path is {data[-1, 0] - data[0, 0]:.0f} s long; the limit is {MAX_DURATION:.0f} s",
        )
    speed = np.linalg.norm(np.diff(data[:, 1:], axis=0), axis=1) / steps
    if np.any(speed > MAX_SPEED):
        i = int(np.argmax(speed > MAX_SPEED)) + 1
        raise InputError(
            source,
            f"line {lines[i]}",
            f"agent {name!r} moves {speed[i - 1] * steps[i - 1]:.3g} m in {steps[i - 1]:.3g} s "
            f"({speed[i - 1]:.3g} m/s, above the {MAX_SPEED:g} m/s limit): a teleport, or not metres and seconds",
        )
    return Agent(name, Trajectory.from_positions(data[:, 0], data[:, 1:]))
