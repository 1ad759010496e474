/* Starting from standing, stopping to standing, standing still and turning on the spot (issue 14):
 * what the paper leaves out (section 5.2, "our system doesn't admit stopping").
 *
 * A walker is in one of model.h's modes. Walking (MODE_WALK) is advance.c's, untouched: a walker
 * that never slows to a stop never comes here. The others wrap advance.c's step clock and plan
 * the steps walking would not take, every curve from now with its value and slope (so nothing
 * pops), through plan.c's plan_step():
 *
 *   stop       the speed asked for falls to zero (online), or a stop point is known ahead (a
 *              trajectory file): shorter braking steps land where the stop point puts them
 *              (plan_stop_step), then a closing step brings the trailing foot down beside the
 *              support foot, flat, as the clip's time warp and the pelvis come to rest at T_OC
 *              (plan_closing).
 *   stand      both feet planted: the pose settles into the standing pose (standing_targets)
 *              by a weight that rises C1 from 0 to 1 (blend_step); each foot rolls flat about the
 *              joint it stands on (blend_foot), so planted joints do not move. At weight 1 the
 *              pose is the standing pose alone, the walking state is not used, and the feet are
 *              stored: standing is exactly still (an idle sway only if the profile asks).
 *   pivot      a heading change while standing is turned with pivot steps, each foot in turn
 *              swung on an arc about the stance's centre, at most PIVOT_MAX a step.
 *   start      from standing, a first, shorter step with the leg on the side of the turn (the
 *              right one straight ahead), after a weight shift while the standing weight falls
 *              back to 0 (begin_start); then walking with the speed ramping up at
 *              max_acceleration (MODE_RAMP) until it has caught up with where the input puts
 *              it (faster than asked for a while: the start left it behind).
 *
 * The ideal position in a start and a stop follows a curve of its own (ideal_path), from where
 * the walker stands, or walks, to where the step plan brings it. */
#include "gait.h"
#include "knots.h"
#include "model.h"

#define SETTLE_STEPS 1.0    /* the standing weight rises over this many of the clip's mean steps, */
#define GO_SETTLE_STEPS 0.4 /* or this many with a velocity asked again */
#define BLEND_STILL 1e-4    /* m: a foot joint the blend into or out of standing moves less than this in all is planted */
#define SHIFT_STEPS 0.6     /* a start's weight shift, before the first lift-off, in mean steps */
#define FIRST_STEP 0.75     /* the first step's length over the steady step at the speed asked for */
#define START_HEEL 0.6      /* how much of the clip's heel rise the stepping foot makes before lift-off */
#define LIFT_HOLD 5e-3    /* clip s: a start's clip time through the weight shift, before the stepping foot's lift-off */
#define START_LIFT_OFF 0.3  /* of the speed the first step lands at: the pelvis's at the first lift-off */
#define CLOSE_SLOW 1.4      /* the closing step's swing over the slowest steady swing */
#define CLOSE_TURN 0.5      /* radians a closing step may turn */
#define PLANNED_BRAKING 0.6 /* of max_deceleration: how hard a stop known ahead plans to brake */
#define CLOSE_REACH 0.15    /* a stop point within this many step lengths of the support foot closes now */
#define CLOSE_AHEAD 0.3     /* step lengths: a stop that a steady step on would leave closer than this brakes now */
#define CLOSE_STAGGER 0.06  /* m: the most a closing foot lands ahead of the support foot */
#define CLOSE_PLACE 0.85    /* of the clip swing's progress: where the closing foot has come over its place */
#define EASE_SAMPLES 48     /* even times through a closing step at which its pelvis curves are sampled for their knots */
#define GROUNDED_ROUNDS 4     /* grounded_origin's rounds (each leaves a few thousandths of the shift: 1e-9 m by the fourth) */
#define FLAT_HEADING_ROUNDS 32 /* at most: ground_flat_elevation's heading corrections (each leaves a third or less of the heading still off) */
#define PIVOT_MIN 0.35      /* radians: a standing heading off by less is not turned (20 degrees) */
#define START_TURN 0.8      /* radians: a start turning more first pivots (46 degrees) */
#define PIVOT_MAX 1.0472    /* radians a pivot step turns at most (60 degrees: at 90, about the stance centre, the first foot lands on the other's heel) */
#define PIVOT_LIFT 0.06     /* of the standing pelvis height: how high a pivoting foot lifts */
#define PIVOT_SHIFT 0.5     /* how far the pelvis moves toward the support foot in a pivot step */
#define IDLE_SWAY 0.007     /* of the standing pelvis height: the idle's weight shift, at IDLE_SWAY_HZ */
#define IDLE_SWAY_HZ 0.15
#define IDLE_BREATH 0.002   /* of the standing pelvis height: the idle's breathing, at IDLE_BREATH_HZ */
#define IDLE_BREATH_HZ 0.25
#define CAUGHT_UP 0.002     /* m: a ramp this close behind the input's ideal walks on as the paper does */
#define CATCH_UP_MAX 0.3    /* of the speed asked for: the most a ramp walks faster to catch up */
#define CATCH_UP_EASE 0.5   /* of max_acceleration: how gently the catching up eases off */
#define CATCH_UP_ASIDE_S 0.5 /* s: a ramp aside of the input's ideal steers onto it at this distance's rate (within CATCH_UP_MAX) */

static const double PI = 3.141592653589793;

/* --- the model's standing geometry ------------------------------------------------------------ */

static double mean_step(const gw_model *K) { return 0.5 * (K->events[0][3] - K->events[0][0] + K->events[1][3] - K->events[1][0]); }

/* Leg's foot at clip time t, relative to its anchor. */
static foot clip_foot_at(const gw_model *K, int leg, double t) {
    foot f = clip_foot(K, seg_at(K, t), leg);
    vec3 a = v3_at(K->anchor[leg]);
    f.ankle = sub(f.ankle, a);
    f.toe = sub(f.toe, a);
    return f;
}

/* Leg's foot at its mid foot-flat (the clip's own flat foot), relative to its anchor (derive_model's). */
static foot flat_foot(const gw_model *K, int leg) { return K->flat_feet[leg]; }

/* The clip times of the first and last frames of step k in which its support foot has both
 * ankle and toe planted (the clip holds them still there); foot_flat's ends where there are none. */
static void flat_frames(const gw_model *K, int k, double *from, double *to) {
    long long lo = (long long)ceil(K->events[k][0] * K->clip_fps - 1e-9), hi = (long long)floor(K->events[k][3] * K->clip_fps + 1e-9);
    *from = K->foot_flat[k][0];
    *to = K->foot_flat[k][1];
    int found = 0;
    for (long long f = imax(lo, 0); f <= imin(hi, K->num_frames - 1); f++) {
        if (K->contacts[4 * f + 2 * k] && K->contacts[4 * f + 2 * k + 1]) {
            if (!found) *from = (double)f / K->clip_fps;
            *to = (double)f / K->clip_fps;
            found = 1;
        }
    }
}

static double ground_heading(vec3 d) { return atan2(d.x, d.z); }
static int side_of(const gw_model *K, int leg) { return leg == K->left_leg ? 1 : -1; }

static vec3 toe_of(const gw_model *K, int leg, vec3 ankle, quat rot) { return add(ankle, qrot(rot, v3_at(K->toe_offset[leg]))); }

/* A planted foot's heading (the step frame it stands in) from where its ankle and toe are. */
static double foot_heading(const gw_model *K, int leg, vec3 ankle, quat rot) {
    return wrap_angle(ground_heading(sub(toe_of(K, leg, ankle, rot), ankle)) - K->flat_headings[leg]);
}

/* The anchor frame (origin on the ground, heading) in which leg's clip foot at clip time t
 * stands where a planted foot (ankle, rot) does: ankle on ankle, toe along toe. */
static void foot_frame(const gw_model *K, int leg, vec3 ankle, quat rot, double t, ground *origin, double *heading) {
    foot sample = clip_foot_at(K, leg, t);
    *heading = wrap_angle(ground_heading(sub(toe_of(K, leg, ankle, rot), ankle)) - ground_heading(sub(sample.toe, sample.ankle)));
    vec3 off = rotate_y(*heading, sample.ankle);
    origin->x = ankle.x - off.x;
    origin->z = ankle.z - off.z;
}

/* The ground's height under a point (0 without a terrain). */
static double ground_at(const gw_model *K, vec3 at) { return K->terrain.heights ? terrain_height(&K->terrain, at.x, at.z) : 0.0; }

/* The elevation of leg's ankle-to-toe line when the foot f stands flat on the ground: the clip's
 * flat foot tilted as ground_under stands a foot (the sole's slope fitted heel to tip, and its
 * roll), turned so its toe points where f's does (a rolled foot's toe line turns with the roll, so
 * the heading is corrected until the two agree, first read from f's line with the tilt taken out).
 * A foot planted flat there is flat already: measured by the ground's slope between ankle and toe
 * instead, the feet of a stop on the hill rolled 0.8 degrees about their toes as they settled, the
 * ankles creeping up to 0.26 mm a frame for 0.5-0.8 s. The heading read from the tilted line and
 * corrected three times fell short of agreeing where the toe line is steep (CesiumMan's, 56-63
 * degrees down: 18 degrees off at first, 0.8 degrees of elevation at the end), and its feet
 * rolled that much about their toes. */
static double ground_flat_elevation(const gw_model *K, int leg, foot f) {
    foot flat = flat_foot(K, leg);
    vec3 toe_line = sub(flat.toe, flat.ankle), line_now = sub(f.toe, f.ankle);
    if (!K->terrain.heights) return elevation(toe_line);
    double heading = foot_heading(K, leg, f.ankle, f.rot);
    heading += wrap_angle(ground_heading(qrot(qinv(ground_standing(K, f.ankle, heading, leg).rot), line_now)) - ground_heading(line_now));
    double standing = 0.0;
    for (int n = 0; n < FLAT_HEADING_ROUNDS; n++) {
        foot_ground under = ground_standing(K, f.ankle, heading, leg);
        vec3 line = qrot(under.rot, rotate_y(heading, toe_line));
        standing = elevation(line);
        double off = wrap_angle(ground_heading(line_now) - ground_heading(line));
        heading += off;
        if (fabs(off) < 1e-12) break;
    }
    return standing;
}

/* A foot on the ground rolled flat on it (ground_flat_elevation), about its toe where its heel is
 * up, else about its ankle; set_down: and set down on the ground where that joint stands flat (the
 * trailing foot of a start that stopped before it lifted: its heel was rising, and its toe may be
 * a few mm up too). */
static foot flattened(const gw_model *K, int leg, foot f, int set_down) {
    foot flat = flat_foot(K, leg);
    double under_ankle = ground_at(K, f.ankle), under_toe = ground_at(K, f.toe);
    int toe_pivot = f.ankle.y - under_ankle - flat.ankle.y > f.toe.y - under_toe - flat.toe.y;
    /* Square to the toe-to-ankle arm, the pitch adds to the arm's elevation exactly. */
    vec3 square = unit(cross(v3(0.0, 1.0, 0.0), sub(f.toe, f.ankle)));
    foot r = flex_foot(f, square, elevation(sub(f.toe, f.ankle)) - ground_flat_elevation(K, leg, f), toe_pivot);
    if (set_down) {
        double down = toe_pivot ? r.toe.y - under_toe - flat.toe.y : r.ankle.y - under_ankle - flat.ankle.y;
        r.ankle.y -= down;
        r.toe.y -= down;
    }
    return r;
}

/* Whether leg is the trailing foot before lift-off at clip time t_clip (flattened's set_down). */
static int trailing_before_lift_off(const gw_model *K, const gw_state *S, long long i, int leg, double t_clip) {
    int k = (int)S->step[i];
    return leg != k && t_clip < K->events[k][1];
}

