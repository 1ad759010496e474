pelvis: Hips
legs:
  left:  {thigh: LeftUpLeg,  knee: LeftLeg,  ankle: LeftFeet,  toe: LeftToeBase}
  right: {thigh: RightUpLeg, knee: RightLeg, ankle: RightFoot, toe: RightToeBase}
