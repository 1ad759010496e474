"""``gaitwalk synth`` through typer's CliRunner, checked with real readers and the validator."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gaitwalk.api import load_trajectory
from gaitwalk.cli.app import app
from gaitwalk.io.bvh import read_bvh
from gaitwalk.io.gltf import read_gltf
from gaitwalk.io.usd import read_usd
from nodetools import validate

runner = CliRunner()


def test_help_lists_the_commands() -> None:
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for command in ("prepare", "synth", "check", "curves", "diff"):
        assert command in result.output


def test_synth_help_has_examples() -> None:
    result = runner.invoke(app, ["synth", "--help"])
    assert result.exit_code == 0
    assert "gaitwalk synth --clip" in result.output


# Each takes longer to import than the default walk takes to prepare and write; only other paths need them.
SLOW_IMPORTS = ("scipy", "pygltflib", "usd", "pxr", "matplotlib")


def test_default_synth_imports_none_of_the_slow_packages(tmp_path: Path) -> None:
    out = tmp_path / "walk.glb"
    script = (
        "import sys\n"
        "from gaitwalk.cli.app import main\n"
        f"sys.argv = ['gaitwalk', 'synth', '-o', {str(out)!r}]\n"
        "try:\n    main()\nexcept SystemExit as e:\n    assert not e.code, e.code\n"
        f"print(sorted({{m.split('.')[0] for m in sys.modules}} & {set(SLOW_IMPORTS)!r}))\n"
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert result.stdout.splitlines()[-1] == "[]", result.stdout
    assert read_gltf(out).clip.num_frames > 100


def test_synth_with_no_arguments_writes_walk_glb(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["synth"])
    assert result.exit_code == 0, result.output
    out = tmp_path / "walk.glb"
    assert out.is_file()
    assert "wrote" in result.output and "walk.glb" in result.output
    report = validate(out)
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0
    # The character travels along the default path: it stands, starts early (the path, known
    # ahead, sets off at 1.3 m/s at once after 2 s), so 1.5 s on its pelvis follows the
    # trajectory's points until the path stops at 1.8 m/s (it brakes for the point ahead of
    # that, a quarter metre behind when the path halts); it stops to standing on the path's end.
    clip = read_gltf(out).clip
    pos = clip.world()[1]
    hips = pos[:, clip.skeleton.index("Hips")][:, [0, 2]]
    path = load_trajectory()
    times = np.arange(clip.num_frames) / clip.fps
    moving = path.times[np.linalg.norm(path.velocities, axis=1) > 0.0]
    on_time = (times >= moving[0] + 1.5) & (times <= moving[-1] - 0.5)
    expected = path.positions_at(times[on_time])
    assert np.linalg.norm(hips[on_time] - expected, axis=1).max() < 0.1
    assert np.linalg.norm(hips[-1] - path.positions[-1]) < 0.15
    assert np.linalg.norm(hips[-1] - hips[0]) > 10.0
    feet = [clip.skeleton.index(name) for name in ("LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase")]
    second = round(clip.fps)
    for still in (pos[:second, feet], pos[-second:, feet]):
        assert np.abs(still - still[0]).max() < 1e-5  # standing: the feet do not move (float32 in the file)


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".bvh", ".glb"])
def test_synth_writes_every_format(tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"walk{suffix}"
    result = runner.invoke(app, ["synth", "-o", str(out), "--fps", "24"])
    assert result.exit_code == 0, result.output
    clip = read_bvh(out).clip if suffix == ".bvh" else read_usd(out) if suffix.startswith(".usd") else read_gltf(out, fps=24).clip
    assert clip.fps == pytest.approx(24.0)
    assert clip.num_frames > 200


def test_in_place_removes_travel(tmp_path: Path) -> None:
    out = tmp_path / "still.usda"
    assert runner.invoke(app, ["synth", "-o", str(out), "--in-place"]).exit_code == 0
    pos = read_usd(out).world()[1][:, 0]
    assert np.ptp(pos[:, [0, 2]], axis=0).max() < 1e-6
    assert np.ptp(pos[:, 1]) > 0.01


def test_bad_output_suffix_is_one_line_and_exit_2(tmp_path: Path) -> None:
    result = runner.invoke(app, ["synth", "-o", str(tmp_path / "walk.fbx")])
    assert result.exit_code == 2
    assert "walk.fbx" in result.output and "Traceback" not in result.output
    assert not (tmp_path / "walk.fbx").exists()


def test_bad_profile_leaves_existing_output_untouched(tmp_path: Path) -> None:
    out = tmp_path / "walk.glb"
    out.write_bytes(b"precious")
    bad = tmp_path / "bad.yaml"
    bad.write_text("speed_range: [0.5, 2.0]\nwobble: 3\n")
    result = runner.invoke(app, ["synth", "--profile", str(bad), "-o", str(out)])
    assert result.exit_code == 2
    assert "bad.yaml" in result.output and "wobble" in result.output
    assert out.read_bytes() == b"precious"