/* A foot on the ground b of the way from the walking foot w to the standing foot s: turned about
 * the joint it stands on (the one nearer its standing place), and twisted about its own axis, so
 * at b = 1 it is s exactly and the joint in contact moves only by what separates the two. */
static foot blend_foot(const gw_model *K, int leg, foot w, foot s, double b) {
    w.toe = toe_of(K, leg, w.ankle, w.rot);
    s.toe = toe_of(K, leg, s.ankle, s.rot);
    int toe_pivot = norm(sub(w.toe, s.toe)) < norm(sub(w.ankle, s.ankle));
    vec3 pw = toe_pivot ? w.toe : w.ankle, ps = toe_pivot ? s.toe : s.ankle;
    vec3 u = sub(toe_pivot ? w.ankle : w.toe, pw), v = sub(toe_pivot ? s.ankle : s.toe, ps);
    quat full = qbetween(u, v);
    double sin_half = sqrt(full.x * full.x + full.y * full.y + full.z * full.z);
    double angle = 2.0 * atan2(sin_half, full.w);
    quat part = sin_half > 1e-12 ? qaxis(v3(full.x / sin_half, full.y / sin_half, full.z / sin_half), b * angle) : q4(0.0, 0.0, 0.0, 1.0);
    quat twist = qmul(s.rot, qinv(qmul(full, w.rot)));
    vec3 axis = unit(v);
    double twist_angle = 2.0 * atan2(twist.x * axis.x + twist.y * axis.y + twist.z * axis.z, twist.w);
    vec3 pivot = add(pw, scale(sub(ps, pw), b));
    vec3 other = add(pivot, qrot(part, u));
    foot r;
    r.rot = qnormalize(qmul(qaxis(unit(qrot(part, u)), b * twist_angle), qmul(part, w.rot)));
    r.ankle = toe_pivot ? other : pivot;
    r.toe = toe_pivot ? pivot : other;
    return r;
}

static foot stored_foot(const gw_state *S, long long i, int leg) {
    const double *f = S->stand_feet + (2 * i + leg) * STAND_FOOT;
    foot r;
    r.ankle = v3_at(f);
    r.rot = q4_at(f + 3);
    r.toe = v3(0.0, 0.0, 0.0);
    return r;
}

static void store_foot(gw_state *S, long long i, int leg, foot f) {
    double *d = S->stand_feet + (2 * i + leg) * STAND_FOOT;
    v3_put(d, f.ankle);
    q4_put(d + 3, f.rot);
}

/* A standing foot's toes, their local rotation (in the ankle's frame): where the walk had them
 * when it comes to stand (a foot planted flat keeps its toes as they came down, so the settling
 * moves nothing of it); standing from the start, the clip's at the foot's mid foot-flat, as a
 * closing foot's come down (pose.c) and a start's support foot holds them. The standing pose's
 * (the clip's double-support mean) stood the tips 4-10 mm above where the walk's rest, and a
 * start turned them down as the standing weight fell. */
static quat stored_toes(const gw_state *S, long long i, int leg) { return q4_at(S->stand_feet + (2 * i + leg) * STAND_FOOT + STAND_TOES); }

static void store_toes(gw_state *S, long long i, int leg, quat toes) { q4_put(S->stand_feet + (2 * i + leg) * STAND_FOOT + STAND_TOES, toes); }

static int feet_stored(const gw_state *S, long long i) { return S->blend[4 * i + 3] < 0.0; }

/* The standing pelvis over two planted feet: over the middle of the feet (each foot's middle
 * between ankle and toe), at the standing height, facing between their headings; shift (x, z)
 * moves it on the ground, the idle sways it. Returns the stance's heading. */
static double standing_pelvis(const gw_model *K, const gw_state *S, long long i, const foot feet[2], vec3 shift, vec3 *pos, quat *rot) {
    double h[2];
    vec3 centre = v3(0.0, 0.0, 0.0);
    for (int leg = 0; leg < 2; leg++) {
        h[leg] = foot_heading(K, leg, feet[leg].ankle, feet[leg].rot);
        centre = add(centre, scale(add(feet[leg].ankle, toe_of(K, leg, feet[leg].ankle, feet[leg].rot)), 0.25));
    }
    double heading = h[0] + 0.5 * wrap_angle(h[1] - h[0]);
    vec3 p = v3(centre.x + shift.x, K->stand_height, centre.z + shift.z);
    quat pelvis_rot = qmul(qabout_y(heading), q4_at(K->stand_root_rot));
    if (K->terrain.heights) {
        /* On a slope the downhill foot stands lower than the ground under the pelvis: the pelvis
         * comes down by as much as that leg, hip to ankle, would be longer than it stands on flat
         * ground (its length there, stand_reach, stand_height gives the longer leg for the feet
         * as initial_standing puts them), beyond what the same stance asks for on flat ground (a
         * closing foot may land a little apart), so a flat ground mesh stands as flat ground does.
         * Held at stand_height over the ground under the stance, on the hill's 12 degree flank
         * the downhill leg of CesiumMan (its clip's knee all but straight) and of RobotExpressive
         * reached the most the IK gives it as the pose settled into standing, and that foot
         * slipped 0.10 and 0.52 mm. */
        double ground_p = ground_at(K, p);
        p.y += ground_p;
        double drop[2] = {0.0, 0.0};
        for (int leg = 0; leg < 2; leg++) {
            vec3 hip = add(p, qrot(pelvis_rot, v3_at(K->stand_hips[leg]))), ankle = feet[leg].ankle;
            double reach2 = K->stand_reach[leg] * K->stand_reach[leg], across2 = (hip.x - ankle.x) * (hip.x - ankle.x) + (hip.z - ankle.z) * (hip.z - ankle.z);
            double allowed = sqrt(pymax(reach2 - across2, 0.0));
            drop[0] = pymax(drop[0], hip.y - ankle.y - allowed);
            drop[1] = pymax(drop[1], hip.y - (ankle.y - ground_at(K, ankle) + ground_p) - allowed);
        }
        p.y -= pymax(drop[0] - drop[1], 0.0);
    }
    if (K->idle > 0.0) {
        double t = S->stand_time[i], fade = smoothstep(t / 1.0);
        vec3 sway = rotate_y(heading, v3(IDLE_SWAY * K->stand_height * sin(2.0 * PI * IDLE_SWAY_HZ * t), 0.0, 0.0));
        p = add(p, scale(sway, fade * K->idle));
        p.y += fade * K->idle * IDLE_BREATH * K->stand_height * sin(2.0 * PI * IDLE_BREATH_HZ * t);
    }
    *pos = p;
    *rot = pelvis_rot;
    return heading;
}

static vec3 stance_centre(const gw_model *K, const foot feet[2]) {
    vec3 c = v3(0.0, 0.0, 0.0);
    for (int leg = 0; leg < 2; leg++) c = add(c, scale(add(feet[leg].ankle, toe_of(K, leg, feet[leg].ankle, feet[leg].rot)), 0.25));
    return c;
}

static double stance_heading(const gw_model *K, const gw_state *S, long long i) {
    double h[2];
    for (int leg = 0; leg < 2; leg++) {
        foot f = stored_foot(S, i, leg);
        h[leg] = foot_heading(K, leg, f.ankle, f.rot);
    }
    return h[0] + 0.5 * wrap_angle(h[1] - h[0]);
}

/* --- small curves ------------------------------------------------------------------------------ */

/* The standing weight one frame on: C1 toward target, arriving with zero rate when the time left runs out. */
static void blend_step(gw_state *S, long long i, double dt, double target) {
    double *bl = S->blend + 4 * i;
    if (bl[2] <= dt) {
        bl[0] = target;
        bl[1] = 0.0;
        bl[2] = 0.0;
        return;
    }
    double t[2] = {0.0, bl[2]}, x[2] = {bl[0], target}, dx[2] = {bl[1], 0.0};
    hermite_vs vs = hermite_at(t, x, dx, 2, dt);
    bl[0] = clamp(vs.value, 0.0, 1.0);
    bl[1] = vs.slope;
    bl[2] -= dt;
}

/* The ideal position's own curve (a start's or a stop's), per coordinate a Hermite curve from p0
 * at velocity v0 to p1 at v1 over duration; ideal_path holds p0, v0, p1, v1, duration, elapsed. */
static void set_ideal_path(gw_state *S, long long i, ground p0, ground v0, ground p1, ground v1, double duration) {
    double *q = S->ideal_path + 10 * i;
    q[0] = p0.x, q[1] = p0.z, q[2] = v0.x, q[3] = v0.z, q[4] = p1.x, q[5] = p1.z, q[6] = v1.x, q[7] = v1.z;
    q[8] = pymax(duration, 1e-3);
    q[9] = 0.0;
}

/* The ideal position elapsed seconds along its curve, and its speed there. */
static ground ideal_at(const gw_state *S, long long i, double elapsed, double *speed) {
    const double *q = S->ideal_path + 10 * i;
    double t[2] = {0.0, q[8]}, s = pymin(elapsed, q[8]);
    double x[2] = {q[0], q[4]}, dx[2] = {q[2], q[6]}, z[2] = {q[1], q[5]}, dz[2] = {q[3], q[7]};
    hermite_vs a = hermite_at(t, x, dx, 2, s), b = hermite_at(t, z, dz, 2, s);
    ground r = {a.value, b.value};
    *speed = elapsed < q[8] ? hypot(a.slope, b.slope) : hypot(q[6], q[7]);
    return r;
}

/* Move the ideal dt along its curve. */
static void follow_ideal_path(gw_state *S, long long i, double dt) {
    S->ideal_path[10 * i + 9] += dt;
    double speed;
    ground at = ideal_at(S, i, S->ideal_path[10 * i + 9], &speed);
    S->ideal[2 * i] = at.x;
    S->ideal[2 * i + 1] = at.z;
    S->follow[i] = speed;
}

/* Knots of one curve from (t0, x0, dx0) to (t1, x1, 0), packed. */
static void rest_curve(candidates *cand, curve_knots *out, double t0, double x0, double dx0, double t1, double x1) {
    put_knot(cand, 0, t0, x0, dx0, 1);
    put_knot(cand, 1, t1, x1, 0.0, 1);
    pack_knots(cand, 2, out);
}

/* The clip pelvis's forward speed per clip second at clip time t. */
static double clip_root_rate(const gw_model *K, double t) {
    return channel_rate(&K->clip, seg_at(K, t), 4 * K->joints + CH_ROOT + 2);
}

/* --- stopping ---------------------------------------------------------------------------------- */

/* Where the middle of the two feet stands, flat, ahead of support foot k's anchor, closing beside it. */
static double stance_centre_z(const gw_model *K, int k) {
    foot flat_k = flat_foot(K, k), flat_s = flat_foot(K, 1 - k);
    return 0.25 * (flat_k.ankle.z + flat_k.toe.z + flat_s.ankle.z + flat_s.toe.z);
}

/* The stop's ideal: from where it is, at speed, to the stop point, at rest (a uniform deceleration). */
static void start_stop_ideal(gw_state *S, long long i, double speed) {
    ground here = {S->ideal[2 * i], S->ideal[2 * i + 1]};
    ground to = {S->stop_point[2 * i], S->stop_point[2 * i + 1]};
    double d = hypot(to.x - here.x, to.z - here.z);
    double h = d > 1e-6 ? atan2(to.x - here.x, to.z - here.z) : S->velocity_heading[i];
    ground v0 = {speed * sin(h), speed * cos(h)}, zero = {0.0, 0.0};
    set_ideal_path(S, i, here, v0, to, zero, 2.0 * d / pymax(speed, 0.1));
    S->follow[i] = speed;
}

/* Step k's time warp from now (clip time t_c at w_c, rate now) to T_OC remaining seconds on,
 * arriving at end_rate, lift-off where the clip time left puts it; kept monotone (the current
 * rate and each end within 3x their segment's secant, as retime() does). */
