defaults:
  output: a.glb
jobs:
  - output: b.glb
