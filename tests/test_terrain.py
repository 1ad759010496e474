"""Issue 16: walking on a ground mesh or a height map (``--terrain``).

The ground is checked against what it was made from: the glTF's own triangles by vertical rays in
numpy (tests/terrain_oracle.py), a USD stage written by usd-core, the hill's analytic height
(examples/make_terrain.py). Walks are checked on what is written, read back by the independent
glTF reader, against that ray-cast ground (tests/terrain_walks.py), for the bundled walk and every
shared real clip. Bad ground files are refused through the real command line.
"""

from __future__ import annotations

import hashlib
import importlib.util
import io
import json
import math
import shutil
import struct
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from PIL import Image
from typer.testing import CliRunner

import terrain_walks
from gaitwalk.api import load_source, load_trajectory, synthesize_trajectory
from gaitwalk.cli.app import app
from gaitwalk.gaitlib.model import build_model
from gaitwalk.gaitlib.terrain import Terrain
from gaitwalk.io import terrain_file
from gaitwalk.io.profile_file import load_profile
from gaitwalk.io.terrain_file import load_terrain
from independent import gltf_world_positions
from terrain_oracle import gltf_triangles, ray_heights
from test_fuzz import fuzz, mutated_bytes, mutated_text, refused_or_valid

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples" / "terrain"
runner = CliRunner()


def _make_terrain() -> ModuleType:
    spec = importlib.util.spec_from_file_location("make_terrain", REPO / "examples" / "make_terrain.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_terrain"] = module
    spec.loader.exec_module(module)
    return module


M = _make_terrain()


def test_the_example_grounds_are_what_the_script_makes() -> None:
    for name, data in M.files().items():
        assert (EXAMPLES / name).read_bytes() == data, f"examples/terrain/{name}: run python examples/make_terrain.py"


# --- the ground --------------------------------------------------------------------------------


def _away_from_edges(z: np.ndarray, margin: float) -> np.ndarray:
    """Points of the strip further than ``margin`` from a riser (where a grid blurs the step) and
    from the ramp's ends (where bilinear heights cut the corner, by up to 0.1 mm at 2 cm)."""
    edges = np.array([M.RAMP_START, M.LANDING_START, *(M.STAIRS_START + M.TREAD * np.arange(M.STEPS))])
    return np.min(np.abs(z[:, None] - edges[None, :]), axis=1) > margin


def test_the_mesh_grid_is_the_mesh_under_vertical_rays() -> None:
    ground = load_terrain(EXAMPLES / "strip.glb")
    triangles = gltf_triangles(EXAMPLES / "strip.glb")
    rng = np.random.default_rng(16)
    x = rng.uniform(-1.4, 1.4, 4000)
    z = rng.uniform(0.05, M.STRIP_LENGTH - 0.05, 4000)
    keep = _away_from_edges(z, 2.0 * ground.cell)
    expected = ray_heights(triangles, x[keep], z[keep])
    assert np.all(np.isfinite(expected))
    np.testing.assert_allclose(ground.height(x[keep], z[keep]), expected, atol=2e-6)  # float32 vertices
    np.testing.assert_allclose(expected, M.strip_height(z[keep]), atol=2e-6)
    # On the ramp the normal is the plane's: 8 degrees from vertical, tilted back along -z.
    on_ramp = np.linspace(M.RAMP_START + 0.1, M.LANDING_START - 0.1, 50)
    normal = ground.normal(np.zeros_like(on_ramp), on_ramp)
    slope = math.radians(M.RAMP_DEG)
    np.testing.assert_allclose(normal, np.tile([0.0, math.cos(slope), -math.sin(slope)], (50, 1)), atol=1e-6)
    # A riser is resolved to within one cell: a cell past it the ground is the lower tread's.
    riser = M.STAIRS_START + M.TREAD
    assert ground.height(0.0, riser - ground.cell) == pytest.approx(M.strip_height(riser - 0.01), abs=1e-6)
    assert ground.height(0.0, riser + ground.cell) == pytest.approx(M.strip_height(riser + 0.01), abs=1e-6)


