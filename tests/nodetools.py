"""Run the Node.js oracles in tests/js (the Khronos glTF validator, three.js's GLTFLoader).

node_modules is taken from $GAITWALK_NODE_MODULES when set, else ./node_modules at the repo root,
tests skip cleanly when node or the package is missing.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[1]
JS = Path(__file__).resolve().parent / "js"


def node_modules(package: str) -> Path | None:
    """The node_modules folder that holds ``package``, or None."""
    env = os.environ.get("GAITWALK_NODE_MODULES")
    candidates = [Path(env)] if env else [REPO / "node_modules"]
    return next((c for c in candidates if (c / package / "package.json").is_file()), None)


def run_node(script: str, *args: object, package: str) -> Any:
    """Run ``tests/js/<script>`` with ``args`` and return its JSON output (skip if ``package`` is absent)."""
    node = shutil.which("node")
    modules = node_modules(package)
    if node is None or modules is None:
        pytest.skip(f"node or the npm package {package!r} is not installed")
    env = {**os.environ, "GAITWALK_NODE_MODULES": str(modules)}
    proc = subprocess.run([node, str(JS / script), *map(str, args)], env=env, capture_output=True, text=True, timeout=300, check=False)
    if proc.returncode != 0:
        raise AssertionError(f"{script} failed ({proc.returncode}):\n{proc.stderr}")
    return json.loads(proc.stdout)


def validate(path: str | Path) -> dict[str, Any]:
    """The Khronos validator's report for ``path``."""
    report: dict[str, Any] = run_node("validate.mjs", path, package="gltf-validator")
    return report


def three_sample(path: str | Path, node: int, animation: str, times: list[float]) -> dict[str, Any]:
    """three.js's world position of glTF ``node`` at ``times`` while ``animation`` plays."""
    result: dict[str, Any] = run_node("three_sample.mjs", path, node, animation, *map(repr, times), package="three")
    return result
