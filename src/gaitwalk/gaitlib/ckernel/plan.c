/* Planning a step: the warp curves' knots from the gait functions and the walker's input.
 *
 * retime()             Table 4 and equation 1: a new time warp from now for a new speed.
 * end_of_step()        where the step ends: the turn, the pelvis target kept within reach, the landing.
 * swing_at_lift_off()  where the swing foot starts, C1 with the trailing foot.
 * plan_step()          every curve from now to a given end (Tables 2-4, the turn of section 4.4):
 *                      the pelvis's height, swivel and forward offset, the swing foot and the flexion
 *                      (and, on terrain, the landing and the swing's ground: terrain.c).
 * plan()               a walking step: plan_step() to the end end_of_step() gives.
 * The steady gait (Table 2) is gait.h's; knots are gathered and packed by knots.h. */
#include "gait.h"
#include "knots.h"
#include "model.h"

/* Re-plan the time warp tau of step k from w_c for a new speed (Tables 2 and 4, equation 1),
 * keeping its value and slope now, and leaving at least min_remaining to T_OC, and at least
 * steady_share of the time the new steady gait takes from here, where the pinned rate lets the
 * warp stay monotone. */
void retime(const gw_model *K, int k, double w_c, const double *value, const double *slope, double speed, const pace *gaits, double min_remaining,
            double steady_share, candidates *cand, curve_knots *tau) {
    const double(*ev)[4] = K->events;
    double t_c = value[TAU];
    double rate = pymax(slope[TAU], 1e-3);
    steady_gait now = gaits->step[k];
    double length = now.length;
    double ev_ot = ev[k][1], ev_fa = ev[k][2], ev_oc = ev[k][3];
    knots3 st = steady_tau(K, k, now, gaits->step[1 - k]);
    double w_steady_c = hermite_invert(st.t, st.x, st.dx, 3, t_c);
    int before_ot = t_c < ev_ot - 1e-9;
    double remaining_steady = st.t[2] - w_steady_c;
    double remaining;
    if (t_c < ev_fa) { /* equation 1, before feet adjacent: the distance left over the new speed */
        double root_now = ch(K, seg_at(K, t_c), 4 * K->joints + CH_ROOT + 2) - K->anchor[k][2] + value[ROOT_Z];
        double root_goal = K->root_end[k][2] + K->beta_p[k] * (length - K->step_length[k]);
        remaining = pymax(root_goal - root_now, 0.0) / pymax(speed, 1e-6);
    } else { /* after: the steady gait's own time to T_OC */
        remaining = remaining_steady;
    }
    /* Keep the re-planned step within reach of the steady one: the heuristic is a heuristic. */
    remaining = pymax(pymin(pymax(remaining, steady_share * remaining_steady), 2.0 * remaining_steady + MIN_GAP), min_remaining);
    double w_oc_new = w_c + pymax(remaining, 2 * MIN_GAP);
    double w_ot_new = pymin(pymax(st.t[1] + (w_c - w_steady_c), w_c + MIN_GAP), w_oc_new - MIN_GAP);
    /* Monotone: the pinned current rate must stay within 3x each segment's secant. */
    double sec_1;
    if (before_ot) {
        w_ot_new = pymin(w_ot_new, w_c + 3.0 * (ev_ot - t_c) / rate);
        w_oc_new = pymax(w_oc_new, w_ot_new + MIN_GAP);
        sec_1 = (ev_ot - t_c) / (w_ot_new - w_c);
    } else {
        w_oc_new = pymin(w_oc_new, w_c + 3.0 * (ev_oc - t_c) / rate);
        sec_1 = (ev_oc - t_c) / (w_oc_new - w_c);
    }
    double sec_2 = (ev_oc - ev_ot) / pymax(w_oc_new - w_ot_new, MIN_GAP);
    double ot_slope = pymin(pymax(harmonic(sec_1, sec_2), 0.0), 3.0 * pymin(sec_1, sec_2));
    double end_slope = pymin(pymax(st.dx[2], 0.0), 3.0 * (before_ot ? sec_2 : sec_1));
    put_knot(cand, 0, w_c, t_c, rate, 1);
    put_knot(cand, 1, w_ot_new, ev_ot, ot_slope, before_ot);
    put_knot(cand, 2, w_oc_new, ev_oc, end_slope, 1);
    pack_knots(cand, 3, tau);
}

