"""Safe YAML (and JSON) reading that remembers where every value came from.

Gait profiles, trajectories, rig maps and batch manifests are hand-edited, so an error must name
the line. :func:`load_yaml` parses with PyYAML's safe composer and returns plain Python values
plus a map from key paths (``functions.step_frequency.knots[2]``) to line numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from gaitwalk.io.errors import InputError
from gaitwalk.io.files import read_limited

MAX_DOCUMENT_BYTES = 16 * 1024 * 1024
MAX_ALIAS_EXPANSION = 100_000  # values built again because an alias re-uses them


@dataclass(frozen=True)
class YamlDocument:
    """A parsed document: ``data`` and the 1-based ``lines`` of each key path."""

    source: str
    data: Any
    lines: dict[str, int]

    def mapping(self, kind: str, keys: set[str], *, format_name: str, version: int) -> dict[str, Any]:
        """The document as a mapping with only ``keys``, of ``format_name`` (when it says) and of
        ``version`` (when it says); an InputError at the offending line otherwise."""
        data = self.data
        if not isinstance(data, dict):
            raise self.error("", f"a {kind} must be a mapping of keys")
        unknown = sorted(set(data) - keys)
        if unknown:
            raise self.error(unknown[0], f"unknown key {unknown[0]!r} (expected one of {', '.join(sorted(keys))})")
        if data.get("format", format_name) != format_name:
            raise self.error("format", f"expected {format_name!r}, got {data['format']!r}")
        if data.get("version", version) != version:
            raise self.error("version", f"unsupported {kind} version {data['version']!r} (this gaitwalk reads version {version})")
        return data

    def error(self, path: str, problem: str) -> InputError:
        """An InputError at ``path`` (or its nearest located parent)."""
        probe = path
        while probe and probe not in self.lines:
            cut = max(probe.rfind("."), probe.rfind("["))
            probe = probe[:cut] if cut > 0 else ""
        where = f"line {self.lines[probe]}" if probe in self.lines else None
        return InputError(self.source, f"{where} ({path})" if where and path else (where or path or None), problem)


def load_yaml(path: str | Path) -> YamlDocument:
    """Read a YAML or JSON file safely; ``InputError`` for unreadable or malformed files."""
    path = Path(path)
    data = read_limited(path, MAX_DOCUMENT_BYTES)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(path, f"line {line}", f"not UTF-8 text (byte 0x{data[exc.start]:02x})") from None
    if path.suffix.lower() == ".json":
        # JSON allows tabs between tokens, YAML does not; in valid JSON a raw tab can only sit
        # between tokens, so a space means the same (and keeps every line number).
        text = text.replace("\t", " ")
    return parse_yaml(text, str(path))


def parse_yaml(text: str, source: str = "<string>") -> YamlDocument:
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else None
        problem = getattr(exc, "problem", None) or str(exc)
        raise InputError(source, where, f"not valid YAML: {problem}") from None
    except RecursionError:  # PyYAML composes recursively: a few hundred nested brackets
        raise InputError(source, None, "nesting too deep") from None
    if node is None:
        return YamlDocument(source, None, {})
    converter = _Converter(source)
    try:
        data = converter.convert(node, "")
    except RecursionError:
        raise InputError(source, None, "nesting too deep") from None
    return YamlDocument(source, data, converter.lines)


class _Converter:
    """Node graph → plain values. PyYAML's composer shares an anchored node among its aliases, so
    values are built per use: the count of re-used nodes is capped (a "billion laughs" document
    of a few lines would otherwise expand to 10^9 values) and an alias inside its own anchor
    (a recursive structure) is refused."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.lines: dict[str, int] = {}
        self.seen: set[int] = set()  # ids of the nodes converted so far
        self.active: set[int] = set()  # ids of the collections being converted (the current branch)
        self.reused = 0

    def error(self, node: yaml.Node, problem: str) -> InputError:
        return InputError(self.source, f"line {node.start_mark.line + 1}", problem)

    def convert(self, node: yaml.Node, path: str) -> Any:
        if id(node) in self.seen:
            self.reused += 1
            if self.reused > MAX_ALIAS_EXPANSION:
                raise self.error(node, f"aliases expand to more than {MAX_ALIAS_EXPANSION} extra values (a YAML bomb?)")
        self.seen.add(id(node))
        self.lines.setdefault(path, node.start_mark.line + 1)
        if not isinstance(node, yaml.CollectionNode):
            try:
                return _scalar(node)
            except yaml.YAMLError as exc:
                raise self.error(node, f"bad value: {exc}") from None
        if id(node) in self.active:
            raise self.error(node, "an alias refers to the collection it is inside (a recursive structure)")
        self.active.add(id(node))
        try:
            if isinstance(node, yaml.SequenceNode):
                return [self.convert(item, f"{path}[{i}]") for i, item in enumerate(node.value)]
            out: dict[str, Any] = {}
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    raise self.error(key_node, "mapping keys must be plain names")
                key = str(key_node.value)
                child = f"{path}.{key}" if path else key
                if key in out:
                    raise self.error(key_node, f"duplicate key {child!r}")
                self.lines[child] = key_node.start_mark.line + 1
                out[key] = self.convert(value_node, child)
            return out
        finally:
            self.active.discard(id(node))


def _scalar(node: yaml.Node) -> Any:
    loader = yaml.SafeLoader("")
    try:
        return loader.construct_object(node, deep=True)
    finally:
        loader.dispose()
