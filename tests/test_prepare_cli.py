"""``gaitwalk prepare`` on the command line: output, report, and one-line errors with exit code 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from gaitwalk.cli.prepare import prepare_command
from gaitwalk.io.bvh import write_bvh
from gaitwalk.io.canonical_file import read_canonical
from prepare_clips import BUNDLED, DATA, bundled, cycles, in_file_space, running

app = typer.Typer()
app.command("prepare")(prepare_command)
app.command("noop")(lambda: None)  # a second command keeps "prepare" a subcommand, as in gaitwalk
runner = CliRunner()


def run(*args: str):
    return runner.invoke(app, ["prepare", *args])


def test_prepare_writes_the_canonical_clip_and_reports(tmp_path: Path) -> None:
    out = tmp_path / "walk.npz"
    result = run(str(BUNDLED), "-o", str(out))
    assert result.exit_code == 0, result.output
    for text in ("LeftUpLeg", "RightToeBase", "pelvis: Hips", "double support", "speed", "wrote"):
        assert text in result.output
    loaded = read_canonical(out)
    assert loaded.header["source"]["format"] == "bvh"
    assert loaded.header["report"]["speed"] == pytest.approx(1.3, rel=0.01)


def test_json_report_is_machine_readable(tmp_path: Path) -> None:
    clip = tmp_path / "take.bvh"
    write_bvh(in_file_space(cycles(bundled(), 3), "z", 0.01, 90.0), clip)
    result = run(str(clip), "-o", str(tmp_path / "take.npz"), "--json")
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["up_axis"] == "+Z" and report["unit"] == "cm"
    assert report["speed"] == pytest.approx(1.3, rel=0.02)
    assert len(report["events"]) == 2 and len(report["events"][0]) == 4


def test_overrides_are_passed_through(tmp_path: Path) -> None:
    clip = tmp_path / "take.bvh"
    write_bvh(in_file_space(cycles(bundled(), 5), "y", 0.0254), clip)
    result = run(str(clip), "-o", str(tmp_path / "o.npz"), "--json", "--scale", "in", "--up", "y", "--window", "2:5")
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert not report["scale_inferred"] and report["unit"] == "in"
    assert 2.0 <= report["window_seconds"][0] and report["window_seconds"][1] <= 5.0


def _one_line_error(result, *words: str) -> None:
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    for word in words:
        assert word in lines[0]


def test_unusable_clip_is_one_line_naming_the_reason_and_writes_nothing(tmp_path: Path) -> None:
    clip = tmp_path / "run.bvh"
    write_bvh(running(cycles(bundled(), 4)), clip)
    out = tmp_path / "run.npz"
    _one_line_error(run(str(clip), "-o", str(out)), "run.bvh", "running")
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--window", "5"], ["--window"]),
        (["--window", "5:2"], ["--window"]),
        (["--scale", "furlongs"], ["--scale"]),
        (["--up", "w"], ["up axis"]),
    ],
)
def test_bad_options_are_one_line(tmp_path: Path, args: list[str], words: list[str]) -> None:
    _one_line_error(run(str(BUNDLED), "-o", str(tmp_path / "o.npz"), *args), *words)


def test_bad_inputs_are_one_line(tmp_path: Path) -> None:
    other = tmp_path / "clip.fbx"
    other.write_bytes(b"x")
    _one_line_error(run(str(other), "-o", str(tmp_path / "o.npz")), "clip.fbx", "unknown clip format")
    rig = tmp_path / "rig.yaml"
    rig.write_text(
        "legs:\n"
        "  left: {thigh: LeftUpLeg, knee: LeftLeg, ankle: Nope, toe: LeftToeBase}\n"
        "  right: {thigh: RightUpLeg, knee: RightLeg, ankle: RightFoot, toe: RightToeBase}\n"
    )
    _one_line_error(run(str(BUNDLED), "-o", str(tmp_path / "o.npz"), "--rig", str(rig)), "legs.left.ankle", "Nope")


@pytest.mark.skipif(not (DATA / "gltf" / "RobotExpressive.glb").exists(), reason="../shared/data not present")
def test_ambiguous_gltf_animation_lists_them(tmp_path: Path) -> None:
    _one_line_error(run(str(DATA / "gltf" / "RobotExpressive.glb"), "-o", str(tmp_path / "o.npz")), "Walking", "Running")
