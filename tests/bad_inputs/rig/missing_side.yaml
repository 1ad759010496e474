pelvis: Hips
legs:
  left:  {thigh: LeftUpLeg,  knee: LeftLeg,  ankle: LeftFoot,  toe: LeftToeBase}
