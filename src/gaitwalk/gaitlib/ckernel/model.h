/* What the kernel reads and writes: the model's constants, the walkers' state and a thread's
 * scratch, as plain structs (gaitwalk/gaitlib/kernel.py fills them from numpy arrays).
 *
 * A walker is always in one of the canonical clip's two steps (step k is supported by leg k);
 * within a step, each warp curve (enum below) is a Hermite curve of KNOTS knots over world time
 * since the step began. gaitwalk/gaitlib/walker.py's docstring explains the curves and frames. */
#ifndef GAITWALK_MODEL_H
#define GAITWALK_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "hermite.h"
#include "ik.h"
#include "knots.h"
#include "sampler.h"
#include "terrain.h"
#include "vec.h"

enum curve {
    TAU,          /* time warp: world time -> clip time (Tables 2 and 4) */
    ROOT_Z,       /* pelvis offset along the walk */
    ROOT_Y,       /* pelvis offset up */
    ROOT_RY,      /* scale of the pelvis yaw (pelvic swivel) */
    SWING_X,      /* swing ankle offsets from lift-off to landing */
    SWING_Y,
    SWING_Z,
    SWING_YAW,
    TURN_ALPHA,   /* the turn of the swing space about the support foot (Fig. 1, equations 2-4) */
    TURN_D,       /* its lateral translation */
    FLEX_SUPPORT, /* foot-flexion functions (Table 3) */
    FLEX_SWING,
    FLEX_TRAILING,
    GROUND_X,     /* on terrain (terrain.c): the swing ankle's offset from the flat ground's, world x, y, z, */
    GROUND_Y,
    GROUND_Z,
    GROUND_PITCH, /* and the pitch and roll of the ground it leaves and lands on */
    GROUND_ROLL,
    NUM_CURVES
};
#define FIRST_GROUND_CURVE GROUND_X

enum gait_function { GAIT_FREQ, GAIT_DS, GAIT_FLEXION, GAIT_SWIVEL, GAIT_APEX, GAIT_NADIR, NUM_GAIT };

#define GRAVITY 9.81
#define EPS_CHANGE 1e-9
#define MAX_LATERAL 0.4   /* step lengths the pelvis's end-of-step target may lie beside the support foot */
#define LANDING_GAIN 0.5  /* how much of the pelvis target's landing a step takes over the steady one (plan.c) */
/* Of the leg's length (its longest hip-ankle reach in the clip): a foot whose lower point, ankle or
 * toe, is higher than AIRBORNE_LOW above where it stands flat is leaving the floor, and by
 * AIRBORNE_LOW + AIRBORNE_SPAN it bears nothing (pose.c's foot_bearing). A rolling human foot's toe rises
 * 3.3 cm at most before the other foot lands (bandai2 active); RobotExpressive's, in flight, 38 cm. */
#define LANDING_SAMPLES 64 /* even lengths at which derive_landings samples a landing's support ankle (plan.c) */
#define AIRBORNE_LOW 0.05
#define AIRBORNE_SPAN 0.05
#define SWING_DROP_END 0.8 /* of the way from feet adjacent to landing, where the pelvis comes down for the swing leg fully (pose.c) */
#define CLOSE_LANDED 0.12   /* of a closing step: how long before the walker comes to rest its closing foot is down on its place (pose.c) */
#define CLOSE_LAND_EASE 0.3 /* of a closing step: how long before the walker comes to rest its closing foot's time begins to run ahead (pose.c) */
#define CLOSE_DOWN 0.6     /* of the way from feet adjacent to landing, from where a closing foot eases onto its place, forward and sideways (pose.c) */
#define SWING_EASE 0.03 /* m short of the clip's longest reach, the furthest a swinging foot's reach eases from (pose.c) */
#define SUPPORT_EASE 0.003 /* m short of the clip's longest reach, the furthest a bearing leg's reach eases from (pose.c's eased_reach) */
#define SUPPORT_SHARE 0.75 /* of the way from there to a straight leg, the most a bearing leg's reach eases toward (pose.c) */
#define SMOOTH_MAX 5e-4 /* m: the smooth maximum of the legs' reach needs is within this of the maximum (pose.c) */
#define HEEL_SOFTNESS 2.5e-4 /* m: how softly a rolling foot's heel is kept off the floor (pose.c): it gives up to 1.5x this, within
                              * the 0.5 mm prepare's cleaning clears a lifted heel by over the 3 mm band (BAND_CLEAR) */
