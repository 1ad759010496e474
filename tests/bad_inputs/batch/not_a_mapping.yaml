- clip: walk.bvh
  output: a.glb
