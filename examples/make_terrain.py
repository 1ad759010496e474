"""Author the example grounds of ``examples/terrain/`` (issue 16), from their analytic shapes.

Run ``python examples/make_terrain.py`` to rebuild:

- ``strip.glb``: a 3 m wide strip along +Z: 3 m flat, an 8° ramp up over 4 m (of ground), a 1.5 m
  landing, four steps down of 15 cm rise and 35 cm tread, then 4.5 m flat. Treads and the ramp
  are quads; risers and the strip's sides are vertical walls, as a modelled set has them.
- ``hill.png`` + ``hill.yaml``: a 16-bit height map of a round hill, ``HILL_HEIGHT`` high, a Gaussian
  of ``HILL_SIGMA`` whose steepest slope is 15°, on a 20 m square at 10 cm.

:func:`strip_height` and :func:`hill_height` are the grounds themselves, which tests use as the
oracle the walks are measured against (never our grid).
"""

from __future__ import annotations

import itertools
import math
import struct
import zlib
from pathlib import Path

import numpy as np
import pygltflib
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]
OUT = Path(__file__).resolve().parent / "terrain"

# The strip, along +Z from z = 0.
STRIP_WIDTH = 3.0
FLAT_M = 3.0
RAMP_DEG = 8.0
RAMP_RUN = 4.0 * math.cos(math.radians(RAMP_DEG))  # 4 m of ramp surface
RAMP_RISE = 4.0 * math.sin(math.radians(RAMP_DEG))
LANDING_M = 1.5
STEPS, RISE, TREAD = 4, 0.15, 0.35
END_FLAT_M = 4.5
RAMP_START = FLAT_M
LANDING_START = RAMP_START + RAMP_RUN
STAIRS_START = LANDING_START + LANDING_M  # the first riser (down) is here
STRIP_LENGTH = STAIRS_START + (STEPS - 1) * TREAD + END_FLAT_M

# The hill: steepest slope A / sigma * exp(-1/2) = tan 15 degrees.
HILL_SIGMA = 3.0
HILL_HEIGHT = math.tan(math.radians(15.0)) * HILL_SIGMA * math.exp(0.5)
HILL_CELL = 0.1
HILL_HALF = 10.0
HILL_SCALE = 1.5 / 65535  # metres per grey level


def strip_height(z: ArrayLike) -> Array:
    """The strip's ground height at ``z`` (it does not vary across the strip)."""
    z = np.asarray(z, dtype=np.float64)
    ramp = np.clip(z - RAMP_START, 0.0, RAMP_RUN) * math.tan(math.radians(RAMP_DEG))
    down = np.clip(np.floor((z - STAIRS_START) / TREAD) + 1.0, 0.0, STEPS) * RISE
    return ramp - down


def hill_height(x: ArrayLike, z: ArrayLike) -> Array:
    x, z = np.asarray(x, dtype=np.float64), np.asarray(z, dtype=np.float64)
    return HILL_HEIGHT * np.exp(-(x * x + z * z) / (2.0 * HILL_SIGMA**2))


def strip_quads() -> list[Array]:
    """The strip's faces as quads (4, 3): treads and ramp on top, then risers and sides."""
    # Where the surface's profile changes: (z, y) along the strip, with the stairs' vertical drops.
    profile = [(0.0, 0.0), (RAMP_START, 0.0), (LANDING_START, RAMP_RISE), (STAIRS_START, RAMP_RISE)]
    y = RAMP_RISE
    for k in range(STEPS):
        y -= RISE
        z = STAIRS_START + k * TREAD
        profile.append((z, y))
        profile.append((z + TREAD if k < STEPS - 1 else STRIP_LENGTH, y))
    return profile_quads(profile)


