jobs:
  - output: a.glb
extra: 1