def test_a_z_up_centimetre_usd_stage_is_the_same_ground(tmp_path: Path) -> None:
    from pxr import Usd, UsdGeom

    triangles = gltf_triangles(EXAMPLES / "strip.glb")
    stage = Usd.Stage.CreateNew(str(tmp_path / "strip.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    xform = UsdGeom.Xform.Define(stage, "/World")
    xform.AddTranslateOp().Set((0.0, 0.0, 0.0))
    mesh = UsdGeom.Mesh.Define(stage, "/World/Strip")
    z_up = np.stack((triangles[..., 0], -triangles[..., 2], triangles[..., 1]), axis=-1) * 100.0  # Y-up metres to Z-up cm
    mesh.GetPointsAttr().Set(z_up.reshape(-1, 3).tolist())
    mesh.GetFaceVertexCountsAttr().Set([3] * len(triangles))
    mesh.GetFaceVertexIndicesAttr().Set(list(range(3 * len(triangles))))
    stage.GetRootLayer().Save()
    from_usd, from_gltf = load_terrain(tmp_path / "strip.usda"), load_terrain(EXAMPLES / "strip.glb")
    assert from_usd.shape == from_gltf.shape
    np.testing.assert_allclose(from_usd.origin, from_gltf.origin, atol=1e-6)
    np.testing.assert_allclose(from_usd.heights, from_gltf.heights, atol=1e-5)


def test_the_height_map_is_the_hill() -> None:
    ground = load_terrain(EXAMPLES / "hill.yaml")
    assert ground.shape == (201, 201) and ground.cell == pytest.approx(M.HILL_CELL)
    coords = -M.HILL_HALF + M.HILL_CELL * np.arange(201)
    x, z = np.meshgrid(coords, coords)
    np.testing.assert_allclose(ground.heights, M.hill_height(x, z), atol=0.5 * M.HILL_SCALE + 1e-12)
    # Rows run along +z: the hill's flank at z = -3 m is row 70, not column 70.
    assert ground.height(0.0, -3.0) == pytest.approx(M.hill_height(0.0, -3.0), abs=M.HILL_SCALE)
    steepest = np.degrees(np.arctan(np.hypot(*np.gradient(ground.heights, M.HILL_CELL)))).max()
    assert steepest == pytest.approx(15.0, abs=0.2)


def test_beyond_the_grid_the_ground_keeps_its_edge_height() -> None:
    ground = Terrain(np.array([[0.0, 1.0], [2.0, 3.0]]), (0.0, 0.0), 1.0, np.ones((2, 2), dtype=bool))
    h, dx, dz = ground.sample([-5.0, 9.0, 0.5, 0.5], [0.5, 0.5, -4.0, 7.0])
    np.testing.assert_allclose(h, [1.0, 2.0, 0.5, 2.5])
    np.testing.assert_allclose(dx, [0.0, 0.0, 1.0, 1.0])
    np.testing.assert_allclose(dz, [2.0, 2.0, 0.0, 0.0])


# --- walks -------------------------------------------------------------------------------------

CLIPS = [None, *terrain_walks.real_clips()]
CMU = "bvh/cmu_131_01_start_walk_stop_maxfriendly.bvh"
CESIUM = "gltf/CesiumMan.glb"


def _assert_issue_figures(f: terrain_walks.WalkFigures) -> None:
    assert f.planted_mm <= 6.0, f
    assert f.drift_mm <= 1.0, f
    # No deeper than 5 mm below standing height, beyond what the clip's own feet do on flat ground.
    assert f.below_mm <= 5.0 + max(f.flat_below_mm, 0.0), f
    assert math.isnan(f.pelvis_cm) or f.pelvis_cm <= 6.0, f
    # At most 3, or (a clip that pops more on flat ground: bandai2 masculine on the hill's circle,
    # 3.33) no more than 5 % over its flat walk.
    assert f.pop_ratio <= max(3.0, 1.05 * f.flat_pop_ratio), f
    assert f.path_worst_m < f.quarter_stride_m and f.path_end_m <= 0.02, f


@pytest.mark.parametrize("spec", CLIPS)
def test_the_strip_up_the_ramp_to_the_stairs(spec: str | None) -> None:
    """The issue's figures over flat ground, the 8 degree ramp and the landing (to 0.5 m before
    the first riser)."""
    _assert_issue_figures(terrain_walks.figures(spec, until_z=terrain_walks.STAIRS - 0.5))


@pytest.mark.parametrize("spec", CLIPS)
def test_the_whole_strip_down_the_stairs(spec: str | None) -> None:
    """The whole strip: the ramp, the landing and the four steps down. The long-stepping clips
    (masculine, CMU) take one tread a step, their steps quickened by the slope ahead (the profile's
    cadence_downhill); CesiumMan two, a step too long for its tread shortened only to the nearest
    clean landing (terrain.c's ground_landing), which kept its pelvis over its feet (pop 4.32 -> 2.21)."""
    _assert_issue_figures(terrain_walks.figures(spec))


# Up the stairs (the strip walked back) the clearance looks where the swing toe is and the swing takes
# its way as late over a riser as its lift needs (terrain.c LIFT_ACCEL). RobotExpressive's sole (0.47 m)
# fits no 35 cm tread: its ankle and toe land on one (terrain.c's bears), and at the foot of the ramp
# its landing moves off the bend its sole would bridge (BRIDGE_MAX; 11 mm off its height there).
# (CesiumMan's steps up them are shortened to what its legs reach, as up the ramp: pop 3.17 -> 2.58.)
@pytest.mark.parametrize("spec", CLIPS)
def test_the_strip_back_up_the_stairs(spec: str | None) -> None:
    """The strip walked from its far end: up the four steps, across the landing and down the ramp."""
    _assert_issue_figures(terrain_walks.figures(spec, path_text=terrain_walks.STRIP_BACK_PATH, pelvis_over=None))


@pytest.mark.parametrize("spec", CLIPS)
def test_the_hill_on_a_circle(spec: str | None) -> None:
    """The 15 degree height map walked on a 3 m circle across its flank, against the hill's own
    formula (not the map's pixels)."""
    f = terrain_walks.figures(spec, terrain_walks.HILL, terrain_walks.HILL_PATH, height=terrain_walks.hill_height, pelvis_over=None)
    _assert_issue_figures(f)


# Up the ramp, the clips whose legs cannot reach the lower ground behind at their flat-ground step
# (model.py's _uphill_reach; CesiumMan's at 1.1 m/s is 21 % longer than its clip's, its knees nearly
# straight and its heel high at push-off) take shorter, quicker steps, down to the profile's
# shortest_uphill_step.
REACH_SHORTENED = {CESIUM, "bvh/bandai1_walk_sad_001.bvh"}


def _uphill_profile(folder: Path, cadence_uphill: float = 0.0, shortest_uphill_step: float = 0.7) -> Path:
    profile = folder / "uphill.yaml"
    text = (REPO / "configs" / "default.yaml").read_text()
    assert "  cadence_uphill: 0.0\n" in text and "  shortest_uphill_step: 0.7\n" in text
    text = text.replace("  cadence_uphill: 0.0\n", f"  cadence_uphill: {cadence_uphill}\n")
    profile.write_text(text.replace("  shortest_uphill_step: 0.7\n", f"  shortest_uphill_step: {shortest_uphill_step}\n"))
    return profile


@pytest.mark.parametrize("spec", CLIPS)
def test_steps_quicken_and_shorten_on_slopes_as_the_profile_says(spec: str | None, tmp_path: Path) -> None:
    """The 8 degree ramp walked down with the default profile (Franz & Kram's +0.77 % cadence per
    degree downhill) and up with one whose uphill cadence is +1 % per degree: at the path's speed,
    steps on the ramp are shorter than on flat ground by 1 / (1 + rate x 8), and quicker; up it,
    a clip whose legs cannot reach steps shorter still, but no shorter than 0.7 of its flat step."""
    profile = _uphill_profile(tmp_path, cadence_uphill=0.01)
    for path_text, rate, file in ((terrain_walks.STRIP_BACK_PATH, 0.0077, None), (terrain_walks.STRIP_PATH, 0.01, profile)):
        steps = terrain_walks.ramp_steps(spec, path_text, file)
        expected = 1.0 / (1.0 + rate * 8.0)
        assert steps.steps >= 2, steps
        if spec in REACH_SHORTENED and path_text == terrain_walks.STRIP_PATH:
            assert 0.7 - 0.015 <= steps.length_ratio < expected - 0.015, (path_text, steps)
            assert abs(steps.time_ratio - steps.length_ratio) <= 0.05, (path_text, steps)
            continue
        assert abs(steps.length_ratio - expected) <= 0.015, (path_text, steps)
        # Landings fall on whole frames, and RobotExpressive's rolling ankle stops late by a frame or
        # two (its time ratio up the ramp: 0.974 against 0.926); steps of unchanged time would be 1.
        assert abs(steps.time_ratio - expected) <= 0.05, (path_text, steps)


@pytest.mark.parametrize("spec", CLIPS)
def test_up_the_ramp_only_legs_that_cannot_reach_take_shorter_steps(spec: str | None, tmp_path: Path) -> None:
    """The default profile (no uphill cadence change, Franz & Kram): up the ramp each clip keeps
    its flat-ground step, but those whose legs cannot reach it there (REACH_SHORTENED), whose steps
    shorten (a profile with shortest_uphill_step: 1 keeps them)."""
    steps = terrain_walks.ramp_steps(spec)
    assert steps.steps >= 2, steps
    if spec not in REACH_SHORTENED:
        assert abs(steps.length_ratio - 1.0) <= 0.015, steps
        return
    assert 0.7 - 0.015 <= steps.length_ratio <= 0.95, steps
    kept = terrain_walks.ramp_steps(spec, profile=_uphill_profile(tmp_path, shortest_uphill_step=1.0))
    assert abs(kept.length_ratio - 1.0) <= 0.015, kept


def _flat_mesh(folder: Path) -> Path:
    path = folder / "flat.glb"
    path.write_bytes(M.quads_glb([np.array([[-10.0, 0.0, -10.0], [10.0, 0.0, -10.0], [10.0, 0.0, 30.0], [-10.0, 0.0, 30.0]])], "flat"))
    return path


@pytest.mark.parametrize("spec", CLIPS)
def test_a_flat_mesh_is_todays_walk(spec: str | None, tmp_path: Path) -> None:
    clip, anim = (None, None) if spec is None else (terrain_walks.DATA / spec.partition(":")[0], spec.partition(":")[2] or None)
    canon = load_source(clip, anim).canonical
    path = load_trajectory(None)
    flat = synthesize_trajectory(build_model(canon, load_profile()), path, 30.0)
    on_mesh = synthesize_trajectory(build_model(canon, load_profile(), load_terrain(_flat_mesh(tmp_path))), path, 30.0)
    assert on_mesh.clip.num_frames == flat.clip.num_frames
    assert np.abs(on_mesh.clip.world()[1] - flat.clip.world()[1]).max() <= 1e-6
    assert np.array_equal(on_mesh.contacts, flat.contacts)


def test_a_path_off_the_ground_warns_once_where_it_leaves(tmp_path: Path) -> None:
    path = tmp_path / "long.yaml"
    path.write_text("start: [0, 0.5]\nheading: 0\nsegments:\n  - straight: {length: 15, speed: 1.1}\n")
    out = tmp_path / "walk.glb"
    result = runner.invoke(
        app,
        ["synth", "--terrain", str(EXAMPLES / "strip.glb"), "--trajectory", str(path), "-o", str(out), "--no-start-standing", "--no-stop"],
    )
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.stderr.splitlines() if "leaves the ground" in line]
    assert len(warnings) == 1 and "(0.00, 14.0" in warnings[0], result.stderr
    assert out.is_file()


def test_check_measures_above_the_ground(tmp_path: Path) -> None:
    path = tmp_path / "strip.yaml"
    path.write_text(terrain_walks.STRIP_PATH)
    strip = str(EXAMPLES / "strip.glb")
    on_strip, on_flat = tmp_path / "strip.glb", tmp_path / "flat.glb"
    assert (
        runner.invoke(
            app, ["synth", "--terrain", strip, "--trajectory", str(path), "-o", str(on_strip), "--no-start-standing", "--no-stop"]
        ).exit_code
        == 0
    )
    assert runner.invoke(app, ["synth", "--trajectory", str(path), "-o", str(on_flat), "--no-start-standing", "--no-stop"]).exit_code == 0

    def feet(*args: str) -> dict[str, dict[str, float]]:
        report = json.loads(runner.invoke(app, ["check", *args, "--json"]).stdout)[0]
        return {foot["label"]: foot for foot in report["fidelity"]["feet"]}

    flat, above, level = feet(str(on_flat)), feet(str(on_strip), "--terrain", strip), feet(str(on_strip))
    for label, foot in flat.items():
        # Above the strip each joint stands where it stands on flat ground; from y = 0 it does not.
        assert above[label]["standing_m"] == pytest.approx(foot["standing_m"], abs=0.006), label
        assert above[label]["penetration_mm"] <= 5.0, label
        assert abs(level[label]["standing_m"] - foot["standing_m"]) > 0.02, label


def test_a_batch_on_terrain_writes_what_synth_writes(tmp_path: Path) -> None:
    """A manifest's ``terrain:`` key and a sweep's ``terrains:`` list (null: flat): each output is
    the single run's bytes, and the index hashes the ground (a height map's with its image)."""
    for name in ("strip.glb", "hill.yaml", "hill.png"):
        shutil.copy(EXAMPLES / name, tmp_path / name)
    (tmp_path / "path.yaml").write_text("start: [0, 0.5]\nheading: 0\nsegments:\n  - straight: {length: 3, speed: 1.1}\n")
    (tmp_path / "jobs.yaml").write_text(
        "jobs:\n  - {output: hill.glb, trajectory: path.yaml, terrain: hill.yaml}\n"
        "sweep:\n  terrains: [strip.glb, null]\n  paths: [{trajectory: path.yaml}]\n  output: 'sweep_{terrain}.glb'\n"
    )
    result = runner.invoke(app, ["synth", "--batch", str(tmp_path / "jobs.yaml")])
    assert result.exit_code == 0, result.output
    for output, terrain in (("hill.glb", "hill.yaml"), ("sweep_strip.glb", "strip.glb"), ("sweep_flat.glb", None)):
        single = tmp_path / f"single_{output}"
        args = ["synth", "--trajectory", str(tmp_path / "path.yaml"), "-o", str(single)]
        assert runner.invoke(app, [*args, *(["--terrain", str(tmp_path / terrain)] if terrain else [])]).exit_code == 0
        assert (tmp_path / output).read_bytes() == single.read_bytes(), output
    rows = {row["output"]: row for row in map(json.loads, (tmp_path / "index.jsonl").read_text().splitlines())}
    assert rows["sweep_flat.glb"]["terrain_sha256"] is None
    assert rows["sweep_strip.glb"]["terrain_sha256"] == hashlib.sha256((tmp_path / "strip.glb").read_bytes()).hexdigest()
    image_digest = hashlib.sha256((tmp_path / "hill.png").read_bytes()).hexdigest()
    descriptor_digest = hashlib.sha256((tmp_path / "hill.yaml").read_bytes()).hexdigest()
    assert rows["hill.glb"]["terrain_sha256"] == hashlib.sha256((descriptor_digest + image_digest).encode()).hexdigest()


def test_a_crowd_on_terrain_walks_each_agent_as_synth_does(tmp_path: Path) -> None:
    """Every agent of ``crowd --terrain`` is the walk ``synth --terrain`` makes of its path (the
    kernel's terrain state is per walker: a crowd is no different from single walks)."""
    (tmp_path / "agents.csv").write_text(
        "agent,t,x,z\n" + "".join(f"a,{t / 2},0,{0.5 + 0.55 * t}\nb,{t / 2},0.8,{1.0 + 0.5 * t}\n" for t in range(12))
    )
    out = tmp_path / "crowd"
    assert (
        runner.invoke(app, ["crowd", str(tmp_path / "agents.csv"), "--terrain", str(EXAMPLES / "strip.glb"), "-o", f"{out}/"]).exit_code
        == 0
    )
    for agent, x, z0, speed in (("a", 0.0, 0.5, 0.55), ("b", 0.8, 1.0, 0.5)):
        path = tmp_path / f"{agent}.csv"
        path.write_text("t,x,z\n" + "".join(f"{t / 2},{x},{z0 + speed * t}\n" for t in range(12)))
        single = tmp_path / f"{agent}.glb"
        assert (
            runner.invoke(
                app,
                [
                    "synth",
                    "--terrain",
                    str(EXAMPLES / "strip.glb"),
                    "--trajectory",
                    str(path),
                    "-o",
                    str(single),
                    "--no-start-standing",
                    "--no-stop",
                ],
            ).exit_code
            == 0
        )
        times = np.arange(150) / 30.0
        ours, theirs = gltf_world_positions(out / f"{agent}.glb", times), gltf_world_positions(single, times)
        assert ours.names == theirs.names
        assert np.abs(ours.positions - theirs.positions).max() <= 1e-6, agent


# --- bad ground --------------------------------------------------------------------------------


def _png(mode: str, size: tuple[int, int] = (8, 8)) -> bytes:
    buffer = io.BytesIO()
    Image.new(mode, size).save(buffer, format="PNG")
    return buffer.getvalue()


def _heightmap(folder: Path, image: str = "map.png", cell: object = 0.1, image_bytes: bytes | None = None) -> Path:
    if image_bytes is not None:
        (folder / image).write_bytes(image_bytes)
    descriptor = folder / "ground.yaml"
    descriptor.write_text(
        f"format: gaitwalk-heightmap\nversion: 1\nimage: {image}\ncell_size: {cell}\norigin: [0, 0]\nheight_scale: 0.001\n"
    )
    return descriptor


def _quad(y: float = 0.0) -> np.ndarray:
    return np.array([[-1.0, y, -1.0], [1.0, y, -1.0], [1.0, y, 1.0], [-1.0, y, 1.0]])


BAD_GROUNDS = {
    "no triangles": (lambda d: _glb(d, M.quads_glb([_quad()], "points", mode=0)), "ground.glb", "no triangles"),
    "a NaN vertex": (lambda d: _glb(d, _first_vertex_y(M.quads_glb([_quad()], "nan"), math.nan)), "ground.glb", "NaN or infinite vertex"),
    "an infinite vertex": (
        lambda d: _glb(d, _first_vertex_y(M.quads_glb([_quad()], "inf"), math.inf)),
        "ground.glb",
        "NaN or infinite vertex",
    ),
    "degenerate triangles only": (lambda d: _glb(d, M.quads_glb([np.zeros((4, 3))], "dot")), "ground.glb", "degenerate"),
    "walls only": (
        lambda d: _glb(d, M.quads_glb([np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])], "wall")),
        "ground.glb",
        "vertical",
    ),
    "a missing image": (lambda d: _heightmap(d, "gone.png"), "ground.yaml", "no such image"),
    "a cell size of zero": (lambda d: _heightmap(d, cell=0, image_bytes=_png("L")), "ground.yaml", "(cell_size): must be a positive"),
    "a negative cell size": (lambda d: _heightmap(d, cell=-0.5, image_bytes=_png("L")), "ground.yaml", "(cell_size): must be a positive"),
    "an RGB image": (lambda d: _heightmap(d, image_bytes=_png("RGB")), "map.png", "8- or 16-bit greyscale"),
    "a greyscale image with alpha": (lambda d: _heightmap(d, image_bytes=_png("LA")), "map.png", "8- or 16-bit greyscale"),
    "a 1-bit image": (lambda d: _heightmap(d, image_bytes=_png("1")), "map.png", "8- or 16-bit greyscale"),
}


