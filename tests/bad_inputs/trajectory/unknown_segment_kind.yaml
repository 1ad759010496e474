format: gaitwalk-trajectory
version: 1
start: [0, 0]
heading: 0
segments:
  - straight: {length: 5, speed: 1.3}
  - spiral: {angle: 90, radius: 3, speed: 1.2}