static void timed_tau(const gw_model *K, int k, double w_c, double t_c, double rate, double remaining, double end_rate, candidates *cand,
                      curve_knots *tau) {
    const double(*ev)[4] = K->events;
    rate = pymax(rate, 1e-3);
    int before_ot = t_c < ev[k][1] - 1e-9;
    double w_oc = w_c + pymax(remaining, 2 * MIN_GAP);
    double w_ot = before_ot ? w_c + (w_oc - w_c) * (ev[k][1] - t_c) / (ev[k][3] - t_c) : w_c;
    double ot_slope = 0.0, last_secant;
    if (before_ot) {
        w_ot = clamp(w_ot, w_c + MIN_GAP, w_c + 3.0 * (ev[k][1] - t_c) / rate);
        w_oc = pymax(w_oc, w_ot + MIN_GAP);
        double sec_1 = (ev[k][1] - t_c) / (w_ot - w_c);
        last_secant = (ev[k][3] - ev[k][1]) / (w_oc - w_ot);
        ot_slope = pymin(pymax(harmonic(sec_1, last_secant), 0.0), 3.0 * pymin(sec_1, last_secant));
    } else {
        w_oc = pymin(w_oc, w_c + 3.0 * (ev[k][3] - t_c) / rate);
        last_secant = (ev[k][3] - t_c) / (w_oc - w_c);
    }
    put_knot(cand, 0, w_c, t_c, rate, 1);
    put_knot(cand, 1, w_ot, ev[k][1], ot_slope, before_ot);
    put_knot(cand, 2, w_oc, ev[k][3], clamp(end_rate, 0.0, 3.0 * last_secant), 1);
    pack_knots(cand, 3, tau);
}

/* The pelvis's forward place and speed now in step k's space (its clip pelvis plus ROOT_Z). */
static void pelvis_now(const gw_model *K, int k, const double *value, const double *slope, double *z, double *speed) {
    segment g = seg_at(K, value[TAU]);
    long long c = 4 * K->joints + CH_ROOT + 2;
    *z = ch(K, g, c) - K->anchor[k][2] + value[ROOT_Z];
    *speed = pymax(channel_rate(&K->clip, g, c) * slope[TAU] + slope[ROOT_Z], 0.0);
}

/* The swing foot's forward offset shaped by the clip swing's own progress p: from (w0, x0, dx0)
 * to (w1, x1, 0), so that the foot (the clip's swing ankle plus the offset) covers its way in
 * proportion to min(1, p / reach_at) of the clip's from clip time tau(w0) to T_OC. A step much
 * shorter than the clip's needs a large offset; spread evenly in world time it would keep pulling
 * the foot back after the clip's foot has all but landed. reach_at below 1 ends the forward
 * travel early, and the foot comes down onto its place from above. aside: the curve is the swing
 * ankle's lateral offset, which from the reach on takes the clip swing's own sideways travel out
 * as the forward one does (a take whose swing foot comes in late, tired's by 3 cm, would slide
 * that far sideways onto the floor). Other curves (aside 0, not forward) follow the progress alone. */
static void progress_curve(const gw_model *K, int k, const curve_knots *tau, candidates *cand, curve_knots *out, double w0, double x0,
                           double dx0, double w1, double x1, double reach_at, int forward, int aside) {
    long long ch_z = 4 * K->joints + CH_ANKLE + 3 * (1 - k) + 2;
    double t0 = hermite_at(tau->t, tau->x, tau->dx, KNOTS, w0).value;
    double z0 = ch(K, seg_at(K, t0), ch_z), span = ch(K, seg_at(K, K->events[k][3]), ch_z) - z0;
    if (!(w1 - w0 > 5 * MIN_GAP) || fabs(span) < 1e-6) {
        rest_curve(cand, out, w0, x0, dx0, w1, x1);
        return;
    }
    /* Forward, the offset takes the clip's own travel back out of the foot's way; sideways the
     * clip's swing hardly moves, and the offset alone follows the progress. */
    double travel = forward ? span + x1 - x0 : x1 - x0;
    double own = forward ? span : 0.0;
    /* Knots where the clip's swing has covered fixed shares of its way (found by bisection: its
     * progress grows with world time), the second where the foot's own way ends; past it, two
     * where the offset still takes the clip's remaining travel back out exactly (so a foot
     * coming down onto its place does not run a few mm past it and back). */
    const double shares[4] = {0.5, 1.0, (2.0 + 1.0 / reach_at) / 3.0, (1.0 + 2.0 / reach_at) / 3.0};
    put_knot(cand, 0, w0, x0, dx0, 1);
    double lo = w0;
    for (int n = 0; n < 4; n++) {
        double goal = shares[n] * reach_at, a = lo, b = w1;
        for (int it = 0; it < 40; it++) {
            double mid = 0.5 * (a + b);
            double t = hermite_at(tau->t, tau->x, tau->dx, KNOTS, mid).value;
            if ((ch(K, seg_at(K, t), ch_z) - z0) / span < goal)
                a = mid;
            else
                b = mid;
        }
        double w = 0.5 * (a + b);
        hermite_vs t = hermite_at(tau->t, tau->x, tau->dx, KNOTS, w);
        segment g = seg_at(K, t.value);
        double progress = (ch(K, g, ch_z) - z0) / span, rate = channel_rate(&K->clip, g, ch_z) * t.slope / span;
        int reached = n >= 1, past = n >= 2;
        double share = reached ? 1.0 : progress / reach_at, share_rate = reached ? 0.0 : rate / reach_at;
        double x = past ? x1 + own * (1.0 - progress) : x0 + travel * share - own * progress, dx = travel * share_rate - own * rate;
        if (aside && reached) {
            long long ch_x = ch_z - 2;
            x = x1 + ch(K, seg_at(K, K->events[k][3]), ch_x) - ch(K, g, ch_x);
            dx = -channel_rate(&K->clip, g, ch_x) * t.slope;
        }
        put_knot(cand, n + 1, w, x, dx, w > lo + MIN_GAP && w < w1 - MIN_GAP && (!past || reach_at < 1.0));
        lo = w;
    }
    put_knot(cand, 5, w1, x1, 0.0, 1);
    pack_knots(cand, 6, out);
}

/* A closing step's or a start's ROOT_Z (axis 2), or a closing step's ROOT_Y (axis 1), from
 * (w0, x0, dx0), after the lead knots already in cand: the pelvis eases on one cubic from where it
 * is at its speed (p0, v0) to p1 at w1 at speed v1 (0: at rest), the offset taking the clip
 * pelvis's own travel along that axis out of it. The offset alone eased, the pelvis followed the
 * clip's through the step: forward, a take whose pelvis stalls and surges within a step
 * (CesiumMan's, 0.45 to 1.22 m/s) ran 1.6 cm past where it came to rest and back;
 * up, the clip's bob showed through the settling, up to 6.9 cm above the standing height
 * (bandai2 active's) before coming down onto it. */
static void eased_root(const gw_model *K, int k, int axis, const curve_knots *tau, candidates *cand, curve_knots *out, double w0, double x0,
                       double dx0, double p0, double v0, double w1, double p1, double v1, int lead) {
    long long c = 4 * K->joints + CH_ROOT + axis;
    double span = w1 - w0;
    if (!(span > KNOTS * MIN_GAP)) {
        put_knot(cand, lead, w0, x0, dx0, 1);
        put_knot(cand, lead + 1, w1, p1 - K->root_end[k][axis], 0.0, 1);
        pack_knots(cand, lead + 2, out);
        return;
    }
    double most = 3.0 * (p1 - p0) / span;
    double t[2] = {w0, w1}, p[2] = {p0, p1}, dp[2] = {clamp(v0, pymin(most, 0.0), pymax(most, 0.0)), v1};
    /* The offset the eased pelvis asks for, at EASE_SAMPLES even times: knots go, one at a time,
     * where the curve through the knots so far is furthest from it (even times between them
     * missed the clip pelvis's stalls and surges: CesiumMan's closing pelvis slowed to 0.18 m/s
     * and surged to 0.52 m/s again). */
    double sw[EASE_SAMPLES + 1], sx[EASE_SAMPLES + 1], sdx[EASE_SAMPLES + 1];
    for (int n = 0; n <= EASE_SAMPLES; n++) {
        double w = w0 + span * n / EASE_SAMPLES;
        hermite_vs eased = hermite_at(t, p, dp, 2, w), clip_t = hermite_at(tau->t, tau->x, tau->dx, KNOTS, w);
        segment g = seg_at(K, clip_t.value);
        sw[n] = w;
        sx[n] = eased.value - (ch(K, g, c) - K->anchor[k][axis]);
        sdx[n] = eased.slope - channel_rate(&K->clip, g, c) * clip_t.slope;
    }
    sx[0] = x0, sdx[0] = dx0;
    int chosen[KNOTS] = {0, EASE_SAMPLES}, count = 2;
    while (count < KNOTS - lead) {
        double kt[KNOTS], kx[KNOTS], kdx[KNOTS], worst = -1.0;
        for (int a = 0; a < count; a++) kt[a] = sw[chosen[a]], kx[a] = sx[chosen[a]], kdx[a] = sdx[chosen[a]];
        int pick = -1;
        for (int n = 1; n < EASE_SAMPLES; n++) {
            int taken = 0;
            for (int a = 0; a < count; a++) taken |= chosen[a] == n;
            if (taken) continue;
            double off = fabs(hermite_at(kt, kx, kdx, count, sw[n]).value - sx[n]);
            if (off > worst) worst = off, pick = n;
        }
        if (pick < 0) break;
        int a = count++;
        while (a > 0 && chosen[a - 1] > pick) chosen[a] = chosen[a - 1], a--;
        chosen[a] = pick;
    }
    for (int a = 0; a < KNOTS - lead; a++) {
        int n = a < count ? chosen[a] : EASE_SAMPLES;
        put_knot(cand, lead + a, sw[n], sx[n], sdx[n], a < count);
    }
    pack_knots(cand, KNOTS, out);
}

/* How long a pelvis at speed takes to come to rest the way on: slowing uniformly where braking
 * from that speed at max_deceleration takes at least the way, else as quickly as the profile
 * lets it (speeding up at max_acceleration, then braking at max_deceleration). Slowed uniformly
 * from any speed, a pelvis all but still after a reversal at 0.7 m/s (0.24 m/s, 0.25 m to go)
 * took 2.1 s over its closing step. */
static double rest_time(const gw_model *K, double way, double speed) {
    double up = K->max_acceleration, down = K->max_deceleration;
    if (speed * speed >= 2.0 * down * way) return 2.0 * way / pymax(speed, 1e-6);
    double peak = sqrt((2.0 * way * up * down + speed * speed * down) / (up + down));
    return (peak - speed) / up + peak / down;
}

/* The closing step from now: the swing foot comes down beside the support foot at the stance
 * width (landing_z ahead of it), flat, at the end of the time warp, which slows to rest there
 * (T_OC with slope 0); the pelvis comes to rest over the middle of the feet at the standing
 * height, without swivel. mid_step: planned from within a step (an online stop), keeping the
 * current timing up to lift-off; else at a step's start, at the slowest steady gait's. */
