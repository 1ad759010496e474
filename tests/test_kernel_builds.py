"""The kernel's two builds (setup.py: generic and, on x86-64, AVX2) give the same outputs to the last bit.

Each build runs in its own process (``GAITWALK_KERNEL=generic`` makes gaitlib/_kernel.py load the
generic one) over the goldens' walks (tests/golden_scenarios.py) and a crowd turning, starting
and stopping on the 15 degree hill, and the arrays are compared for exact equality.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gaitwalk.gaitlib import _kernel

HERE = Path(__file__).resolve().parent
HILL = HERE.parent / "examples" / "terrain" / "hill.yaml"

WALKS = """
import dataclasses
import sys
import numpy as np
from golden_scenarios import GOLDENS, model_of, outputs, save
from gaitwalk.gaitlib import _kernel
from gaitwalk.gaitlib.model import build_model
from gaitwalk.gaitlib.walker import Crowd
from gaitwalk.io.profile_file import load_profile
from gaitwalk.io.terrain_file import load_terrain

model = model_of(GOLDENS / "bundled_canonical.npz", GOLDENS / "bundled_profile.yaml")
got = outputs(model)
hill = build_model(model.canon, load_profile(GOLDENS / "bundled_profile.yaml"), load_terrain(sys.argv[2]))
n, rng = 60, np.random.default_rng(3)
speed, heading, phase = rng.uniform(0.9, 1.7, n), rng.uniform(-np.pi, np.pi, n), rng.uniform(0, 2 * np.pi, n)
crowd = Crowd(hill, rng.uniform(-4.0, 4.0, (n, 2)), heading, speed, threads=2)
for f in range(150):
    t = f / 30.0
    walking = np.sin(0.8 * t + phase) > -0.3
    s = np.where(walking, speed + 0.2 * np.sin(t + phase), 0.0)
    h = heading + 0.5 * np.sin(0.4 * t + phase)
    pose = crowd.update(1.0 / 30.0, np.stack((s * np.sin(h), s * np.cos(h)), axis=1))
    for field in dataclasses.fields(pose):
        got[f"hill/{f}/{field.name}"] = getattr(pose, field.name)
print(_kernel.BUILD)
save(sys.argv[1], got)
"""


def walks_of(build: str | None, out: Path) -> dict[str, np.ndarray]:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    env.pop("GAITWALK_KERNEL", None)
    if build is not None:
        env["GAITWALK_KERNEL"] = build
    done = subprocess.run([sys.executable, "-c", WALKS, str(out), str(HILL)], env=env, capture_output=True, text=True, check=True)
    assert done.stdout.strip() == (build or "avx2")
    with np.load(out) as f:
        return {k: f[k] for k in f.files}


@pytest.mark.skipif(not _kernel.cpu_has_avx2(), reason="this CPU has no AVX2: only the generic build runs here")
def test_the_avx2_build_is_loaded_and_gives_the_generic_builds_outputs_bit_for_bit(tmp_path: Path) -> None:
    assert _kernel.BUILD == "avx2"
    generic, avx2 = walks_of("generic", tmp_path / "generic.npz"), walks_of(None, tmp_path / "avx2.npz")
    assert generic.keys() == avx2.keys() and len(generic) > 600
    differing = [k for k in generic if not np.array_equal(generic[k], avx2[k])]
    assert not differing, f"{len(differing)} of {len(generic)} arrays differ between the builds, e.g. {differing[:5]}"
