# A sharp 90-degree corner: 4 m along +Z, then 4 m along +X (a left turn). The path itself has a
# sharp corner; the walker spreads the turn over its next steps (the profile's max_turn_per_step).
format: gaitwalk-trajectory
version: 1
name: corner
start: [0, 0]
segments:
  - waypoints: {points: [[0, 4], [4, 4]], speed: 1.3}
