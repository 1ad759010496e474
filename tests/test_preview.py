"""Stick-figure previews, opened again with Pillow: size, content, and frames that change only
where the figure moves."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from gaitwalk.gaitlib.quality import Motion, motion_from_clip
from gaitwalk.io.bvh import read_bvh
from gaitwalk.io.preview import PreviewError, render_preview

BUNDLED = Path(__file__).resolve().parents[1] / "src" / "gaitwalk" / "data" / "walk.bvh"
BLUE = np.array([0x1F, 0x6F, 0xD1])
RED = np.array([0xD1, 0x36, 0x1F])


@pytest.fixture(scope="module")
def walk() -> Motion:
    motion = motion_from_clip(read_bvh(BUNDLED).clip)
    return replace(motion, positions=motion.positions[: round(1.5 * motion.fps)])  # quick to draw


def _has_colour(rgb: np.ndarray, colour: np.ndarray, tol: int = 40) -> bool:
    return bool(np.any(np.all(np.abs(rgb.astype(int) - colour) < tol, axis=-1)))


def test_filmstrip_png(tmp_path: Path, walk: Motion) -> None:
    out = tmp_path / "walk.png"
    assert render_preview(walk, out, panels=4) == 4
    with Image.open(out) as im:
        assert im.format == "PNG"
        width, height = im.size
        rgb = np.asarray(im.convert("RGB"))
    assert width > 1000 and height > 500
    assert len(np.unique(rgb.reshape(-1, 3), axis=0)) > 50  # drawn, not blank
    assert _has_colour(rgb, BLUE) and _has_colour(rgb, RED)  # left and right limbs and footprints


def _side_view(frame: Image.Image) -> np.ndarray:
    """The side view's plot area of an animation frame (left half, below the clock)."""
    rgb = np.asarray(frame.convert("RGB")).astype(int)
    h, w = rgb.shape[:2]
    return rgb[h // 6 : h - h // 6, w // 12 : w // 2]


def test_gif_frames_change_where_the_figure_moves(tmp_path: Path, walk: Motion) -> None:
    out = tmp_path / "walk.gif"
    frames = render_preview(walk, out, fps=10.0)
    assert frames == int(np.ceil(len(walk.positions) * 10.0 / walk.fps))  # every 6th frame of 60 fps
    with Image.open(out) as im:
        assert im.n_frames == frames
        assert im.size == (960, 416)
        first = _side_view(im)
        im.seek(5)
        later = _side_view(im)
    assert np.mean(np.any(first != later, axis=-1)) > 0.002

    # A motion that holds one pose: the side view (which follows the pelvis) never changes.
    still = replace(walk, positions=np.repeat(walk.positions[:1], len(walk.positions), axis=0))
    out = tmp_path / "still.gif"
    render_preview(still, out, fps=10.0)
    with Image.open(out) as im:
        first = _side_view(im)
        im.seek(5)
        assert np.array_equal(first, _side_view(im))


def test_bad_outputs(tmp_path: Path, walk: Motion) -> None:
    with pytest.raises(PreviewError, match="must end in"):
        render_preview(walk, tmp_path / "walk.jpg")
    if shutil.which("ffmpeg") is None:
        with pytest.raises(PreviewError, match="ffmpeg"):
            render_preview(walk, tmp_path / "walk.mp4")
        assert not (tmp_path / "walk.mp4").exists()


@pytest.mark.skipif(shutil.which("ffprobe") is None, reason="MP4 previews need ffmpeg (ffprobe reads them back)")
def test_mp4_has_every_frame(tmp_path: Path, walk: Motion) -> None:
    import subprocess

    frames = render_preview(walk, tmp_path / "walk.mp4", fps=10)
    probe = subprocess.run(
        [
            "ffprobe",
            "-v",
            "error",
            "-count_frames",
            "-show_entries",
            "stream=nb_read_frames,width,height",
            "-of",
            "csv=p=0",
            str(tmp_path / "walk.mp4"),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    width, height, count = (int(v) for v in probe.stdout.strip().split(","))
    assert count == frames > 10
    assert width > 400 and height > 200