#define CLEARANCE_SOFTNESS 1e-3 /* m: the deficit under the clip's toe over which the swing foot's raise eases in (pose.c) */
#define MAX_CHAIN 32      /* the pelvis and the joints between it and the thighs */
#define MAX_HEEL_ELEVATION 1.2217304763960306 /* 70 degrees: the steepest a lifted heel puts the ankle over the toe (terrain.c, model.py's _uphill_reach) */
#define UPHILL_GRADES 10  /* slopes of 0, 1, .. 9 degrees at which a step's reach uphill is known (model.py's _uphill_reach) */
#define SWING_SAMPLES 12  /* intervals of a swing at which its clearance over the ground is checked (terrain.c) */
#define TOE_CLEAR_SAMPLES 64 /* intervals of a swing at which the clip's toe height is read for its last trough or apex (pose.c) */

#define LIFT_OFF_EPS 1e-3 /* s of clip time: the step over which the swing foot's motion at lift-off is differenced (plan.c, terrain.c) */

/* A foot: ankle position and rotation, toe position, and base: its rotation before any flexion. */
typedef struct { vec3 ankle; quat rot; vec3 toe; quat base; } foot;
#define STAND_FOOT 11 /* doubles per standing foot in gw_state's stand_feet: ankle position (3), rotation (4), toes' local rotation (4) */
#define STAND_TOES 7  /* where the toes' rotation starts in it */
/* A foot in some frame, and the axis its flexion pitches it about there (pose.c's flex_axis). */
typedef struct { foot at; vec3 axis; } flexing_foot;

/* Channel layout of the clip sampler, after 4 * joints local rotations. */
enum channel {
    CH_ROOT = 0,          /* pelvis position (3) and rotation (4) */
    CH_ANKLE = 7,         /* ankle positions (2 x 3) */
    CH_ANKLE_ROT = 13,    /* ankle rotations (2 x 4) */
    CH_TOE = 21,          /* toe positions (2 x 3) */
    CH_BEND = 27          /* knee bend per leg (2 x 2): its offset from the hip-ankle axis, r cos and r sin of the swivel */
};

