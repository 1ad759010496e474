"""Gait profile files (YAML): the six gait functions as knots an artist edits.

Angles in the file are degrees (radians inside the library); see ``configs/default.yaml`` for a
documented example. Every problem is reported with its line and key path.
"""

from __future__ import annotations

import math
import reprlib
from dataclasses import fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from gaitwalk.gaitlib.hermite import Hermite
from gaitwalk.gaitlib.profile import (
    GAIT_FUNCTIONS,
    MAX_ACCELERATION,
    MAX_DECELERATION,
    REFERENCE_LEG_M,
    GaitProfile,
    GroundResponse,
    ProfileError,
)
from gaitwalk.io.yamlfile import YamlDocument, load_yaml, parse_yaml

VERSION = 1
_DEGREE_FUNCTIONS = {"foot_flexion", "pelvic_swivel"}
_TOP_KEYS = {
    "format",
    "version",
    "name",
    "description",
    "anchor_to_clip",
    "speed_range",
    "lean_stiffness",
    "max_turn_per_step",
    "leg_length",
    "terrain",
    "max_acceleration",
    "max_deceleration",
    "stand_idle",
    *GAIT_FUNCTIONS,
}
_TERRAIN_KEYS = tuple(f.name for f in fields(GroundResponse))
_PER_DEGREE_TERRAIN_KEYS = frozenset({"cadence_uphill", "cadence_downhill"})
_FUNCTION_KEYS = {"knots", "description"}


def default_profile_path() -> Path:
    return Path(str(resources.files("gaitwalk") / "data" / "default_profile.yaml"))


def load_profile(path: str | Path | None = None) -> GaitProfile:
    """Read a gait profile; ``None`` reads the bundled default."""
    return profile_from_document(load_yaml(default_profile_path() if path is None else path))


def parse_profile(text: str, source: str = "<string>") -> GaitProfile:
    return profile_from_document(parse_yaml(text, source))


def profile_from_document(doc: YamlDocument) -> GaitProfile:
    data = doc.mapping("gait profile", _TOP_KEYS, format_name="gaitwalk-profile", version=VERSION)
    for key in ("speed_range", "lean_stiffness", "max_turn_per_step", *GAIT_FUNCTIONS):
        if key not in data:
            raise doc.error("", f"missing key {key!r}")
    speed_range = data["speed_range"]
    if not (isinstance(speed_range, list) and len(speed_range) == 2):
        raise doc.error("speed_range", "expected [min, max] in m/s")
    lo, hi = (_number(doc, f"speed_range[{i}]", v) for i, v in enumerate(speed_range))
    anchor_to_clip = data.get("anchor_to_clip", True)
    if not isinstance(anchor_to_clip, bool):
        raise doc.error("anchor_to_clip", "expected true or false")
    stand_idle = data.get("stand_idle", False)
    if not isinstance(stand_idle, bool):
        raise doc.error("stand_idle", "expected true or false")
    name = data.get("name", Path(doc.source).stem)
    if not isinstance(name, str):
        raise doc.error("name", "expected a string")
    curves = {key: _curve(doc, key, data[key]) for key in GAIT_FUNCTIONS}
    ground = _ground(doc, data.get("terrain", {}))
    try:
        return GaitProfile(
            name=name,
            speed_range=(lo, hi),
            lean_stiffness=_number(doc, "lean_stiffness", data["lean_stiffness"]),
            max_turn_per_step=math.radians(_number(doc, "max_turn_per_step", data["max_turn_per_step"])),
            anchor_to_clip=anchor_to_clip,
            leg_length=_number(doc, "leg_length", data["leg_length"]) if "leg_length" in data else REFERENCE_LEG_M,
            ground=ground,
            max_acceleration=_number(doc, "max_acceleration", data.get("max_acceleration", MAX_ACCELERATION)),
            max_deceleration=_number(doc, "max_deceleration", data.get("max_deceleration", MAX_DECELERATION)),
            stand_idle=stand_idle,
            **curves,
        )
    except ProfileError as exc:
        raise doc.error(exc.field, exc.problem) from None


def _number(doc: YamlDocument, path: str, value: Any) -> float:
    try:
        number = float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan
    except OverflowError:  # an integer too large for a float
        number = math.inf
    if not math.isfinite(number):
        raise doc.error(path, f"expected a finite number, got {reprlib.repr(value)}")
    return number


def _curve(doc: YamlDocument, key: str, spec: Any) -> Hermite:
    if not isinstance(spec, dict):
        raise doc.error(key, "expected a mapping with 'knots'")
    unknown = sorted(set(spec) - _FUNCTION_KEYS)
    if unknown:
        raise doc.error(f"{key}.{unknown[0]}", f"unknown key {unknown[0]!r} (expected 'knots' or 'description')")
    knots = spec.get("knots")
    if not isinstance(knots, list) or not knots:
        raise doc.error(f"{key}.knots", "expected a non-empty list of [x, value, slope] knots")
    rows = []
    for i, knot in enumerate(knots):
        where = f"{key}.knots[{i}]"
        if not isinstance(knot, list) or len(knot) != 3:
            raise doc.error(where, "each knot is [x, value, slope]")
        rows.append([_number(doc, f"{where}[{j}]", v) for j, v in enumerate(knot)])
    table = np.array(rows)
    for i in range(1, len(rows)):
        if table[i, 0] <= table[i - 1, 0]:
            raise doc.error(f"{key}.knots[{i}]", f"knot x values must increase ({table[i, 0]:g} after {table[i - 1, 0]:g})")
    if key in _DEGREE_FUNCTIONS:
        table[:, 1:] = np.radians(table[:, 1:])
    return Hermite(table[:, 0], table[:, 1], table[:, 2])


def _ground(doc: YamlDocument, section: Any) -> GroundResponse:
    """The optional ``terrain:`` section: how the walk takes uneven ground (GroundResponse's fields)."""
    if not isinstance(section, dict):
        raise doc.error("terrain", f"expected a mapping of {', '.join(_TERRAIN_KEYS)}")
    unknown = sorted(set(section) - set(_TERRAIN_KEYS))
    if unknown:
        raise doc.error(f"terrain.{unknown[0]}", f"unknown key {unknown[0]!r} (expected one of {', '.join(_TERRAIN_KEYS)})")
    values = {key: _number(doc, f"terrain.{key}", value) for key, value in section.items()}
    for key in _PER_DEGREE_TERRAIN_KEYS.intersection(values):
        values[key] = math.degrees(values[key])  # per degree in the file, per radian inside
    try:
        return GroundResponse(**values)
    except ProfileError as exc:
        raise doc.error(exc.field, exc.problem) from None