/* Where the trailing foot really is where the clip has the swing foot at lift-off (later: at
 * LIFT_OFF_EPS after it), as an offset of the swing ankle from the clip's in the current step space. */
static vec3 swing_offset(const gw_model *K, int k, int later, ground trailing_origin, yaw trailing_heading, double flex, ground origin,
                         double heading) {
    vec3 held = held_foot(K, K->held_lift_off[k][later], trailing_origin, trailing_heading, flex, 1 - k).ankle;
    vec3 clip_ankle = sub(K->lift_off_feet[k][later].ankle, v3_at(K->anchor[k]));
    return sub(rotate_y(-heading, sub(held, v3(origin.x, 0.0, origin.z))), clip_ankle);
}

/* Where a walking step ends (model.h's step_end), from the ideal position and the input
 * (target_direction: the sine and cosine of target_heading, which the caller's velocity took);
 * the step turns by no less than turn_range[0] and no more than turn_range[1]. */
step_end end_of_step(const gw_model *K, int k, double length, double w_remaining, ground origin, double heading, ground ideal,
                            ground velocity, double target_heading, ground target_direction, yaw lean, const double turn_range[2]) {
    step_end e;
    /* Where the pelvis must be at the end of the step: the ideal position then, plus the clip's own
     * offset from its line of travel (zero every second step). */
    double off_x = K->end_offset[k][0], off_z = K->end_offset[k][1];
    double c = target_direction.z, s = target_direction.x;
    double target_x = ideal.x + velocity.x * w_remaining + (c * off_x + s * off_z);
    double target_z = ideal.z + velocity.z * w_remaining + (-s * off_x + c * off_z);
    double turn = wrap_angle(target_heading - heading);
    set_turn(&e, clamp(turn, turn_range[0], turn_range[1]));
    /* Into the turned step's space: unless the turn is clamped, heading + alpha is the target heading. */
    vec3 to_target = v3(target_x - origin.x, 0.0, target_z - origin.z);
    vec3 local = e.alpha == turn ? v3(c * to_target.x - s * to_target.z, 0.0, s * to_target.x + c * to_target.z) : rotate_y(-(heading + e.alpha), to_target);
    /* A target the legs cannot reach (a reversal, a 180-degree turn in one frame) would have the IK
     * drag a planted foot: keep the pelvis between the feet and at most MAX_LATERAL step lengths
     * aside (normal paths stay well inside: a 90-degree corner takes 0.26), and let the next steps
     * catch up with the ideal position instead. */
    double root_target_z = pymin(pymax(local.z, 0.0), 1.5 * K->beta_p[k] * length);
    /* The lean swings the pelvis about the line of travel on the ground; place the line so the
     * leaning pelvis, not the upright one, meets the target. */
    double lateral = local.x - K->root_end[k][0] - K->root_end[k][1] * lean.s;
    e.lateral = clamp(lateral, -MAX_LATERAL * length, MAX_LATERAL * length);
    /* The landing: the steady step, corrected toward where the pelvis target puts it by only
     * LANDING_GAIN of the difference. Placed to put the pelvis at its forward bias exactly, a
     * step's error came back from the next one times (1 - beta) / beta: about 1 for a clip's bias
     * of one half, more below it, so a disturbance (a turn, a speed change) went on as long and
     * short steps in turn, and grew on uneven clips (CMU's went 0.8 / 0.8 m to 0.4 / 1.2 m at
     * 1.9 m/s). The pelvis still meets its target: ROOT_Z takes what the landing does not. */
    double placed = root_target_z / K->beta_p[k];
    e.landing = clamp(length + LANDING_GAIN * (placed - length), 0.5 * length, 1.5 * length);
    e.root_z = root_target_z - K->root_end[k][2];
    e.swing_x = e.swing_y = e.swing_dz = 0.0;
    e.place_at = 1.0;
    return e;
}

/* The swing foot at lift-off (T_OT at w_ot under the time warp tau): where the trailing foot
 * really is then and how it moves then (a finite difference over a short clip-time step eps), so
 * the swing curves start C1; and the trailing foot's flexion then. Once lifted (not before_ot),
 * the swing curves start from their own value and slope now instead: the offsets are zero. */
typedef struct { vec3 offset, offset_slope; hermite_vs flex; } lift_off;