/* The model's constants: per step k (support leg k, swing leg 1 - k) unless said otherwise. */
typedef struct {
    sampler clip;
    long long joints;
    double events[2][4]; /* T_IC, T_OT, T_FA, T_OC */
    double foot_flat[2][2];
    double extremes[2][2];
    unsigned char is_apex[2][2];
    double step_length[2], beta_p[2], beta_w[2];
    double anchor[2][3], next_anchor[2][3], trailing_anchor[2][3];
    double root_end[2][3], end_offset[2][2];
    double step_hips[2][2][2][3];       /* per step, at its first pelvis extreme and at T_OC: each leg's hip less the pelvis (plan.c) */
    double line_x[2], duration_ratio[2], length_ratio[2], ds_ratio[2];
    double flexion_ratio[2][3];
    double flexion_at_clip[2], swivel_at_clip[2], apex_at_clip[2], nadir_at_clip[2];
    double landing_turn[2];             /* per leg: its foot's pitch toe down from its landing to its foot flat, in the clip */
    double anc_rot[4], anc_pos[3];     /* world transform of the pelvis's parent */
    const int64_t *hip_chain;           /* joints from the pelvis (exclusive) to the thighs' parents */
    long long hip_chain_length;
    const int64_t *chain_slot;          /* (J,) a joint's place in scratch's world transforms, or -1 */
    const int64_t *parents;             /* (J,) */
    const double *rest_offsets;         /* (J, 3) */
    double root_t0[3], root0[3];
    int64_t legs[2][4];                 /* thigh, knee, ankle, toe */
    long long pelvis;
    double toe_offset[2][3], leg_reach[2][3], max_step_length[2];
    const unsigned char *contacts;      /* (F, 2, 2) */
    double clip_fps;
    long long num_frames;
    double speed_lo, speed_hi, lean_stiffness, max_turn;
    const double *gait_t, *gait_x, *gait_dx; /* (NUM_GAIT, gait_width) knots, padded */
    int64_t gait_k[NUM_GAIT];
    long long gait_width;
    /* The ground (terrain.c); terrain.heights NULL: flat ground at y = 0, and none of what follows is read. */
    gw_terrain terrain;
    double foot_pivot[2][3];            /* per leg: its ankle at its step's initial contact, in that step's space */
    double foot_ankle[2][3], foot_toe[2][3]; /* per leg: its flat-standing ankle and toe, in its step's space */
    double toe_out[2], foot_length[2];  /* per leg: the foot's heading off the step's, its ankle-toe length on the ground */
    double toe_out_cos[2], toe_out_sin[2];
    double swing_progress[2][SWING_SAMPLES + 1]; /* per step: the swing ankle's way along its path at even clip times, T_OT to T_OC */
    double swing_reach[2][SWING_SAMPLES + 1];    /* and its toe ahead of it along the path then, in foot lengths (0 to 1) */
    double swing_pitch[2][SWING_SAMPLES + 1];    /* and the foot's pitch then, toe up, off its flat-standing pitch (radians) */
    double swing_lift[2][SWING_SAMPLES + 1];     /* and the lower of its ankle and toe above their flat-standing heights (m) */
    double stance_back[2][SWING_SAMPLES + 1];    /* per leg: its ankle from its foot flat to the end of the step it supports, */
    double stance_rise[2][SWING_SAMPLES + 1];    /* how far back along the step's way and how far above its standing height */
    double pelvis_stiffness, heel_lift_ratio;
    double lean_uphill, lean_downhill; /* radians of trunk lean per radian of slope: uphill forward, downhill */
    double cadence_uphill, cadence_downhill; /* step frequency's change per radian of slope climbed, descended */
    double uphill_reach[2][UPHILL_GRADES]; /* per step: the longest step, of the clip's, its legs reach up 0, 1, .. 9 degrees (model.py) */
    double shortest_uphill_step;        /* the shortest an uphill step is made for them, of its flat length */
    /* Standing (stand.c; model.py's _standing says how each comes from the clip). */
    const double *stand_rotations;      /* (J, 4) local rotations of the standing pose */
    double stand_root_rot[4];           /* the pelvis's world rotation standing, heading +Z */
    double stand_height;                /* pelvis height standing */
    double stand_hips[2][3];            /* each hip in the standing pelvis's frame */
    double stand_reach[2];              /* each leg's hip-to-ankle length standing (on flat ground the longer one's, at stand_height) */
    double stand_bend[2][2];            /* knee bend per leg standing (CH_BEND's r cos, r sin) */
    double stance_width;                /* lateral distance between the standing ankles */
    double flat_time[2];                /* clip time of each leg's mid foot-flat (its anchor) */
    long long left_leg;                 /* the leg on +X */
    double max_acceleration, max_deceleration, stand_speed, idle;
    double heel_clear; /* m: a heel the clip lifts is kept this far above where it stands (model.h's rolled_foot) */
    /* Derived from the above once (pose.c's derive_model): per step, the swing leg's clip foot at
     * T_OT and LIFT_OFF_EPS later, which every re-plan before lift-off starts the swing from, and
     * both legs' clip feet at its landing (T_OC) and at its first pelvis extreme, with the clip's
     * root then, which every re-plan's reach planning reads (plan.c's landing_drop, extreme_drop);
     * per leg, its clip foot at its mid foot-flat relative to its anchor and the heading of its toe
     * from its ankle on the ground, which standing, starting and stopping walkers read (stand.c's
     * flat_foot, foot_heading), and its bones for the IK; per step, the support and swing feet's
     * pitch at T_OC off their mid foot-flat (toe down positive), which a closing step flexes out
     * (stand.c's plan_closing), and how far behind its ankle the swing foot's heel is, on the
     * floor, for the foot at its mid foot-flat turned about it to stand as the clip's lands (pose.c's
     * heel_rise). */
    foot lift_off_feet[2][2];
    /* What planning flexes of those (plan.c): per step, the swing foot at lift-off (and
     * LIFT_OFF_EPS later) and at its first extreme held as the trailing foot (held_clip_foot), and
     * the support foot at its landing less its anchor, each with its flex_axis. */
    flexing_foot held_lift_off[2][2], held_extreme[2], support_landed[2];
    vec3 landed_ankle[2]; /* per step, its swing foot's clip ankle at its landing in its space (plan.c's landing_drop) */
    foot landing_feet[2][2], extreme_feet[2][2]; /* [step][leg] */
    double extreme_root[2][3];
    /* [step][first extreme, T_OC][leg]: where a bearing leg's reach eases from and toward then, the
     * clip's own hip-ankle distance then being its leg's (support_ease; plan.c's drop_for_reach). */
    double clip_ease[2][2][2][2];
    foot flat_feet[2];
    double flat_headings[2];
    vec3 foot_lateral[2]; /* each foot's lateral axis in its aimed frame (foot_of_channels' rot), from its foot flat */
    double closing_pitch[2][2]; /* [step][support, swing] */
    double closing_flex[2];     /* [step] the flexion about its flex_axis that lays the closing foot's toe line at its mid foot-flat elevation (pose.c) */
    double closing_heel[2];     /* [step] */
    double toe_down[2];         /* [step] clip time from which the swing foot's clearance raise fades out by the landing (pose.c) */
    leg_bones bones[2];
    /* Per step, at its landing (T_OC), what every re-plan's reach check reads (plan.c's
     * within_reach): how much its support leg bears there (pose.c's foot_bearing), and its support
     * ankle, pitched as a landing that long pitches it, at LANDING_SAMPLES + 1 even lengths from 0
     * to the step's longest (max_step_length). */
    double landing_bearing[2];
    double landing_support[2][LANDING_SAMPLES + 1][3];
    double quickest_freq; /* the profile's step frequency at its top speed, the quickest a turn's steps are (gait.h's pace_turning) */
} gw_model;

