"""``gaitwalk check``: the fidelity figures, ``--reference``, thresholds that exit 1, bad input that
exits 2 with one line, and tables that fit an 80-column terminal."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console
from typer.testing import CliRunner

from gaitwalk.api import bundled_clip_path
from gaitwalk.cli.app import app
from gaitwalk.cli.check import LIMITS, print_reports
from gaitwalk.io.bvh import write_bvh
from prepare_clips import bundled, renamed, standing
from test_bad_inputs import assert_one_line

runner = CliRunner()


@pytest.fixture(scope="module")
def export(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The bundled walk synthesised along the default path: a walk whose reference is the bundled clip."""
    out = tmp_path_factory.mktemp("check") / "walk.glb"
    result = runner.invoke(app, ["synth", "-o", str(out)])
    assert result.exit_code == 0, result.output
    return out


def _reports(*args: str) -> list[dict]:
    result = runner.invoke(app, ["check", *args, "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def _render(reports: list[dict]) -> str:
    out = io.StringIO()
    print_reports(reports, Console(file=out, width=80, color_system=None))
    return out.getvalue()


def _assert_fits(text: str, words: list[str]) -> None:
    assert "…" not in text, text
    assert max(len(line) for line in text.splitlines()) <= 80
    flat = " ".join(text.split())
    for word in words:
        assert word in flat, f"{word!r} not shown whole in\n{text}"


def test_one_file_is_a_vertical_table_that_fits_80_columns(export: Path) -> None:
    reports = _reports(str(export), "--reference", str(bundled_clip_path()))
    text = _render(reports)
    _assert_fits(text, ["metric", "value", "reference", "unit", "penetration", "knee peak accel", "pop ratio", "pelvis drop below ref."])
    # One row per metric: the metric names run down the first column.
    assert text.index("penetration") < text.index("knee peak accel") < text.index("pelvis lowest / mean")


def test_several_files_are_compact_tables_that_fit_80_columns(export: Path, tmp_path: Path) -> None:
    long_name = tmp_path / "a_rather_long_export_name_for_a_walk.glb"
    long_name.write_bytes(export.read_bytes())
    reports = _reports(str(export), str(long_name), str(bundled_clip_path()), "--reference", str(bundled_clip_path()))
    text = _render(reports)
    # Headers may wrap between words, never cut inside one.
    _assert_fits(text, ["drift", "skate", "ratio", "knee", "acc", "m/s²", "pelvis", "clearance", "deficit", "drop", "pinned", "left ankle"])
    assert "a_rather_lo" in text and "walk.bvh" in text


def test_json_has_the_fidelity_figures_and_the_reference_comparison(export: Path) -> None:
    report = _reports(str(export), "--reference", str(bundled_clip_path()))[0]
    fidelity, compared = report["fidelity"], report["reference"]
    assert fidelity["fps"] == 30.0 and len(fidelity["knees"]) == 2
    assert {j["label"] for j in fidelity["feet"]} >= {"left ankle", "left toe", "right ankle", "right toe"}
    assert compared["reference"]["frames"] > 0 and compared["cycles"] >= 2
    assert 0.9 < compared["speed_ratio"] < 1.6  # the default path walks 1.2 to 1.8 m/s; the clip 1.3
    # The clip against its own walk: ratio 1, no drop.
    own = _reports(str(bundled_clip_path()), "--reference", str(bundled_clip_path()))[0]["reference"]
    assert own["knee_accel_raw_ratio"] == pytest.approx(1.0, abs=0.05)


def test_thresholds_exit_1_and_name_what_failed(export: Path) -> None:
    ref = ["--reference", str(bundled_clip_path())]
    report = _reports(str(export), *ref)[0]
    ratio = report["reference"]["knee_accel_ratio"]
    passing = runner.invoke(app, ["check", str(export), *ref, "--max-knee-accel-ratio", f"{ratio * 1.01:.6g}", "--max-pop-ratio", "100"])
    assert passing.exit_code == 0, passing.output
    failing = runner.invoke(app, ["check", str(export), *ref, "--max-knee-accel-ratio", f"{ratio * 0.99:.6g}", "--max-pop-ratio", "100"])
    assert failing.exit_code == 1
    assert "reference.knee_accel_ratio" in failing.stderr and "--max-knee-accel-ratio" in failing.stderr
    assert "pop_ratio" not in failing.stderr
    # --max-penetration-mm bounds the dip beyond the reference's own with --reference, the dip itself without.
    dip = _reports(str(export))[0]["fidelity"]["penetration_mm"]  # without the reference's End Sites: no toe tips
    # Half the dip, however small (the bundled walk's is float32 rounding in the file, 2e-4 mm); any bound where there is none.
    alone = runner.invoke(app, ["check", str(export), "--max-penetration-mm", f"{dip * 0.5 if dip > 0 else 1e-3:.6g}"])
    assert alone.exit_code == (1 if dip > 0 else 0)
    assert ("fidelity.penetration_mm" in alone.stderr) == (dip > 0)


@pytest.mark.parametrize("text", ["abc", "-1", "0", "nan", "inf"])
def test_a_threshold_that_is_not_a_positive_number_is_one_line(export: Path, text: str) -> None:
    result = runner.invoke(app, ["check", str(export), "--max-pop-ratio", text])
    assert_one_line(result, "--max-pop-ratio", "—", "expected a positive number")


@pytest.mark.parametrize("limit", [limit for limit in LIMITS if limit.needs_reference], ids=lambda limit: limit.option)
def test_reference_thresholds_need_a_reference(export: Path, limit: object) -> None:
    option = limit.option  # type: ignore[attr-defined]
    result = runner.invoke(app, ["check", str(export), option, "1"])
    assert_one_line(result, option, "—", "needs --reference")


def test_a_reference_of_another_skeleton_is_one_line(export: Path, tmp_path: Path) -> None:
    other = tmp_path / "other.bvh"
    write_bvh(renamed(bundled(), {"LeftFoot": "LeftAnkle", "RightFoot": "RightAnkle"}), other)
    result = runner.invoke(app, ["check", str(export), "--reference", str(other)])
    assert_one_line(result, "other.bvh", "—", "not the same skeleton")
    assert "walk.glb" in result.stderr


def test_a_reference_with_no_walk_is_one_line(export: Path, tmp_path: Path) -> None:
    still = tmp_path / "still.bvh"
    write_bvh(standing(bundled()), still)
    result = runner.invoke(app, ["check", str(export), "--reference", str(still)])
    assert_one_line(result, "still.bvh", "—", "no walk to compare with")


def test_a_missing_reference_is_one_line(export: Path, tmp_path: Path) -> None:
    result = runner.invoke(app, ["check", str(export), "--reference", str(tmp_path / "gone.bvh")])
    assert_one_line(result, "gone.bvh", "—", "no such file")


def test_a_gltf_reference_reads_its_swing_apex_at_every_phase_of_our_frames(shared_data: Path, tmp_path: Path) -> None:
    """``--reference`` reads a glTF take at 8 phases of a frame, as benchmarks/fidelity.py does:
    RobotExpressive's swing apex is the least of them, 419.7 mm (tests/test_quality.py checks each
    phase against an independent reader), not the 426.6 its first phase alone reads."""
    take = shared_data / "gltf" / "RobotExpressive.glb"
    out = tmp_path / "robot.glb"
    result = runner.invoke(app, ["synth", "--clip", str(take), "--anim", "Walking", "-o", str(out)])
    assert result.exit_code == 0, result.output
    compared = _reports(str(out), "--reference", str(take), "--reference-anim", "Walking")[0]["reference"]
    assert compared["reference"]["swing_height_mm"][0] == pytest.approx(419.7, abs=0.1)


@pytest.mark.xfail(
    strict=True,
    reason="issue 12: its left toe tops 1.39 mm under the take's least top (pinned 0.79 mm low, the kernel 0.95 under its frames')",
)
def test_a_fast_robot_walk_keeps_its_takes_swing_height(shared_data: Path, tmp_path: Path) -> None:
    """RobotExpressive walked straight at the profile's fastest, 2.69 m/s (its clip walks 3.2): its
    swing toe peaks no more than the 1 mm a swing may fall short (benchmarks/fidelity.py) under
    the least top the take reads at any phase of our frames (--reference): 0.73 mm. Its right toe
    fell 4.9 mm short while prepare pinned it at its contact's median, 3.6 mm above where it lands
    and rests, and 1.1 mm while the kernel's clearance raise fell 0.5 mm short of a deficit (its
    own flexion 2.0 mm under the clip's toe at the swing top). prepare's window still reads the
    keyed feet on chords, 0.96 of a frame off the take's 30 fps frames: 1.25 mm off the top. Read
    at its keys and tiled every 23/24 s (not every 29 frames of 30 fps, 0.967 s), the take's least
    top is another (419.7 mm), and the left toe falls 1.39 mm short of it: its canonical clip pins
    it 0.79 mm lower in stance than the take stands, and the walk tops out 0.95 mm under the
    canonical frames' highest."""
    take = shared_data / "gltf" / "RobotExpressive.glb"
    path = tmp_path / "fast.yaml"
    path.write_text("format: gaitwalk-trajectory\nversion: 1\nsegments:\n  - straight: {duration: 8, speed: 2.69}\n")
    out = tmp_path / "robot.glb"
    walk = ["--trajectory", str(path), "--no-start-standing", "--no-stop", "-o", str(out)]
    result = runner.invoke(app, ["synth", "--clip", str(take), "--anim", "Walking", *walk])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["check", str(out), "--reference", str(take), "--reference-anim", "Walking", "--json"])
    assert json.loads(result.stdout)[0]["reference"]["swing_height_deficit_mm"] <= 1.0


def test_a_walk_on_an_ik_rig_is_read_at_the_virtual_toes_of_its_reference(shared_data: Path, tmp_path: Path) -> None:
    """RobotExpressive's toes are virtual, rigid with its IK feet where prepare put them (ahead of
    the ankle the way the knees point while the foot is down, read from the take's frames). A walk
    synthesised from it, read back for ``--reference``, is measured at those toes (the reference's
    ``feet_m``): here composed by tests/independent.py from the file's knee and foot with the
    canonical clip's two lengths. Placed again from the walk's own frames, around this turn its
    toes sat 19 and 30 mm elsewhere on the foot (3 and 4 mm on a straight line), so its swing apex
    was read at another point than the reference's."""
    import independent as I
    from gaitwalk.api import synthesize_trajectory
    from gaitwalk.cli.check import load_motion
    from gaitwalk.gaitlib import quality as Q
    from gaitwalk.gaitlib.canonical import to_character
    from gaitwalk.gaitlib.model import build_model
    from gaitwalk.gaitlib.prep import prepare
    from gaitwalk.gaitlib.trajectory import Arc, Straight, Trajectory
    from gaitwalk.io.clips import read_clip
    from gaitwalk.io.export import Character, write_clip
    from gaitwalk.io.profile_file import load_profile

    take = shared_data / "gltf" / "RobotExpressive.glb"
    loaded = read_clip(take, animation="Walking")
    result = prepare(loaded.clip)
    reference = Q.reference_walk(loaded.clip, prepared=result)
    model = build_model(result.canonical, load_profile())
    turn = Trajectory.from_segments([Straight(length=1.0, speed=2.0), Arc(angle_deg=180.0, radius=2.5)])
    walk = synthesize_trajectory(model, turn, fps=30.0, start_standing=False, stop=False)
    out = tmp_path / "turn.glb"
    write_clip(to_character(walk.clip, model.canon.virtual), out, character=Character(loaded.asset, result.placement))
    back = load_motion(out, None, None, None, None, reference)
    assert back.up_axis == "+Y" and back.scale == 1.0

    # The rig's joints by name from its skin: RobotExpressive's meshes are named as its bones.
    nodes = dict(zip(I.skin_joint_names(out), I.gltf_document(out).skins[0].joints, strict=True))
    world = I.gltf_world_matrices(out, I.gltf_animation_times(out, None, 30.0))
    canon = result.canonical
    names = canon.clip.skeleton.names
    offsets = canon.clip.skeleton.rest_offsets
    for _, knee, ankle, toe in canon.legs:
        foot = names[dict(canon.virtual.tolist())[int(ankle)]]
        knee_p, foot_m = world[nodes[names[knee]]][:, :3, 3], world[nodes[foot]]
        foot_r = foot_m[:, :3, :3] / np.linalg.norm(foot_m[:, :3, :3], axis=1, keepdims=True)
        shin = (foot_m[:, :3, 3] - knee_p) / np.linalg.norm(foot_m[:, :3, 3] - knee_p, axis=1, keepdims=True)
        oracle = knee_p + np.linalg.norm(offsets[ankle]) * shin + foot_r @ offsets[toe]
        np.testing.assert_allclose(back.positions[:, back.names.index(names[toe])], oracle, atol=5e-5)
