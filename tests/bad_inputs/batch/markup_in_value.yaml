jobs:
  - output: a.glb
    fps: "[/x]"
