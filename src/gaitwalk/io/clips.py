"""Reading a clip by its file suffix: ``.bvh``, ``.glb``/``.gltf`` or ``.usd``/``.usda``/``.usdc``/``.usdz``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gaitwalk.gaitlib.skeleton import Clip
from gaitwalk.io.errors import InputError

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")
SUFFIXES = (".bvh", ".glb", ".gltf", *USD_SUFFIXES)
DEFAULT_GLTF_FPS = 30.0
# How many phases of a frame a reference walk reads a take at (quality.reference_walk).
REFERENCE_PHASES = 8


@dataclass(frozen=True, eq=False)
class LoadedClip:
    """clip: the animation in the file's own axes and units. format: ``"bvh"``, ``"gltf"`` or ``"usd"``.
    animation: the glTF animation's name (None for BVH). asset: the glTF asset (a
    :class:`gaitwalk.io.gltf.GltfAsset`) so exports can reuse the character; None for BVH. notes:
    what a user should know about the reading (which animation was taken, what was approximated).
    keyed: the clip's frames are the file's own keys (a glTF keyed at a steady rate, read at it)."""

    clip: Clip
    path: Path
    format: str
    animation: str | None = None
    asset: object | None = None
    notes: tuple[str, ...] = ()
    keyed: bool = False


def animation_key(text: str | None) -> str | int | None:
    """A command line's ``--anim``: digits name an index, anything else a name (or a USD prim path)."""
    return int(text) if text is not None and text.strip().isdigit() else text


def read_clip(path: str | Path, animation: str | int | None = None, fps: float | None = None) -> LoadedClip:
    """Read ``path``. animation: glTF animation name or index, or a USD Skeleton prim path; fps:
    glTF sampling rate (BVH and USD have their own), by default :data:`DEFAULT_GLTF_FPS`, but for
    a loop (its last keys repeat its first) that is no whole number of frames at that rate, read
    at its own keys when they are evenly spaced (``loop_at_keys`` of
    :func:`gaitwalk.io.gltf.read_gltf`: RobotExpressive's walk, 24 keys at 24 fps over 23/24 s,
    so its period is 23 frames where at 30 fps it would be 28.75)."""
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

        asset = read_gltf(path, animation=animation, fps=DEFAULT_GLTF_FPS if fps is None else fps, loop_at_keys=fps is None)
        return LoadedClip(asset.clip, path, "gltf", asset.animation, asset, asset.notes, asset.keyed)
    raise InputError(path, None, f"unknown clip format {path.suffix or '(no suffix)'!r}; expected one of {', '.join(SUFFIXES)}")


def read_phases(
    path: str | Path, animation: str | int | None = None, fps: float | None = None, count: int = REFERENCE_PHASES
) -> tuple[Clip, ...]:
    """The take :func:`read_clip` reads at ``fps`` (default :data:`DEFAULT_GLTF_FPS`), sampled
    ``count - 1`` more times, the k-th ``k / count`` of a frame later, frame for frame as many:
    where else its frames can fall in it. A glTF's keys say what the take does between frames; a
    BVH or USD take has its own frames only: ``()``. A glTF read at its own keys
    (``LoadedClip.keyed``) needs none: a reference walk reads it between them itself
    (``keyed_phases`` of :func:`gaitwalk.gaitlib.quality.reference_walk`)."""
    path = Path(path)
    if path.suffix.lower() not in (".glb", ".gltf"):
        return ()
    from gaitwalk.io.gltf import read_gltf_phases

    rate = fps or DEFAULT_GLTF_FPS
    offsets = [k / (count * rate) for k in range(1, count)]
    return tuple(asset.clip for asset in read_gltf_phases(path, animation=animation, fps=rate, offsets=offsets))


def reference_phases(loaded: LoadedClip, animation: str | int | None = None, fps: float | None = None) -> tuple[tuple[Clip, ...], int]:
    """What :func:`gaitwalk.gaitlib.quality.reference_walk` reads a take ``loaded`` (read from its
    file by :func:`read_clip` at ``fps``) at between its frames: its :func:`read_phases` and no
    keyed phases, or, for a glTF read at its own keys, none and :data:`REFERENCE_PHASES` keyed ones."""
    if loaded.keyed:
        return (), REFERENCE_PHASES
    return read_phases(loaded.path, animation, fps), 0
