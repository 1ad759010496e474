jobs:
  - output: a.glb
   fps: 30
