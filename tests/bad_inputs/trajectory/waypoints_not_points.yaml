format: gaitwalk-trajectory
version: 1
start: [0, 0]
heading: 0
segments:
  - straight: {length: 5, speed: 1.3}
  - waypoints: {points: [[1, 2], [3]]}
