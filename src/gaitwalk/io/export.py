"""Writing a synthesised clip in the format its file name asks for.

``.glb`` (glTF binary), ``.usda`` / ``.usdc`` / ``.usd`` / ``.usdz`` (UsdSkel) and ``.bvh``. Every
writer writes atomically: a failed run leaves no partial file and never clobbers an existing one.
"""

from __future__ import annotations

from pathlib import Path

from gaitwalk.gaitlib.skeleton import Clip
from gaitwalk.io.errors import InputError

EXPORT_SUFFIXES = (".glb", ".usda", ".usdc", ".usd", ".usdz", ".bvh")


def check_export_path(path: str | Path) -> Path:
    """The output path, or an InputError when its suffix names no format we write."""
    path = Path(path)
    if path.suffix.lower() not in EXPORT_SUFFIXES:
        raise InputError(path, None, f"cannot write {path.suffix or 'a file without a suffix'!r}; use one of {', '.join(EXPORT_SUFFIXES)}")
    return path


def write_clip(clip: Clip, path: str | Path, *, in_place: bool = False, name: str = "Character") -> None:
    """Write ``clip`` to ``path`` in the format its suffix names; ``in_place`` drops the travel."""
    path = check_export_path(path)
    if in_place:
        clip = clip.without_travel()
    suffix = path.suffix.lower()
    if suffix == ".glb":
        from gaitwalk.io.gltf_write import write_glb

        write_glb(clip, path)
    elif suffix == ".bvh":
        from gaitwalk.io.bvh import write_bvh

        write_bvh(clip, path)
    else:
        from gaitwalk.io.usd import write_usd

        write_usd(clip, path, name=name)
