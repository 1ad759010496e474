# One full circle of radius 1.5 m to the left at 1 m/s (2π·1.5 ≈ 9.42 s); it ends where it starts.
format: gaitwalk-trajectory
version: 1
name: circle
start: [0, 0]
heading: 0
segments:
  - arc: {angle: 360, radius: 1.5, speed: 1.0}   # centre at (1.5, 0): a left turn bends toward +X
