pelvis: Hips
legs:
  left:  {thigh: LeftUpLeg,  kne: LeftLeg,  ankle: LeftFoot,  toe: LeftToeBase}
  right: {thigh: RightUpLeg, knee: RightLeg, ankle: RightFoot, toe: RightToeBase}