static lift_off swing_at_lift_off(const gw_model *K, int k, int before_ot, double w_ot, const curve_knots *tau, const curve_knots *trailing_flex,
                                  ground trailing_origin, yaw trailing, ground origin, double heading) {
    lift_off r;
    r.flex = hermite_at(trailing_flex->t, trailing_flex->x, trailing_flex->dx, KNOTS, w_ot);
    r.offset = r.offset_slope = v3(0.0, 0.0, 0.0);
    if (before_ot) {
        double tau_rate_ot = pymax(hermite_at(tau->t, tau->x, tau->dx, KNOTS, w_ot).slope, 1e-3);
        double eps = LIFT_OFF_EPS;
        r.offset = swing_offset(K, k, 0, trailing_origin, trailing, r.flex.value, origin, heading);
        vec3 offset_eps = swing_offset(K, k, 1, trailing_origin, trailing, r.flex.value + r.flex.slope * eps / tau_rate_ot, origin,
                                       heading);
        r.offset_slope = scale(sub(offset_eps, r.offset), tau_rate_ot / eps);
    }
    return r;
}

/* How far to lower the pelvis (root, step space) so that each leg counted (bearing) reaches its
 * ankle as pose.c's reach limit would have it (eased_reach: up to the clip's own leg then, eased
 * beyond, between ease's bounds: the model's clip_ease), hips being each hip's place less the pelvis. Planned into the pelvis's height (ROOT_Y,
 * C1) at the step's landing and first extreme, a step longer than the legs were built for brings
 * the pelvis down ahead of the feet's reach; the runtime reach limit (pose.c's reach_drop), which
 * sees the legs only as they reach, dropped it in the last frames of a swing, after snapping the
 * knee straight. Zero at the clip's own step. */
static double drop_for_reach(vec3 root, const double hips[2][3], const vec3 ankles[2], const double bearing[2], const double ease[2][2]) {
    double drop = 0.0;
    for (int leg = 0; leg < 2; leg++) {
        if (bearing[leg] <= 0.0) continue;
        vec3 delta = sub(add(root, v3_at(hips[leg])), ankles[leg]);
        double reach = eased_toward(norm(delta), ease[leg][0], ease[leg][1]), horizontal2 = delta.x * delta.x + delta.z * delta.z;
        drop = pymax(drop, bearing[leg] * (delta.y - sqrt(pymax(reach * reach - horizontal2, 0.0))));
    }
    return drop;
}

/* A clip foot's ankle in step k's space. */
static vec3 step_ankle(const gw_model *K, int k, const foot *f) { return sub(f->ankle, v3_at(K->anchor[k])); }

/* Step k's support foot at its landing (T_OC), less its anchor, pitched by flex. */
static foot landing_support(const gw_model *K, int k, double flex) {
    foot clip = K->support_landed[k].at;
    vec3 axis = K->support_landed[k].axis;
    return K->events[k][3] > K->foot_flat[k][1] ? rolled_foot(clip, axis, flex, K->foot_ankle[k][1], K->heel_clear) : flex_foot(clip, axis, flex, 0);
}

/* How far step k's support foot is pitched at a landing that long (plan_step's flex_landing). */
static double landing_flex(const gw_model *K, int k, double landing) {
    return (gait(K, GAIT_FLEXION, landing) - K->flexion_at_clip[k]) * K->flexion_ratio[k][1];
}

/* Step k's support ankle at a landing that long: derive_landings' samples, linearly between them
 * (within 0.2 mm of the foot itself on every shared clip), beyond them the foot itself. */
static vec3 landing_support_ankle(const gw_model *K, int k, double landing) {
    double at = landing / K->max_step_length[k] * LANDING_SAMPLES;
    if (!(at >= 0.0 && at <= LANDING_SAMPLES)) return landing_support(K, k, landing_flex(K, k, landing)).ankle;
    int n = (int)pymin(at, LANDING_SAMPLES - 1);
    vec3 a = v3_at(K->landing_support[k][n]), b = v3_at(K->landing_support[k][n + 1]);
    return add(a, scale(sub(b, a), at - n));
}

/* drop_for_reach at the landing (T_OC): the pelvis root_y and root_z along the walk and lateral
 * aside from the clip's in the swing space turned by alpha (unturn: -alpha's sine and cosine),
 * the support ankle there (support, in the step's space: taken as it was, unturned, a turn's
 * support leg was reached for as if the pelvis had not turned over it), the landing ankle swing
 * from the clip's. */
