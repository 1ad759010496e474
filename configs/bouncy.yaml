# gaitwalk gait profile: bouncy. Bouncy cartoon: springy high strides, big bob, a strong toe push and a swaggering pelvis.
#
# A stylised, absolute profile (anchor_to_clip: false): its values are targets, compared with what
# the clip itself shows, so the style shows at every speed, the clip's own included. See
# configs/default.yaml for what each function means. Units: m/s, steps/s, m, degrees.
format: gaitwalk-profile
version: 1
name: bouncy
description: "Bouncy cartoon: springy high strides, big bob, a strong toe push and a swaggering pelvis."
anchor_to_clip: false
speed_range: [0.5, 2.0]
lean_stiffness: 60.0
max_turn_per_step: 90

step_frequency:              # steps per second over speed (m/s)
  knots:
    - [0.5, 1.150, 0.667]
    - [0.8, 1.350, 0.683]
    - [1.3, 1.700, 0.707]
    - [2, 2.200, 0.714]
double_support:              # fraction of a step with both feet down, over step frequency
  knots:
    - [1.15, 0.224, -0.094]
    - [1.35, 0.205, -0.092]
    - [1.7, 0.174, -0.089]
    - [2.2, 0.130, -0.088]
foot_flexion:                # foot pitch at toe-off (degrees) over step length (m)
  knots:
    - [0.435, 55.0, 44.3]
    - [0.593, 62.0, 45.4]
    - [0.765, 70.0, 50.6]
    - [0.909, 78.0, 55.6]
pelvic_swivel:               # pelvis yaw amplitude (degrees) over step length (m)
  knots:
    - [0.435, 8.0, 6.3]
    - [0.593, 9.0, 8.2]
    - [0.765, 11.0, 12.7]
    - [0.909, 13.0, 13.9]
hip_apex:                    # pelvis height at its apex above its mean (m) over step length
  knots:
    - [0.435, 0.0300, 0.0506]
    - [0.593, 0.0380, 0.0541]
    - [0.765, 0.0480, 0.0685]
    - [0.909, 0.0600, 0.0833]
hip_nadir:                   # pelvis height at its nadir relative to its mean (m) over step length
  knots:
    - [0.435, -0.0300, -0.0633]
    - [0.593, -0.0400, -0.0664]
    - [0.765, -0.0520, -0.0787]
    - [0.909, -0.0650, -0.0903]
