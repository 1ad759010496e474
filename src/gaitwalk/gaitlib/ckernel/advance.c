/* A walker's frame: the lean spring, the ideal position, the step switch and re-planning.
 *
 * initial_one()  a walker in steady-state walking at the start of step 0.
 * advance_one()  one frame of the online update (section 4.3): a new velocity re-plans every
 *                curve from now (Table 4); where the time warp reaches T_OC the landing foot
 *                becomes the support foot and the next step is planned. */
#include "gait.h"
#include "knots.h"
#include "model.h"

/* The first curves of a plan into walker i's state (walked_curves(K) of them for a re-plan), and
 * when its time warp ends the step (warp_end of its TAU in the walker's step, which the caller
 * has at hand: the frame's switch test reads it rather than inverting the warp every frame). */
void store_plan(gw_state *S, long long i, const curve_knots *plan_knots, int curves, double step_end) {
    S->step_end[i] = step_end;
    for (int c = 0; c < curves; c++) walker_curves(S, i)[c] = plan_knots[c];
}

/* A re-plan (stand.c's) into walker i's state, its end found from its own time warp. */
void store_replan(const gw_model *K, gw_state *S, long long i, const curve_knots *plan_knots) {
    const curve_knots *tau = &plan_knots[TAU];
    store_plan(S, i, plan_knots, walked_curves(K), warp_end(K, (int)S->step[i], tau->t, tau->x, tau->dx));
}

/* Both steps' steady gait at speed (step frequency freq: gait(K, GAIT_FREQ, speed)) for a step from
 * origin in direction: on a terrain, at the cadence of the slope ahead (terrain.c's ground_cadence). */
static pace pace_on(const gw_model *K, double speed, double freq, ground origin, ground direction, yaw lean) {
    return pace_turning(K, speed, freq, K->terrain.heights ? ground_cadence(K, speed, origin, direction) : 1.0, turn_stretch(K, speed, lean));
}

void initial_one(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double px, double pz, double heading, double start_speed) {
    double speed = clamp(start_speed, K->speed_lo, K->speed_hi);
    pace gaits = pace_at(K, speed);
    steady_gait now = gaits.step[0];
    steady_gait prev = gaits.step[1];
    double root_z = (K->beta_w[0] - 1.0) * (now.length - K->step_length[0]);
    vec3 root_clip = sub(v3_at(K->root0), v3_at(K->anchor[0]));
    vec3 o = rotate_y(heading, v3(root_clip.x + 0.0, 0.0, root_clip.z + root_z));
    ground origin = {px - o.x, pz - o.z};
    /* The virtual previous step: the trailing foot one steady step length behind. */
    vec3 shift = sub(v3_at(K->anchor[0]), v3_at(K->trailing_anchor[0]));
    shift = rotate_y(heading, v3(shift.x, shift.y, shift.z + (prev.length - K->step_length[1])));
    ground trailing_origin = {origin.x - shift.x, origin.z - shift.z};
    double flex_prev = gait(K, GAIT_FLEXION, prev.length) - K->flexion_at_clip[1];
    double flex_now = gait(K, GAIT_FLEXION, now.length) - K->flexion_at_clip[0];
    put_knot(&work->cand, 0, 0.0, flex_prev * K->flexion_ratio[1][1], 0.0, 1);
    put_knot(&work->cand, 1, now.ds * now.duration, flex_prev, 0.0, 1);
    pack_knots(&work->cand, 2, &work->trailing_flex);
    knots3 st = steady_tau(K, 0, now, prev);
    for (int j = 0; j < 3; j++) put_knot(&work->cand, j, st.t[j], st.x[j], st.dx[j], 1);
    pack_knots(&work->cand, 3, &work->tau);
    double *value = work->value, *slope = work->slope;
    for (int c = 0; c < NUM_CURVES; c++) value[c] = slope[c] = 0.0;
    value[TAU] = K->events[0][0];
    slope[TAU] = st.dx[0];
    value[ROOT_Z] = root_z;
    value[ROOT_RY] = gait(K, GAIT_SWIVEL, now.length) / pymax(K->swivel_at_clip[0], 1e-9);
    value[FLEX_SUPPORT] = pymin(flex_now * K->flexion_ratio[0][0], K->landing_turn[0]); /* as plan_step lands a swing foot */
    /* The pelvis height offset at T_IC, value and slope, as a steady walk carries it over the
     * switch: the virtual previous step's at its landing, planned from (plan_step holds the nadir
     * from it). Step 0's own, set after planning, was off by the clip's two steps' unevenness
     * (CesiumMan's step 0 lands 0.25 mm lower for its legs' reach at its own speed, step 1 not at
     * all), and the nadir planned from an offset of 0 rose 6.8 mm in the first frame at 2.0 m/s. */
    hermite_vs carried_y = steady_landing_root_y(K, 1, &gaits);
    value[ROOT_Y] = carried_y.value;
    slope[ROOT_Y] = carried_y.slope;
    ground direction = {sin(heading), cos(heading)};
    ground velocity = {speed * direction.x, speed * direction.z};
    ground ideal = {px, pz};
    S->step[i] = 0;
    double w_oc = warp_end(K, 0, work->tau.t, work->tau.x, work->tau.dx);
    const double any_turn[2] = {-K->max_turn, K->max_turn};
    plan(K, 0, 0.0, value, slope, origin, heading, trailing_origin, heading, yaw_of(heading), &work->trailing_flex, ideal, velocity, &gaits, heading, direction, yaw_of(0.0), any_turn,
         &work->tau, w_oc, work->plan, &work->cand);
    if (!K->terrain.heights) flat_ground_curves(work->plan, 0.0);
    store_plan(S, i, work->plan, NUM_CURVES, w_oc);
    S->time[i] = 0.0;
    S->origin[2 * i] = origin.x;
    S->origin[2 * i + 1] = origin.z;
    S->trailing_origin[2 * i] = trailing_origin.x;
    S->trailing_origin[2 * i + 1] = trailing_origin.z;
    set_headings(S, i, heading, heading);
    S->ideal[2 * i] = px;
    S->ideal[2 * i + 1] = pz;
    S->plan_speed[i] = speed;
    S->plan_heading[i] = heading;
    S->velocity_heading[i] = heading;
    set_lean(S, i, 0.0);
    S->lean_rate[i] = 0.0;
    S->clamped[i] = 0;
    ground_initial(K, S, i, origin, trailing_origin, heading);
    clear_transitions(S, i, speed);
}