static double landing_drop(const gw_model *K, int k, double root_y, double root_z, double lateral, sin_cos_pair unturn, vec3 support, vec3 swing) {
    vec3 ankles[2];
    ankles[k] = rotate_y_by(unturn, support); /* into the swing space, turned by alpha, which the pelvis and the landing foot are in */
    ankles[1 - k] = add(K->landed_ankle[k], swing);
    double bearing[2];
    bearing[k] = K->landing_bearing[k];
    bearing[1 - k] = 1.0;
    return drop_for_reach(add(v3_at(K->root_end[k]), v3(lateral, root_y, root_z)), K->step_hips[k][1], ankles, bearing, K->clip_ease[k][1]);
}

/* landing_drop of a walking step's end e (its pelvis height offset taken as the clip's), the walker
 * at origin facing heading. On terrain, with its feet on their ground: the support foot on its
 * own (support_lift, ground_under's lift), the landing foot on the ground under it (landing_ground),
 * and the pelvis over them as ground_filter will have it then (landing_pelvis_ground). */
static double end_drop(const gw_model *K, int k, const step_end *e, ground origin, double heading, double support_lift) {
    vec3 swing = v3(e->swing_x + e->lateral, e->swing_y, e->landing - K->step_length[k] + e->swing_dz);
    double root_y = 0.0;
    if (K->terrain.heights) {
        double landing_lift = landing_ground(K, k, e->landing, e->lateral, e->alpha, origin, heading).lift;
        root_y = landing_pelvis_ground(K, k, support_lift, landing_lift) - support_lift;
        swing.y += landing_lift - support_lift;
    }
    return landing_drop(K, k, root_y, e->root_z, e->lateral, e->unturn, landing_support_ankle(K, k, e->landing), swing);
}

/* e as the steady step of that length takes it: landing that long, without lateral shift, the
 * pelvis at the clip's bias between the feet. */
static step_end steady_end(const gw_model *K, int k, double length, const step_end *e) {
    step_end steady = *e;
    steady.landing = length;
    steady.lateral = 0.0;
    steady.root_z = K->beta_p[k] * length - K->root_end[k][2];
    return steady;
}

void derive_landings(gw_model *K) {
    for (int k = 0; k < 2; k++) {
        K->landing_bearing[k] = foot_bearing(K, k, foot_minus(K->landing_feet[k][k], v3_at(K->anchor[k])));
        for (int n = 0; n <= LANDING_SAMPLES; n++)
            v3_put(K->landing_support[k][n], landing_support(K, k, landing_flex(K, k, n * K->max_step_length[k] / LANDING_SAMPLES)).ankle);
    }
}

/* The steady step's end of e with share of e's correction toward its pelvis target (its landing,
 * lateral shift and pelvis offset off the steady step's). */
static step_end corrected(const step_end *steady, const step_end *e, double share) {
    step_end c = *steady;
    c.landing = steady->landing + share * (e->landing - steady->landing);
    c.lateral = share * e->lateral;
    c.root_z = steady->root_z + share * (e->root_z - steady->root_z);
    return c;
}

/* A step's correction toward its pelvis target, scaled down as far as the legs need to reach the
 * landing with the pelvis at most REACH_SLACK lower than the steady step has it (each on the ground
 * it lands on); the next steps take the rest. Taken whole, the step after a corner met late in a
 * swing (it turns what the swing could not, from a foot landed past the corner) landed 90 cm from
 * the support foot (steady 69) and the bundled walk's pelvis came down 15-22 cm; CesiumMan's, at
 * the waypoints' first corner, 38 cm. The share is found by regula falsi (Illinois) between the
 * steady step and the whole correction, up to REACH_ROUNDS drops, the last share found within
 * reach kept once its drop is within REACH_TOLERANCE of the limit: the drop grows smoothly with
 * the share, and the bisection this replaces took 12 drops a re-plan of a walker out of reach
 * (800 turning walkers: 43 % more instructions a frame, half their re-plans out of reach). */
