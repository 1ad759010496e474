# An S-curve: a straight lead-in, a quarter circle left, a quarter circle right, a straight exit.
# Heading is continuous throughout; the turn direction flips at the middle.
format: gaitwalk-trajectory
version: 1
name: s-curve
start: [0, 0]
heading: 0
segments:
  - straight: {length: 2, speed: 1.3}
  - arc: {angle: 90, radius: 2.5}      # left, 1.3 m/s carries over
  - arc: {angle: -90, radius: 2.5}     # right
  - straight: {length: 2}
