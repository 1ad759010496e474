# gaitwalk gait profile: brisk. Brisk, purposeful: quick short steps, little double support, a swinging pelvis.
#
# A stylised, absolute profile (anchor_to_clip: false): its values are targets, compared with what
# the clip itself shows, so the style shows at every speed, the clip's own included. See
# configs/default.yaml for what each function means. Units: m/s, steps/s, m, degrees.
format: gaitwalk-profile
version: 1
name: brisk
description: "Brisk, purposeful: quick short steps, little double support, a swinging pelvis."
anchor_to_clip: false
speed_range: [0.5, 2.0]
lean_stiffness: 45.0
max_turn_per_step: 90

step_frequency:              # steps per second over speed (m/s)
  knots:
    - [0.5, 1.450, 0.833]
    - [0.8, 1.700, 0.761]
    - [1.3, 2.050, 0.707]
    - [2, 2.550, 0.714]
double_support:              # fraction of a step with both feet down, over step frequency
  knots:
    - [1.45, 0.199, -0.067]
    - [1.7, 0.182, -0.073]
    - [2.05, 0.154, -0.079]
    - [2.55, 0.115, -0.078]
foot_flexion:                # foot pitch at toe-off (degrees) over step length (m)
  knots:
    - [0.345, 30.0, 63.5]
    - [0.471, 38.0, 51.2]
    - [0.634, 45.0, 44.7]
    - [0.784, 52.0, 46.7]
pelvic_swivel:               # pelvis yaw amplitude (degrees) over step length (m)
  knots:
    - [0.345, 5.0, 7.9]
    - [0.471, 6.0, 8.5]
    - [0.634, 7.5, 9.6]
    - [0.784, 9.0, 10.0]
hip_apex:                    # pelvis height at its apex above its mean (m) over step length
  knots:
    - [0.345, 0.0060, 0.0079]
    - [0.471, 0.0070, 0.0096]
    - [0.634, 0.0090, 0.0152]
    - [0.784, 0.0120, 0.0200]
hip_nadir:                   # pelvis height at its nadir relative to its mean (m) over step length
  knots:
    - [0.345, -0.0060, -0.0238]
    - [0.471, -0.0090, -0.0268]
    - [0.634, -0.0140, -0.0389]
    - [0.784, -0.0220, -0.0533]
