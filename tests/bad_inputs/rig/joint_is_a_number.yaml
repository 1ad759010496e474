pelvis: Hips
legs:
  left:  {thigh: LeftUpLeg,  knee: LeftLeg,  ankle: LeftFoot,  toe: LeftToeBase}
  right: {thigh: RightUpLeg, knee: RightLeg, ankle: RightFoot, toe: 3}