/* The fastest the walker turns (rad/s): max_turn a steady step, at step frequency freq. */
static double max_turn_rate(const gw_model *K, const gw_state *S, long long i, double freq) {
    return K->max_turn * freq / K->duration_ratio[S->step[i]];
}

/* The lean (section 4.4): a critically damped spring driven by the centripetal acceleration,
 * integrated exactly over dt. The walker turns at most max_turn_per_step a step: an input heading
 * changing faster (a reversal in one frame) is not a turn it could lean into, and would throw the
 * hips out of reach. Sets the new lean (set_lean). A frame advances all its walkers by one dt:
 * the spring's decay over it is computed once (kept in work). */
static void lean_spring(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double dt, double speed, double freq, double heading) {
    double max_rate = max_turn_rate(K, S, i, freq);
    double turn_rate = clamp(wrap_angle(heading - S->velocity_heading[i]) / dt, -max_rate, max_rate);
    double target = atan(speed * turn_rate / GRAVITY);
    double omega = sqrt(K->lean_stiffness);
    double err = S->lean[i] - target;
    double j = S->lean_rate[i] + omega * err;
    if (work->lean_dt != dt) {
        work->lean_dt = dt;
        work->lean_decay = exp(-omega * dt);
    }
    double decay = work->lean_decay;
    double lean = target + (err + j * dt) * decay;
    S->lean_rate[i] = (S->lean_rate[i] - j * omega * dt) * decay;
    set_lean(S, i, lean);
}

/* How fast a swing may be turned: by at most SWING_TURN times max_turn over its whole time, and
 * over the last share s of it by SWING_TURN max_turn s^2 (a turn's angular acceleration grows as
 * the turn over its time squared). A corner met late in a swing turned the swing foot and the
 * upper body 90 degrees, the foot 50 cm, in its last three frames (pop ratio 6); at 4 times
 * max_turn, a 90-degree corner at 1.3 m/s met with a third of the swing left still turned bandai1
 * sad's swing toe 0.78 m aside in 5 frames (3.11 at 30 fps; 3 times: 2.51). An input heading
 * turning faster than CORNER_RATE times the walker's fastest turn is a corner; a swing waits for
 * its turn until LATE_MAX steady steps from its step's start at the latest. */
#define SWING_TURN 3.0
#define CORNER_RATE 2.0
#define LATE_MAX 1.5
/* s: a turn the swing takes in this long or less needs no waiting, and the turn range is taken
 * over no less (two frames at 30 fps, in seconds so at every frame rate: counted as two frames, at
 * 300 fps (tests/terrain_walks.py's path figures) every step round the hill's circle waited for a
 * turn of 7 ms and the walker fell 0.4-1.0 m behind its path). */