def profile_quads(profile: list[tuple[float, float]]) -> list[Array]:
    """The faces (quads (4, 3)) of a ground ``STRIP_WIDTH`` wide along +Z whose surface runs through
    ``profile``, its (z, y) points in order (a vertical drop: two points at one z): its tops and
    risers, then its sides down to 0.2 m below its lowest point."""
    w = STRIP_WIDTH / 2
    top = []
    for (z0, y0), (z1, y1) in itertools.pairwise(profile):
        if z1 > z0:
            top.append(np.array([[-w, y0, z0], [w, y0, z0], [w, y1, z1], [-w, y1, z1]]))
        elif y1 != y0:  # a riser at z0
            top.append(np.array([[-w, y0, z0], [w, y0, z0], [w, y1, z0], [-w, y1, z0]]))
    floor = min(y for _, y in profile) - 0.2
    sides = []
    for (z0, y0), (z1, y1) in itertools.pairwise(profile):
        for x in (-w, w) if z1 > z0 else ():
            sides.append(np.array([[x, floor, z0], [x, floor, z1], [x, y1, z1], [x, y0, z0]]))
    return top + sides


def strip_gltf() -> bytes:
    """strip.glb: one mesh of the strip's quads as triangles, under a node at the origin."""
    return quads_glb(strip_quads(), "strip")


def quads_glb(quads: list[Array], name: str, mode: int = pygltflib.TRIANGLES) -> bytes:
    """A GLB of one mesh (primitive ``mode``) of ``quads`` (4, 3) as two triangles each, under a node
    at the origin."""
    positions = np.concatenate(quads).astype(np.float32)
    indices = np.concatenate([np.array([0, 1, 2, 0, 2, 3]) + 4 * i for i in range(len(quads))]).astype(np.uint32)
    blob = positions.tobytes() + indices.tobytes()
    doc = pygltflib.GLTF2(
        asset=pygltflib.Asset(version="2.0", generator="gaitwalk examples/make_terrain.py"),
        scene=0,
        scenes=[pygltflib.Scene(nodes=[0])],
        nodes=[pygltflib.Node(name=name, mesh=0)],
        meshes=[
            pygltflib.Mesh(name=name, primitives=[pygltflib.Primitive(attributes=pygltflib.Attributes(POSITION=0), indices=1, mode=mode)])
        ],
        accessors=[
            pygltflib.Accessor(
                bufferView=0,
                componentType=pygltflib.FLOAT,
                count=len(positions),
                type=pygltflib.VEC3,
                min=positions.min(axis=0).tolist(),
                max=positions.max(axis=0).tolist(),
            ),
            pygltflib.Accessor(bufferView=1, componentType=pygltflib.UNSIGNED_INT, count=len(indices), type=pygltflib.SCALAR),
        ],
        bufferViews=[
            pygltflib.BufferView(buffer=0, byteOffset=0, byteLength=positions.nbytes, target=pygltflib.ARRAY_BUFFER),
            pygltflib.BufferView(buffer=0, byteOffset=positions.nbytes, byteLength=indices.nbytes, target=pygltflib.ELEMENT_ARRAY_BUFFER),
        ],
        buffers=[pygltflib.Buffer(byteLength=len(blob))],
    )
    doc.set_binary_blob(blob)
    return b"".join(doc.save_to_bytes())


def png16(grey: NDArray[np.uint16]) -> bytes:
    """A 16-bit greyscale PNG of ``grey`` (rows top to bottom), written with zlib alone."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    h, w = grey.shape
    rows = b"".join(b"\x00" + row.astype(">u2").tobytes() for row in grey)
    header = struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows, 9)) + chunk(b"IEND", b"")


def hill_png() -> bytes:
    n = round(2 * HILL_HALF / HILL_CELL) + 1
    coords = -HILL_HALF + HILL_CELL * np.arange(n)
    x, z = np.meshgrid(coords, coords)  # rows along z, columns along x
    return png16(np.rint(hill_height(x, z) / HILL_SCALE).astype(np.uint16))


HILL_YAML = f"""\
# A round hill, steepest slope 15 degrees (examples/make_terrain.py).
format: gaitwalk-heightmap
version: 1
image: hill.png
cell_size: {HILL_CELL}
origin: [{-HILL_HALF}, {-HILL_HALF}]
height_scale: {HILL_SCALE!r}
"""


def files() -> dict[str, bytes]:
    return {"strip.glb": strip_gltf(), "hill.png": hill_png(), "hill.yaml": HILL_YAML.encode()}


def main() -> None:
    OUT.mkdir(exist_ok=True)
    for name, data in files().items():
        (OUT / name).write_bytes(data)
        print(f"wrote {OUT / name} ({len(data):,} bytes)")


if __name__ == "__main__":
    main()
