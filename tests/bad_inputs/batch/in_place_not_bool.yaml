jobs:
  - output: a.glb
    in_place: maybe