static void plan_closing(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double landing_z, int mid_step) {
    int k = (int)S->step[i], s = 1 - k;
    const double(*ev)[4] = K->events;
    double w_c = S->time[i];
    double *value = work->value, *slope = work->slope;
    double t_c = value[TAU], rate = slope[TAU];
    double lo = K->speed_lo;
    /* The time warp: the pelvis comes to rest over the middle of the feet (rest_time), the
     * clip's time with it, no quicker than the slowest steady swing. */
    foot flat_s = flat_foot(K, s);
    double centre_z = stance_centre_z(K, k) + 0.5 * landing_z;
    double pelvis_z, pelvis_speed;
    pelvis_now(K, k, value, slope, &pelvis_z, &pelvis_speed);
    pace slowest_gaits = pace_at(K, lo);
    steady_gait slowest = slowest_gaits.step[k];
    double shortest = (ev[k][3] - t_c) / (ev[k][3] - ev[k][0]) * slowest.duration;
    double remaining = pymax(rest_time(K, pymax(centre_z - pelvis_z, 0.0), pelvis_speed), shortest);
    (void)mid_step;
    timed_tau(K, k, w_c, t_c, rate, remaining, 0.0, &work->cand, &work->tau);
    double w_oc = work->tau.t[last_valid_knot(work->tau.t)];

    /* Where the swing ankle lands: beside the support foot at the stance width, at its flat height. */
    double heading = S->heading[i];
    double alpha = clamp(wrap_angle(S->velocity_heading[i] - heading), -CLOSE_TURN, CLOSE_TURN);
    double side = side_of(K, s) * K->stance_width;
    long long b = 4 * K->joints + CH_ANKLE + 3 * s;
    segment g_oc = seg_at(K, ev[k][3]);
    vec3 landed = sub(v3(ch(K, g_oc, b), ch(K, g_oc, b + 1), ch(K, g_oc, b + 2)), v3_at(K->anchor[k])); /* clip swing ankle at T_OC */
    step_end end;
    set_turn(&end, alpha);
    end.lateral = 0.5 * side - K->root_end[k][0];
    end.landing = landing_z;
    end.swing_x = side - landed.x - end.lateral;
    end.swing_y = flat_s.ankle.y - landed.y;
    end.swing_dz = K->step_length[k] - landed.z;
    end.root_z = centre_z - K->root_end[k][2];
    end.place_at = CLOSE_PLACE;
    ground origin = {S->origin[2 * i], S->origin[2 * i + 1]};
    ground trailing = {S->trailing_origin[2 * i], S->trailing_origin[2 * i + 1]};
    work->trailing_flex = walker_curves(S, i)[FLEX_TRAILING];
    plan_step(K, k, w_c, value, slope, origin, heading, trailing, S->trailing_heading[i], heading_yaw(S, i, 1), &work->trailing_flex, &end, &slowest_gaits, &work->tau,
              warp_end(K, k, work->tau.t, work->tau.x, work->tau.dx), work->plan, &work->cand);
    /* Everything comes to rest at T_OC: the pelvis at the standing height without swivel, both feet flat. */
    curve_knots *plan = work->plan;
    const int placed[3] = {SWING_Z, SWING_X, TURN_D};
    for (int n = 0; n < 3; n++) {
        curve_knots *c = &plan[placed[n]];
        progress_curve(K, k, &work->tau, &work->cand, c, c->t[0], c->x[0], c->dx[0], w_oc, c->x[last_valid_knot(c->t)], end.place_at, n == 0, placed[n] == SWING_X);
    }
    eased_root(K, k, 2, &work->tau, &work->cand, &plan[ROOT_Z], plan[ROOT_Z].t[0], plan[ROOT_Z].x[0], plan[ROOT_Z].dx[0], pelvis_z, pelvis_speed, w_oc,
               centre_z, 0.0, 0);
    segment g_now = seg_at(K, t_c);
    long long c_y = 4 * K->joints + CH_ROOT + 1;
    double height = ch(K, g_now, c_y) - K->anchor[k][1] + value[ROOT_Y], rising = channel_rate(&K->clip, g_now, c_y) * rate + slope[ROOT_Y];
    eased_root(K, k, 1, &work->tau, &work->cand, &plan[ROOT_Y], w_c, value[ROOT_Y], slope[ROOT_Y], height, rising, w_oc, K->stand_height, 0.0, 0);
    rest_curve(&work->cand, &plan[ROOT_RY], w_c, value[ROOT_RY], slope[ROOT_RY], w_oc, 0.0);
    rest_curve(&work->cand, &plan[FLEX_SWING], plan[FLEX_SWING].t[0], plan[FLEX_SWING].x[0], plan[FLEX_SWING].dx[0], w_oc, K->closing_flex[k]);
    /* The ankle comes down the rest of its way to where it stands as the foot turns flat about its
     * heel (pose.c's heel_rise, of the landing's pitch less the flexion): all of it, unless the heel
     * is further than the foot is long. */
    double landing_pitch = -K->closing_pitch[k][1];
    rest_curve(&work->cand, &plan[SWING_Y], plan[SWING_Y].t[0], plan[SWING_Y].x[0], plan[SWING_Y].dx[0], w_oc,
               end.swing_y + heel_rise(K, k, landing_pitch) - heel_rise(K, k, landing_pitch - K->closing_flex[k]));
    const double *tt = work->tau.t, *tx = work->tau.x, *tdx = work->tau.dx;
    int before_flat = t_c < K->foot_flat[k][0], before_heel_off = t_c < K->foot_flat[k][1];
    put_knot(&work->cand, 0, w_c, value[FLEX_SUPPORT], slope[FLEX_SUPPORT], 1);
    put_knot(&work->cand, 1, before_flat ? hermite_invert(tt, tx, tdx, KNOTS, K->foot_flat[k][0]) : w_c, 0.0, 0.0, before_flat);
    put_knot(&work->cand, 2, before_heel_off ? hermite_invert(tt, tx, tdx, KNOTS, K->foot_flat[k][1]) : w_c, 0.0, 0.0, before_heel_off);
    put_knot(&work->cand, 3, w_oc, -K->closing_pitch[k][0], 0.0, 1);
    pack_knots(&work->cand, 4, &plan[FLEX_SUPPORT]);
    store_replan(K, S, i, plan);
    S->mode[i] = MODE_CLOSE;
    S->blend[4 * i + 3] = w_oc;
    /* A support foot not yet rising on its toe stays flat: a stop has no push-off. It is held at
     * its mid foot-flat pose, which the next start stands in (begin_start), or where it is. */
    double flat_from, flat_to;
    flat_frames(K, k, &flat_from, &flat_to);
    S->hold[2 * i] = -INFINITY;
    S->hold[2 * i + 1] = t_c < flat_to ? pymax(t_c, K->flat_time[k]) : INFINITY;
    S->plan_speed[i] = lo;
    S->plan_heading[i] = S->velocity_heading[i];
}

/* Where, beside the support foot k (in its frame), a stop's stance centres when the next foot
 * lands without a lateral offset: between that landing and the closing foot beside it. */
static double stance_line(const gw_model *K, int k) { return K->next_anchor[k][0] - K->anchor[k][0] + 0.5 * side_of(K, k) * K->stance_width; }

/* alpha, or the turn nearest it about support foot k whose step still centres the stance on the
 * stop point (local: in that foot's frame) with a lateral offset of at most reach. */
static double toward_stop(const gw_model *K, int k, vec3 local, double alpha, double reach) {
    double r = hypot(local.x, local.z), line = stance_line(K, k);
    if (local.z <= 0.0 || r <= fabs(line) + reach) return alpha;
    double bearing = atan2(local.x, local.z);
    return clamp(alpha, bearing - asin((line + reach) / r), bearing - asin((line - reach) / r));
}

/* A braking step's landing ahead of the support foot, for the last two feet z_feet ahead of it:
 * there, no longer than the steady step (half way when further: two braking steps; mid-step, the
 * steady step), never within CLOSE_REACH steps nor behind the swing foot (at swing_z). */
static double braking_landing(double z_feet, double longest, double length, double swing_z, int mid_step) {
    double landing = z_feet <= longest ? z_feet : pymin(longest, mid_step ? longest : 0.5 * z_feet);
    return pymax(landing, pymax(CLOSE_REACH * length, swing_z + 0.02));
}

/* How far the walker has to go to the stop point (local: in support foot k's frame): along the arc
 * from the stance's line, tangent to the heading, that reaches it. A path curving to its point
 * takes about that way (exactly, on a circle), and straight ahead it is the distance; the point's
 * own z along the heading falls short of it, on a 1.5 m circle 0.8 m for 3.7 m of path, and a stop
 * planned from that braked at once, 2.6 m short. A point not ahead: its z (due now). */
static double way_to_stop(const gw_model *K, int k, vec3 local) {
    if (local.z <= 0.0) return local.z;
    double aside = local.x - stance_line(K, k), chord = hypot(aside, local.z), half_turn = atan2(fabs(aside), local.z);
    return half_turn > 1e-6 ? chord * half_turn / sin(half_turn) : chord;
}

/* The stop's next step, planned from now: the closing step if the stop point is at the support
 * foot (within CLOSE_REACH steps) and the swing foot has not passed it; else a braking step
 * landing where the stop point puts the last support foot, no longer than the steady step (half
 * way when it is further: two braking steps), never behind the swing foot. mid_step: from within
 * a step (an online stop), keeping its timing; else at a step's start, timed as the steady gait
 * whose step is that long. */
static void plan_stop_step(const gw_model *K, gw_state *S, gw_scratch *work, long long i, int mid_step) {
    int k = (int)S->step[i];
    const double(*ev)[4] = K->events;
    double w_c = S->time[i];
    double *value = work->value, *slope = work->slope;
    curves_at(K, S, i, w_c, value, slope);
    value[TAU] = pymin(value[TAU], ev[k][3] - 1e-6);
    double t_c = value[TAU];
    ground origin = {S->origin[2 * i], S->origin[2 * i + 1]};
    double heading = S->heading[i];
    ground to = {S->stop_point[2 * i], S->stop_point[2 * i + 1]};
    vec3 local = rotate_y(-heading, v3(to.x - origin.x, 0.0, to.z - origin.z));
    double centre_z = stance_centre_z(K, k);
    double z_feet = local.z - centre_z; /* where the last two feet stand, ahead of the support foot */
    double length = K->step_length[k];
    if (t_c < ev[k][2] && z_feet <= CLOSE_REACH * length) {
        plan_closing(K, S, work, i, clamp(2.0 * z_feet, 0.0, CLOSE_STAGGER), mid_step);
        return;
    }
    double longest = steady(K, S->plan_speed[i], k).length;
    double swing_z = -length;
    if (t_c >= ev[k][1]) {
        foot f = clip_foot(K, seg_at(K, t_c), 1 - k);
        swing_z = f.ankle.z - K->anchor[k][2] + value[SWING_Z];
    }
    /* The step turns as the walk was turning, or further toward the point where its landing could
     * not reach it aside: a path that curves to its point curves on past the heading the stop began
     * with (a weave's last 1.6 m by 64 degrees: braking straight on stopped 0.37 m off it). */
    double alpha = clamp(wrap_angle(S->velocity_heading[i] - heading), -K->max_turn, K->max_turn);
    double landing = braking_landing(rotate_y(-alpha, local).z - centre_z, longest, length, swing_z, mid_step);
    alpha = clamp(toward_stop(K, k, local, alpha, MAX_LATERAL * landing), -K->max_turn, K->max_turn);
    vec3 turned = rotate_y(-alpha, local);
    landing = braking_landing(turned.z - centre_z, longest, length, swing_z, mid_step);

    /* Timing: the pelvis slows uniformly to rest at the stop point; this step ends at its bias
     * between the feet, at the speed that leaves (mid-step: the timing it has). */
    double pelvis_z, pelvis_speed;
    pelvis_now(K, k, value, slope, &pelvis_z, &pelvis_speed);
    /* At a step's start, from the walking speed, not the clip's pelvis there: a bouncy take's
     * surges to 1.5x its mean (braking from that timed a quicker, faster step), and
     * RobotExpressive's lags at 0.33x (its two braking steps took 4 and 11 s, 74 cm short). */
    if (!mid_step) pelvis_speed = S->mode[i] == MODE_RAMP ? S->follow[i] : S->plan_speed[i];
    double to_go = pymax(turned.z - pelvis_z, 1e-3), in_step = pymax(K->beta_p[k] * landing - pelvis_z, 1e-3);
    double braking = pelvis_speed * pelvis_speed / (2.0 * to_go);
    double leaving = sqrt(pymax(pelvis_speed * pelvis_speed - 2.0 * braking * pymin(in_step, to_go), 0.09 * pelvis_speed * pelvis_speed));
    double speed = clamp(0.5 * (pelvis_speed + leaving), K->speed_lo, K->speed_hi);
    work->tau = walker_curves(S, i)[TAU];
    if (!mid_step)
        timed_tau(K, k, w_c, t_c, slope[TAU], 2.0 * in_step / pymax(pelvis_speed + leaving, 0.1), leaving / pymax(clip_root_rate(K, ev[k][3]), 1e-3),
                  &work->cand, &work->tau);
    step_end end;
    set_turn(&end, alpha);
    end.landing = landing;
    end.root_z = K->beta_p[k] * landing - K->root_end[k][2];
    /* Aim the landing so the closing foot, beside it, centres the stance on the stop point. */
    double lateral = turned.x - stance_line(K, k);
    end.lateral = clamp(lateral, -MAX_LATERAL * landing, MAX_LATERAL * landing);
    end.swing_x = end.swing_y = end.swing_dz = 0.0;
    end.place_at = 1.0;
    ground trailing = {S->trailing_origin[2 * i], S->trailing_origin[2 * i + 1]};
    work->trailing_flex = walker_curves(S, i)[FLEX_TRAILING];
    pace gaits = pace_at(K, speed);
    plan_step(K, k, w_c, value, slope, origin, heading, trailing, S->trailing_heading[i], heading_yaw(S, i, 1), &work->trailing_flex, &end, &gaits, &work->tau,
              warp_end(K, k, work->tau.t, work->tau.x, work->tau.dx), work->plan, &work->cand);
    curve_knots *z = &work->plan[SWING_Z];
    int last = last_valid_knot(z->t);
    progress_curve(K, k, &work->tau, &work->cand, z, z->t[0], z->x[0], z->dx[0], z->t[last], z->x[last], 1.0, 1, 0);
    store_replan(K, S, i, work->plan);
    S->mode[i] = MODE_BRAKE;
    S->plan_speed[i] = speed;
    S->plan_heading[i] = wrap_angle(heading + alpha);
}