#define REACH_SLACK 0.03
#define REACH_TOLERANCE 0.001
#define REACH_ROUNDS 12
static void within_reach(const gw_model *K, int k, double length, ground origin, double heading, step_end *e) {
    double support_lift = K->terrain.heights ? ground_under(K, origin, heading, k).lift : 0.0;
    double drop = end_drop(K, k, e, origin, heading, support_lift);
    /* A drop is never below zero, so one within REACH_SLACK is within the limit: most are, and
     * the steady step's drop need not be found. */
    if (drop <= REACH_SLACK) return;
    step_end steady = steady_end(K, k, length, e);
    double limit = end_drop(K, k, &steady, origin, heading, support_lift) + REACH_SLACK;
    double lo = 0.0, hi = 1.0, over_lo = -REACH_SLACK, over_hi = drop - limit;
    if (over_hi <= 0.0) return;
    int moved = 0; /* which end the last round moved: -1 the low, 1 the high (twice the same: Illinois halves the other's) */
    for (int n = 0; n < REACH_ROUNDS; n++) {
        double share = lo - over_lo * (hi - lo) / (over_hi - over_lo);
        step_end trial = corrected(&steady, e, share);
        double over = end_drop(K, k, &trial, origin, heading, support_lift) - limit;
        if (over > 0.0) {
            hi = share;
            over_hi = over;
            if (moved == 1) over_lo *= 0.5;
            moved = 1;
        } else {
            lo = share;
            over_lo = over;
            if (moved == -1) over_hi *= 0.5;
            moved = -1;
            if (over >= -REACH_TOLERANCE) break;
        }
    }
    *e = corrected(&steady, e, lo);
}

/* drop_for_reach at the step's first pelvis extreme (world time w, offset up root_y): the pelvis
 * where the curves out (ROOT_Z, the turn) put it; the trailing foot, while it is still down, where
 * it is held (trailing_foot at its flexion then). */
static double extreme_drop(const gw_model *K, int k, double w, double root_y, const curve_knots *out, const curve_knots *trailing_flex,
                           ground trailing_origin, yaw trailing_heading, ground origin, double heading) {
    vec3 root = sub(v3_at(K->extreme_root[k]), v3_at(K->anchor[k]));
    root.y += root_y;
    root.z += hermite_at(out[ROOT_Z].t, out[ROOT_Z].x, out[ROOT_Z].dx, KNOTS, w).value;
    root.x += hermite_at(out[TURN_D].t, out[TURN_D].x, out[TURN_D].dx, KNOTS, w).value;
    sin_cos_pair turn = sin_cos_of(hermite_at(out[TURN_ALPHA].t, out[TURN_ALPHA].x, out[TURN_ALPHA].dx, KNOTS, w).value);
    double hips[2][3];
    for (int leg = 0; leg < 2; leg++) v3_put(hips[leg], rotate_y_by(turn, v3_at(K->step_hips[k][0][leg])));
    vec3 ankles[2];
    ankles[k] = step_ankle(K, k, &K->extreme_feet[k][k]);
    double bearing[2];
    bearing[k] = foot_bearing(K, k, foot_minus(K->extreme_feet[k][k], v3_at(K->anchor[k])));
    int trailing_down = K->extremes[k][0] < K->events[k][1];
    bearing[1 - k] = trailing_down ? foot_bearing(K, 1 - k, foot_minus(K->extreme_feet[k][1 - k], v3_at(K->anchor[1 - k]))) : 0.0;
    if (trailing_down) {
        double flex = hermite_at(trailing_flex->t, trailing_flex->x, trailing_flex->dx, KNOTS, w).value;
        vec3 held = held_foot(K, K->held_extreme[k], trailing_origin, trailing_heading, flex, 1 - k).ankle;
        ankles[1 - k] = rotate_y(-heading, sub(held, v3(origin.x, 0.0, origin.z)));
    } else {
        ankles[1 - k] = ankles[k];
    }
    return drop_for_reach(rotate_y_by(turn, root), hips, ankles, bearing, K->clip_ease[k][0]);
}

/* Step k's pelvis height offset (ROOT_Y) at its landing (T_OC, at w_oc), value and slope: its
 * second extreme (ext_value_1 at w_ext_1) extended periodically toward the next step's first (both
 * steps at gaits' steady gait), lowered as far as the legs need to reach the landing e puts
 * (landing_drop; the support foot pitched by flex_landing). */
