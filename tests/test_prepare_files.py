"""The canonical-clip file and the rig mapping file: round trips and errors that name the field."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

from gaitwalk.gaitlib.prep import prepare
from gaitwalk.io.canonical_file import load_canonical, read_canonical, save_canonical
from gaitwalk.io.errors import InputError
from gaitwalk.io.rig import check_rig, load_rig
from prepare_clips import bundled


@pytest.fixture(scope="module")
def prepared():
    return prepare(bundled())


@pytest.fixture()
def saved(prepared, tmp_path: Path) -> Path:
    path = tmp_path / "walk.npz"
    save_canonical(prepared.canonical, path, prepared.report.to_dict(), extra={"source": {"path": "walk.bvh"}})
    return path


def test_round_trip_keeps_every_array_and_the_report(prepared, saved: Path) -> None:
    loaded = read_canonical(saved)
    a, b = prepared.canonical, loaded.canonical
    assert b.clip.skeleton.names == a.clip.skeleton.names
    for name in ("parents", "rest_offsets", "rest_rotations"):
        np.testing.assert_array_equal(getattr(b.clip.skeleton, name), getattr(a.clip.skeleton, name))
    np.testing.assert_array_equal(b.clip.rotations, a.clip.rotations)
    np.testing.assert_array_equal(b.clip.root_translation, a.clip.root_translation)
    for name in ("legs", "events", "pelvis_extremes", "contacts"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name))
    assert b.pelvis == a.pelvis and b.clip.fps == a.clip.fps
    assert loaded.header["report"]["speed"] == pytest.approx(prepared.report.speed)
    assert loaded.header["source"] == {"path": "walk.bvh"}
    # Derived quantities come back identical too.
    np.testing.assert_allclose(b.step_lengths, a.step_lengths)
    # Plain arrays only: numpy refuses pickles, and the archive is a normal zip.
    with np.load(saved, allow_pickle=False) as npz:
        assert set(npz.files) >= {"header", "names", "rotations", "contacts"}


def _rewrite(path: Path, **changes) -> None:
    with np.load(path, allow_pickle=False) as npz:
        data = {k: npz[k] for k in npz.files}
    data.update(changes)
    with open(path, "wb") as fh:
        np.savez(fh, **data)


def _header(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as npz:
        return json.loads(str(npz["header"]))


def test_wrong_version_names_the_field(saved: Path) -> None:
    header = _header(saved) | {"version": 3}
    _rewrite(saved, header=np.array(json.dumps(header)))
    with pytest.raises(InputError, match=r"header\.version.*version 3 is not supported"):
        load_canonical(saved)


def test_version_1_files_still_load_without_virtual_joints(saved: Path) -> None:
    """Version 2 added the ``virtual`` array; a version 1 file (without it) loads with none."""
    assert _header(saved)["version"] == 2
    with np.load(saved, allow_pickle=False) as npz:
        data = {name: npz[name] for name in npz.files}
    assert data["virtual"].shape == (0, 2)
    del data["virtual"]
    data["header"] = np.array(json.dumps(_header(saved) | {"version": 1}))
    with open(saved, "wb") as fh:
        np.savez(fh, **data)
    canon = load_canonical(saved)
    assert canon.virtual.shape == (0, 2)
    # A version 2 file must hold the array.
    data["header"] = np.array(json.dumps(_header(saved) | {"version": 2}))
    with open(saved, "wb") as fh:
        np.savez(fh, **data)
    with pytest.raises(InputError, match=r"virtual: missing array"):
        load_canonical(saved)


def test_wrong_format_names_the_field(saved: Path) -> None:
    _rewrite(saved, header=np.array(json.dumps(_header(saved) | {"format": "something-else"})))
    with pytest.raises(InputError, match=r"header\.format"):
        load_canonical(saved)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("rotations", lambda a: a[:, :-1], r"rotations:.*axis 1"),
        ("contacts", lambda a: a.astype(np.float64), r"contacts:.*values"),
        ("events", lambda a: a.ravel(), r"events:.*dimensions"),
        ("root_translation", lambda a: np.where(a == a[0, 0], np.nan, a), r"root_translation:.*NaN"),
        ("rotations", lambda a: a * 2.0, r"rotations:.*unit length"),
        ("events", lambda a: a[::-1], r"events:"),
    ],
)
def test_corrupted_arrays_name_the_field(saved: Path, field: str, value, message: str) -> None:
    with np.load(saved, allow_pickle=False) as npz:
        original = npz[field]
    _rewrite(saved, **{field: value(original)})
    with pytest.raises(InputError, match=message):
        load_canonical(saved)


def test_missing_array_names_it(saved: Path) -> None:
    with np.load(saved, allow_pickle=False) as npz:
        data = {k: npz[k] for k in npz.files if k != "legs"}
    with open(saved, "wb") as fh:
        np.savez(fh, **data)
    with pytest.raises(InputError, match=r"legs: missing"):
        load_canonical(saved)


def test_truncated_or_foreign_files_are_input_errors(saved: Path, tmp_path: Path) -> None:
    saved.write_bytes(saved.read_bytes()[:200])
    with pytest.raises(InputError, match="not a gaitwalk canonical-clip file"):
        load_canonical(saved)
    other = tmp_path / "other.npz"
    with zipfile.ZipFile(other, "w") as z:
        z.writestr("x.npy", b"not an array")
    with pytest.raises(InputError):
        load_canonical(other)
    with pytest.raises(InputError, match="cannot read"):
        load_canonical(tmp_path / "absent.npz")


def test_failed_save_leaves_an_existing_file_alone(prepared, saved: Path) -> None:
    before = saved.read_bytes()
    with pytest.raises(TypeError):
        save_canonical(prepared.canonical, saved, {"bad": object()})
    assert saved.read_bytes() == before
    assert sorted(p.name for p in saved.parent.iterdir()) == [saved.name]


RIG = """\
pelvis: Hips
legs:
  left:  {thigh: LeftUpLeg,  knee: LeftLeg,  ankle: LeftFoot,  toe: LeftToeBase}
  right: {thigh: RightUpLeg, knee: RightLeg, ankle: RightFoot, toe: RightToeBase}
"""


def test_rig_file_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "rig.yaml"
    path.write_text(RIG)
    rig = load_rig(path)
    assert rig.left == ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase") and rig.pelvis == "Hips"
    check_rig(rig, bundled().skeleton, path)


@pytest.mark.parametrize(
    ("text", "where"),
    [
        (RIG.replace("knee: LeftLeg,", "kne: LeftLeg,"), "legs.left.kne"),
        (RIG.replace("knee: RightLeg, ", ""), "legs.right.knee"),
        (RIG + "extra: 1\n", "extra"),
        ("legs: {left: {thigh: a, knee: b, ankle: c, toe: d}}\n", "legs.right"),
        (RIG.replace("toe: LeftToeBase", "toe: 3"), "legs.left.toe"),
        ("legs: [1, 2]\n", "legs"),
        ("legs: {left: [\n", "line"),
    ],
)
def test_rig_file_errors_name_the_key(tmp_path: Path, text: str, where: str) -> None:
    path = tmp_path / "rig.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        load_rig(path)
    assert err.value.where is not None and err.value.where.startswith(where)
    assert str(path) in err.value.line()


def test_rig_naming_an_absent_joint(tmp_path: Path) -> None:
    path = tmp_path / "rig.yaml"
    path.write_text(RIG.replace("LeftFoot", "LeftFeet"))
    with pytest.raises(InputError, match=r"legs\.left\.ankle: no joint named 'LeftFeet'"):
        check_rig(load_rig(path), bundled().skeleton, path)