/* A stop is due at this step's start when the stop point is within a steady step, or when
 * waiting another step would leave too little room to brake at PLANNED_BRAKING of max_deceleration
 * (harder, a walker on time for the point at full speed brakes in one step that brings its pelvis
 * next to the point still moving, and the closing step carries it a few cm past), or would leave
 * its last feet within CLOSE_AHEAD steps of it, where the next step closes short of it instead of
 * braking onto it (RobotExpressive's 1.5 m steps: 0.2 m short after a 3 m arc). */
static int stop_due(const gw_model *K, const gw_state *S, gw_scratch *work, long long i, ground to) {
    int k = (int)S->step[i];
    ground origin = {S->origin[2 * i], S->origin[2 * i + 1]};
    double way = way_to_stop(K, k, rotate_y(-S->heading[i], v3(to.x - origin.x, 0.0, to.z - origin.z)));
    double longest = steady(K, S->plan_speed[i], k).length;
    if (way <= longest) return 1;
    curves_at(K, S, i, S->time[i], work->value, work->slope);
    double pelvis = ch(K, seg_at(K, work->value[TAU]), 4 * K->joints + CH_ROOT + 2) - K->anchor[k][2] + work->value[ROOT_Z];
    double v = S->mode[i] == MODE_RAMP ? S->follow[i] : S->plan_speed[i];
    double room = way - longest - pelvis; /* to brake in, once the next step has been walked */
    double beyond = way - longest - stance_centre_z(K, k); /* where a steady step on leaves the last feet short of it */
    return way <= 2.0 * longest && (room < v * v / (2.0 * PLANNED_BRAKING * K->max_deceleration) || beyond < CLOSE_AHEAD * K->step_length[k]);
}

/* At a step's start with the stop point rest (x, z) ahead: if the stop is due, this step is re-planned
 * as its first braking step, the stop's ideal setting off at speed. */
static void stop_if_due(const gw_model *K, gw_state *S, gw_scratch *work, long long i, const double *rest, double speed) {
    ground to = {rest[0], rest[1]};
    if (!stop_due(K, S, work, i, to)) return;
    S->stop_point[2 * i] = to.x;
    S->stop_point[2 * i + 1] = to.z;
    start_stop_ideal(S, i, speed);
    plan_stop_step(K, S, work, i, 0);
}

/* Begin a stop toward to: this frame walks on as planned, then the step is re-planned. */
static int begin_stop(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double dt, ground to, double speed) {
    double h = S->plan_heading[i];
    int switched = advance_one(K, S, work, i, dt, S->plan_speed[i] * sin(h), S->plan_speed[i] * cos(h));
    S->stop_point[2 * i] = to.x;
    S->stop_point[2 * i + 1] = to.z;
    start_stop_ideal(S, i, speed);
    plan_stop_step(K, S, work, i, 1);
    return switched;
}

/* --- standing ---------------------------------------------------------------------------------- */

static void enter_stand(gw_state *S, long long i, double rest_time, double settle) {
    S->mode[i] = MODE_STAND;
    S->blend[4 * i + 2] = settle;
    S->blend[4 * i + 3] = rest_time;
    S->stand_time[i] = 0.0;
    S->pivot[6 * i] = -1.0;
    S->clamped[i] = 0;
}

/* The clip time whose sample of the support foot a start or a closing step, and the settling
 * into standing that follows either, holds at clip time t_clip (plan_closing, begin_start):
 * t_clip itself where none is held. */
static double held_time(const gw_state *S, long long i, double t_clip) {
    int mode = (int)S->mode[i];
    if (mode != MODE_CLOSE && mode != MODE_START && mode != MODE_STAND) return t_clip;
    return clamp(t_clip, S->hold[2 * i], S->hold[2 * i + 1]);
}

/* walk_targets, with the support foot held flat where held_time holds it, its toes too. */
static void held_targets(const gw_model *K, const gw_state *S, gw_scratch *work, long long i, pose_targets *p) {
    walk_targets(K, S, work, i, p);
    int k = (int)S->step[i];
    double held = held_time(S, i, p->t_clip);
    if (held != p->t_clip) {
        foot f = foot_minus(clip_foot(K, seg_at(K, held), k), v3_at(K->anchor[k]));
        /* The held foot bears as it stands: weighed as the clip's foot, rising into heel-off there,
         * CesiumMan's closing step's support leg was let go of (no pelvis drop for it, its target
         * eased short), so its planted foot rose 3.6 mm on the strip's landing (0.2 mm on flat
         * ground) and came down in the frame the standing took over. */
        p->weights[k] = p->exact[k] = foot_bearing(K, k, f);
        yaw heading = heading_yaw(S, i, 0);
        ground origin = {S->origin[2 * i], S->origin[2 * i + 1]};
        p->ankles[k] = add(v3(origin.x, 0.0, origin.z), yaw_rotate(heading, f.ankle));
        p->ankle_rots[k] = qmul(yaw_quat(heading), f.rot);
        /* The toes are the clip's at the held time: solve_targets puts the clip's toes at the
         * pose's time on the base, so the base carries the turn from those to the held ones. At
         * the pose's time, CMU 131's held support toe tip sank 5 mm through the closing step and
         * CesiumMan's moved 7.7 mm, while the ankle and toe joints stood. */
        quat held_toes = qmul(clip_toes(K, seg_at(K, held), k), qinv(clip_toes(K, p->g, k)));
        p->bases[k] = qmul(yaw_quat(heading), qmul(f.base, held_toes));
        if (K->terrain.heights) { /* on the ground the support foot stands on, as walk_targets puts it */
            foot_ground under = ground_under(K, origin, S->heading[i], k);
            p->ankles[k] = on_ground(&under, p->ankles[k]);
            p->ankle_rots[k] = qmul(under.rot, p->ankle_rots[k]);
            p->bases[k] = qmul(under.rot, p->bases[k]);
        }
    }
}

/* walk_contacts, with the support foot's read where held_targets holds it: read at the clip's
 * own time, CesiumMan's held support foot was not planted through its closing step (the clip's
 * heel-off) nor through the settling after it, so what measures planted feet did not see it. */
static void held_contacts(const gw_model *K, const gw_state *S, const gw_scratch *work, long long i, double t_clip, unsigned char *contacts) {
    walk_contacts(K, work, t_clip, contacts);
    double held = held_time(S, i, t_clip);
    if (held != t_clip) {
        unsigned char at_hold[4];
        walk_contacts(K, work, held, at_hold);
        int k = (int)S->step[i];
        contacts[2 * k] = at_hold[2 * k];
        contacts[2 * k + 1] = at_hold[2 * k + 1];
    }
    /* A closing foot down on its place (pose.c's closing_foot_time) stays there until it stands,
     * and in the frame it comes to stand (MODE_STAND at the standing weight 0, the walker's time
     * at rest): read at the clip's time there, every clip's closing foot was let go of for that
     * one frame. */
    int mode = (int)S->mode[i];
    if ((mode == MODE_CLOSE || mode == MODE_STAND) && closing_foot_time(S, i) >= S->blend[4 * i + 3]) {
        int swing = 1 - (int)S->step[i];
        contacts[2 * swing] = contacts[2 * swing + 1] = 1;
    }
}

/* Leg's toes' local rotation as walk targets p put them (solve_targets's: the clip's toes on the
 * foot's base, in the ankle's frame). */
static quat walking_toes(const gw_model *K, const pose_targets *p, int leg) {
    return qnormalize(qmul(qinv(p->ankle_rots[leg]), qmul(p->bases[leg], clip_toes(K, p->g, leg))));
}

/* The walking feet now, rolled flat, and their toes: what standing keeps. */
static void flattened_feet(const gw_model *K, const gw_state *S, gw_scratch *work, long long i, foot feet[2], quat toes[2]) {
    pose_targets p;
    held_targets(K, S, work, i, &p);
    for (int leg = 0; leg < 2; leg++) {
        foot f;
        f.ankle = p.ankles[leg];
        f.rot = p.ankle_rots[leg];
        f.toe = toe_of(K, leg, f.ankle, f.rot);
        feet[leg] = flattened(K, leg, f, trailing_before_lift_off(K, S, i, leg, p.t_clip));
        toes[leg] = walking_toes(K, &p, leg);
    }
}

void initial_standing(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double px, double pz, double heading) {
    initial_one(K, S, work, i, px, pz, heading, K->speed_lo);
    for (int leg = 0; leg < 2; leg++) {
        foot flat = flat_foot(K, leg);
        vec3 middle = scale(add(flat.ankle, flat.toe), 0.5);
        vec3 at = v3(side_of(K, leg) * 0.5 * K->stance_width - middle.x, 0.0, -middle.z);
        foot f;
        f.ankle = add(v3(px, 0.0, pz), rotate_y(heading, add(at, flat.ankle)));
        f.rot = qmul(qabout_y(heading), flat.rot);
        if (K->terrain.heights) { /* on the ground under it, as a closing foot comes to stand */
            foot_ground under = ground_standing(K, f.ankle, heading, leg);
            f.ankle = on_ground(&under, f.ankle);
            f.rot = qmul(under.rot, f.rot);
        }
        store_foot(S, i, leg, f);
        store_toes(S, i, leg, clip_toes(K, seg_at(K, K->flat_time[leg]), leg));
    }
    enter_stand(S, i, 0.0, 0.0);
    S->blend[4 * i] = 1.0;
    S->blend[4 * i + 1] = 0.0;
    S->blend[4 * i + 3] = -1.0;
    S->follow[i] = 0.0;
    S->stop_point[2 * i] = px;
    S->stop_point[2 * i + 1] = pz;
}

