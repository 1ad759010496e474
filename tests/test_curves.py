"""``gaitwalk curves`` / ``gaitwalk diff`` and :mod:`gaitwalk.gaitlib.curves`.

Oracles: scipy ``Rotation`` for angles between rotations, rotation vectors and edits of a pose;
the chord formula for how far a joint moves when the root turns; the source clip and float32
precision for what a GLB, a USD and a BVH of the same clip must agree on.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from gaitwalk.cli.app import app
from gaitwalk.cli.curves import format_csv, format_json, load_curves, parse_csv, parse_json
from gaitwalk.gaitlib import curves as C
from gaitwalk.gaitlib.skeleton import Clip, Skeleton, local_from_world
from gaitwalk.io.bvh import read_bvh, write_bvh
from gaitwalk.io.gltf_write import write_glb
from gaitwalk.io.usd import write_usd

FPS = 50.0  # not glTF's default 30, so diff must sample a GLB at the other file's rate
NAMES = ("Hips", "Spine", "Head", "LeftUpLeg", "LeftLeg", "LeftFoot", "RightUpLeg")
PARENTS = np.array([-1, 0, 1, 0, 3, 4, 0])
# float32 storage: quaternion components to ~6e-8, so angles to ~1e-5 degrees; positions to ~1e-7 m.
FLOAT32_DEG = 1e-4
FLOAT32_M = 1e-6


def walk_clip(frames: int = 40, seed: int = 0) -> Clip:
    """A small leg-and-spine skeleton with tilted rest rotations, a travelling, bobbing root and a
    stretching spine (an animated non-root translation)."""
    rng = np.random.default_rng(seed)
    offsets = np.array([[0, 0.95, 0], [0, 0.12, 0.01], [0, 0.45, 0], [0.1, -0.05, 0], [0, -0.42, 0], [0, -0.4, 0.02], [-0.1, -0.05, 0]])
    rest = Rotation.from_rotvec(rng.normal(scale=0.5, size=(len(NAMES), 3))).as_quat()
    t = np.arange(frames) / FPS
    swing = 0.6 * np.sin(2 * np.pi * 1.1 * t[:, None, None] + rng.normal(size=(1, len(NAMES), 3)))
    local = Rotation.from_rotvec(swing.reshape(-1, 3)) * Rotation.from_quat(np.tile(rest, (frames, 1)))
    translations = np.broadcast_to(offsets, (frames, len(NAMES), 3)).copy()
    translations[:, 0] = np.stack((0.1 * np.sin(t), 0.95 + 0.03 * np.sin(4 * np.pi * t), 1.3 * t), axis=1)
    translations[:, 1, 1] += 0.02 * np.sin(2 * np.pi * t)
    return Clip(Skeleton(NAMES, PARENTS, offsets, rest), FPS, local.as_quat().reshape(frames, -1, 4), translations[:, 0], translations)


def with_rotations(clip: Clip, rotations: np.ndarray) -> Clip:
    return Clip(clip.skeleton, clip.fps, rotations, clip.root_translation, clip.joint_translations)


def nudged(clip: Clip, joint: str, frame: int, degrees: float, axis: tuple[float, float, float] = (0.3, 0.8, -0.5)) -> Clip:
    """``clip`` with one joint's local rotation turned by ``degrees`` on one frame (scipy does the turn)."""
    rotations = np.array(clip.rotations)
    j = clip.skeleton.index(joint)
    turn = Rotation.from_rotvec(np.radians(degrees) * np.asarray(axis) / np.linalg.norm(axis))
    rotations[frame, j] = (Rotation.from_quat(rotations[frame, j]) * turn).as_quat()
    return with_rotations(clip, rotations)


