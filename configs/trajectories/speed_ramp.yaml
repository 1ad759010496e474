# Speed ramp: a straight line from a slow stroll (0.5 m/s) to a fast walk (2.0 m/s) and back,
# covering the default profile's whole speed range.
format: gaitwalk-trajectory
version: 1
name: speed-ramp
start: [0, 0]
heading: 0
segments:
  - straight: {duration: 2, speed: 0.5}
  - ramp: {duration: 6, from: 0.5, to: 2.0}    # (0.5 + 2.0) / 2 · 6 = 7.5 m
  - straight: {duration: 2}                    # hold 2.0 m/s
  - ramp: {duration: 4, to: 1.0}               # slow down again