#define LATE_TURN_MIN (2.0 / 30.0)
/* A walker whose support foot is more than BEHIND_MAX steady step lengths from its ideal position
 * (on every bundled path at most 0.71; a reversal in one frame 1.8) has fallen behind its path:
 * input that keeps jumping (reversals or 90-degree flips every frame, noise) asked for turns its
 * swings, smoothed, never made, and it walked straight on, 6 m from the ideal in 15 s. Such a
 * walker turns as the input asks, without waiting: keeping up comes before a smooth corner. */
#define BEHIND_MAX 2.0

/* How much faster than asked a walker far behind its ideal position walks its next step. A step
 * catches up by its landing (plan.c's end_of_step: a pelvis target at most half its forward bias
 * beyond the steady one, and the legs' reach less), about 0.1 m a step at 1.3 m/s: a walker left
 * 2.2 m behind (white-noise input, then 1.3 m/s straight on) was still 0.3 m behind 12 s later.
 * What a step's landing cannot take up is walked off over CATCH_UP_STEPS steps at a quicker gait
 * (up to the top speed), planned at the step switch (that walker: within 1 cm in 5 s); the ideal
 * goes on at the input's speed, and the plan's speed stays the input's, so no re-plan undoes it. */
#define CATCH_UP_STEPS 4.0
/* A walker whose ideal position at its step's end lies more than OFF_PATH step lengths beside the
 * steady step's pelvis is off its path: end_of_step's lateral takes MAX_LATERAL step lengths a
 * step, about 0.3 m a loop at 1.3 m/s, and a walker left 2.8 m off aside (white noise, then
 * straight on) still missed by 0.23 m 8.7 s later. Such a walker walks diagonally back, as a
 * person does: toward the point of the ideal's path CATCH_UP_STEPS steps ahead, less the OFF_PATH
 * the landings take, at the speed that keeps its progress along the path the catch-up's. */
#define OFF_PATH (2.0 * MAX_LATERAL)

/* The least share of the new steady gait's time left that a re-planned step takes (retime): half
 * (equation 1's timing, kept within reach of the steady step), rising to all of it for a walker
 * whose speed rises by STEADY_RISE or more. A swing asked to go further (a longer step) in less
 * time whipped (bandai1 sad, 0.6 to 1.3 m/s mid-swing: its toe at 248 mm a frame, a pop ratio of
 * 3.56, with equation 1 halving the time left); the steps after it take up the lag. A start's
 * ramp, re-planned every frame by a little, and a speed barely changed (a path's arc joining a
 * straight, by 3e-6 m/s) keep equation 1's timing (held to the steady time, a slow start's
 * planted feet drifted 18 mm, CesiumMan's knees on a turn peaked 6 % higher). */
#define STEADY_RISE 0.2
static double steady_share(const gw_state *S, long long i, double speed) {
    if (S->mode[i] != MODE_WALK) return 0.5;
    return clamp(0.5 + 0.5 * (speed / S->plan_speed[i] - 1.0) / STEADY_RISE, 0.5, 1.0);
}

/* The course a walker takes from step k's switch: its gait speed and the heading (and its sine and
 * cosine) it heads for. */
typedef struct {
    double speed, heading;
    ground direction;
} course;

/* The course of a walker at origin, walking at speed along heading (direction), whose ideal
 * position is ideal: the input's, at the catch-up speed if it is far behind its ideal position
 * (CATCH_UP_STEPS), or back toward its path if it is off it (OFF_PATH). */
