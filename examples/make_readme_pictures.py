"""Regenerate the pictures in the README with gaitwalk's own commands.

Run from the repository root: ``python examples/make_readme_pictures.py``. Each picture is made by
the same command a user would type, so the README shows what the tool really does.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IMAGES = ROOT / "docs" / "images"


def gaitwalk(*args: str) -> None:
    print("gaitwalk", " ".join(args))
    subprocess.run([sys.executable, "-m", "gaitwalk", *args], check=True, cwd=ROOT)


def main() -> None:
    IMAGES.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        walk = Path(tmp) / "walk.glb"
        gaitwalk("synth", "-o", str(walk))
        gaitwalk("preview", str(walk), "-o", str(IMAGES / "walk.png"), "--trajectory", "configs/trajectories/default.yaml")
        gaitwalk("preview", str(walk), "-o", str(IMAGES / "walk.gif"), "--fps", "10")
        gaitwalk("plot", "configs/default.yaml", "--speed", "1.6", "-o", str(IMAGES / "profile.png"))
        bouncy = Path(tmp) / "bouncy.glb"
        gaitwalk("synth", "--profile", "configs/bouncy.yaml", "--trajectory", "configs/trajectories/s_curve.yaml", "-o", str(bouncy))
        gaitwalk("preview", str(bouncy), "-o", str(IMAGES / "bouncy.png"), "--trajectory", "configs/trajectories/s_curve.yaml")


if __name__ == "__main__":
    main()