static hermite_vs landing_root_y(const gw_model *K, int k, const pace *gaits, double w_ext_1, double ext_value_1, double w_oc, const step_end *e,
                                 double flex_landing) {
    steady_gait next = gaits->step[1 - k];
    knots3 nt = steady_tau(K, 1 - k, next, gaits->step[k]);
    double w_next_ext = w_oc + hermite_invert(nt.t, nt.x, nt.dx, 3, K->extremes[1 - k][0]);
    /* The next step's first extreme, as that step will plan it: its own offsets from its clip step
     * at its steady length (this step's would differ by the two clip steps' unevenness). */
    double next_value = K->is_apex[1 - k][0] ? gait(K, GAIT_APEX, next.length) - K->apex_at_clip[1 - k]
                                             : gait(K, GAIT_NADIR, next.length) - K->nadir_at_clip[1 - k];
    double y_t[2] = {w_ext_1, pymax(w_next_ext, w_ext_1 + MIN_GAP)}, y_x[2] = {ext_value_1, next_value}, y_dx[2] = {0.0, 0.0};
    hermite_vs y = hermite_at(y_t, y_x, y_dx, 2, w_oc);
    vec3 swing = v3(e->swing_x + e->lateral, e->swing_y, e->landing - K->step_length[k] + e->swing_dz);
    y.value -= landing_drop(K, k, y.value, e->root_z, e->lateral, e->unturn, landing_support(K, k, flex_landing).ankle, swing);
    return y;
}

/* landing_root_y of a fresh steady step: its steady time warp (steady_tau) and its steady end
 * (steady_end: landing that long, no lateral shift, the pelvis at the clip's bias). */
hermite_vs steady_landing_root_y(const gw_model *K, int k, const pace *gaits) {
    steady_gait now = gaits->step[k];
    knots3 st = steady_tau(K, k, now, gaits->step[1 - k]);
    double w_oc = hermite_invert(st.t, st.x, st.dx, 3, K->events[k][3] - 1e-9);
    double w_ext_1 = K->events[k][0] < K->extremes[k][1] ? hermite_invert(st.t, st.x, st.dx, 3, K->extremes[k][1]) : 0.0;
    double ext_value_1 = K->is_apex[k][1] ? gait(K, GAIT_APEX, now.length) - K->apex_at_clip[k] : gait(K, GAIT_NADIR, now.length) - K->nadir_at_clip[k];
    step_end fresh = {0};
    set_turn(&fresh, 0.0);
    step_end e = steady_end(K, k, now.length, &fresh);
    return landing_root_y(K, k, gaits, w_ext_1, ext_value_1, w_oc, &e, landing_flex(K, k, now.length));
}

/* A swing curve: from lift-off (or now, once lifted) to end at landing, flat there. */
static void swing_curve(curve_knots *out, int curve, int before_ot, double w_ot, double w_c, double w_oc, double start, double start_slope, double end,
                        const double *value, const double *slope) {
    if (before_ot)
        two_knots(&out[curve], w_ot, start, start_slope, w_oc, end, 0.0);
    else
        two_knots(&out[curve], w_c, value[curve], slope[curve], w_oc, end, 0.0);
}

/* New knots out (t, x, dx per curve) for every curve from the current configuration: step k at
 * w_c under the time warp tau (which reaches T_OC at w_oc: warp_end), every curve's value and
 * slope now and the walker's placement, to the step's end; the steady gait of gaits' speed times
 * the next step. trailing_yaw is yaw_of trailing_heading (the walker's heading_yaw, kept in its
 * state), trailing_flex the trailing foot's flexion curve; cand is scratch. On flat
 * ground the GROUND_* curves are not planned (terrain.c's flat_ground_curves: zero, never read). */
