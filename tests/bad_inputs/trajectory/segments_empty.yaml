format: gaitwalk-trajectory
version: 1
start: [0, 0]
heading: 0
segments: []