/* A start that stops before the stepping foot lifts: every curve coasts to rest before T_OT. */
static double coast_to_rest(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double settle) {
    int k = (int)S->step[i];
    double w_c = S->time[i];
    double *value = work->value, *slope = work->slope;
    curves_at(K, S, i, w_c, value, slope);
    double room = K->events[k][1] - 1e-3 - value[TAU];
    double span = slope[TAU] > 1e-9 ? pymin(settle, 2.0 * pymax(room, 0.0) / slope[TAU]) : settle;
    span = pymax(span, MIN_GAP);
    for (int c = 0; c < NUM_CURVES; c++) rest_curve(&work->cand, &work->plan[c], w_c, value[c], slope[c], w_c + span, value[c] + 0.5 * slope[c] * span);
    store_replan(K, S, i, work->plan);
    return w_c + span;
}

/* --- pivot steps ------------------------------------------------------------------------------- */

static void begin_pivot(const gw_model *K, gw_state *S, long long i, double target) {
    double turn = wrap_angle(target - stance_heading(K, S, i));
    double steps = ceil(fabs(turn) / PIVOT_MAX);
    foot feet[2] = {stored_foot(S, i, 0), stored_foot(S, i, 1)};
    vec3 c = stance_centre(K, feet);
    double *p = S->pivot + 6 * i;
    p[0] = (double)(turn > 0.0 ? K->left_leg : 1 - K->left_leg); /* a left turn opens with the left foot */
    p[1] = 0.0;
    p[2] = turn / pymax(steps, 1.0);
    p[3] = c.x;
    p[4] = c.z;
    p[5] = 1.0;
}

/* Where the pivoting foot is at u (0..1) of its step: swung on an arc about the centre, lifted. */
static foot pivot_foot(const gw_model *K, const gw_state *S, long long i, double u) {
    const double *p = S->pivot + 6 * i;
    int leg = (int)p[0];
    foot f = stored_foot(S, i, leg);
    double turn = p[2] * smoothstep(u);
    vec3 c = v3(p[3], 0.0, p[4]);
    vec3 rel = sub(f.ankle, c);
    f.ankle = add(c, rotate_y(turn, rel));
    double lift = sin(PI * clamp(u, 0.0, 1.0));
    f.ankle.y += PIVOT_LIFT * K->stand_height * lift * lift;
    f.rot = qmul(qabout_y(turn), f.rot);
    return f;
}

static double pivot_duration(const gw_model *K) { return mean_step(K); }

/* One frame of a pivot step; returns 1 when a foot comes down. */
static int pivot_frame(const gw_model *K, gw_state *S, long long i, double dt) {
    double *p = S->pivot + 6 * i;
    p[1] += dt;
    if (p[1] < pivot_duration(K)) return 0;
    int leg = (int)p[0];
    foot f = pivot_foot(K, S, i, 1.0);
    store_foot(S, i, leg, f);
    if (p[5] > 0.0) { /* the other foot follows about the same centre */
        p[0] = (double)(1 - leg);
        p[1] = 0.0;
        p[5] = 0.0;
    } else {
        p[0] = -1.0;
    }
    return 1;
}

/* --- starting ---------------------------------------------------------------------------------- */

/* The origin of a foot's frame near origin (heading, leg's) that puts the point offset from it
 * (world axes), as walking grounds the foot planted there (ground_under, on_ground), over want on
 * the ground: the ground under the frame moves little with it, so a few rounds converge. */
static ground grounded_origin(const gw_model *K, ground origin, double heading, int leg, vec3 offset, vec3 want) {
    for (int round = 0; round < GROUNDED_ROUNDS; round++) {
        foot_ground under = ground_under(K, origin, heading, leg);
        vec3 at = on_ground(&under, v3(origin.x + offset.x, offset.y, origin.z + offset.z));
        origin.x += want.x - at.x;
        origin.z += want.z - at.z;
    }
    return origin;
}

/* foot_frame for a foot standing on terrain, where walking stands a planted foot on the ground
 * under its frame, tilted about its pivot (ground_under, on_ground): that moves the ankle off
 * where the frame puts it by up to its height times the slope's sine, and turns a toe line that
 * falls from the ankle. Framed as on flat ground, a start on the hill's 12 degree flank slid the
 * support foot's ankle 16 mm and its toe 13 mm sideways as the standing weight fell, the ramp's
 * 1.8 mm. */
static void grounded_frame(const gw_model *K, int leg, vec3 ankle, quat rot, double t, ground *origin, double *heading) {
    foot_frame(K, leg, ankle, rot, t, origin, heading);
    if (!K->terrain.heights) return;
    foot sample = clip_foot_at(K, leg, t);
    vec3 line = sub(toe_of(K, leg, ankle, rot), ankle);
    for (int round = 0; round < GROUNDED_ROUNDS; round++) {
        foot_ground under = ground_under(K, *origin, *heading, leg);
        *heading = wrap_angle(ground_heading(qrot(qinv(under.rot), line)) - ground_heading(sub(sample.toe, sample.ankle)));
        *origin = grounded_origin(K, *origin, *heading, leg, rotate_y(*heading, sample.ankle), ankle);
    }
}

/* From standing (feet stored), a start toward (vx, vz): the walking state set up with the
 * stepping foot as the trailing foot and the other as the support, both where they stand, at
 * the clip time where the support foot is flat, at rest; then the first step planned: a weight
 * shift while the standing weight falls to 0, a swing to a first, shorter step, landing at the
 * speed the walker has reached at max_acceleration. */
static void begin_start(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double vx, double vz, double lead) {
    double raw = sqrt(vx * vx + vz * vz);
    double target_heading = atan2(vx, vz);
    double asked = clamp(raw, K->speed_lo, K->speed_hi);
    double turn = wrap_angle(target_heading - stance_heading(K, S, i));
    int stepping = turn > 0.09 ? (int)K->left_leg : 1 - (int)K->left_leg; /* straight on (within 5 degrees) or right: the right leg */
    int k = 1 - stepping;
    const double(*ev)[4] = K->events;
    foot support_foot = stored_foot(S, i, k), step_foot = stored_foot(S, i, stepping);
    /* Each foot's frame puts the clip's foot at its mid foot-flat on the standing foot, and the
     * support foot is held at that sample (the clip's may turn on the floor over its foot-flat, 27
     * degrees in the CMU take: held at another it would sweep round as the standing pose fades). */
    ground origin, trailing;
    double heading, trailing_heading;
    grounded_frame(K, k, support_foot.ankle, support_foot.rot, K->flat_time[k], &origin, &heading);
    grounded_frame(K, stepping, step_foot.ankle, step_foot.rot, K->flat_time[stepping], &trailing, &trailing_heading);

    /* The clip's time stays at the stepping foot's lift-off through the weight shift, and that
     * foot's toe at lift-off stands over the standing toe: the standing weight, falling, lifts the
     * heel about the toe and the toe straight up. Begun earlier, the clip's toe rolled forward on
     * its tip over the shift (the Bandai takes' from the other foot's landing on) while it was
     * still within a few mm of the floor: 1.1-1.7 mm of drift. The support foot is held at its
     * mid foot-flat pose until the clip's is there. */
    double t_s = pymax(ev[k][1] - LIFT_HOLD, ev[k][0]);
    segment g_s = seg_at(K, t_s);
    vec3 toe_place = rotate_y(trailing_heading, sub(clip_foot(K, g_s, stepping).toe, v3_at(K->trailing_anchor[k])));
    vec3 standing_toe = toe_of(K, stepping, step_foot.ankle, step_foot.rot);
    trailing.x = standing_toe.x - toe_place.x;
    trailing.z = standing_toe.z - toe_place.z;
    if (K->terrain.heights) trailing = grounded_origin(K, trailing, trailing_heading, stepping, toe_place, standing_toe);
    S->hold[2 * i] = K->flat_time[k];
    S->hold[2 * i + 1] = INFINITY;
    double *value = work->value, *slope = work->slope;
    for (int c = 0; c < NUM_CURVES; c++) value[c] = slope[c] = 0.0;
    /* The walking pose at t_s stands where the standing one does: its pelvis over the stance, at its
     * height; its support foot held flat (the clip's may not be quite flat yet). */
    foot feet[2] = {stored_foot(S, i, 0), stored_foot(S, i, 1)};
    vec3 pelvis;
    quat pelvis_rot;
    standing_pelvis(K, S, i, feet, v3(0.0, 0.0, 0.0), &pelvis, &pelvis_rot);
    vec3 local = rotate_y(-heading, v3(pelvis.x - origin.x, 0.0, pelvis.z - origin.z));
    long long rb = 4 * K->joints + CH_ROOT;
    value[TAU] = t_s;
    value[ROOT_Z] = local.z - (ch(K, g_s, rb + 2) - K->anchor[k][2]);
    value[ROOT_Y] = K->stand_height - ch(K, g_s, rb + 1);

    double shift = SHIFT_STEPS * mean_step(K);
    steady_gait target_gait = steady(K, asked, k);
    double first = FIRST_STEP * target_gait.length;
    double travel = pymax(K->beta_p[k] * first - local.z, 0.05);
    double reached = pymin(asked, sqrt(2.0 * K->max_acceleration * travel));
    pace first_gaits = pace_at(K, clamp(reached, K->speed_lo, K->speed_hi));
    steady_gait first_gait = first_gaits.step[k];
    double swing = first_gait.duration * (1.0 - first_gait.ds);
    double w_ot = shift, w_oc = shift + swing;
    double root_rate = pymax(clip_root_rate(K, ev[k][3]), 1e-3);
    double sec_1 = (ev[k][1] - t_s) / w_ot, sec_2 = (ev[k][3] - ev[k][1]) / swing;
    double end_rate = pymin(reached / root_rate, 3.0 * sec_2);
    double ot_rate = pymin(pymax(harmonic(sec_1, sec_2), 0.0), 3.0 * pymin(sec_1, sec_2));
    put_knot(&work->cand, 0, 0.0, t_s, 0.0, 1);
    put_knot(&work->cand, 1, w_ot, ev[k][1], ot_rate, 1);
    put_knot(&work->cand, 2, w_oc, ev[k][3], end_rate, 1);
    pack_knots(&work->cand, 3, &work->tau);
    /* The stepping foot's heel rises only part of the way the clip's does before it lifts. */
    segment g_ot = seg_at(K, ev[k][1]);
    foot stepping_flat = flat_foot(K, stepping);
    double flat_elev = elevation(sub(stepping_flat.toe, stepping_flat.ankle));
    foot at_s = clip_foot(K, g_s, stepping), at_ot = clip_foot(K, g_ot, stepping);
    double heel_s = flat_elev - elevation(sub(at_s.toe, at_s.ankle)), heel_ot = flat_elev - elevation(sub(at_ot.toe, at_ot.ankle));
    put_knot(&work->cand, 0, 0.0, -(1.0 - START_HEEL) * heel_s, 0.0, 1);
    put_knot(&work->cand, 1, w_ot, -(1.0 - START_HEEL) * heel_ot, 0.0, 1);
    pack_knots(&work->cand, 2, &work->trailing_flex);

    step_end end;
    set_turn(&end, clamp(turn, -K->max_turn, K->max_turn));
    end.landing = first;
    end.root_z = K->beta_p[k] * first - K->root_end[k][2];
    end.lateral = 0.0;
    end.swing_x = end.swing_y = end.swing_dz = 0.0;
    end.place_at = 1.0;
    plan_step(K, k, 0.0, value, slope, origin, heading, trailing, trailing_heading, yaw_of(trailing_heading), &work->trailing_flex, &end, &first_gaits, &work->tau,
              warp_end(K, k, work->tau.t, work->tau.x, work->tau.dx), work->plan, &work->cand);
    /* The stepping foot goes forward as the clip's swing foot does, from lift-off: it starts
     * beside the support foot, not behind it, and moved on at once its toe would drag. */
    curve_knots *z = &work->plan[SWING_Z];
    int z_last = last_valid_knot(z->t);
    progress_curve(K, k, &work->tau, &work->cand, z, z->t[0], z->x[0], z->dx[0], z->t[z_last], z->x[z_last], 1.0, 1, 0);
    /* The pelvis through the weight shift: it eases forward from rest, to START_LIFT_OFF of the
     * speed the step lands at by lift-off (the clip's time all but held, its pelvis with it); then on
     * one cubic to that speed where the step lands, however the clip's pelvis surges and stalls
     * within the step. The offset eased alone, RobotExpressive's pelvis (its clip's at 0.33x its
     * mean speed at the step's start, 1.7x mid-swing) went 27 cm back first. */
    double lift_off_speed = START_LIFT_OFF * reached, shift_travel = 0.5 * lift_off_speed * w_ot;
    double clip_shift = ch(K, g_ot, rb + 2) - ch(K, g_s, rb + 2);
    double shift_x = value[ROOT_Z] + shift_travel - clip_shift, shift_dx = lift_off_speed - clip_root_rate(K, ev[k][1]) * ot_rate;
    put_knot(&work->cand, 0, 0.0, value[ROOT_Z], 0.0, 1);
    eased_root(K, k, 2, &work->tau, &work->cand, &work->plan[ROOT_Z], w_ot, shift_x, shift_dx, local.z + shift_travel, lift_off_speed, w_oc,
               K->beta_p[k] * first, root_rate * end_rate, 1);
    S->step[i] = k;
    S->time[i] = 0.0;
    S->origin[2 * i] = origin.x;
    S->origin[2 * i + 1] = origin.z;
    S->trailing_origin[2 * i] = trailing.x;
    S->trailing_origin[2 * i + 1] = trailing.z;
    set_headings(S, i, heading, trailing_heading);
    /* The feet's ground for the frames just set: left as the last step's, the support foot, once no
     * longer held, stood on the ground of the step before the stop (3.1 mm off on the hill). */
    if (K->terrain.heights) ground_feet(K, S, i, k, origin, heading, trailing, trailing_heading);
    store_replan(K, S, i, work->plan);
    S->plan_speed[i] = clamp(reached, K->speed_lo, K->speed_hi);
    S->plan_heading[i] = target_heading;
    S->velocity_heading[i] = target_heading;
    set_lean(S, i, 0.0);
    S->lean_rate[i] = 0.0;
    /* The ideal: from under the standing pelvis to where the first step puts it, then on at the speed reached. */
    double turned = heading + end.alpha;
    vec3 pelvis_end = rotate_y(turned, v3(K->root_end[k][0], 0.0, K->beta_p[k] * first));
    double c = cos(target_heading), s = sin(target_heading);
    double off_x = K->end_offset[k][0], off_z = K->end_offset[k][1];
    ground from = {pelvis.x, pelvis.z};
    ground to = {origin.x + pelvis_end.x - (c * off_x + s * off_z), origin.z + pelvis_end.z - (-s * off_x + c * off_z)};
    ground v_end = {reached * s, reached * c}, zero = {0.0, 0.0};
    set_ideal_path(S, i, from, zero, to, v_end, w_oc);
    S->ideal[2 * i] = from.x;
    S->ideal[2 * i + 1] = from.z;
    /* The input's own ideal (follow_input) is where its path is: an input run ahead of its path
     * (a start begun early, lead seconds at this start's velocity) has it that far back along
     * the start's way. Counted instead as lead seconds along the heading of the moment, a path
     * turning during the ramp put it beside the path (0.88 m at the end of a 90 degree arc, where
     * the walker stopped). */
    double back = lead * asked / raw;
    S->input_ideal[2 * i] = from.x - vx * back;
    S->input_ideal[2 * i + 1] = from.z - vz * back;
    S->follow[i] = 0.0;
    S->mode[i] = MODE_START;
    S->blend[4 * i + 2] = shift;
    S->clamped[i] = 0;
}

