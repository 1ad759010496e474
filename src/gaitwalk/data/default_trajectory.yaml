# gaitwalk trajectory: the path `gaitwalk synth` walks when no --trajectory is given.
#
# Standing, then straight ahead at an everyday pace, a gentle left turn, speeding up to a brisk
# walk, and standing again where the path ends (about 16.6 s, 17.7 m). Ground is x/z in metres (Y up), time in seconds, angles in degrees;
# heading 0 walks along +Z and the heading increases toward +X, so a positive arc angle turns
# left. Segments are walked in order; position, heading and speed carry over between them.
# See configs/trajectories/README.md for every key.
format: gaitwalk-trajectory
version: 1
name: default
description: Stand, straight, a 90-degree left turn, faster, then stand.
start: [0, 0]        # (x, z) metres
heading: 0           # degrees: facing +Z
segments:
  - stand: 2                                   # 2 s standing still, then a start (begun early, in the second)
  - straight: {length: 5, speed: 1.3}          # 3.8 s at a preferred walking speed
  - arc: {angle: 90, radius: 3, speed: 1.2}    # a quarter circle to the left, 3.9 s
  - ramp: {duration: 2, to: 1.8}               # speed up from 1.2 to 1.8 m/s along a straight line
  - straight: {length: 5}                      # 2.8 s at 1.8 m/s (the speed carries over)
  - stand: 2                                   # stop to standing at the end, and stand