def _first_vertex_y(glb: bytes, value: float) -> bytes:
    """``glb`` with its first vertex's y set to ``value`` in the binary chunk (JSON cannot hold a
    NaN accessor bound, so the file is written finite and patched)."""
    (json_length,) = struct.unpack_from("<I", glb, 12)
    at = 20 + json_length + 8 + 4  # the BIN chunk's data, then x of vertex 0
    return glb[:at] + struct.pack("<f", value) + glb[at + 4 :]


def _glb(folder: Path, data: bytes) -> Path:
    path = folder / "ground.glb"
    path.write_bytes(data)
    return path


def _assert_refused(result: object, name: str, problem: str, out: Path) -> None:
    assert result.exit_code == 2, f"exit {result.exit_code}: {result.output!r} {result.exception!r}"  # type: ignore[attr-defined]
    lines = result.stderr.splitlines()  # type: ignore[attr-defined]
    assert len(lines) == 1 and name in lines[0] and problem in lines[0] and "Traceback" not in lines[0], lines
    assert not out.exists()


@pytest.mark.parametrize("case", list(BAD_GROUNDS))
@pytest.mark.parametrize("command", ["synth", "crowd"])
def test_bad_ground_is_one_line_and_no_output(case: str, command: str, tmp_path: Path) -> None:
    make, name, problem = BAD_GROUNDS[case]
    ground = make(tmp_path)
    out = tmp_path / "walk.glb"
    if command == "synth":
        args = ["synth", "--terrain", str(ground), "-o", str(out)]
    else:
        agents = tmp_path / "agents.csv"
        agents.write_text("agent,t,x,z\na,0,0,0\na,1,0,1.2\n")
        out = tmp_path / "crowd.usda"
        args = ["crowd", str(agents), "--terrain", str(ground), "-o", str(out)]
    _assert_refused(runner.invoke(app, args), name, problem, out)


