"""Reading a clip by its file suffix: ``.bvh``, ``.glb``/``.gltf`` or ``.usd``/``.usda``/``.usdc``/``.usdz``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gaitwalk.gaitlib.skeleton import Clip
from gaitwalk.io.errors import InputError

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")
SUFFIXES = (".bvh", ".glb", ".gltf", *USD_SUFFIXES)
DEFAULT_GLTF_FPS = 30.0


@dataclass(frozen=True, eq=False)
class LoadedClip:
    """clip: the animation in the file's own axes and units. format: ``"bvh"``, ``"gltf"`` or ``"usd"``.
    animation: the glTF animation's name (None for BVH). asset: the glTF asset (a
    :class:`gaitwalk.io.gltf.GltfAsset`) so exports can reuse the character; None for BVH. notes:
    what a user should know about the reading (which animation was taken, what was approximated)."""

    clip: Clip
    path: Path
    format: str
    animation: str | None = None
    asset: object | None = None
    notes: tuple[str, ...] = ()


def animation_key(text: str | None) -> str | int | None:
    """A command line's ``--anim``: digits name an index, anything else a name (or a USD prim path)."""
    return int(text) if text is not None and text.strip().isdigit() else text


def read_clip(path: str | Path, animation: str | int | None = None, fps: float | None = None) -> LoadedClip:
    """Read ``path``. animation: glTF animation name or index, or a USD Skeleton prim path; fps:
    glTF sampling rate (BVH and USD have their own)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in USD_SUFFIXES:
        from gaitwalk.io.usd import read_usd

        if isinstance(animation, int):
            raise InputError(path, None, "for USD, --anim names a Skeleton prim path, not an index")
        return LoadedClip(read_usd(path, skeleton_path=animation), path, "usd", animation)
    if suffix == ".bvh":
        from gaitwalk.io.bvh import read_bvh

        if animation is not None:
            raise InputError(path, None, "a BVH file holds one animation; --anim is for glTF files")
        return LoadedClip(read_bvh(path).clip, path, "bvh")
    if suffix in (".glb", ".gltf"):
        from gaitwalk.io.gltf import read_gltf

        asset = read_gltf(path, animation=animation, fps=fps or DEFAULT_GLTF_FPS)
        return LoadedClip(asset.clip, path, "gltf", asset.animation, asset, asset.notes)
    raise InputError(path, None, f"unknown clip format {path.suffix or '(no suffix)'!r}; expected one of {', '.join(SUFFIXES)}")


def read_phases(path: str | Path, animation: str | int | None = None, fps: float | None = None, count: int = 8) -> tuple[Clip, ...]:
    """The take :func:`read_clip` reads, sampled ``count - 1`` more times, the k-th ``k / count``
    of a frame later, frame for frame as many: where else its frames can fall in it. A glTF's keys
    say what the take does between frames; a BVH or USD take has its own frames only: ``()``."""
    path = Path(path)
    if path.suffix.lower() not in (".glb", ".gltf"):
        return ()
    from gaitwalk.io.gltf import read_gltf_phases

    rate = fps or DEFAULT_GLTF_FPS
    offsets = [k / (count * rate) for k in range(1, count)]
    return tuple(asset.clip for asset in read_gltf_phases(path, animation=animation, fps=rate, offsets=offsets))
