# gaitwalk gait profile: how a walk changes with speed (the six gait functions of the paper).
#
# Each function is a Hermite curve: knots of [x, value, slope], x strictly increasing; past the
# last knot the curve continues along its end slope. Edit values and slopes like keyframe curves.
# Units: speed m/s, frequency steps/s, lengths m, angles degrees (slopes in value units per x unit).
#
# This default is grounded in biomechanics (Grieve & Gear cadence, Kirtley stance fraction, Miff
# trunk excursion; see the README) and anchored to the clip: at the clip's own speed every warp is
# the identity, and the curves say how the gait departs from the clip as speed changes.
format: gaitwalk-profile
version: 1
name: default
description: Everyday adult walking, anchored to the clip.
anchor_to_clip: true
speed_range: [0.5, 2.0]      # m/s; slower or faster input is clamped with a warning
lean_stiffness: 30.0         # k of the critically damped lean spring (1/s^2): higher leans sooner
max_turn_per_step: 90        # degrees; sharper corners are spread over the next steps
# Starting and stopping (m/s^2). Gait initiation reaches steady speed within about two steps,
# the centre of mass accelerating at about 1-1.5 m/s^2 (Jian, Winter et al. 1993, Gait & Posture
# 1:9-22; Breniere & Do 1986, J Biomech 19:1035); a planned stop brakes harder, over one or two
# steps (Jaeger & Vanitchatchavan 1992, J Biomech 25:1233).
max_acceleration: 1.2
max_deceleration: 2.0
stand_idle: false            # true: a standing walker shifts its weight and breathes

step_frequency:              # steps per second over speed: f = 1.56 v^0.58, raised when slow
  knots:
    - [0.5, 1.25, 0.667]
    - [0.8, 1.45, 0.692]
    - [1.3, 1.81, 0.731]
    - [2.0, 2.33, 0.743]
double_support:              # fraction of a step with both feet down, over step frequency: 0.284 - 0.07 v
  knots:
    - [1.25, 0.249, -0.105]
    - [1.45, 0.228, -0.101]
    - [1.81, 0.193, -0.096]
    - [2.33, 0.144, -0.094]
foot_flexion:                # foot pitch at toe-off (degrees) over step length
  knots:
    - [0.40, 35.0, 52.7]
    - [0.55, 43.0, 46.8]
    - [0.72, 50.0, 48.4]
    - [0.86, 58.0, 57.1]
pelvic_swivel:               # pelvis yaw amplitude (degrees) over step length
  knots:
    - [0.40, 2.5, 3.3]
    - [0.55, 3.0, 4.3]
    - [0.72, 4.0, 8.5]
    - [0.86, 6.0, 14.3]
hip_apex:                    # pelvis height at its apex above its mean (m) over step length
  knots:
    - [0.40, 0.008, 0.0066]
    - [0.55, 0.009, 0.0097]
    - [0.72, 0.012, 0.0221]
    - [0.86, 0.016, 0.0285]
hip_nadir:                   # pelvis height at its nadir relative to its mean (m) over step length
  knots:
    - [0.40, -0.008, -0.0264]
    - [0.55, -0.012, -0.0366]
    - [0.72, -0.022, -0.0729]
    - [0.86, -0.035, -0.0928]

# How the walk takes uneven ground (synth --terrain; the kernel's ckernel/terrain.c). Optional: these
# are the defaults. Foot placement follows UE5's Foot Placement node (its heel lift ratio: the share of
# a planted leg's shortfall taken by lifting that heel rather than dropping the hips).
terrain:
  pelvis_stiffness: 30.0     # k (1/s^2) of the critically damped pelvis-height filter: about 0.2 s to settle;
                             # stiffer filters drop the pelvis late onto a lower tread (the landing heel lifts)
  heel_lift_ratio: 0.5       # 0 drops the hips for a lower foot, 1 lifts its heel
  # Trunk lean per unit of slope angle, forward going up and back going down (degrees per degree).
  # Direction and rough size after Leroux, Fung & Barbeau 2002 (Gait & Posture 15:64-74: the trunk
  # pitches forward with the uphill grade, and changes little downhill); the ratios are ours: an 8 degree
  # ramp leans the trunk 3.2 degrees forward up, 1.2 back down.
  lean_uphill: 0.4
  lean_downhill: 0.15
  # Cadence on slopes, as the step frequency's relative change per degree of slope (positive: quicker
  # steps). The path sets the speed, so the step length changes inversely (length = speed / cadence).
  # From Franz & Kram 2012 (Gait & Posture 35:143-147, Table 1): ten adults on a treadmill at fixed
  # speeds and grades of 0, 3, 6 and 9 degrees either way. At 1.25 m/s the stride frequency rose
  # downhill, 0.93 Hz level to 0.95 / 0.98 / 0.99 at -3 / -6 / -9 degrees (a least-squares line:
  # +0.77 % per degree, so shorter steps), and uphill it did not differ significantly from level
  # (0.91 / 0.91 / 0.92 Hz: 0 here). Beyond 9 degrees (stairs) the slope is held at 9.
  cadence_uphill: 0.0
  cadence_downhill: 0.0077
  # Step length on slopes: the cadence above sets it (length = speed / cadence). People keep their step
  # length up slopes of up to 9 degrees at a set speed (Franz & Kram 2012, Table 1: stride frequency
  # within 1 % of level) and shorten it coming down (the same table; Sun, Walters, Svensson & Lloyd
  # 1996, Ergonomics 39:677-692: 2400 pedestrians on a ramp of up to 9 degrees, step length shorter in
  # descent). A clip whose legs are nearly straight at push-off on flat ground, its heel already high
  # (CesiumMan), cannot reach the lower ground behind it uphill: the kernel makes such a step no longer
  # than its legs reach (with the pelvis down at most 2 cm) and quicker, but no shorter than this
  # share of its flat-ground length (ours: a 30 % shorter step is still a walk, not a shuffle).
  shortest_uphill_step: 0.7