void plan_step(const gw_model *K, int k, double w_c, const double *value, const double *slope, ground origin, double heading,
               ground trailing_origin, double trailing_heading, yaw trailing_yaw, const curve_knots *trailing_flex, const step_end *end_in, const pace *gaits,
               const curve_knots *tau, double w_oc, curve_knots *out, candidates *cand) {
    const double(*ev)[4] = K->events;
    double t_c = value[TAU];
    steady_gait now = gaits->step[k];
    steady_gait next = gaits->step[1 - k];
    double length = now.length;
    double length_clip = K->step_length[k];
    double ev_ot = ev[k][1];
    int before_ot = t_c < ev_ot - 1e-9;
    if (tau != &out[TAU]) out[TAU] = *tau; /* a plan made in place keeps its walker's (advance_one) */
    const double *tau_t = out[TAU].t, *tau_x = out[TAU].x, *tau_dx = out[TAU].dx;
    double w_ot = before_ot ? hermite_invert(tau_t, tau_x, tau_dx, KNOTS, ev_ot) : w_c;
    double flat_from = K->foot_flat[k][0], flat_to = K->foot_flat[k][1];
    int before_flat = t_c < flat_from;
    int before_heel_off = t_c < flat_to;
    double w_flat = before_flat ? hermite_invert(tau_t, tau_x, tau_dx, KNOTS, flat_from) : w_c;
    double w_heel_off = before_heel_off ? hermite_invert(tau_t, tau_x, tau_dx, KNOTS, flat_to) : w_c;

    step_end end = *end_in;
    foot_ground land = {0};
    vec3 landing_shift = v3(0.0, 0.0, 0.0); /* what the ground adds to the landing ankle (the GROUND_* curves' ends) */
    if (K->terrain.heights) {
        end.landing = ground_landing(K, k, end.landing, length, end.lateral, end.alpha, origin, heading, &land);
        landing_shift.y = land.lift;
        if (end.swing_x != 0.0 || end.swing_y != 0.0 || end.swing_dz != 0.0) {
            /* A closing foot comes down flat where it stands, not on the clip's heel strike (the
             * landing ground's pivot): on the ground as a foot standing there is. Lifted as a heel
             * strike is, it stood 6-7 mm low on an 8 degree ramp. */
            vec3 swing = v3(end.swing_x + end.lateral, end.swing_y, end.landing - length_clip + end.swing_dz);
            vec3 at = rotate_y(heading + end.alpha, add(K->landed_ankle[k], swing));
            vec3 ankle = v3(origin.x + at.x, at.y, origin.z + at.z);
            land = ground_standing(K, ankle, heading + end.alpha, 1 - k);
            landing_shift = sub(on_ground(&land, ankle), ankle);
        }
    }
    double landing = end.landing;
    double flex_gain = gait(K, GAIT_FLEXION, landing) - K->flexion_at_clip[k];
    double swivel_scale = gait(K, GAIT_SWIVEL, landing) / pymax(K->swivel_at_clip[k], 1e-9);
    double apex = gait(K, GAIT_APEX, landing) - K->apex_at_clip[k];
    double nadir = gait(K, GAIT_NADIR, landing) - K->nadir_at_clip[k];

    /* Pelvis height: nadir and apex, then the value at T_OC from extending them periodically. */
    double ext_0 = K->extremes[k][0], ext_1 = K->extremes[k][1];
    double ext_value_0 = K->is_apex[k][0] ? apex : nadir;
    double ext_value_1 = K->is_apex[k][1] ? apex : nadir;
    int before_ext_0 = t_c < ext_0, before_ext_1 = t_c < ext_1;
    double w_ext_0 = before_ext_0 ? hermite_invert(tau_t, tau_x, tau_dx, KNOTS, ext_0) : w_c;
    double w_ext_1 = before_ext_1 ? hermite_invert(tau_t, tau_x, tau_dx, KNOTS, ext_1) : w_c;

    lift_off swing = swing_at_lift_off(K, k, before_ot, w_ot, &out[TAU], trailing_flex, trailing_origin, trailing_yaw, origin, heading);
    double yaw_ot = wrap_angle(trailing_heading - heading);

    two_knots(&out[ROOT_Z], w_c, value[ROOT_Z], slope[ROOT_Z], w_oc, end.root_z, 0.0);
    two_knots(&out[ROOT_RY], w_c, value[ROOT_RY], slope[ROOT_RY], w_oc, swivel_scale, 0.0);
    /* The swing foot and the turn: SWING_X .. TURN_D, then FLEX_SWING. */
    const int curves[7] = {SWING_X, SWING_Y, SWING_Z, SWING_YAW, TURN_ALPHA, TURN_D, FLEX_SWING};
    const double starts[7] = {swing.offset.x, swing.offset.y, swing.offset.z, yaw_ot, 0.0, 0.0, swing.flex.value};
    const double start_slopes[7] = {swing.offset_slope.x, swing.offset_slope.y, swing.offset_slope.z, 0.0, 0.0, 0.0, swing.flex.slope};
    /* The swing foot lands flexed no flatter than the clip's is at its foot flat (landing_turn): the
     * support foot takes that flexion out by then, and taking out more turned its toe back up
     * (bandai2 masculine at 0.5 m/s, whose foot flat is a quarter frame after its landing: 9 degrees
     * in a 60 fps frame, the toe 8 mm up at the landing). */
    double flex_end = pymin(flex_gain * K->flexion_ratio[k][2], K->landing_turn[1 - k]);
    const double ends[7] = {end.swing_x, end.swing_y, landing - length_clip + end.swing_dz, 0.0, end.alpha, end.lateral, flex_end};
    for (int j = 0; j < 7; j++)
        swing_curve(out, curves[j], before_ot, w_ot, w_c, w_oc, starts[j], start_slopes[j], ends[j], value, slope);
    /* The pelvis's height, lowered where the legs need it at the first extreme and the landing
     * (drop_for_reach), from where the pelvis, the turn and the feet are planned to be then. */
    double flex_landing = flex_gain * K->flexion_ratio[k][1];
    double drop_0 = before_ext_0 ? extreme_drop(K, k, w_ext_0, ext_value_0, out, trailing_flex, trailing_origin, trailing_yaw, origin, heading)
                                 : 0.0;
    hermite_vs y_end = landing_root_y(K, k, gaits, w_ext_1, ext_value_1, w_oc, &end, flex_landing);
    put_knot(cand, 0, w_c, value[ROOT_Y], slope[ROOT_Y], 1);
    /* A nadir is the pelvis's lowest: a step begun lower than its nadir's offset (a long step's
     * landing lowered for the legs' reach, drop_oc, carried over the switch) holds it there, rather
     * than rising out of the landing's drop into the nadir within a frame or two (2.0 m/s: 8.2 mm
     * in the 18 ms between them, every step). Offsets, so the clip's own speed keeps the clip's. */
    double first_y = K->is_apex[k][0] ? ext_value_0 - drop_0 : pymin(ext_value_0 - drop_0, value[ROOT_Y]);
    put_knot(cand, 1, w_ext_0, first_y, 0.0, before_ext_0);
    put_knot(cand, 2, w_ext_1, ext_value_1, 0.0, before_ext_1);
    put_knot(cand, 3, w_oc, y_end.value, y_end.slope, 1);
    pack_knots(cand, 4, &out[ROOT_Y]);
    put_knot(cand, 0, w_c, value[FLEX_SUPPORT], slope[FLEX_SUPPORT], 1);
    put_knot(cand, 1, w_flat, 0.0, 0.0, before_flat);
    put_knot(cand, 2, w_heel_off, 0.0, 0.0, before_heel_off);
    put_knot(cand, 3, w_oc, flex_landing, 0.0, 1);
    put_knot(cand, 4, w_oc + next.ds * next.duration, flex_gain, 0.0, 1);
    pack_knots(cand, 5, &out[FLEX_SUPPORT]);
    if (trailing_flex != &out[FLEX_TRAILING]) out[FLEX_TRAILING] = *trailing_flex;
    if (K->terrain.heights)
        ground_plan(K, k, w_c, value, slope, w_ot, w_oc, before_ot, &land, landing_shift, origin, heading, end.place_at, trailing_origin, trailing_heading, trailing_flex, out, cand);
}

/* A walking step: every curve from now (plan_step) to where end_of_step() puts the step's end
 * (tau reaches T_OC at w_oc). */
void plan(const gw_model *K, int k, double w_c, const double *value, const double *slope, ground origin, double heading, ground trailing_origin,
          double trailing_heading, yaw trailing_yaw, const curve_knots *trailing_flex, ground ideal, ground velocity, const pace *gaits, double target_heading,
          ground target_direction, yaw lean, const double turn_range[2], const curve_knots *tau, double w_oc, curve_knots *out, candidates *cand) {
    step_end end = end_of_step(K, k, gaits->step[k].length, w_oc - w_c, origin, heading, ideal, velocity, target_heading, target_direction, lean,
                               turn_range);
    within_reach(K, k, gaits->step[k].length, origin, heading, &end);
    plan_step(K, k, w_c, value, slope, origin, heading, trailing_origin, trailing_heading, trailing_yaw, trailing_flex, &end, gaits, tau, w_oc, out, cand);
}