/* What a walker is doing (stand.c): walking as the paper does, or one of the transitions. */
enum mode {
    MODE_WALK,  /* the paper's walking: the input speed, clamped to the profile's range */
    MODE_RAMP,  /* walking after a start, the speed rising at max_acceleration until it has caught up with the input's */
    MODE_BRAKE, /* a shorter step toward the stop point */
    MODE_CLOSE, /* the closing step: the trailing foot comes down beside the support foot */
    MODE_STAND, /* both feet planted: settling into the standing pose, standing, or a pivot step */
    MODE_START  /* the first step from standing */
};

/* N walkers, every field an array over walkers (struct of arrays; kernel.py's CrowdState). */
typedef struct {
    int64_t *step;
    double *time, *origin, *heading, *trailing_origin, *trailing_heading;
    curve_knots *knots;                /* (N, NUM_CURVES): each curve's KNOTS knot times, values and slopes */
    double *step_end;                  /* (N,) when the time warp (TAU's knots) reaches T_OC, the step switch: warp_end, kept with the knots */
    double *ideal, *plan_speed, *plan_heading, *velocity_heading, *lean, *lean_rate;
    unsigned char *clamped;
    double *ground; /* (N, GROUND_STATE): on terrain, the pelvis's ground filter and the planted feet's ground (terrain.c) */
    int64_t *mode;                     /* enum mode */
    double *follow;                    /* (N,) the speed a ramp or a stop has reached */
    double *stop_point;                /* (N, 2) where a stop brings the pelvis to rest */
    double *blend;                     /* (N, 4) standing weight, its rate, time left to its target, walking curves' rest time */
    double *stand_feet;                /* (N, 2, STAND_FOOT) each standing foot: ankle position, rotation, its toes' local rotation */
    double *stand_time;                /* (N,) seconds standing (the idle's clock) */
    double *pivot;                     /* (N, 6) a pivot step: leg (-1: none), elapsed, angle, centre x, z, first of a pair */
    double *hold;                      /* (N, 2) clip times between which a start or a closing step holds its support foot's */
    double *ideal_path;                /* (N, 10) the ideal's own curve in a start or stop: from, velocity, to, velocity, duration, elapsed */
    double *input_ideal;               /* (N, 2) where the input alone puts the ideal since a start: the ramp catches it up */
    double *heading_yaw;               /* (N, 2, 4) yaw_of heading and of trailing_heading, set with them (set_headings): a frame's pose turns by them */
    double *lean_yaw;                  /* (N, 4) yaw_of lean, set with it (set_lean): the pose leans by it, a re-plan reads its sine */
    long long size;
} gw_state;

/* Walker i's frame heading and trailing heading, and their yaw_of, which the pose reads every frame. */
static inline void set_headings(gw_state *S, long long i, double heading, double trailing_heading) {
    S->heading[i] = heading;
    S->trailing_heading[i] = trailing_heading;
    yaw y[2] = {yaw_of(heading), yaw_of(trailing_heading)};
    for (int t = 0; t < 2; t++) {
        double *at = S->heading_yaw + 8 * i + 4 * t;
        at[0] = y[t].s, at[1] = y[t].c, at[2] = y[t].half_s, at[3] = y[t].half_c;
    }
}

/* Walker i's lean, and its yaw_of, which the pose and every re-plan read. */
static inline void set_lean(gw_state *S, long long i, double lean) {
    S->lean[i] = lean;
    yaw y = yaw_of(lean);
    double *at = S->lean_yaw + 4 * i;
    at[0] = y.s, at[1] = y.c, at[2] = y.half_s, at[3] = y.half_c;
}

static inline yaw lean_yaw(const gw_state *S, long long i) {
    const double *at = S->lean_yaw + 4 * i;
    yaw y = {at[0], at[1], at[2], at[3]};
    return y;
}

/* yaw_of walker i's heading (trailing 0) or trailing heading (1). */
static inline yaw heading_yaw(const gw_state *S, long long i, int trailing) {
    const double *at = S->heading_yaw + 8 * i + 4 * trailing;
    yaw y = {at[0], at[1], at[2], at[3]};
    return y;
}

