# gaitwalk gait profile: heavy. Heavy, tired: slow cadence, long double support, a deep sag at every step, flat feet.
#
# A stylised, absolute profile (anchor_to_clip: false): its values are targets, compared with what
# the clip itself shows, so the style shows at every speed, the clip's own included. See
# configs/default.yaml for what each function means. Units: m/s, steps/s, m, degrees.
format: gaitwalk-profile
version: 1
name: heavy
description: "Heavy, tired: slow cadence, long double support, a deep sag at every step, flat feet."
anchor_to_clip: false
speed_range: [0.5, 2.0]
lean_stiffness: 15.0
max_turn_per_step: 60

step_frequency:              # steps per second over speed (m/s)
  knots:
    - [0.5, 1.050, 0.500]
    - [0.8, 1.200, 0.545]
    - [1.3, 1.500, 0.621]
    - [2, 1.950, 0.643]
double_support:              # fraction of a step with both feet down, over step frequency
  knots:
    - [1.05, 0.361, -0.203]
    - [1.2, 0.331, -0.185]
    - [1.5, 0.280, -0.163]
    - [1.95, 0.209, -0.158]
foot_flexion:                # foot pitch at toe-off (degrees) over step length (m)
  knots:
    - [0.476, 18.0, 20.9]
    - [0.667, 22.0, 24.7]
    - [0.867, 28.0, 33.4]
    - [1.026, 34.0, 37.7]
pelvic_swivel:               # pelvis yaw amplitude (degrees) over step length (m)
  knots:
    - [0.476, 1.5, 2.6]
    - [0.667, 2.0, 2.6]
    - [0.867, 2.5, 2.8]
    - [1.026, 3.0, 3.1]
hip_apex:                    # pelvis height at its apex above its mean (m) over step length
  knots:
    - [0.476, 0.0040, 0.0052]
    - [0.667, 0.0050, 0.0051]
    - [0.867, 0.0060, 0.0072]
    - [1.026, 0.0080, 0.0126]
hip_nadir:                   # pelvis height at its nadir relative to its mean (m) over step length
  knots:
    - [0.476, -0.0250, -0.0524]
    - [0.667, -0.0350, -0.0617]
    - [0.867, -0.0500, -0.0836]
    - [1.026, -0.0650, -0.0943]
