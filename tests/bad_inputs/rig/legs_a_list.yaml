legs: [LeftUpLeg, RightUpLeg]
