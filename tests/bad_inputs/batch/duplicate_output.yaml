jobs:
  - output: a.glb
  - output: ./a.glb