def test_a_ground_over_the_triangle_limit_is_refused_before_reading(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(terrain_file, "MAX_TRIANGLES", 10)
    out = tmp_path / "walk.glb"
    result = runner.invoke(app, ["synth", "--terrain", str(EXAMPLES / "strip.glb"), "-o", str(out)])
    _assert_refused(result, "strip.glb", "triangles; the limit is 10", out)


# --- fuzzing the ground readers ------------------------------------------------------------------


def _check_ground(ground: Terrain) -> None:
    assert np.all(np.isfinite(ground.heights)) and ground.cell > 0.0
    h = ground.height(np.linspace(-50.0, 50.0, 7), np.linspace(-50.0, 50.0, 7))
    assert np.all(np.isfinite(h))


@fuzz(300)
@given(data=st.data())
def test_fuzz_mesh_bytes(data: st.DataObject, tmp_path_factory: pytest.TempPathFactory) -> None:
    path = tmp_path_factory.getbasetemp() / "fuzz_ground.glb"
    path.write_bytes(data.draw(mutated_bytes((EXAMPLES / "strip.glb").read_bytes())))
    refused_or_valid(lambda: load_terrain(path), str(path), _check_ground)


@fuzz(300)
@given(data=st.data())
def test_fuzz_height_map_descriptor_and_image(data: st.DataObject, tmp_path_factory: pytest.TempPathFactory) -> None:
    folder = tmp_path_factory.getbasetemp() / "fuzz_map"
    folder.mkdir(exist_ok=True)
    image = (EXAMPLES / "hill.png").read_bytes()
    mutate_image = data.draw(st.booleans())
    (folder / "hill.png").write_bytes(data.draw(mutated_bytes(image)) if mutate_image else image)
    text = (EXAMPLES / "hill.yaml").read_text()
    descriptor = folder / "hill.yaml"
    descriptor.write_text(text if mutate_image else data.draw(mutated_text(text)), encoding="utf-8", errors="surrogatepass")
    try:
        ground = load_terrain(descriptor)
    except terrain_file.InputError as e:
        assert e.file in (str(descriptor), str(folder / "hill.png")), e
        return
    _check_ground(ground)


def _ground_rows(frame: Image.Image) -> np.ndarray:
    """Per column of the side view (an animation frame's left half), the top row of the ground's
    fill (#d8c9a8 at half alpha over white: a colour no limb's antialiasing makes), or -1 where the
    column has none."""
    rgb = np.asarray(frame.convert("RGB")).astype(int)
    h, w = rgb.shape[:2]
    side = rgb[h // 6 : h - h // 12, w // 12 : w // 2]
    fill = np.all(np.abs(side - np.array([229, 222, 207])) <= 6, axis=-1)
    return np.where(fill.any(axis=0), np.argmax(fill, axis=0), -1)


def test_preview_draws_the_ground_profile_under_the_side_view(tmp_path: Path) -> None:
    """On the stairs the side view's ground line steps (three risers in its 3 m); without
    --terrain it is one level line."""
    path = tmp_path / "stairs.yaml"
    path.write_text("start: [0, 8.0]\nheading: 0\nsegments:\n  - straight: {length: 1.6, speed: 1.1}\n")
    strip = str(EXAMPLES / "strip.glb")
    walk = tmp_path / "stairs.glb"
    assert (
        runner.invoke(
            app, ["synth", "--terrain", strip, "--trajectory", str(path), "-o", str(walk), "--no-start-standing", "--no-stop"]
        ).exit_code
        == 0
    )
    spreads = {}
    for name, extra in (("ground", ["--terrain", strip]), ("level", [])):
        out = tmp_path / f"{name}.gif"
        result = runner.invoke(app, ["preview", str(walk), "-o", str(out), "--fps", "5", *extra])
        assert result.exit_code == 0, result.output
        with Image.open(out) as im:
            im.seek(im.n_frames // 2)
            rows = _ground_rows(im)
        drawn = rows[rows >= 0]
        assert drawn.size > 0.5 * rows.size, name
        # Over the middle 90 % of the columns: a foot standing on the line hides its top rows.
        low, high = np.percentile(drawn, [5, 95])
        spreads[name] = int(high - low)
    assert spreads["level"] <= 1 and spreads["ground"] >= 20, spreads
