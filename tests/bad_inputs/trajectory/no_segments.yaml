format: gaitwalk-trajectory
start: [0, 0]
