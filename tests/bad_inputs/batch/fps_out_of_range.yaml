jobs:
  - output: a.glb
    fps: 0
