# Waypoints: straight legs through world (x, z) points in order, with sharp corners of different
# angles (a right angle, a shallow bend and a hairpin). The first leg starts at `start`.
format: gaitwalk-trajectory
version: 1
name: waypoints
start: [0, 0]
segments:
  - waypoints:
      points:
        - [0, 4]
        - [3, 4]       # 90° left
        - [6, 5]       # an 18° bend to the right
        - [6, 1]       # a sharp 108° left turn
        - [2, 0]
      speed: 1.2