static course rejoin(const gw_model *K, int k, double speed, double heading, ground direction, const pace *gaits, ground origin, ground ideal) {
    const steady_gait *g = &gaits->step[k];
    double to_x = ideal.x - origin.x, to_z = ideal.z - origin.z;
    /* Along the input direction, how far the ideal at the step's end is beyond where the steady
     * step puts the pelvis (zero walking steadily); across it, how far aside (end_of_step's lateral
     * without the lean). */
    double behind = to_x * direction.x + to_z * direction.z + speed * g->duration + K->end_offset[k][1] - K->beta_p[k] * g->length;
    double aside = direction.z * to_x - direction.x * to_z + K->end_offset[k][0] - K->root_end[k][0];
    double landing_takes = 0.5 * K->beta_p[k] * g->length;
    course c = {speed, heading, direction};
    if (behind > landing_takes) c.speed = pymin(speed + (behind - landing_takes) / (CATCH_UP_STEPS * g->duration), K->speed_hi);
    double landings_take = OFF_PATH * g->length;
    if (fabs(aside) <= landings_take) return c;
    /* In the input's frame (x aside, z along): the path's point ahead, from the steady pelvis. */
    double ahead = CATCH_UP_STEPS * speed * g->duration;
    double across = aside - copysign(landings_take, aside), along = ahead + pymax(behind - landing_takes, 0.0);
    double distance = hypot(across, along);
    c.direction = (ground){(direction.z * across + direction.x * along) / distance, (direction.z * along - direction.x * across) / distance};
    c.heading = atan2(c.direction.x, c.direction.z);
    c.speed = clamp(speed * distance / ahead, speed, K->speed_hi);
    return c;
}

static double swing_time(const pace *gaits, int k) { return gaits->step[k].duration * (1.0 - gaits->step[k].ds); }

/* The most step k's swing can turn in the time remaining to its landing. */
static double turn_within(const gw_model *K, int k, const pace *gaits, double remaining) {
    double share = remaining / swing_time(gaits, k);
    return SWING_TURN * K->max_turn * share * share;
}

/* The time step k's swing, at turn value[TURN_ALPHA] and rate slope[TURN_ALPHA] with remaining to
 * its landing, needs to end turned by wanted: by what its rate does not carry it to (a Hermite
 * ending flat goes on by half its rate times the time left), no faster than turn_within allows.
 * Zero for a turn of LATE_TURN_MIN or less, which needs no waiting; at most until LATE_MAX
 * steady steps from the step's start (the step began time ago). */
static double late_turn_time(const gw_model *K, int k, const pace *gaits, double wanted, const double *value, const double *slope, double remaining,
                             double time) {
    double rest = wanted - value[TURN_ALPHA] - 0.5 * slope[TURN_ALPHA] * remaining;
    double needed = swing_time(gaits, k) * sqrt(fabs(rest) / (SWING_TURN * K->max_turn));
    return needed > LATE_TURN_MIN ? pymin(needed, pymax(LATE_MAX * gaits->step[k].duration - time, 0.0)) : 0.0;
}

/* The turns a swing at turn value and rate slope can end in remaining (at least least) without
 * turning faster than turn_within allows: a Hermite ending flat at the landing accelerates by
 * 6 (end - value - 2/3 slope remaining) / remaining^2 now and by 6 (end - value - 1/3 slope
 * remaining) / remaining^2 at the landing. */
static void turn_range(const gw_model *K, int k, const pace *gaits, double value, double slope, double remaining, double least, double range[2]) {
    double within = turn_within(K, k, gaits, pymax(remaining, least));
    double now = value + 2.0 / 3.0 * slope * remaining, landing = value + 1.0 / 3.0 * slope * remaining;
    double lo = pymax(now, landing) - within, hi = pymin(now, landing) + within;
    if (lo > hi) lo = hi = value + 0.5 * slope * remaining;
    range[0] = pymax(lo, -K->max_turn);
    range[1] = pymin(hi, K->max_turn);
}

