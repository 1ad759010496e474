jobs:
  - fps: 30
