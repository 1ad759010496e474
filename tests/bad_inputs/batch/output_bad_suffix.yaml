jobs:
  - output: a.fbx