/* One thread's working memory: the kernel allocates nothing. */
typedef struct {
    double value[NUM_CURVES], slope[NUM_CURVES];     /* every curve's value and slope now */
    double carried[NUM_CURVES], carried_slope[NUM_CURVES];
    candidates cand;
    curve_knots trailing_flex, tau;
    curve_knots plan[NUM_CURVES];                    /* a new plan */
    quat world_rot[MAX_CHAIN];                       /* world transforms down to the thighs' parents */
    vec3 world_pos[MAX_CHAIN];
    double heel_rise[2];                             /* on terrain: how far (m) each leg's ankle rose for its heel lift */
    double lean_dt, lean_decay;                      /* the lean spring's decay over the last dt it was advanced by (advance.c) */
} gw_scratch;

/* A walker's pose outputs for one frame. */
typedef struct {
    double *rot;            /* (J, 4) local rotations */
    double *trans;          /* (J, 3) local translations */
    unsigned char *contacts;/* (2, 2) planted (ankle, toe) per leg */
    double *root;           /* (3,) the pelvis before any drop */
} gw_pose;

/* The curves a walker reads: on flat ground the ground's (FIRST_GROUND_CURVE on) are zero, and
 * neither evaluated nor stored once a walker is under way (initial_one stores them once). */
static inline int walked_curves(const gw_model *K) { return K->terrain.heights ? NUM_CURVES : FIRST_GROUND_CURVE; }

/* Walker i's curves (NUM_CURVES of them): a walking frame plans into them in place (advance_one). */
static inline curve_knots *walker_curves(const gw_state *S, long long i) { return S->knots + i * NUM_CURVES; }
static inline const double *knots_t(const gw_state *S, long long i, int c) { return walker_curves(S, i)[c].t; }
static inline const double *knots_x(const gw_state *S, long long i, int c) { return walker_curves(S, i)[c].x; }
static inline const double *knots_dx(const gw_state *S, long long i, int c) { return walker_curves(S, i)[c].dx; }
/* Walker i's clip time now: its time warp (TAU) at its time. */
static inline double clip_time_now(const gw_state *S, long long i) {
    return hermite_at(knots_t(S, i, TAU), knots_x(S, i, TAU), knots_dx(S, i, TAU), KNOTS, S->time[i]).value;
}

/* Every curve's value and, where slope is not NULL, slope at w (the ground's only on terrain:
 * elsewhere they are zero): hermite_at of each, its segment found curve by curve, then the cubics
 * (or the end tangents past either end) of all of them in loops the compiler vectorises. */
static inline void curves_at(const gw_model *K, const gw_state *S, long long i, double w, double *value, double *slope) {
    int count = walked_curves(K);
    const curve_knots *curves = walker_curves(S, i);
    double t0[NUM_CURVES], t1[NUM_CURVES], x0[NUM_CURVES], x1[NUM_CURVES], m0[NUM_CURVES], m1[NUM_CURVES];
    for (int c = 0; c < count; c++) {
        const double *t = curves[c].t; /* hermite_at's segment: the last interior knot at or before w */
        int at = t[4] <= w ? 4 : t[3] <= w ? 3 : t[2] <= w ? 2 : t[1] <= w ? 1 : 0;
        t0[c] = curves[c].t[at], t1[c] = curves[c].t[at + 1];
        x0[c] = curves[c].x[at], x1[c] = curves[c].x[at + 1];
        m0[c] = curves[c].dx[at], m1[c] = curves[c].dx[at + 1];
    }
    double a[NUM_CURVES], b[NUM_CURVES], u[NUM_CURVES];
    for (int c = 0; c < count; c++) {
        double h = t1[c] - t0[c];
        u[c] = (w - t0[c]) / h; /* within [0, 1] where it is used, between t0 and t1 (hermite_at) */
        segment_powers(h, x0[c], x1[c], m0[c], m1[c], &a[c], &b[c]);
        double inside = segment_value(u[c], h, x0[c], m0[c], a[c], b[c]);
        value[c] = w < t0[c] ? x0[c] + m0[c] * (w - t0[c]) : w > t1[c] ? x1[c] + m1[c] * (w - t1[c]) : inside;
    }
    for (int c = count; c < NUM_CURVES; c++) value[c] = 0.0;
    if (slope == NULL) return;
    for (int c = 0; c < count; c++) {
        double inside = segment_slope(u[c], t1[c] - t0[c], m0[c], a[c], b[c]);
        slope[c] = w < t0[c] ? m0[c] : w > t1[c] ? m1[c] : inside;
    }
    for (int c = count; c < NUM_CURVES; c++) slope[c] = 0.0;
}

