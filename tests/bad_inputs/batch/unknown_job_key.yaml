jobs:
  - output: a.glb
    speed: 2
