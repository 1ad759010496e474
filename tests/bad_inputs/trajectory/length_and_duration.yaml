format: gaitwalk-trajectory
version: 1
start: [0, 0]
heading: 0
segments:
  - straight: {length: 5, duration: 2, speed: 1.3}
  - arc: {angle: 90, radius: 3, speed: 1.2}