/* When the time warp of step k (knots t, x, dx) reaches T_OC: where the step ends. */
static inline double warp_end(const gw_model *K, int k, const double *t, const double *x, const double *dx) {
    return hermite_invert(t, x, dx, KNOTS, K->events[k][3] - 1e-9);
}

static inline double ch(const gw_model *K, segment g, long long c) { return channel_at(&K->clip, g, c); }
static inline segment seg_at(const gw_model *K, double t_clip) { return segment_at(&K->clip, t_clip); }
static inline double gait(const gw_model *K, int g, double s) {
    return hermite_at(K->gait_t + g * K->gait_width, K->gait_x + g * K->gait_width, K->gait_dx + g * K->gait_width, K->gait_k[g], s).value;
}

/* A step's steady-state gait at a speed (plan.c). */
typedef struct { double duration, ds, length; } steady_gait;
/* Both steps' steady gait at one speed (gait.h's pace_at). */
typedef struct { steady_gait step[2]; } pace;
/* Three knots of a time warp: (world, clip, slope). */
typedef struct { double t[3], x[3], dx[3]; } knots3;
typedef struct { double x, z; } ground;

/* Where a step ends (section 4.3, Fig. 1): the turn alpha of the swing space, and in the turned
 * step space the pelvis's forward offset at T_OC, the lateral place of the line of travel and the
 * step length the swing foot lands at. A walking step's swing foot lands on the clip's own foot
 * placement there; a stop's closing step moves it by swing_x, swing_y and swing_dz more, and has it
 * over its place once the clip's swing has come place_at of its way (1 for a walking step). */
typedef struct {
    double alpha, root_z, lateral, landing, swing_x, swing_y, swing_dz, place_at;
    sin_cos_pair unturn; /* of -alpha: every reach check of the landing turns its support ankle back by it (plan.c's landing_drop) */
} step_end;
static inline void set_turn(step_end *e, double alpha) {
    e->alpha = alpha;
    e->unturn = sin_cos_of(-alpha);
}

/* plan.c: planning a step (sections 4.2-4.4). */
step_end end_of_step(const gw_model *K, int k, double length, double w_remaining, ground origin, double heading, ground ideal, ground velocity,
                     double target_heading, ground target_direction, yaw lean, const double turn_range[2]);
void plan_step(const gw_model *K, int k, double w_c, const double *value, const double *slope, ground origin, double heading,
               ground trailing_origin, double trailing_heading, yaw trailing_yaw, const curve_knots *trailing_flex, const step_end *end, const pace *gaits,
               const curve_knots *tau, double w_oc, curve_knots *out, candidates *cand);
/* A steady step k's pelvis height offset (ROOT_Y) at its landing, value and slope, both steps at
 * gaits' steady gait: what a steady walk carries over the switch into step 1 - k. */
hermite_vs steady_landing_root_y(const gw_model *K, int k, const pace *gaits);
void retime(const gw_model *K, int k, double w_c, const double *value, const double *slope, double speed, const pace *gaits, double min_remaining,
            double steady_share, candidates *cand, curve_knots *tau);
void plan(const gw_model *K, int k, double w_c, const double *value, const double *slope, ground origin, double heading, ground trailing_origin,
          double trailing_heading, yaw trailing_yaw, const curve_knots *trailing_flex, ground ideal, ground velocity, const pace *gaits, double target_heading,
          ground target_direction, yaw lean, const double turn_range[2], const curve_knots *tau, double w_oc, curve_knots *out, candidates *cand);

/* advance.c: a walker's frame (section 4.3's online update, the lean of 4.4). */
void initial_one(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double px, double pz, double heading, double start_speed);
int advance_one(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double dt, double vx, double vz);
void store_plan(gw_state *S, long long i, const curve_knots *plan_knots, int curves, double step_end);
void store_replan(const gw_model *K, gw_state *S, long long i, const curve_knots *plan_knots);

/* pose.c: warps, turning, lean and IK to local joint transforms (sections 4.2-4.5). */
/* What the IK is asked for: the clip sample of the upper body, the pelvis, the ankles, each leg's
 * heading and how much its reach counts (pose.c's reach_drop) and is exact (swing_target). */