/* --- a walker's frame -------------------------------------------------------------------------- */

/* The input's own ideal, dt on at the input's speed (clamped to the range, as advance_one's). */
static void follow_input(const gw_model *K, gw_state *S, long long i, double dt, double vx, double vz) {
    double raw = sqrt(vx * vx + vz * vz);
    if (raw <= 1e-9) return;
    double scale_to = clamp(raw, K->speed_lo, K->speed_hi) / raw;
    S->input_ideal[2 * i] += vx * scale_to * dt;
    S->input_ideal[2 * i + 1] += vz * scale_to * dt;
}

/* Walking with a stop point known ahead, or after a start (the speed ramping up). */
static int walking_frame(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double dt, double vx, double vz, const double *rest, double lead,
                         int has_rest) {
    double raw = sqrt(vx * vx + vz * vz);
    double asked = clamp(raw, K->speed_lo, K->speed_hi);
    double heading = atan2(vx, vz);
    double speed = asked, aside = 0.0, sideways = 0.0;
    if (S->mode[i] == MODE_RAMP) {
        /* Faster than asked while the start has left the walker behind where the input puts it:
         * by as much as max_acceleration can take away again over the way left, so the speed
         * comes down to the input's as the walker arrives; not with a stop point ahead, which
         * it would reach too fast to brake for (its pelvis would run 3-12 cm past the feet).
         * Without a lead (online, or a path that sets off at once) nothing runs ahead of the
         * walker, so an input's ideal behind it along the heading is an input that turned by
         * more than a right angle while the start left the walker behind: it walks as much
         * slower, so that ideal comes up to it. After a start begun early, the path behind the
         * walker is the lead it was given, which the path makes up as the walker ramps up. */
        follow_input(K, S, i, dt, vx, vz);
        int unled = lead == 0.0;
        double dx = S->input_ideal[2 * i] - S->ideal[2 * i], dz = S->input_ideal[2 * i + 1] - S->ideal[2 * i + 1];
        double lag = dx * sin(heading) + dz * cos(heading);
        double catch_up = pymin(sqrt(2.0 * CATCH_UP_EASE * K->max_acceleration * fabs(lag)), CATCH_UP_MAX * asked);
        if (lag < 0.0)
            catch_up = unled ? -catch_up : 0.0;
        else if (has_rest)
            catch_up = 0.0;
        speed = pymin(pymin(asked + catch_up, K->speed_hi), S->follow[i] + K->max_acceleration * dt);
        S->follow[i] = speed;
        /* Aside of the input's ideal (the input turned while the start left the walker behind: it
         * would walk a parallel path, and stop that far off its point), the walker steers onto it,
         * with a stop point ahead too: a turn costs no room to brake in. */
        aside = dx * cos(heading) - dz * sin(heading);
        sideways = clamp(aside / CATCH_UP_ASIDE_S, -CATCH_UP_MAX * asked, CATCH_UP_MAX * asked);
        /* On the input's ideal again, along and aside: walking as the paper does, the ideal moved
         * onto it (the last mm); after a start begun early (run ahead), the ideal is where the
         * path is, and stays. Without a lead, caught up once no longer behind along the heading,
         * a walker whose input had turned by 115 degrees had its ideal moved 1.5 m, beside and
         * behind it, where the paper's steps, kept within reach, could not take it: it was 0.9 m
         * off when the input stopped, and walked on to there for 2.6 s. */
        int caught = unled ? within_distance(lag, aside, CAUGHT_UP) && (lag < 0.0 || speed >= asked - 1e-9)
                           : lag <= CAUGHT_UP && fabs(aside) <= CAUGHT_UP && speed >= asked - 1e-9;
        if (caught) {
            S->mode[i] = MODE_WALK;
            if (unled) {
                S->ideal[2 * i] = S->input_ideal[2 * i];
                S->ideal[2 * i + 1] = S->input_ideal[2 * i + 1];
            }
        }
    }
    int switched = advance_one(K, S, work, i, dt, speed * sin(heading) + sideways * cos(heading), speed * cos(heading) - sideways * sin(heading));
    /* Slower than the range with a stop point ahead is slowing to stop there, not a speed to clamp. */
    S->clamped[i] = (raw < K->speed_lo - 1e-9 && !has_rest) || raw > K->speed_hi + 1e-9;
    if (has_rest && switched) stop_if_due(K, S, work, i, rest, S->plan_speed[i]);
    return switched;
}

/* Whether walker i's swing foot is past feet adjacent, on its way down to land. */
static int swing_coming_down(const gw_model *K, const gw_state *S, long long i) { return clip_time_now(S, i) >= K->events[(int)S->step[i]][2]; }

/* A braking or closing walker asked to walk again walks on, its speed rising from the slowest walk. */
static void resume_walking(const gw_model *K, gw_state *S, long long i) {
    S->mode[i] = MODE_RAMP;
    S->follow[i] = pymax(S->follow[i], K->speed_lo);
}

/* Whether walker i's closing foot has begun to come down onto its place: past feet adjacent,
 * where pose.c's closing terms (the foot eased onto its place, landing flat, on its own time) set
 * in. Walking on from there dropped them in a frame, and the swing toe jumped (online on the
 * bundled walk, 0.29 m/frame^2, a pop ratio of 7.5): the walker puts that foot down first. */
static int closing_foot_down(const gw_model *K, const gw_state *S, long long i) {
    return swing_coming_down(K, S, i) || closing_foot_time(S, i) > S->time[i];
}