int advance_one(const gw_model *K, gw_state *S, gw_scratch *work, long long i, double dt, double vx, double vz) {
    double raw = sqrt(vx * vx + vz * vz);
    double speed = clamp(raw, K->speed_lo, K->speed_hi);
    /* The input heading, and its sine and cosine (end_of_step's too): the velocity's direction. */
    double heading = raw > 1e-9 ? atan2(vx, vz) : S->velocity_heading[i];
    ground direction = {vx / raw, vz / raw};
    if (!(raw > 1e-9)) direction = (ground){sin(heading), cos(heading)};
    ground vel = {speed * direction.x, speed * direction.z};
    double freq = gait(K, GAIT_FREQ, speed); /* the lean's, the re-plan's and the corner test's */
    lean_spring(K, S, work, i, dt, speed, freq, heading);
    yaw lean = lean_yaw(S, i);
    S->clamped[i] = raw < K->speed_lo - 1e-9 || raw > K->speed_hi + 1e-9;
    S->velocity_heading[i] = heading;

    S->ideal[2 * i] += vel.x * dt;
    S->ideal[2 * i + 1] += vel.z * dt;
    double time = S->time[i] + dt;
    int k = (int)S->step[i];
    const double(*ev)[4] = K->events;
    /* Step switch where the time warp has reached T_OC. */
    double end_w = S->step_end[i];
    int switched = time >= end_w;
    int new_speed = fabs(speed - S->plan_speed[i]) > EPS_CHANGE;
    int new_heading = fabs(wrap_angle(heading - S->plan_heading[i])) > EPS_CHANGE;
    /* With the step switch due before the next frame, a re-plan could move the landing's targets
     * only within less than a frame (within MIN_GAP of the end, past it): the slopes that took,
     * carried over the switch, dropped the pelvis 12 mm for a frame on a 1.5 m circle at 60 fps.
     * The step lands as planned, and the switch plans the next one for the new input. */
    int last_frame = !switched && end_w - time < dt;
    if (!(switched || new_speed || new_heading) || last_frame) {
        S->time[i] = time;
        ground_filter(K, S, i, dt);
        return 0;
    }
    double *value = work->value, *slope = work->slope;
    ground origin = {S->origin[2 * i], S->origin[2 * i + 1]};
    double head = S->heading[i];
    pace gaits;
    double w_oc; /* where the new plan's time warp ends the step */
    if (switched) {
        curves_at(K, S, i, end_w, value, slope);
        double alpha = value[TURN_ALPHA];
        vec3 shift = sub(v3_at(K->next_anchor[k]), v3_at(K->anchor[k]));
        vec3 moved = rotate_y(head, rotate_y(alpha, v3(shift.x + value[TURN_D], shift.y, shift.z + value[SWING_Z])));
        ground new_origin = {origin.x + moved.x, origin.z + moved.z};
        gaits = pace_on(K, speed, freq, new_origin, direction, lean);
        int new_k = 1 - k;
        double remainder = time - end_w;
        ground ideal = {S->ideal[2 * i] - vel.x * remainder, S->ideal[2 * i + 1] - vel.z * remainder};
        course to = {speed, heading, direction};
        if (S->mode[i] == MODE_WALK) to = rejoin(K, new_k, speed, heading, direction, &gaits, new_origin, ideal);
        if (to.speed > speed) gaits = pace_on(K, to.speed, gait(K, GAIT_FREQ, to.speed), new_origin, to.direction, lean);
        /* The landing foot becomes the support foot: carry the pelvis and flexion curves over. */
        double *carried = work->carried, *carried_slope = work->carried_slope;
        for (int c = 0; c < NUM_CURVES; c++) carried[c] = carried_slope[c] = 0.0;
        carried[TAU] = ev[new_k][0];
        carried_slope[TAU] = slope[TAU];
        carried[ROOT_Z] = value[ROOT_Z] - value[SWING_Z];
        carried[ROOT_Y] = value[ROOT_Y];
        carried_slope[ROOT_Y] = slope[ROOT_Y];
        carried[ROOT_RY] = value[ROOT_RY];
        carried_slope[ROOT_RY] = slope[ROOT_RY];
        carried[FLEX_SUPPORT] = value[FLEX_SWING];
        carried_slope[FLEX_SUPPORT] = slope[FLEX_SWING];
        work->trailing_flex = walker_curves(S, i)[FLEX_SUPPORT];
        for (int a = 0; a < KNOTS; a++) work->trailing_flex.t[a] -= end_w;
        knots3 st = steady_tau(K, new_k, gaits.step[new_k], gaits.step[k]);
        put_knot(&work->cand, 0, st.t[0], st.x[0], slope[TAU], 1);
        for (int a = 1; a < 3; a++) put_knot(&work->cand, a, st.t[a], st.x[a], st.dx[a], 1);
        pack_knots(&work->cand, 3, &work->tau);
        w_oc = warp_end(K, new_k, work->tau.t, work->tau.x, work->tau.dx);
        const double any_turn[2] = {-K->max_turn, K->max_turn};
        plan(K, new_k, 0.0, carried, carried_slope, new_origin, head + alpha, origin, head, heading_yaw(S, i, 0), &work->trailing_flex, ideal, vel, &gaits, to.heading,
             to.direction, lean, any_turn, &work->tau, w_oc, walker_curves(S, i), &work->cand);
        S->step[i] = new_k;
        S->trailing_origin[2 * i] = origin.x;
        S->trailing_origin[2 * i + 1] = origin.z;
        S->origin[2 * i] = new_origin.x;
        S->origin[2 * i + 1] = new_origin.z;
        set_headings(S, i, head + alpha, head);
        S->time[i] = remainder;
        if (K->terrain.heights) ground_switch(K, S, i, new_origin, head + alpha, new_k);
    } else {
        /* Re-plan from now (Table 4): the input changed. The time warp, retimed, and the
         * trailing foot's flexion, kept, are planned where they are. */
        curves_at(K, S, i, time, value, slope);
        value[TAU] = pymin(value[TAU], ev[k][3] - 1e-6);
        /* A new speed asked for once the swing foot is coming down (past feet adjacent) keeps this
         * step's landing, where and when: the step switch plans the next step at the new speed
         * from this one's value and slope (section 4.4's re-planning), as stand.c's braking step
         * lets a swing foot coming down land. Re-planned with a few frames left, the landing moved
         * by the steps' difference in length and the swing toe jumped (online, 1.3 to 0.6 m/s, a
         * pop ratio of 4.5 on the bundled walk and up to 6.6 on the shared clips). A turn asked
         * for then is still re-planned, at the speed the step was planned for. */
        if (new_speed && S->mode[i] == MODE_WALK && value[TAU] >= ev[k][2]) {
            if (!new_heading) {
                S->time[i] = time;
                ground_filter(K, S, i, dt);
                return 0;
            }
            speed = S->plan_speed[i];
            freq = gait(K, GAIT_FREQ, speed);
            new_speed = 0;
        }
        gaits = pace_on(K, speed, freq, origin, direction, lean);
        curve_knots *curves = walker_curves(S, i);
        /* A corner (the input heading turning faster than the walker can, or a turn a corner left
         * to the next step) met late in the swing: the landing waits as long as the rest of the
         * turn takes (as far as the time warp can be slowed), and the swing turns as far as it
         * can by then; the next step takes the rest. A re-plan for a new speed does not hurry a
         * turn either. Starts and stops plan their own steps (stand.c); a walker fallen behind its
         * path (BEHIND_MAX) turns at once. */
        int smoothing = (S->mode[i] == MODE_WALK || S->mode[i] == MODE_RAMP) &&
                        within_distance(S->ideal[2 * i] - origin.x, S->ideal[2 * i + 1] - origin.z, BEHIND_MAX * gaits.step[k].length);
        double planned = knots_x(S, i, TURN_ALPHA)[last_valid_knot(knots_t(S, i, TURN_ALPHA))];
        int cornered = smoothing && (fabs(wrap_angle(heading - S->plan_heading[i])) > CORNER_RATE * max_turn_rate(K, S, i, freq) * dt ||
                                   fabs(clamp(wrap_angle(S->plan_heading[i] - head), -K->max_turn, K->max_turn) - planned) > 1e-9);
        double turning = smoothing ? late_turn_time(K, k, &gaits, clamp(wrap_angle(heading - head), -K->max_turn, K->max_turn), value, slope,
                                                  end_w - time, time)
                                 : 0.0;
        int late = cornered && end_w - time < turning;
        if (new_speed || late)
            retime(K, k, time, value, slope, speed, &gaits, late ? turning : pymin(turning, end_w - time),
                   steady_share(S, i, speed), &work->cand, &curves[TAU]);
        ground trailing = {S->trailing_origin[2 * i], S->trailing_origin[2 * i + 1]};
        ground ideal = {S->ideal[2 * i], S->ideal[2 * i + 1]};
        /* Unless retimed, the warp is the one whose end end_w is. */
        w_oc = new_speed || late ? warp_end(K, k, curves[TAU].t, curves[TAU].x, curves[TAU].dx) : end_w;
        double turn[2] = {-K->max_turn, K->max_turn};
        if (cornered || turning > 0.0) turn_range(K, k, &gaits, value[TURN_ALPHA], slope[TURN_ALPHA], w_oc - time, LATE_TURN_MIN, turn);
        /* A walker off its path keeps heading back to it (its speed stays the one planned): the
         * ideal at the step's start, as the switch had it, walked on at the input's velocity. */
        ground ideal_then = {ideal.x - vel.x * time, ideal.z - vel.z * time};
        course to = {speed, heading, direction};
        if (S->mode[i] == MODE_WALK) to = rejoin(K, k, speed, heading, direction, &gaits, origin, ideal_then);
        plan(K, k, time, value, slope, origin, head, trailing, S->trailing_heading[i], heading_yaw(S, i, 1), &curves[FLEX_TRAILING], ideal, vel, &gaits, to.heading,
             to.direction, lean, turn, &curves[TAU], w_oc, curves, &work->cand);
        S->time[i] = time;
    }
    S->step_end[i] = w_oc;
    S->plan_speed[i] = speed;
    S->plan_heading[i] = heading;
    ground_filter(K, S, i, dt);
    return switched;
}