typedef struct {
    segment g;
    double t_clip;
    vec3 root;
    quat root_rot;
    vec3 ankles[2];
    quat ankle_rots[2], bases[2];
    vec3 forwards[2]; /* each leg's heading_direction */
    double weights[2], exact[2];
    /* On terrain (ground_heel_shares): each leg's share of a shortfall its heel takes; and over how
     * much (m) its reach limit sets in (reach_drop: on terrain ground_heel_shares', and no less than
     * the pelvis's raise above the clip's, walk_targets); standing feet take neither. */
    double heel_lift[2], reach_ease[2];
} pose_targets;
/* The standing pose mixed into the clip's upper body (stand.c): weight 0 is the clip's. */
typedef struct { double weight; const double *rotations; double bend[2][2]; } upper_mix;
foot clip_foot(const gw_model *K, segment g, int leg);
vec3 flex_axis(const gw_model *K, int leg, foot f);
foot heel_kept_foot(foot f, vec3 axis, double delta, double standing, double keep, double short_by);
double heel_rise(const gw_model *K, int k, double phi);
double closing_foot_time(const gw_state *S, long long i);
double foot_bearing(const gw_model *K, int leg, foot f);
void derive_landings(gw_model *K);
double eased_toward(double dist, double start, double end);
double eased_reach(const gw_model *K, int leg, double dist, double clip_dist);
void support_ease(const gw_model *K, int leg, double clip_dist, double ease[2]);

/* The feet's flexion, inline: where only a foot's ankle is read (plan.c's reach checks and swing
 * starts), what would give its rotation and toe is never computed. */

/* Pitch a rigid foot by delta about axis (level: flex_axis), pivoting on the toe where toe_pivot
 * and on the ankle elsewhere, so the joint in contact stays where it is. */
static inline foot flex_foot(foot f, vec3 axis, double delta, int toe_pivot) {
    quat q = qaxis(axis, delta);
    foot r;
    r.base = f.base;
    r.rot = qmul(q, f.rot);
    if (toe_pivot) {
        r.ankle = add(f.toe, qrot(q, sub(f.ankle, f.toe)));
        r.toe = f.toe;
    } else {
        r.ankle = f.ankle;
        r.toe = add(f.ankle, qrot(q, sub(f.toe, f.ankle)));
    }
    return r;
}

/* A foot rolling on its toe (the late support foot, the trailing foot), pitched by its flexion
 * delta about axis (flex_axis), with its heel kept off the floor: a flexion that lowers the heel (a
 * slower step's foot flexes less than the clip's) lowers it no further than heel_clear above where
 * it stands, nor below the clip's own heel where that is lower, softly (within 1.5 HEEL_SOFTNESS;
 * pose.c's heel_kept_foot). Lowered further, a heel the clip has lifted would sink back into the
 * band in which a foot counts as planted while the clip's heel whips round: a planted foot that
 * slides. (CMU 131's heel, which the cleaning clears by only 3.5 mm, was let down to 2.9 mm while
 * it swept 30 mm sideways.) standing: the height at which the ankle stands, heel_clear: the model's. */
static inline foot rolled_foot(foot f, vec3 axis, double delta, double standing, double heel_clear) {
    foot r = flex_foot(f, axis, delta, 1);
    double rise = f.ankle.y - standing;
    double gap = rise - heel_clear;
    double keep = 0.5 * (rise + heel_clear - sqrt(gap * gap + HEEL_SOFTNESS * HEEL_SOFTNESS)); /* a smooth minimum, below both */
    double short_by = r.ankle.y - standing - keep;
    if (short_by >= 0.0) return r;
    return heel_kept_foot(f, axis, delta, standing, keep, short_by);
}

static inline foot foot_minus(foot f, vec3 base) {
    f.ankle = sub(f.ankle, base);
    f.toe = sub(f.toe, base);
    return f;
}

/* A clip foot of leg held in the previous step's frame of step, as the trailing foot is (less
 * trailing_anchor), with its flex_axis. */
static inline flexing_foot held_clip_foot(const gw_model *K, int step, foot clip, int leg) {
    flexing_foot h;
    h.at = foot_minus(clip, v3_at(K->trailing_anchor[step]));
    h.axis = flex_axis(K, leg, h.at);
    return h;
}

/* World ankle position, rotation and toe position of the trailing foot of leg (held in the
 * previous step's frame at origin and heading, rolling on its toe, flexed by flex) where the clip
 * has it held (held_clip_foot). */
static inline foot held_foot(const gw_model *K, flexing_foot held, ground origin, yaw heading, double flex, int leg) {
    foot f = rolled_foot(held.at, held.axis, flex, K->foot_ankle[leg][1], K->heel_clear);
    vec3 place = v3(origin.x, 0.0, origin.z);
    foot w;
    w.ankle = add(place, yaw_rotate(heading, f.ankle));
    w.rot = qmul(yaw_quat(heading), f.rot);
    w.base = qmul(yaw_quat(heading), f.base);
    w.toe = add(place, yaw_rotate(heading, f.toe));
    return w;
}

