jobs:
  - output: a.glb
    clip: no_such_clip.bvh