int walker_frame(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double dt, double vx, double vz, const double *rest, double lead) {
    double raw = sqrt(vx * vx + vz * vz);
    int halt = raw < K->stand_speed;
    int has_rest = rest != NULL && isfinite(rest[0]) && isfinite(rest[1]);
    int mode = (int)S->mode[i];
    /* A start's standing weight falls to 0 through its weight shift (MODE_START's blend_step); a
     * stop that cuts the start short after its lift-off, and whatever follows it, let it fall on.
     * Held where the start was cut short (2 %), every later step's feet were pulled by as much
     * toward where the walker had stood, and a planted toe slid 1-12 mm. */
    if (mode != MODE_START && mode != MODE_STAND && S->blend[4 * i] > 0.0) blend_step(S, i, dt, 0.0);
    if (mode == MODE_WALK && !halt && !has_rest) return advance_one(K, S, work, i, dt, vx, vz);
    switch (mode) {
    case MODE_WALK:
    case MODE_RAMP:
        if (halt) {
            double v = mode == MODE_RAMP ? S->follow[i] : S->plan_speed[i];
            double h = S->velocity_heading[i];
            double reach = v * v / (2.0 * K->max_deceleration);
            ground to = {S->ideal[2 * i] + reach * sin(h), S->ideal[2 * i + 1] + reach * cos(h)};
            if (has_rest) to = (ground){rest[0], rest[1]};
            S->clamped[i] = 0;
            return begin_stop(K, S, work, i, dt, to, v);
        }
        return walking_frame(K, S, work, i, dt, vx, vz, rest, lead, has_rest);
    case MODE_BRAKE:
    case MODE_CLOSE: {
        /* Walking on is re-planned from now as any speed change, but a braking step's swing foot
         * already coming down lands where the braking put it (re-planned with a few frames left,
         * its toe jumped 0.25 m/frame^2 on the bundled walk, a pop ratio of 5.5): the walk goes on
         * from the next step. */
        int go = !halt && !has_rest;
        if (go && !(mode == MODE_CLOSE ? closing_foot_down(K, S, i) : swing_coming_down(K, S, i))) {
            resume_walking(K, S, i);
            return walking_frame(K, S, work, i, dt, vx, vz, rest, lead, 0);
        }
        S->clamped[i] = 0;
        int switched = 0;
        if (mode == MODE_BRAKE) {
            double h = S->plan_heading[i];
            switched = advance_one(K, S, work, i, dt, S->plan_speed[i] * sin(h), S->plan_speed[i] * cos(h));
            S->clamped[i] = 0;
            if (switched && go) resume_walking(K, S, i);
            else if (switched) plan_stop_step(K, S, work, i, 0);
        } else {
            S->time[i] += dt;
            if (S->time[i] >= S->blend[4 * i + 3]) {
                /* Asked online to walk again as its closing foot came down (closing_foot_down), it
                 * settles quicker, and starts. */
                S->time[i] = S->blend[4 * i + 3];
                enter_stand(S, i, S->time[i], (halt || has_rest ? SETTLE_STEPS : GO_SETTLE_STEPS) * mean_step(K));
                switched = 1;
            }
        }
        follow_ideal_path(S, i, dt); /* after advance_one, which moved it on as walking does */
        return switched;
    }
    case MODE_START: {
        int k = (int)S->step[i];
        curves_at(K, S, i, S->time[i], work->value, work->slope);
        if (halt) {
            if (work->value[TAU] < K->events[k][1] - 1e-3) {
                double rest_time = coast_to_rest(K, S, work, i, SETTLE_STEPS * mean_step(K));
                enter_stand(S, i, rest_time, SETTLE_STEPS * mean_step(K));
                return 0;
            }
            double v = S->follow[i], h = S->velocity_heading[i];
            double reach = v * v / (2.0 * K->max_deceleration);
            ground to = {S->ideal[2 * i] + reach * sin(h), S->ideal[2 * i + 1] + reach * cos(h)};
            if (has_rest) to = (ground){rest[0], rest[1]};
            return begin_stop(K, S, work, i, dt, to, v);
        }
        blend_step(S, i, dt, 0.0);
        follow_ideal_path(S, i, dt);
        follow_input(K, S, i, dt, vx, vz);
        double v = S->plan_speed[i], h = S->plan_heading[i];
        ground vel = {v * sin(h), v * cos(h)};
        /* advance_one adds vel * dt to the ideal, and at the step switch plans from it. */
        S->ideal[2 * i] -= vel.x * dt;
        S->ideal[2 * i + 1] -= vel.z * dt;
        double reached = S->follow[i];
        int switched = advance_one(K, S, work, i, dt, vel.x, vel.z);
        S->follow[i] = reached;
        S->clamped[i] = 0;
        if (switched) {
            S->mode[i] = MODE_RAMP;
            S->blend[4 * i] = S->blend[4 * i + 1] = S->blend[4 * i + 2] = 0.0;
            if (has_rest) stop_if_due(K, S, work, i, rest, S->follow[i]);
        }
        return switched;
    }
    default: { /* MODE_STAND */
        S->clamped[i] = 0;
        if (S->stand_time[i] == 0.0) { /* where the ideal came to rest: settling carries it to over the stance */
            S->ideal_path[10 * i] = S->ideal[2 * i];
            S->ideal_path[10 * i + 1] = S->ideal[2 * i + 1];
        }
        S->stand_time[i] += dt;
        if (!feet_stored(S, i)) {
            /* Asked online to walk again as it settles, it settles quicker (as asked when its
             * closing foot came down), and starts: at the closing step's SETTLE_STEPS, a go just
             * after the closing foot landed waited 0.57 s for the start on the bundled walk. */
            if (!halt && !has_rest && raw > 1e-9) S->blend[4 * i + 2] = pymin(S->blend[4 * i + 2], GO_SETTLE_STEPS * mean_step(K));
            S->time[i] = pymin(S->time[i] + dt, S->blend[4 * i + 3]);
            blend_step(S, i, dt, 1.0);
            foot feet[2];
            quat toes[2];
            flattened_feet(K, S, work, i, feet, toes);
            /* The ideal follows the pelvis to over the stance as the pose settles (C1, with the weight). */
            vec3 c = stance_centre(K, feet);
            double b = S->blend[4 * i], *rest = S->ideal_path + 10 * i;
            S->ideal[2 * i] = rest[0] + b * (c.x - rest[0]);
            S->ideal[2 * i + 1] = rest[1] + b * (c.z - rest[1]);
            if (b < 1.0) return 0;
            for (int leg = 0; leg < 2; leg++) {
                store_foot(S, i, leg, feet[leg]);
                store_toes(S, i, leg, toes[leg]);
            }
            S->blend[4 * i + 3] = -1.0;
            return 0;
        }
        if (S->pivot[6 * i] >= 0.0) return pivot_frame(K, S, i, dt);
        if (raw <= 1e-9) return 0;
        double turn = wrap_angle(atan2(vx, vz) - stance_heading(K, S, i));
        if (fabs(turn) > (halt ? PIVOT_MIN : START_TURN)) {
            begin_pivot(K, S, i, atan2(vx, vz));
            return 0;
        }
        if (!halt) begin_start(K, S, work, i, vx, vz, lead);
        return 0;
    }
    }
}

/* --- a walker's pose --------------------------------------------------------------------------- */

/* q and r mixed by weight w (r's sign flipped onto q's hemisphere), normalised. */
static quat mix_rotation(quat q, quat r, double w) {
    double s = q.x * r.x + q.y * r.y + q.z * r.z + q.w * r.w < 0.0 ? -w : w;
    return qnormalize(q4((1.0 - w) * q.x + s * r.x, (1.0 - w) * q.y + s * r.y, (1.0 - w) * q.z + s * r.z, (1.0 - w) * q.w + s * r.w));
}

/* The standing pose's upper body and knee bend, mixed in by weight. */
static upper_mix standing_mix(const gw_model *K, double weight) {
    upper_mix mix = {weight, K->stand_rotations, {{K->stand_bend[0][0], K->stand_bend[0][1]}, {K->stand_bend[1][0], K->stand_bend[1][1]}}};
    return mix;
}

/* The pose at the standing weight 1: the stored feet (one of them pivoting), the standing pelvis
 * and upper body. */
static void standing_pose(const gw_model *K, const gw_state *S, gw_scratch *work, long long i, gw_pose out) {
    foot feet[2] = {stored_foot(S, i, 0), stored_foot(S, i, 1)};
    int pivoting = S->pivot[6 * i] >= 0.0 ? (int)S->pivot[6 * i] : -1;
    vec3 shift = v3(0.0, 0.0, 0.0);
    if (pivoting >= 0) {
        double u = S->pivot[6 * i + 1] / pivot_duration(K);
        feet[pivoting] = pivot_foot(K, S, i, u);
        vec3 c = stance_centre(K, feet);
        foot support = feet[1 - pivoting];
        vec3 mid = scale(add(support.ankle, toe_of(K, 1 - pivoting, support.ankle, support.rot)), 0.5);
        double s = sin(PI * clamp(u, 0.0, 1.0));
        shift = scale(v3(mid.x - c.x, 0.0, mid.z - c.z), PIVOT_SHIFT * s * s);
    }
    pose_targets p;
    p.t_clip = K->flat_time[0];
    p.g = seg_at(K, p.t_clip);
    standing_pelvis(K, S, i, feet, shift, &p.root, &p.root_rot);
    for (int leg = 0; leg < 2; leg++) {
        p.ankles[leg] = feet[leg].ankle;
        p.ankle_rots[leg] = feet[leg].rot;
        p.bases[leg] = feet[leg].rot; /* the toes are the stored ones, set below */
        p.forwards[leg] = heading_direction(foot_heading(K, leg, feet[leg].ankle, feet[leg].rot));
        p.weights[leg] = leg == pivoting ? 0.0 : 1.0;
        p.exact[leg] = 1.0;
        p.heel_lift[leg] = p.reach_ease[leg] = 0.0;
    }
    upper_mix mix = standing_mix(K, 1.0);
    solve_targets(K, work, &p, &mix, out.rot, out.trans);
    for (int leg = 0; leg < 2; leg++) q4_put(out.rot + 4 * K->legs[leg][3], stored_toes(S, i, leg));
    v3_put(out.root, p.root);
    for (int leg = 0; leg < 2; leg++) out.contacts[2 * leg] = out.contacts[2 * leg + 1] = leg != pivoting;
}

void walker_pose(const gw_model *K, const gw_state *S, gw_scratch *work, long long i, gw_pose out) {
    double b = S->blend[4 * i];
    int mode = (int)S->mode[i];
    if (mode == MODE_STAND && feet_stored(S, i)) {
        standing_pose(K, S, work, i, out);
        return;
    }
    pose_targets p;
    held_targets(K, S, work, i, &p);
    if (b <= 0.0) {
        solve_targets(K, work, &p, NULL, out.rot, out.trans);
        v3_put(out.root, p.root);
        held_contacts(K, S, work, i, p.t_clip, out.contacts);
        return;
    }
    /* Between walking and standing: both feet on the ground, each rolled toward where it stands. */
    foot walking[2], standing[2];
    quat toes[2];
    for (int leg = 0; leg < 2; leg++) {
        /* The toes go from the walk's to the standing foot's in the ankle's frame: settling, the
         * walk's (held still) are what standing keeps, so a planted foot's toes do not turn. Mixed
         * in the world on the standing weight instead, they turned on as the pelvis settled, and
         * CMU 131's right toe tip sank 5.5 mm standing. */
        quat walk_toes = walking_toes(K, &p, leg);
        toes[leg] = feet_stored(S, i) ? mix_rotation(walk_toes, stored_toes(S, i, leg), b) : walk_toes;
        walking[leg].ankle = p.ankles[leg];
        walking[leg].rot = p.ankle_rots[leg];
        walking[leg].toe = toe_of(K, leg, p.ankles[leg], p.ankle_rots[leg]);
        standing[leg] = feet_stored(S, i) ? stored_foot(S, i, leg) : flattened(K, leg, walking[leg], trailing_before_lift_off(K, S, i, leg, p.t_clip));
    }
    vec3 pelvis;
    quat pelvis_rot;
    standing_pelvis(K, S, i, standing, v3(0.0, 0.0, 0.0), &pelvis, &pelvis_rot);
    for (int leg = 0; leg < 2; leg++) {
        foot f = blend_foot(K, leg, walking[leg], standing[leg], b);
        p.ankles[leg] = f.ankle;
        p.ankle_rots[leg] = f.rot;
        p.weights[leg] = p.exact[leg] = 1.0;
    }
    p.root = add(p.root, scale(sub(pelvis, p.root), b));
    p.root_rot = mix_rotation(p.root_rot, pelvis_rot, b);
    upper_mix mix = standing_mix(K, b);
    solve_targets(K, work, &p, &mix, out.rot, out.trans);
    for (int leg = 0; leg < 2; leg++) q4_put(out.rot + 4 * K->legs[leg][3], toes[leg]);
    v3_put(out.root, p.root);
    /* Each foot turns about the joint it stands on, which goes from where the walk has it to where
     * standing does (blend_foot): planted are the joints both put in one place (a held support
     * foot; a closing foot come down flat; a start's stepping toe, its heel rising). Read at the
     * clip's time instead, CesiumMan's closing foot was not planted through the settling (30 frames). */
    for (int leg = 0; leg < 2; leg++) {
        out.contacts[2 * leg] = norm(sub(walking[leg].ankle, standing[leg].ankle)) <= BLEND_STILL;
        out.contacts[2 * leg + 1] = norm(sub(walking[leg].toe, toe_of(K, leg, standing[leg].ankle, standing[leg].rot))) <= BLEND_STILL;
    }
}

void clear_transitions(gw_state *S, long long i, double speed) {
    S->mode[i] = MODE_WALK;
    S->follow[i] = speed;
    S->stop_point[2 * i] = S->stop_point[2 * i + 1] = 0.0;
    for (int a = 0; a < 4; a++) S->blend[4 * i + a] = 0.0;
    for (int a = 0; a < 2 * STAND_FOOT; a++) S->stand_feet[2 * STAND_FOOT * i + a] = 0.0;
    S->stand_time[i] = 0.0;
    S->hold[2 * i] = -INFINITY;
    S->hold[2 * i + 1] = INFINITY;
    for (int a = 0; a < 6; a++) S->pivot[6 * i + a] = 0.0;
    S->pivot[6 * i] = -1.0;
    for (int a = 0; a < 10; a++) S->ideal_path[10 * i + a] = 0.0;
    S->input_ideal[2 * i] = S->input_ideal[2 * i + 1] = 0.0;
}