@pytest.fixture(scope="module")
def exports(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("exports")
    clip = walk_clip()
    files = {"glb": folder / "walk.glb", "usda": folder / "walk.usda", "bvh": folder / "walk.bvh"}
    write_glb(clip, files["glb"])
    write_usd(clip, files["usda"])
    write_bvh(clip, files["bvh"])
    return files


runner = CliRunner()


def gaitwalk(*args: object) -> tuple[int, str, str]:
    result = runner.invoke(app, [str(a) for a in args])
    if result.exception and not isinstance(result.exception, SystemExit):
        raise result.exception
    return result.exit_code, result.stdout, result.stderr


def diff_json(*args: object) -> tuple[int, dict]:
    code, out, err = gaitwalk("diff", *args, "--json", "--top", "0")
    assert code in (0, 1), err
    return code, json.loads(out)


# --- across formats ------------------------------------------------------------------------


def test_glb_and_usd_of_one_clip_are_equal_within_float32(exports: dict[str, Path]) -> None:
    code, report = diff_json(exports["glb"], exports["usda"])
    assert code == 0 and report["equal"] and not report["problems"]
    # The GLB was sampled at the USD's 50 fps without being told (glTF's default is 30).
    assert report["a"]["fps"] == report["b"]["fps"] == FPS and report["frames_compared"] == 40
    assert report["max_delta"]["m"] < FLOAT32_M and report["max_delta"]["deg"] < FLOAT32_DEG
    # Every joint's translation and rotation was compared, not only the animated ones.
    assert len(report["channels"]) == 2 * len(NAMES)
    # Both agree with the source clip to float32 precision too.
    source = C.channel_table(walk_clip())
    for f in ("glb", "usda"):
        r = C.compare(source, load_curves(exports[f], fps=FPS))
        assert r.equal and r.max_delta("m") < FLOAT32_M and r.max_delta("deg") < FLOAT32_DEG


def test_bvh_and_glb_agree_in_local_and_world_mode(exports: dict[str, Path]) -> None:
    # BVH has no rest rotations; the GLB keeps the clip's tilted ones: the rest poses differ...
    bvh_rest = read_bvh(exports["bvh"]).clip.skeleton.rest_rotations
    assert np.allclose(bvh_rest, [0, 0, 0, 1]) and not np.allclose(walk_clip().skeleton.rest_rotations, [0, 0, 0, 1])
    # ...but the animated local transforms are the same, and so is the world motion.
    for mode in ([], ["--world"]):
        code, report = diff_json(exports["bvh"], exports["glb"], *mode)
        assert code == 0 and report["equal"], report
        assert report["mode"] == ("world" if mode else "local")
        # BVH prints 6 decimals: 5e-7 per translation component, 5e-7 degrees per Euler angle.
        assert report["max_delta"]["m"] < 2e-6 and report["max_delta"]["deg"] < FLOAT32_DEG


# --- what a difference looks like ------------------------------------------------------------


def test_a_half_degree_change_on_one_frame_is_found(exports: dict[str, Path], tmp_path: Path) -> None:
    changed = tmp_path / "changed.glb"
    write_glb(nudged(walk_clip(), "LeftLeg", 11, 0.5), changed)
    code, report = diff_json(exports["usda"], changed)
    assert code == 1 and not report["equal"] and not report["problems"]
    worst = report["channels"][0]
    assert (worst["joint"], worst["channel"], worst["frame"], worst["unit"]) == ("LeftLeg", "rotation", 11, "deg")
    assert worst["delta"] == pytest.approx(0.5, abs=FLOAT32_DEG) and worst["frames_over"] == 1
    assert report["channels_over"] == 1  # local channels: nothing else changed
    # The table names it too, in red and first.
    code, out, _ = gaitwalk("diff", exports["usda"], changed, "--top", "3")
    assert code == 1
    first_row = next(line for line in out.splitlines() if "LeftLeg" in line)
    assert "rotation" in first_row and " 11 " in first_row and "0.5" in first_row
    assert "different" in out
    # A looser tolerance accepts it.
    assert gaitwalk("diff", exports["usda"], changed, "--angle-tol", "0.6")[0] == 0
    # In world mode the turn shows on the joint and every descendant, not on the rest.
    code, report = diff_json(exports["usda"], changed, "--world")
    over = {(c["joint"], c["channel"]) for c in report["channels"] if c["frames_over"]}
    assert over == {("LeftLeg", "orientation"), ("LeftFoot", "orientation"), ("LeftFoot", "position")}


def test_world_mode_matches_the_chord_of_a_root_turn() -> None:
    clip = walk_clip()
    frame, degrees = 7, 0.5
    rotations = np.array(clip.rotations)
    # Turn the whole body about world +Y through the root: every joint moves on a circle about it.
    rotations[frame, 0] = (Rotation.from_euler("y", degrees, degrees=True) * Rotation.from_quat(rotations[frame, 0])).as_quat()
    a, b = C.channel_table(clip), C.channel_table(with_rotations(clip, rotations))
    local = C.compare(a, b)
    assert [(c.joint, c.channel, c.frame) for c in local.over] == [("Hips", "rotation", frame)]
    assert local.over[0].delta == pytest.approx(degrees, abs=1e-9)
    world = C.compare(a, b, world=True)
    _, pos = clip.world()
    radius = np.linalg.norm((pos[frame] - pos[frame, 0])[:, [0, 2]], axis=1)
    chord = 2 * radius * np.sin(np.radians(degrees) / 2)
    got = {(c.joint, c.channel): c for c in world.channels}
    for j, name in enumerate(NAMES):
        assert got[name, "orientation"].delta == pytest.approx(degrees, abs=1e-9)
        assert got[name, "position"].delta == pytest.approx(chord[j], abs=1e-12)
        assert got[name, "position"].frames_over == (1 if chord[j] > C.DEFAULT_ABS_TOL else 0)


def test_rotation_delta_is_the_angle_between_rotations() -> None:
    rng = np.random.default_rng(5)
    frames, joints = 30, 4
    qa = Rotation.random(frames * joints, rng).as_quat().reshape(frames, joints, 4)
    qb = (Rotation.from_quat(qa.reshape(-1, 4)) * Rotation.from_rotvec(rng.normal(scale=0.05, size=(frames * joints, 3)))).as_quat()
    qb = qb.reshape(frames, joints, 4) * rng.choice([-1.0, 1.0], size=(frames, joints, 1))  # random signs
    t = np.zeros((frames, joints, 3))
    names = tuple(f"j{k}" for k in range(joints))
    parents = np.array([-1, 0, 1, 1])

    def curves(q: np.ndarray) -> C.Curves:
        return C.Curves(names, parents, 30.0, t, q, np.zeros((joints, 3)), np.ones(joints, bool))

    result = C.compare(curves(qa), curves(qb))
    oracle = np.degrees((Rotation.from_quat(qa.reshape(-1, 4)).inv() * Rotation.from_quat(qb.reshape(-1, 4))).magnitude()).reshape(
        frames, joints
    )
    for c in result.channels:
        if c.channel == "rotation":
            k = names.index(c.joint)
            assert c.delta == pytest.approx(oracle[:, k].max(), rel=1e-9) and c.frame == int(oracle[:, k].argmax())
            assert c.frames_over == int((oracle[:, k] > C.DEFAULT_ANGLE_TOL_DEG).sum())
    assert [c.severity for c in result.channels] == sorted((c.severity for c in result.channels), reverse=True)


def test_q_and_minus_q_are_equal() -> None:
    clip = walk_clip()
    a = C.channel_table(clip)
    # Negate whole joints in the clip (its rotations stay continuous, so the sign survives)...
    flipped = with_rotations(clip, clip.rotations * np.array([-1, 1, -1, 1, 1, -1, 1.0])[None, :, None])
    assert np.allclose(flipped.rotations[:, 0], -clip.rotations[:, 0])
    b = C.channel_table(flipped)
    assert format_csv(a) == format_csv(b)  # the export is canonical (qw >= 0 on frame 0)
    # ...and every other frame in raw curves, where component differences would be 2.
    signs = np.where(np.arange(clip.num_frames) % 2, -1.0, 1.0)[:, None, None]
    raw = C.Curves(a.names, a.parents, a.fps, a.translations, a.rotations * signs, a.rest_offsets, a.translated)
    result = C.compare(a, raw)
    assert result.equal and result.max_delta("deg") < 1e-9


# --- structure -------------------------------------------------------------------------------


def test_mismatched_frame_counts_are_reported_and_not_equal(exports: dict[str, Path], tmp_path: Path) -> None:
    clip = walk_clip()
    short = Clip(clip.skeleton, clip.fps, clip.rotations[:-1], clip.root_translation[:-1], clip.local_translations()[:-1])
    write_glb(short, tmp_path / "short.glb")
    code, out, _ = gaitwalk("diff", exports["usda"], tmp_path / "short.glb")
    assert code == 1
    assert "frame counts differ: 40 in walk.usda, 39 in short.glb; compared the first 39" in " ".join(out.split())
    code, report = diff_json(exports["usda"], tmp_path / "short.glb")
    assert report["frames_compared"] == 39 and report["channels_over"] == 0 and len(report["problems"]) == 1


def test_mismatched_frame_rates_and_joints(exports: dict[str, Path], tmp_path: Path) -> None:
    code, report = diff_json(exports["usda"], exports["glb"], "--fps", "25")
    assert code == 1 and report["frames_compared"] == 0
    assert report["problems"] == ["frame rates differ: 50 fps in walk.usda, 25 fps in walk.glb; frames not compared"]
    clip = walk_clip()
    renamed = Skeleton(("Hips", "Spine", "Neck", *NAMES[3:]), PARENTS, clip.skeleton.rest_offsets, clip.skeleton.rest_rotations)
    write_usd(Clip(renamed, FPS, clip.rotations, clip.root_translation, clip.joint_translations), tmp_path / "renamed.usda")
    code, report = diff_json(exports["usda"], tmp_path / "renamed.usda")
    assert code == 1 and report["channels_over"] == 0
    assert report["problems"] == ["1 joint(s) only in walk.usda: 'Head'", "1 joint(s) only in renamed.usda: 'Neck'"]


def test_world_mode_compares_different_hierarchies(tmp_path: Path) -> None:
    clip = walk_clip()
    # The same world motion with RightUpLeg hung under Spine instead of Hips.
    parents = PARENTS.copy()
    parents[6] = 1
    rot, pos = clip.world()
    lrot, lpos = local_from_world(parents, rot, pos)
    rest_rot, rest_pos = local_from_world(parents, *clip.skeleton.rest_pose())
    other = Clip(Skeleton(NAMES, parents, rest_pos, rest_rot), FPS, lrot, lpos[:, 0], lpos)
    write_usd(clip, tmp_path / "a.usda")
    write_usd(other, tmp_path / "b.usda")
    code, report = diff_json(tmp_path / "a.usda", tmp_path / "b.usda")
    assert code == 1 and report["problems"] == [
        "joint 'RightUpLeg' has parent 'Hips' in a.usda but 'Spine' in b.usda; its local channels are not comparable (try world mode)"
    ]
    assert "RightUpLeg" not in {c["joint"] for c in report["channels"]}
    code, report = diff_json(tmp_path / "a.usda", tmp_path / "b.usda", "--world")
    assert code == 0 and report["max_delta"]["m"] < FLOAT32_M


# --- the curves export -----------------------------------------------------------------------


def test_curves_csv_layout_and_values(exports: dict[str, Path]) -> None:
    code, out, _ = gaitwalk("curves", exports["usda"])
    assert code == 0
    lines = out.splitlines()
    assert lines[:4] == ["# gaitwalk curves 1", "# source,walk.usda", "# fps,50.0", "# frames,40"]
    start = lines.index("joint,channel,frame,value")
    rows = list(csv.reader(lines[start + 1 :]))
    clip = walk_clip()
    # Translations for the root and the stretching spine only; rotations for every joint.
    per_joint = {n: 7 + (3 if n in ("Hips", "Spine") else 0) for n in NAMES}
    assert len(rows) == sum(per_joint.values()) * clip.num_frames
    assert [r[0] for r in rows[::10]][: 2 * 40] == ["Hips"] * 40 + ["Spine"] * 40  # joint-major, then frame
    assert [r[1] for r in rows[:10]] == ["tx", "ty", "tz", "qx", "qy", "qz", "qw", "rx", "ry", "rz"]
    values = {(r[0], r[1], int(r[2])): r[3] for r in rows}
    for j, name in enumerate(NAMES):
        q = clip.rotations[:, j] * np.sign(clip.rotations[0, j, 3])  # qw >= 0 on frame 0, continuous after
        rotvec = Rotation.from_quat(clip.rotations[:, j]).as_rotvec(degrees=True)
        for f in (0, 17, 39):
            got_q = [float(values[name, c, f]) for c in ("qx", "qy", "qz", "qw")]
            assert np.allclose(got_q, q[f], atol=5e-7 + 1e-7)
            assert np.allclose([float(values[name, c, f]) for c in ("rx", "ry", "rz")], rotvec[f], atol=5e-4 + 1e-5)
            assert all(len(values[name, c, f].split(".")[1]) == 6 for c in ("qx", "qy", "qz", "qw"))
    assert float(values["Spine", "ty", 10]) == pytest.approx(clip.local_translations()[10, 1, 1], abs=5e-6 + 1e-7)
    assert not any(v.startswith("-0.") and float(v) == 0 for v in values.values())


def test_curves_output_is_byte_identical(exports: dict[str, Path], tmp_path: Path) -> None:
    for sub in ("one", "two"):  # two writes of the same clip, in different folders
        (tmp_path / sub).mkdir()
        write_glb(walk_clip(), tmp_path / sub / "walk.glb")
        assert gaitwalk("curves", tmp_path / sub / "walk.glb", "--fps", FPS, "-o", tmp_path / sub / "walk.csv")[0] == 0
        assert gaitwalk("curves", tmp_path / sub / "walk.glb", "--fps", FPS, "-o", tmp_path / sub / "walk.json")[0] == 0
    for name in ("walk.csv", "walk.json"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()
    _, stdout, _ = gaitwalk("curves", tmp_path / "one" / "walk.glb", "--fps", FPS)
    assert stdout.encode() == (tmp_path / "one" / "walk.csv").read_bytes()
    _, again, _ = gaitwalk("curves", tmp_path / "one" / "walk.glb", "--fps", FPS)
    assert again == stdout
    doc = json.loads((tmp_path / "one" / "walk.json").read_text())
    assert doc["source"] == "walk.glb" and doc["fps"] == FPS and doc["frames"] == 40
    assert [j["name"] for j in doc["joints"]] == list(NAMES)
    # Same data as the CSV: every channel, the same rounded values.
    csv_rows = list(csv.reader(stdout.splitlines()[stdout.splitlines().index("joint,channel,frame,value") + 1 :]))
    from_csv = {(r[0], r[1], int(r[2])): float(r[3]) for r in csv_rows}
    from_json = {(c["joint"], c["channel"], f): v for c in doc["channels"] for f, v in enumerate(c["values"])}
    assert from_csv == from_json


def test_exports_read_back_as_golden_files(exports: dict[str, Path], tmp_path: Path) -> None:
    golden = tmp_path / "golden.csv"
    assert gaitwalk("curves", exports["glb"], "--fps", FPS, "-o", golden)[0] == 0
    assert gaitwalk("curves", exports["glb"], "--fps", FPS, "-o", tmp_path / "golden.json")[0] == 0
    # Rounding to the printed decimals stays inside the default tolerances.
    for other in (exports["usda"], exports["bvh"], exports["glb"], tmp_path / "golden.json"):
        code, report = diff_json(golden, other)
        assert code == 0, report
    code, report = diff_json(golden, exports["usda"], "--world")
    assert code == 0
    # An edited golden value is found: Hips tx on frame 3, 1 mm off.
    lines = golden.read_text().splitlines()
    k = lines.index(next(line for line in lines if line.startswith("Hips,tx,3,")))
    lines[k] = f"Hips,tx,3,{float(lines[k].split(',')[3]) + 0.001:.5f}"
    golden.write_text("\n".join(lines) + "\n")
    code, report = diff_json(golden, exports["usda"])
    assert code == 1
    assert (report["channels"][0]["joint"], report["channels"][0]["channel"], report["channels"][0]["frame"]) == ("Hips", "translation", 3)
    assert report["channels"][0]["delta"] == pytest.approx(0.001, abs=1e-5)


def test_text_formats_round_trip_awkward_names(tmp_path: Path) -> None:
    clip = walk_clip()
    names = ('Hips, "main"', "#Spine", "Head", "Left Up Leg", "mixamorig:LeftLeg", "LeftFoot", "")
    odd = Clip(
        Skeleton(names, PARENTS, clip.skeleton.rest_offsets, clip.skeleton.rest_rotations),
        FPS,
        clip.rotations,
        clip.root_translation,
        clip.joint_translations,
    )
    curves = C.channel_table(odd, "odd.glb")
    for back in (parse_csv(format_csv(curves), tmp_path / "x.csv"), parse_json(format_json(curves), tmp_path / "x.json")):
        assert back.names == names and np.array_equal(back.parents, PARENTS) and np.array_equal(back.translated, curves.translated)
        result = C.compare(curves, back)
        assert result.equal and result.max_delta("m") <= 0.5e-5 * np.sqrt(3) and result.max_delta("deg") < 2e-4


# --- bad input -------------------------------------------------------------------------------


def test_bad_input_exits_2_with_one_line(exports: dict[str, Path], tmp_path: Path) -> None:
    code, _, err = gaitwalk("diff", tmp_path / "missing.glb", exports["glb"])
    assert code == 2 and "missing.glb" in err and "no such file" in err and len(err.strip().splitlines()) == 1
    bad = tmp_path / "bad.csv"
    text = format_csv(C.channel_table(walk_clip(frames=3), "x.glb")).splitlines()
    k = text.index("joint,channel,frame,value") + 5
    text[k] = text[k].rsplit(",", 1)[0] + ",oops"
    bad.write_text("\n".join(text) + "\n")
    code, _, err = gaitwalk("diff", bad, exports["glb"])
    assert code == 2 and f"bad.csv:line {k + 1}: frame and value must be numbers" in err
    (tmp_path / "not.csv").write_text("a,b\n1,2\n")
    assert gaitwalk("diff", tmp_path / "not.csv", exports["glb"])[0] == 2
    code, _, err = gaitwalk("curves", exports["glb"], "-o", tmp_path / "out.txt")
    assert code == 2 and "--format" in err and not (tmp_path / "out.txt").exists()
    assert gaitwalk("curves", exports["bvh"], "--anim", "walk")[0] == 2