/* held_foot where the clip has the trailing foot at clip (clip_foot of leg). */
static inline foot trailing_foot(const gw_model *K, int step, foot clip, ground origin, yaw heading, double flex, int leg) {
    return held_foot(K, held_clip_foot(K, step, clip, leg), origin, heading, flex, leg);
}
void derive_model(gw_model *K);
void walk_targets(const gw_model *K, const gw_state *S, gw_scratch *work, long long i, pose_targets *p);
void solve_targets(const gw_model *K, gw_scratch *work, const pose_targets *p, const upper_mix *mix, double *rot, double *trans);
quat clip_toes(const gw_model *K, segment g, int leg); /* leg's toes' local rotation in the clip at g */
void walk_contacts(const gw_model *K, const gw_scratch *work, double t_clip, unsigned char *contacts);
void pose_one(const gw_model *K, const gw_state *S, gw_scratch *work, long long i, gw_pose out);
void play_one(const gw_model *K, double t_clip, double *world_rot, double *world_pos);

/* terrain.c: walking on the ground of K->terrain. */
/* clean: the whole sole on one surface; bears: its ankle and toe on one; bridge: the sole's height
 * above the ground at the ankle or toe, the higher (ground_under). */
typedef struct { quat rot; vec3 pivot; double lift, pitch, roll, height, heading, bridge; int clean, bears; } foot_ground;
#define GROUND_STATE 23 /* pelvis height and rate, the support's and the trailing foot's foot_ground (10 each), the filter's last target */
foot_ground ground_under(const gw_model *K, ground origin, double heading, int leg);
foot_ground ground_standing(const gw_model *K, vec3 ankle, double heading, int leg);
vec3 on_ground(const foot_ground *g, vec3 x);
quat ground_rotation(double heading, double pitch, double roll);
void ground_initial(const gw_model *K, gw_state *S, long long i, ground origin, ground trailing_origin, double heading);
void ground_switch(const gw_model *K, gw_state *S, long long i, ground origin, double heading, int step);
/* The support foot's ground (step's frame) and the trailing foot's (its own frame), kept in the state. */
void ground_feet(const gw_model *K, gw_state *S, long long i, int step, ground origin, double heading, ground trailing_origin, double trailing_heading);
void ground_filter(const gw_model *K, gw_state *S, long long i, double dt);
double ground_cadence(const gw_model *K, double speed, ground origin, ground direction);
double ground_landing(const gw_model *K, int k, double landing, double length, double lateral, double alpha, ground origin, double heading,
                      foot_ground *land);
/* The ground step k's swing foot lands on for a landing length, its lateral shift and the turn. */
foot_ground landing_ground(const gw_model *K, int k, double landing, double lateral, double alpha, ground origin, double heading);
/* The pelvis's ground as step k lands (ground_filter's target then, before its lead), the support
 * and the landing foot on ground of heights (lifts) support and landing. */
double landing_pelvis_ground(const gw_model *K, int k, double support, double landing);
void flat_ground_curves(curve_knots *out, double w_c);
/* On terrain only (plan_step): the GROUND_* curves of a plan. */
void ground_plan(const gw_model *K, int k, double w_c, const double *value, const double *slope, double w_ot, double w_oc, int before_ot,
                 const foot_ground *land, vec3 landing_shift, ground origin, double heading, double place_at, ground trailing_origin, double trailing_heading, const curve_knots *trailing_flex, curve_knots *out,
                 candidates *cand);
double lift_off_weight(const gw_model *K, int k, double t_clip);
void ground_heel_shares(const gw_model *K, const gw_state *S, long long i, int k, double t_clip, double heel[2], double ease[2]);
void ground_heel_lift(const gw_model *K, const vec3 hips[2], vec3 ankles[2], quat ankle_rots[2], const double heel[2], double rise[2]);
void ground_contacts(const gw_scratch *work, unsigned char contacts[4]);
void ground_pose(const gw_model *K, const gw_state *S, long long i, const double *value, const double *foot_value, int lifted, vec3 *support_ankle, quat *support_rot,
                 quat *support_base, vec3 *swing_ankle, quat *swing_rot, quat *swing_base, double swing_heading, vec3 *root, quat *root_rot);
/* stand.c: starting, stopping, standing and turning on the spot (issue 14). */
void clear_transitions(gw_state *S, long long i, double speed);
void initial_standing(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double px, double pz, double heading);
/* One frame of walker i under velocity (vx, vz); rest: where it is to come to rest (NULL or NaN:
 * nowhere known); lead: seconds an offline input runs ahead of its path since the last start
 * (begun early, synthesize.py's early_starts), 0 online. Returns whether a new step began. */
int walker_frame(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double dt, double vx, double vz, const double *rest, double lead);
void walker_pose(const gw_model *K, const gw_state *S, gw_scratch *work, long long i, gw_pose out);

#endif
