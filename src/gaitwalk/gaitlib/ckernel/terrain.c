/* Walking on the ground of K->terrain (issue 16): the flat-ground walk of the other files, carried
 * onto the surface. Nothing here runs without a terrain, so the flat walk is untouched.
 *
 * ground_under()    how a foot planted in a frame rests on the ground: the sole pitched and rolled
 *                   to the surface (clamped; beyond the clamp, or over an edge, the toe or heel
 *                   overhangs), turned about the ankle at initial contact and lifted so the ankle
 *                   stands at its flat-ground height above the surface.
 * ground_initial(), ground_switch(), ground_feet()   the planted feet's ground, kept in the state per
 *                   step.
 * ground_landing()  a landing across an edge (a stair nosing) moved onto one tread.
 * ground_plan()     the swing foot's GROUND_* curves: from the trailing foot's ground to the
 *                   landing's, C1, raised wherever the ground under the foot's path rises above it.
 * ground_filter()   the pelvis's height over the ground: a critically damped filter of the planted
 *                   and landing feet's ground heights.
 * ground_heel_shares(), ground_heel_lift()   where a planted leg cannot reach its foot on
 *                   uneven ground, part of the shortfall is taken by lifting its heel (UE5's heel
 *                   lift ratio), the rest by the pelvis (pose.c's reach_drop, which sets in
 *                   earlier for a leg to lower ground).
 * ground_pose()     all of it applied to a pose: feet, swing foot, pelvis height and slope lean. */
#include "gait.h"
#include "hermite.h"
#include "knots.h"
#include "model.h"

#define MAX_TILT_SLOPE 0.4663076581549986 /* tan 25 degrees: a sole pitches or rolls no further with the ground */
#define EDGE_SLOPE 0.5                   /* the ground under a sole that steepens by more than this between samples has an edge, */
#define EDGE_SPACING 0.05                /* m: sampled at most this far apart */
#define HEEL_BACK 0.4                    /* the sole's heel and tip beyond the ankle and the toe, in ankle-toe lengths */
#define TIP_AHEAD 0.4
#define CLEAR_BEHIND 0.1                 /* a landing on one surface keeps this much of it behind the heel (ankle-toe lengths), */
#define CLEAR_CELLS 1.5                  /* and this many grid cells of it beyond the sole (where the grid blurs an edge), */
#define CLEAR_MAX 0.05                   /* but no more than this (m) on a coarse grid */
#define BALL 0.7                         /* where across the foot its roll is measured, from the ankle */
#define HALF_WIDTH 0.3                   /* the sole's half width there, in ankle-toe lengths */
#define LANDING_STEP 0.01                /* m between the landings tried to take a sole off a bend it bridges */
#define BRIDGE_MAX 0.003                 /* m: a landing's ankle and toe stand no higher than this above the ground under them */
#define LANDING_TRIES 25                 /* each way */
#define LANDING_REACH (LANDING_TRIES * LANDING_STEP) /* m: the most a landing moves, either way, to find one surface */
#define RISE_MOST 0.75                   /* a landing stands no higher above the support foot's ground than this of the swing leg's reach */
#define MAX_PIECES 256                   /* grid-line crossings a ground profile is cut at, at most (more: even pieces) */
#define CLEARANCE_KNOTS (KNOTS - 2)      /* knots a swing's height over the ground may add to clear it */
#define EARLY_FROM 0.03                  /* m: ground this far above a swing's straight way down (or up) has an edge the foot steps over, */
#define EARLY_FULL 0.15                  /* and from this far on, the swing reaches over it early: */
#define EARLY_MOST 0.3                   /* it is over its landing horizontally this much of the swing before it lands */
#define LATE_MOST 0.5                    /* up over one (a riser), late: its way at most that at the swing fraction to the power 1 / (1 - this), */
#define LATE_AT_RISER 0.7                /* or this, for a foot that lifts off with a riser under its first clearance sample, */
#define LATE_STEP 0.05                   /* as late as it must be, tried in these steps, */
#define LIFT_ACCEL 10.0                  /* m/s^2: for its lift to the ground ahead to need no more than this mean acceleration from lift-off */
#define SWING_KEEP 0.06                  /* m: down, a swing foot keeps this much of its clip's own lift above the ground under it, */
#define PASS_ABOVE 0.03                  /* and passes its support no more than this above the support's ground (and the hip's, */
#define FOLD_FROM 0.03                   /* a curve higher than that by this much or less is left as it is, and from this much */
#define FOLD_FULL 0.08                   /* more on, lowered all the way) */
#define EARLY_KNOTS 3                    /* knots of GROUND_X and GROUND_Z that carry it */
#define LIFT_OFF_FADE 1.0                /* of the way from lift-off to feet adjacent, over which a lifted foot stops bearing */
#define MAX_GROUND_RATE 1.0              /* m/s: the most the pelvis filter leads the ground's rate of rise or fall by */
#define CADENCE_SLOPE 0.15707963267948966 /* 9 degrees: the steepest grade of the cadence's source (configs/default.yaml) */
#define DEGREE 0.017453292519943295    /* radians */
#define HEEL_LIFT_FROM 0.015             /* m: a planted leg's shortfall the pelvis alone makes up, so a slope lifts no planted heel */
#define HEEL_LIFT_DEPTH 0.03            /* m: a foot this far below the pelvis's ground takes its full heel-lift share */
#define REACH_EASE 0.04                 /* m: and its leg's reach limit sets in over this much before the clip's longest (reach_drop) */
#define HEEL_PLANTED_RISE 2e-4         /* m: an ankle lifted more than this for its heel is not planted */
#define KICK_RISE 0.01                  /* m: ground behind a planted ankle this far above its sole's plane is a riser it must not kick back into */
                                        /* (at 3 mm the foot of the strip's 8 degree ramp was one too), */
#define KICK_SOFT 0.03                  /* m: and its kick back slows over this much (at most all the room there is) before it */
#define AHEAD_MARGIN 0.02               /* m: a planted foot carried forward to a riser ahead is held this much short of where it rises */
                                        /* (a leg that cannot reach its foot straightens it past where it is held: CesiumMan's ankle, 1 cm, */
                                        /* over the nosing) */

static void ground_put(double *slot, const foot_ground *g) {
    q4_put(slot, g->rot);
    v3_put(slot + 4, g->pivot);
    slot[7] = g->lift;
    slot[8] = g->pitch;
    slot[9] = g->roll;
}

static foot_ground ground_get(const double *slot) {
    foot_ground g;
    g.rot = q4_at(slot);
    g.pivot = v3_at(slot + 4);
    g.lift = slot[7];
    g.pitch = slot[8];
    g.roll = slot[9];
    g.height = g.heading = g.bridge = 0.0;
    g.clean = g.bears = 1;
    return g;
}

/* A foot turned by pitch (toe up) about its lateral axis, then rolled (left side up) about its own
 * axis, for a foot heading along heading. */
quat ground_rotation(double heading, double pitch, double roll) {
    vec3 dir = v3(sin(heading), 0.0, cos(heading)), left = v3(cos(heading), 0.0, -sin(heading));
    return qmul(qaxis(left, -pitch), qaxis(dir, roll));
}

vec3 on_ground(const foot_ground *g, vec3 x) {
    vec3 p = add(g->pivot, qrot(g->rot, sub(x, g->pivot)));
    return v3(p.x, p.y + g->lift, p.z);
}

/* v turned about +Y by the angle of cosine c and sine s (vec.h's rotate_y, its trigonometry done). */
static inline vec3 turn_y(double c, double s, vec3 v) { return v3(c * v.x + s * v.z, v.y, -s * v.x + c * v.z); }

/* Half-angle cosine and sine of atan(slope), without the trigonometry. */
static inline void half_tilt(double slope, double *c, double *s) {
    double cosine = 1.0 / sqrt(1.0 + slope * slope);
    *c = sqrt(0.5 * (1.0 + cosine));
    *s = copysign(sqrt(pymax(0.5 * (1.0 - cosine), 0.0)), slope);
}

/* The most the ground under a sole (along dir from ankle) rises or falls against slope between
 * neighbouring samples s[order[j]] (heights g), sampled at most EDGE_SPACING apart between them:
 * a riser between samples a long foot apart (RobotExpressive's ankle and toe, 0.26 m) reads as
 * a slope otherwise (15 cm over them: 21 degrees, within the clamp), and the foot stood pitched
 * across it, its ankle 56 mm off its height. */
static double edge_bend(const gw_terrain *T, vec3 ankle, vec3 dir, const double *s, const double *g, const int *order, int n, double slope) {
    double bend = 0.0;
    for (int j = 0; j + 1 < n; j++) {
        int a = order[j], b = order[j + 1];
        int pieces = (int)imax(1, (long long)ceil((s[b] - s[a]) / EDGE_SPACING - 1e-9));
        double from_s = s[a], from_g = g[a];
        for (int q = 1; q <= pieces; q++) {
            double to_s = q == pieces ? s[b] : s[a] + (s[b] - s[a]) * q / pieces;
            double to_g = q == pieces ? g[b] : terrain_height(T, ankle.x + dir.x * to_s, ankle.z + dir.z * to_s);
            bend = pymax(bend, fabs((to_g - from_g) / (to_s - from_s) - slope));
            from_s = to_s, from_g = to_g;
        }
    }
    return bend;
}

/* The ground along the line from p in direction dir (unit, horizontal) from s_from to s_to, cut
 * where it crosses the grid's lines (between them the bilinear ground does not bend, so a riser
 * blurred over one cell is one steep piece, found to the cell line): n points s[j] in order, both
 * ends included, and their heights g[j]. A profile crossing more lines than MAX_PIECES holds is
 * cut evenly instead. */
static int ground_profile(const gw_terrain *T, vec3 p, vec3 dir, double s_from, double s_to, double *s, double *g) {
    int n = 0;
    double span = s_to - s_from;
    if (span * (fabs(dir.x) + fabs(dir.z)) / T->cell + 2.0 > MAX_PIECES) {
        for (n = 0; n < MAX_PIECES; n++) s[n] = s_from + span * n / (MAX_PIECES - 1);
    } else {
        const double d[2] = {dir.x, dir.z}, at[2] = {p.x - T->x0, p.z - T->z0};
        double next[2], stride[2];
        for (int a = 0; a < 2; a++) {
            next[a] = INFINITY, stride[a] = 0.0;
            if (fabs(d[a]) < 1e-12) continue;
            double u = (at[a] + s_from * d[a]) / T->cell, line = d[a] > 0.0 ? floor(u) + 1.0 : ceil(u) - 1.0;
            next[a] = s_from + (line - u) * T->cell / d[a];
            stride[a] = T->cell / fabs(d[a]);
        }
        s[n++] = s_from;
        for (int a = next[0] <= next[1] ? 0 : 1; next[a] < s_to && n < MAX_PIECES - 1; a = next[0] <= next[1] ? 0 : 1) {
            if (next[a] - s[n - 1] > 1e-9) s[n++] = next[a];
            next[a] += stride[a];
        }
        s[n++] = s_to;
    }
    for (int j = 0; j < n; j++) g[j] = terrain_height(T, p.x + dir.x * s[j], p.z + dir.z * s[j]);
    return n;
}

/* Whether a sole's ankle and toe (heights g_ankle and g_toe, L apart along dir) are on one surface
 * (the ground between them, cut at the grid's lines, nowhere steeper than EDGE_SLOPE against
 * their slope), so they can bear the foot whatever its heel and tip are over, however little room
 * the surface leaves beyond them (ground_landing gives them what it has). Asked for a margin of 1.5
 * cells beyond each, checked 5 cm apart, RobotExpressive's 0.26 m fitted the strip's 35 cm treads
 * in a stretch 5 mm long, and a tread 5 mm shorter not at all; and asked for room behind for the
 * ankle's kick back as the foot lifts (kick_room), a foot that had too little stood on the nosing
 * behind, pitched 25 degrees, its ankle 126 mm above its height. */
static int ankle_and_toe_bear(const gw_terrain *T, vec3 ankle, vec3 dir, double L, double g_ankle, double g_toe) {
    double slope = (g_toe - g_ankle) / L, s[MAX_PIECES], g[MAX_PIECES];
    if (!(fabs(slope) <= MAX_TILT_SLOPE)) return 0;
    int n = ground_profile(T, ankle, dir, 0.0, L, s, g);
    for (int j = 0; j + 1 < n; j++)
        if (!(fabs((g[j + 1] - g[j]) / (s[j + 1] - s[j]) - slope) <= EDGE_SLOPE)) return 0;
    return 1;
}

/* How far behind its ankle a leg's foot needs the ground to keep below where it kicks its ankle
 * back after it lifts (stance_back, stance_rise), with margin more, on a surface the ground behind
 * rises above by rise (a tread just below a riser, down stairs): a foot there with less
 * (RobotExpressive's, down the strip) kicked its ankle 2 mm into the riser, 10 cm under its top. */
static double kick_room(const gw_model *K, int leg, double rise, double margin) {
    double room = 0.0;
    for (int q = 0; q <= SWING_SAMPLES; q++) {
        double back = K->stance_back[leg][q];
        if (back > 0.0 && rise >= K->stance_rise[leg][q] + K->foot_ankle[leg][1]) room = pymax(room, back + margin);
    }
    return room;
}

/* The line a leg's sole lies along for a step's frame at origin heading heading: its ankle's place
 * on the ground (y = 0) and its direction (heading + toe_out), and the cosine and sine of heading. */
static void sole_line(const gw_model *K, ground origin, double heading, int leg, vec3 *ankle, vec3 *dir, double *c, double *sn) {
    *c = cos(heading), *sn = sin(heading);
    double fc = *c * K->toe_out_cos[leg] - *sn * K->toe_out_sin[leg], fs = *sn * K->toe_out_cos[leg] + *c * K->toe_out_sin[leg];
    *dir = v3(fs, 0.0, fc);
    *ankle = add(v3(origin.x, 0.0, origin.z), turn_y(*c, *sn, v3_at(K->foot_ankle[leg])));
}

/* How far a joint of a planted foot that has moved moved (> 0) along way (unit, horizontal) from its
 * flat-standing place from goes: no further than margin short of the start of the grid piece in
 * which the ground along way rises KICK_RISE above the sole's plane (rising slope along way).
 * Within KICK_SOFT of there its way eases (C1) toward it; short of that, and wherever no such rise
 * is within reach (flat ground), it goes all of moved. */
static double kept_short(const gw_terrain *T, vec3 from, vec3 way, double slope, double margin, double moved) {
    double s[MAX_PIECES], h[MAX_PIECES], limit = INFINITY;
    int n = ground_profile(T, from, way, 0.0, moved + margin + KICK_SOFT, s, h);
    for (int j = 1; j < n && limit == INFINITY; j++)
        if (h[j] - h[0] - slope * s[j] > KICK_RISE) limit = pymax(s[j - 1] - margin, 0.0); /* (the riser is somewhere in the piece that rises: at its start, at worst) */
    double soft = pymin(limit, KICK_SOFT), start = limit - soft;
    if (!(moved > start)) return moved;
    return soft > 0.0 ? start + soft * (1.0 - exp(-(moved - start) / soft)) : start;
}

/* A planted foot's ankle p (its rotation rot, on the ground g of a foot standing in the frame at
 * origin, heading heading), kept off the risers behind and ahead of it, along the heading from its
 * flat-standing place no further than kept_short lets it: its ankle kicked back low as it lifts
 * (the clip's stance_back) on a tread shorter than the sole and its kick back (a 28 cm tread under
 * RobotExpressive's 0.26 m sole and 7 cm kick: ground_landing leaves it 2 cm); and its toe and
 * ankle carried forward by a clip that lifts its support foot before the step ends (CesiumMan's,
 * 8 cm forward and 7 cm up, up the 30 cm stairs with the riser 4 cm ahead of its toe: its ankle
 * went over the landing 58 mm below its height), AHEAD_MARGIN short of it. Lifted over the riser
 * instead, it would have to rise 15 to 18 cm in the frame it crosses it; the swing, from where it
 * is held, takes it over. */
static vec3 kept_off_risers(const gw_model *K, const foot_ground *g, ground origin, double heading, int leg, vec3 p, quat rot) {
    double c, sn;
    vec3 ankle, sole;
    sole_line(K, origin, heading, leg, &ankle, &sole, &c, &sn);
    vec3 dir = v3(sn, 0.0, c);
    double back = dot(sub(ankle, p), dir), slope = tan(g->pitch);
    if (back > 0.0) p = add(p, scale(dir, back - kept_short(&K->terrain, ankle, scale(dir, -1.0), -slope, 0.0, back)));
    /* Ahead, the toe and then the ankle, each from its own flat-standing place: a clip that lifts
     * its heel past upright carries the ankle ahead of the toe (CesiumMan's, by 1.5 cm). */
    const vec3 from[2] = {add(v3(origin.x, 0.0, origin.z), turn_y(c, sn, v3_at(K->foot_toe[leg]))), ankle};
    const vec3 offset[2] = {qrot(rot, v3_at(K->toe_offset[leg])), v3(0.0, 0.0, 0.0)};
    for (int q = 0; q < 2; q++) {
        double ahead = dot(sub(add(p, offset[q]), from[q]), dir);
        if (ahead > 0.0) p = sub(p, scale(dir, ahead - kept_short(&K->terrain, from[q], dir, slope, AHEAD_MARGIN, ahead)));
    }
    return p;
}

foot_ground ground_under(const gw_model *K, ground origin, double heading, int leg) {
    const gw_terrain *T = &K->terrain;
    double c, sn;
    vec3 ankle, dir;
    sole_line(K, origin, heading, leg, &ankle, &dir, &c, &sn);
    vec3 left = v3(dir.z, 0.0, -dir.x), place = v3(origin.x, 0.0, origin.z);
    double L = K->foot_length[leg], margin = pymin(CLEAR_CELLS * T->cell, CLEAR_MAX);
    /* Along the sole: heel, ankle, toe, tip; then the ground kept clear behind and ahead of it. */
    const double s[6] = {-HEEL_BACK * L, 0.0, L, (1.0 + TIP_AHEAD) * L, -(HEEL_BACK + CLEAR_BEHIND) * L - margin, (1.0 + TIP_AHEAD) * L + margin};
    double g[6], mean_s = 0.0, mean_g = 0.0;
    for (int j = 0; j < 6; j++) g[j] = terrain_height(T, ankle.x + dir.x * s[j], ankle.z + dir.z * s[j]);
    for (int j = 0; j < 4; j++) {
        mean_s += 0.25 * s[j];
        mean_g += 0.25 * g[j];
    }
    double cov = 0.0, var = 0.0;
    for (int j = 0; j < 4; j++) {
        cov += (s[j] - mean_s) * (g[j] - mean_g);
        var += (s[j] - mean_s) * (s[j] - mean_s);
    }
    double slope = cov / var;
    /* An edge: between two neighbouring samples (behind the heel to beyond the tip) the ground
     * rises or falls steeply against the sole's slope, which a smooth slope's curvature never does. */
    const int order[6] = {4, 0, 1, 2, 3, 5};
    double bend = edge_bend(T, ankle, dir, s, g, order, 6, slope);
    foot_ground r;
    r.clean = fabs(slope) <= MAX_TILT_SLOPE && bend <= EDGE_SLOPE;
    r.bears = r.clean || ankle_and_toe_bear(T, ankle, dir, L, g[1], g[2]);
    int first = 0, last = 3; /* the samples the sole rests on */
    if (!r.clean && r.bears) {
        /* An edge under the heel or the tip only (a sole longer than its tread: RobotExpressive's,
         * 0.47 m, on 35 cm treads): the ankle and toe bear it on their surface and the heel and tip
         * overhang the edge, or stand into the riser. Lifted onto the higher tread instead, the foot
         * stood pitched 21 degrees toe up, its ankle 56 mm off its height. */
        slope = (g[2] - g[1]) / L;
        first = 1, last = 2;
    } else if (!r.clean) {
        /* An edge under the ankle or toe (a stair nosing) or a slope too steep: the sole takes the
         * slope of its higher end, which bears it, and the other end overhangs. A heel (or tip)
         * across an edge from its ankle (toe) stands into the riser there, as a bearing sole's may,
         * and is no part of its end: the end is its ankle (toe) alone, laid level. Taken with it,
         * RobotExpressive's left foot, landed 2 cm down from the top landing of the 30 cm stairs
         * with its ankle and toe each 0.4 mm into the grid cells that blur the risers at the ends
         * of the tread (its 26.19 cm between them, the tread 26.11 cm of flat grid along its sole),
         * took the slope from its heel, over the landing 15 cm up, to its ankle, pitched 25 degrees
         * toe down onto the tread, its ankle 122 mm above its height. */
        const int heel_pair[2] = {0, 1}, tip_pair[2] = {2, 3};
        double heel_slope = (g[1] - g[0]) / (s[1] - s[0]), tip_slope = (g[3] - g[2]) / (s[3] - s[2]);
        int heel_across = edge_bend(T, ankle, dir, s, g, heel_pair, 2, heel_slope) > EDGE_SLOPE;
        int tip_across = edge_bend(T, ankle, dir, s, g, tip_pair, 2, tip_slope) > EDGE_SLOPE;
        double heel_end = heel_across ? 2.0 * g[1] : g[0] + g[1], tip_end = tip_across ? 2.0 * g[2] : g[2] + g[3];
        if (heel_end >= tip_end)
            slope = heel_across ? 0.0 : heel_slope;
        else
            slope = tip_across ? 0.0 : tip_slope;
        slope = clamp(slope, -MAX_TILT_SLOPE, MAX_TILT_SLOPE);
        first = heel_across ? 1 : 0, last = tip_across ? 2 : 3;
    }
    double rest = -1e300; /* the sole line's height at the ankle: on or above every sample it rests on, touching the highest */
    for (int j = first; j <= last; j++) rest = pymax(rest, g[j] - slope * s[j]);
    vec3 ball = add(ankle, scale(dir, BALL * L));
    double w = HALF_WIDTH * L;
    double across = (terrain_height(T, ball.x + left.x * w, ball.z + left.z * w) - terrain_height(T, ball.x - left.x * w, ball.z - left.z * w)) / (2.0 * w);
    r.clean = r.clean && fabs(across) <= MAX_TILT_SLOPE;
    r.bears = r.bears && fabs(across) <= MAX_TILT_SLOPE;
    across = clamp(across, -MAX_TILT_SLOPE, MAX_TILT_SLOPE);
    r.pitch = atan(slope);
    r.roll = atan(across);
    /* ground_rotation(heading + toe_out, pitch, roll), from the slopes' half angles. */
    double pc, ps, rc, rs;
    half_tilt(slope, &pc, &ps);
    half_tilt(across, &rc, &rs);
    r.rot = qmul(q4(-left.x * ps, 0.0, -left.z * ps, pc), q4(dir.x * rs, 0.0, dir.z * rs, rc));
    r.pivot = add(place, turn_y(c, sn, v3_at(K->foot_pivot[leg])));
    vec3 turned = add(r.pivot, qrot(r.rot, sub(ankle, r.pivot)));
    double along = dot(sub(turned, ankle), dir);
    r.lift = rest + slope * along + ankle.y - turned.y;
    r.height = rest;
    r.heading = heading;
    /* How high the sole stands above the ground at its ankle and toe: a long sole bridging a
     * concave bend (the foot of a ramp) stands its ankle off its height. */
    r.bridge = pymax(rest - g[1], rest + slope * L - g[2]);
    return r;
}

/* The ground a foot standing flat with its ankle over ankle (x, z) rests on (a stop's closing foot,
 * which comes down flat where it will stand, not on the clip's heel strike): ground_under in the
 * frame that puts the clip's flat-standing ankle there. */
foot_ground ground_standing(const gw_model *K, vec3 ankle, double heading, int leg) {
    vec3 off = rotate_y(heading, v3_at(K->foot_ankle[leg]));
    ground frame = {ankle.x - off.x, ankle.z - off.z};
    return ground_under(K, frame, heading, leg);
}

void ground_feet(const gw_model *K, gw_state *S, long long i, int step, ground origin, double heading, ground trailing_origin, double trailing_heading) {
    double *slot = S->ground + GROUND_STATE * i;
    foot_ground support = ground_under(K, origin, heading, step), trailing = ground_under(K, trailing_origin, trailing_heading, 1 - step);
    ground_put(slot + 2, &support);
    ground_put(slot + 12, &trailing);
}

void ground_initial(const gw_model *K, gw_state *S, long long i, ground origin, ground trailing_origin, double heading) {
    double *slot = S->ground + GROUND_STATE * i;
    for (int j = 0; j < GROUND_STATE; j++) slot[j] = 0.0;
    if (!K->terrain.heights) return;
    ground_feet(K, S, i, 0, origin, heading, trailing_origin, heading);
    slot[0] = slot[22] = 0.5 * (slot[2 + 7] + slot[12 + 7]); /* at initial contact both feet bear the body (their lifts) */
}

void ground_switch(const gw_model *K, gw_state *S, long long i, ground origin, double heading, int step) {
    double *slot = S->ground + GROUND_STATE * i;
    for (int j = 0; j < 10; j++) slot[12 + j] = slot[2 + j];
    foot_ground support = ground_under(K, origin, heading, step);
    ground_put(slot + 2, &support);
}

/* The pelvis follows the feet that bear the body (UE5's Foot Placement, AllPlantedFeet): the
 * support foot's ground, the trailing foot's until it has lifted off (lift_off_weight), and the
 * landing foot's as it swings in to take the weight. Their mean, filtered by a critically damped spring integrated exactly over dt, so the
 * pelvis moves C1 whatever the ground does; the feet's reach (pose.c) covers what the filter lags. */
/* How much the trailing foot still bears the body at clip time t_clip of step k: fully until it
 * lifts off, then less and less over LIFT_OFF_FADE of its way to feet adjacent (C1): on uneven
 * ground it may leave the ground while the pelvis is lowered for it, which must not end at once. */
double lift_off_weight(const gw_model *K, int k, double t_clip) {
    const double(*ev)[4] = K->events;
    return 1.0 - smoothstep((t_clip - ev[k][1]) / (LIFT_OFF_FADE * (ev[k][2] - ev[k][1])));
}

/* How much the landing foot already counts at clip time t_clip of step k: from nothing at lift-off
 * to fully where it takes the weight (pose.c's SWING_DROP_END), so a pelvis coming down a step
 * has the whole swing to do it, and the foot comes down ready to bear. */
static double landing_weight_at(const gw_model *K, int k, double t_clip) {
    const double(*ev)[4] = K->events;
    double bearing = ev[k][2] + SWING_DROP_END * (ev[k][3] - ev[k][2]);
    return smoothstep((t_clip - ev[k][1]) / (bearing - ev[k][1]));
}

/* The share of a planted leg's shortfall its heel takes (heel[2], ground_heel_lift): the
 * profile's ratio, the swing foot's fading with its weight after lift-off and growing back as it
 * comes down to land (a foot landing down a step lands on its forefoot); and how early each leg's
 * reach limit sets in (ease[2], pose.c's reach_drop). */
void ground_heel_shares(const gw_model *K, const gw_state *S, long long i, int k, double t_clip, double heel[2], double ease[2]) {
    const double *slot = S->ground + GROUND_STATE * i;
    double bearing = lift_off_weight(K, k, t_clip), r = K->heel_lift_ratio;
    /* Each foot's ground below the pelvis's (the filtered height): the support's, the trailing
     * foot's until lift-off, then the landing's. Only a foot that much lower lifts its heel, so on
     * level ground (a flat mesh) nothing does and the walk is the flat walk. */
    double landing = knots_x(S, i, GROUND_Y)[last_valid_knot(knots_t(S, i, GROUND_Y))];
    double swing_ground = t_clip < K->events[k][1] ? slot[12 + 7] : landing;
    double support_lower = smoothstep((slot[0] - slot[2 + 7]) / HEEL_LIFT_DEPTH);
    heel[k] = r * support_lower;
    heel[1 - k] = r * pymax(bearing, landing_weight_at(K, k, t_clip)) * smoothstep((slot[0] - swing_ground) / HEEL_LIFT_DEPTH);
    /* A leg to a foot on lower ground is the one the pelvis, rising to the higher, stretches: up
     * stairs it did so at 30 mm a frame, and the knee hit straight at full speed (a pop ratio of
     * 3). The swing leg's ground is the trailing foot's until feet adjacent, when the leg bears
     * nothing (pose.c's weights), so its ease changes while it does not count. */
    double swing_lower = smoothstep((slot[0] - (t_clip < K->events[k][2] ? slot[12 + 7] : landing)) / HEEL_LIFT_DEPTH);
    ease[k] = REACH_EASE * support_lower;
    ease[1 - k] = REACH_EASE * swing_lower;
}

/* A planted leg whose hip is further from its ankle than the clip's own longest reach (by more
 * than HEEL_LIFT_FROM: the pelvis alone takes a shortfall that small) lifts its heel: its foot
 * turns about the toe until the ankle has risen by the share heel[leg] of the shortfall beyond
 * that (taken smoothly from zero), and the pelvis drop (reach_drop) makes up the rest. */
void ground_heel_lift(const gw_model *K, const vec3 hips[2], vec3 ankles[2], quat ankle_rots[2], const double heel[2], double rise_out[2]) {
    for (int leg = 0; leg < 2; leg++) {
        rise_out[leg] = 0.0;
        vec3 delta = sub(hips[leg], ankles[leg]);
        double reach = K->leg_reach[leg][0], horizontal2 = delta.x * delta.x + delta.z * delta.z;
        double short_by = delta.y - sqrt(pymax(reach * reach - horizontal2, 0.0)) - HEEL_LIFT_FROM;
        double rise = heel[leg] * 0.5 * (short_by + sqrt(short_by * short_by + SMOOTH_MAX * SMOOTH_MAX) - SMOOTH_MAX);
        if (!(rise > 1e-9)) continue;
        vec3 toe = add(ankles[leg], qrot(ankle_rots[leg], v3_at(K->toe_offset[leg])));
        vec3 v = sub(ankles[leg], toe);
        double length = norm(v), flat = sqrt(v.x * v.x + v.z * v.z);
        double elevation = atan2(v.y, flat);
        double lifted = asin(clamp(sin(elevation) + rise / pymax(length, 1e-6), -1.0, sin(MAX_HEEL_ELEVATION)));
        quat q = qaxis(unit(cross(v3(0.0, 1.0, 0.0), scale(v, -1.0))), pymax(lifted - elevation, 0.0));
        ankles[leg] = add(toe, qrot(q, v));
        ankle_rots[leg] = qmul(q, ankle_rots[leg]);
        rise_out[leg] = ankles[leg].y - toe.y - v.y;
    }
}

/* An ankle whose heel is lifted off the ground (ground_heel_lift: a foot landing toe first down a
 * step, or pushing off up a slope) is not planted, whatever the clip's contact there: it is still
 * moving; its toe, which it turns about, is. */
void ground_contacts(const gw_scratch *work, unsigned char contacts[4]) {
    for (int leg = 0; leg < 2; leg++)
        if (work->heel_rise[leg] > HEEL_PLANTED_RISE) contacts[2 * leg] = 0;
}

/* Where the pelvis's ground goes at clip time t_clip of step k (ground_filter's target, before its
 * lead), from the ground heights (lifts) of the trailing, support and landing feet. */
static double pelvis_ground(const gw_model *K, int k, double t_clip, const double heights[3]) {
    const double weights[3] = {lift_off_weight(K, k, t_clip), 1.0, landing_weight_at(K, k, t_clip)};
    /* A bearing foot below the mean is out of its leg's reach by what it is below: the pelvis comes
     * down for (1 - heel_lift_ratio) of it, the foot's heel lifts for the rest (ground_heel_lift).
     * The same share for the trailing foot up to its lift-off: all of it there dipped the pelvis
     * 8 cm below its height over an 8 degree ramp once a step (the issue allows 6). A lower landing
     * foot has the pelvis come down for all of it: the swing leg reaching down a step (two treads
     * of a long step) reached at full length with half, and its knee snapped straight at landing. */
    const double shares[3] = {1.0 - K->heel_lift_ratio, 1.0 - K->heel_lift_ratio, 1.0};
    double total = weights[0] + weights[1] + weights[2];
    double mean = (weights[0] * heights[0] + heights[1] + weights[2] * heights[2]) / total, drop = 0.0;
    for (int f = 0; f < 3; f++) drop = pymax(drop, weights[f] * shares[f] * (mean - heights[f]));
    return mean - drop;
}

double landing_pelvis_ground(const gw_model *K, int k, double support, double landing) {
    /* (By the landing the trailing foot has long stopped bearing: lift_off_weight is 0 there.) */
    const double heights[3] = {support, support, landing};
    return pelvis_ground(K, k, K->events[k][3], heights);
}

void ground_filter(const gw_model *K, gw_state *S, long long i, double dt) {
    if (!K->terrain.heights) return;
    double *slot = S->ground + GROUND_STATE * i;
    int k = (int)S->step[i];
    double t = clip_time_now(S, i);
    const double *land_y = knots_x(S, i, GROUND_Y);
    int last = last_valid_knot(knots_t(S, i, GROUND_Y));
    const double heights[3] = {slot[12 + 7], slot[2 + 7], land_y[last]};
    double target = pelvis_ground(K, k, t, heights);
    /* A critically damped filter lags a moving target by 2 / omega of its rate: lead it by that, so
     * a steady slope, or the pelvis coming down a step over a swing, is followed in time (the rate
     * taken as at most MAX_GROUND_RATE: a landing re-planned onto another tread moves the target at once). */
    double omega = sqrt(K->pelvis_stiffness);
    double lead = 2.0 / omega * clamp((target - slot[22]) / pymax(dt, 1e-6), -MAX_GROUND_RATE, MAX_GROUND_RATE);
    slot[22] = target;
    target += lead;
    double err = slot[0] - target;
    double j = slot[1] + omega * err;
    double decay = exp(-omega * dt);
    slot[0] = target + (err + j * dt) * decay;
    slot[1] = (slot[1] - j * omega * dt) * decay;
}

/* The frame a landing of length landing (lateral shift lateral, turned by alpha) puts step k's swing foot in. */
static ground landing_frame(const gw_model *K, int k, double landing, double lateral, double alpha, ground origin, double heading) {
    vec3 shift = sub(v3_at(K->next_anchor[k]), v3_at(K->anchor[k]));
    vec3 moved = rotate_y(heading, rotate_y(alpha, v3(shift.x + lateral, shift.y, shift.z + landing - K->step_length[k])));
    ground frame = {origin.x + moved.x, origin.z + moved.z};
    return frame;
}

foot_ground landing_ground(const gw_model *K, int k, double landing, double lateral, double alpha, ground origin, double heading) {
    return ground_under(K, landing_frame(K, k, landing, lateral, alpha, origin, heading), heading + alpha, 1 - k);
}

/* A landing whose sole rests on one surface but bridges a bend (its ankle or toe more than
 * BRIDGE_MAX above the ground: RobotExpressive's, at the foot of the 8 degree ramp, 11 mm) moves,
 * in LANDING_STEP steps, only to the nearest length within lo..hi that does not; none: it stays. */
static double off_the_bend(const gw_model *K, int k, double landing, double lo, double hi, double lateral, double alpha, ground origin, double heading,
                           foot_ground *land) {
    for (int n = 1; n <= LANDING_TRIES; n++)
        for (int sign = 1; sign >= -1; sign -= 2) {
            double tried = landing + sign * n * LANDING_STEP;
            if (tried < lo || tried > hi) continue;
            foot_ground there = landing_ground(K, k, tried, lateral, alpha, origin, heading);
            if (there.clean && there.bridge <= BRIDGE_MAX) {
                *land = there;
                return tried;
            }
        }
    return landing;
}

/* The stretches of one surface along a profile (s, g, n: ground_profile): pieces between bends
 * of more than EDGE_SLOPE from one piece to the next, no steeper than a sole tilts (a riser
 * blurred over a grid cell is a steep stretch of its own, and no surface). Each as its first and
 * last points' indices, from[r] and to[r]; how many. */
static int surface_runs(const double *s, const double *g, int n, int *from, int *to) {
    int runs = 0, start = 0;
    for (int j = 0; j + 1 < n; j++) {
        double slope = (g[j + 1] - g[j]) / (s[j + 1] - s[j]);
        if (j + 2 < n && fabs((g[j + 2] - g[j + 1]) / (s[j + 2] - s[j + 1]) - slope) <= EDGE_SLOPE) continue;
        if (fabs((g[j + 1] - g[start]) / (s[j + 1] - s[start])) <= MAX_TILT_SLOPE) from[runs] = start, to[runs] = j + 1, runs++;
        start = j + 1;
    }
    return runs;
}

/* The landing nearest want at which a sole spanning x0..x1 along its line (from its ankle) keeps
 * room behind to the back end and ahead to the front end of a surface running from b to a along
 * the line of the sole landed at from, or, where less fits, shares what there is between them in
 * that ratio (none: centred); within lo..hi. Its room, the least to either end (negative: the sole
 * overhangs), goes to room. */
static double placed_on(double from, double b, double a, double x0, double x1, double want, double behind, double ahead, double lo, double hi, double *room) {
    double first = from + b - x0, last = from + a - x1, slack = last - first, at;
    if (slack >= behind + ahead)
        at = clamp(want, first + behind, last - ahead);
    else
        at = slack > 0.0 && behind + ahead > 0.0 ? first + slack * behind / (behind + ahead) : 0.5 * (first + last);
    at = clamp(at, lo, hi);
    *room = pymin(at - first, last - at);
    return at;
}

/* The room behind a surface (from[r] to[r] of a profile s, g) its sole needs: the kick back
 * (kick_room) from the highest ground within reach behind it. */
static double room_behind(const gw_model *K, int leg, const double *s, const double *g, int start, double reach, double margin) {
    double rise = 0.0;
    for (int j = start - 1; j >= 0 && s[j] >= s[start] - reach; j--) rise = pymax(rise, g[j] - g[start]);
    return kick_room(K, leg, rise, margin);
}

/* The landing (placed_on) for the span fits of a sole L long (from its ankle) on a surface from b
 * to a along its line landed at from, the room behind its ankle kicks back into there kick: 0, the
 * whole sole clear of the edges as ground_under's clean asks, with that room, keeping margin more
 * behind (its clearance ahead is in its span); 1, its ankle and toe with that room, keeping margin
 * more at both ends; 2, its ankle and toe alone, keeping margin at both ends, or (a foot whose
 * kick back needs room) all the room there is behind, the toe to the edge ahead: centred,
 * RobotExpressive's left ankle, which kicks back 7 cm as it lifts, went 147 mm into the riser
 * behind a 35 cm tread. The span's middle goes to middle. */
static double place_span(int fits, double L, double margin, double kick, double from, double b, double a, double want, double lo, double hi, double *room,
                         double *middle) {
    double back = -kick, ahead = L, keep_behind = margin, keep_ahead = margin;
    if (fits == 0) back = pymin(-(HEEL_BACK + CLEAR_BEHIND) * L - margin, -kick), ahead = (1.0 + TIP_AHEAD) * L + margin, keep_ahead = 0.0;
    if (fits == 2) back = 0.0, keep_behind = kick > 0.0 ? kick : margin, keep_ahead = kick > 0.0 ? 0.0 : margin;
    *middle = 0.5 * (back + ahead);
    return placed_on(from, b, a, back, ahead, want, keep_behind, keep_ahead, lo, hi, room);
}

/* A landing whose sole would straddle an edge (a stair nosing) goes onto one surface (a tread),
 * placed there from the ground's shape rather than looked for: the ground along the sole's line,
 * over every landing within LANDING_REACH either way and within the step lengths a step may take
 * (half to one and a half times the steady one, and no longer than the legs allow), is cut into its
 * surfaces (surface_runs), and on each the landing nearest the planned one is found (placed_on)
 * that keeps the sole's span on it with 1.5 grid cells (up to CLEAR_MAX) more behind it, and, for
 * its ankle and toe, as much ahead: where less fits, what fits is shared, and a sole that does not
 * fit is centred, its overhang shared. The spans, the first that fits on any surface taken,
 * nearest the planned landing: the whole sole clear of the edges as ground_under's clean asks; its
 * ankle and toe (ground_under's bears); each with the room behind its ankle kicks back into as it
 * lifts (room_behind); then its ankle and toe alone, as far from the riser behind as they fit
 * (place_span); else the one with the most room. The room kept
 * behind is the heel's to the nosing a foot stepping down passes over as it comes down: landed just
 * clear of it (clean, no more), bandai2 masculine's swing ankle cut through the nosing down the
 * strip, 61 mm below its height. Moved to the middle of the landings that fit instead, CesiumMan's
 * two-tread steps down the strip came 10 cm shorter each, 20 cm behind its path in two steps: its
 * pelvis, still planned to its place on the path, was lowered 11 cm for the stretched support leg at
 * one landing (that knee folded over) and 32 cm at the next, a longer step to catch up (pop 4.32).
 * The place found assumes the edges cross the sole's line where they cross it at the planned
 * landing; it is found again from the ground at that place, once. Looked for in 2.5 mm steps for
 * where its ankle and toe bore with 1.5 cells of room, RobotExpressive's 0.26 m found a stretch 5 mm
 * long on the strip's 35 cm treads, none on one 5 mm shorter, and none down the strip: its left
 * foot stood flat on the landing above the stairs, its ankle 4 cm from the nosing and its toe 19 cm
 * above the tread below (its left ankle kicks back 7 cm as it lifts, which no tread below a riser
 * leaves it room for; it lands on the landing, 25 cm shorter). A landing on one surface whose sole
 * bridges a bend moves off it (off_the_bend). Up, a landing stands no higher above the ground
 * under the support foot's ankle than RISE_MOST of the swing leg's reach: one higher goes to the
 * surfaces low enough, as one across an edge goes to any, centred on the one it takes. CesiumMan
 * (legs 0.54 m; its clip lifts its swing foot 30 cm on flat ground) stepped from the first tread of
 * the 28 cm stairs onto the landing above the fourth riser, 54 cm up: its swing ankle passed 6 cm
 * from its hip and its knee swung round it in two frames. Placed nearest the planned landing on the
 * tread below instead of centred, its toe 6 cm from the riser ahead, the support ankle its clip
 * carries 9 cm forward before the step ends, its leg at full reach as the pelvis rose toward the
 * landing, went 2 cm past where kept_off_risers holds it, over the nosing, 31.5 mm below its
 * height. The landing's ground goes to land. */
double ground_landing(const gw_model *K, int k, double landing, double length, double lateral, double alpha, ground origin, double heading,
                      foot_ground *land) {
    *land = landing_ground(K, k, landing, lateral, alpha, origin, heading);
    int leg = 1 - k;
    double s[MAX_PIECES], g[MAX_PIECES], c, sn, middle;
    vec3 ankle, dir;
    sole_line(K, origin, heading, k, &ankle, &dir, &c, &sn);
    double highest = terrain_height(&K->terrain, ankle.x, ankle.z) + RISE_MOST * K->leg_reach[leg][0]; /* (the support's ankle's ground) */
    int too_high = land->height > highest;
    if (!too_high && land->clean && land->bridge <= BRIDGE_MAX) return landing;
    double lo = 0.5 * length, hi = pymin(1.5 * length, K->max_step_length[k]);
    if (!too_high && land->clean) return off_the_bend(K, k, landing, lo, hi, lateral, alpha, origin, heading, land);
    lo = pymax(lo, landing - LANDING_REACH), hi = pymin(hi, landing + LANDING_REACH);
    if (!(lo <= hi)) return landing;
    double L = K->foot_length[leg], margin = pymin(CLEAR_CELLS * K->terrain.cell, CLEAR_MAX), reach = kick_room(K, leg, INFINITY, margin);
    double behind_most = pymin(-(HEEL_BACK + CLEAR_BEHIND) * L - margin, -reach), ahead_most = (1.0 + TIP_AHEAD) * L + margin;
    int from[MAX_PIECES], to[MAX_PIECES];
    sole_line(K, landing_frame(K, k, landing, lateral, alpha, origin, heading), heading + alpha, leg, &ankle, &dir, &c, &sn);
    int n = ground_profile(&K->terrain, ankle, dir, lo - landing + behind_most, hi - landing + ahead_most, s, g);
    int runs = surface_runs(s, g, n, from, to);
    double best = landing, best_room = -INFINITY;
    int level = 4, chosen = 2; /* the first of the spans that fits (3: none does; chosen: the span placed) */
    for (int r = 0; r < runs; r++) {
        if (pymax(g[from[r]], g[to[r]]) > highest) continue;
        double kick = room_behind(K, leg, s, g, from[r], reach, margin);
        for (int fits = 0; fits < 3; fits++) {
            double room, at = place_span(fits, L, margin, kick, landing, s[from[r]], s[to[r]], landing, lo, hi, &room, &middle);
            if (too_high) at = place_span(fits, L, margin, kick, landing, s[from[r]], s[to[r]], landing + 0.5 * (s[from[r]] + s[to[r]]) - middle, lo, hi, &room, &middle);
            int here = room >= 0.0 ? fits : 3;
            if (here == 3 && fits < 2) continue; /* (a sole none of whose spans fits is measured by its ankle and toe alone) */
            if (here < level || (here == level && (here < 3 ? fabs(at - landing) < fabs(best - landing) : room > best_room)))
                best = at, best_room = room, level = here, chosen = fits;
            if (room >= 0.0) break;
        }
    }
    if (level == 4) return landing;
    /* Found again from the ground along the sole's line where it lands: the surface under the
     * middle of what is placed. */
    sole_line(K, landing_frame(K, k, best, lateral, alpha, origin, heading), heading + alpha, leg, &ankle, &dir, &c, &sn);
    n = ground_profile(&K->terrain, ankle, dir, behind_most - LANDING_REACH, ahead_most + LANDING_REACH, s, g);
    runs = surface_runs(s, g, n, from, to);
    for (int r = 0; r < runs; r++) {
        double kick = room_behind(K, leg, s, g, from[r], reach, margin), room;
        double at = place_span(chosen, L, margin, kick, best, s[from[r]], s[to[r]], landing, lo, hi, &room, &middle);
        if (too_high) at = place_span(chosen, L, margin, kick, best, s[from[r]], s[to[r]], best + 0.5 * (s[from[r]] + s[to[r]]) - middle, lo, hi, &room, &middle);
        if (s[from[r]] <= middle && middle <= s[to[r]]) best = at;
    }
    *land = landing_ground(K, k, best, lateral, alpha, origin, heading);
    return best;
}

/* Interior knots of a curve (t, x, count) get slopes that keep it monotone between knots: the
 * harmonic mean of the secants on each side where they agree in sign, else flat. */
static void monotone_interior(const double *t, const double *x, double *dx, int count) {
    for (int a = 1; a < count - 1; a++) {
        double before = (x[a] - x[a - 1]) / (t[a] - t[a - 1]), after = (x[a + 1] - x[a]) / (t[a + 1] - t[a]);
        dx[a] = before * after > 0.0 ? 2.0 * before * after / (before + after) : 0.0;
    }
}

/* One of the model's per-swing samples (SWING_SAMPLES + 1 at even clip times from lift-off to
 * landing) at swing fraction u (0 at lift-off, 1 at landing). */
static double swing_sampled(const double *samples, double u) {
    double x = clamp(u, 0.0, 1.0) * SWING_SAMPLES;
    int a = (int)imin((long long)x, SWING_SAMPLES - 1);
    return samples[a] + (samples[a + 1] - samples[a]) * (x - a);
}

/* The swing ankle's way along its path (0 to 1) at swing fraction u, from the clip. */
static double swing_way(const gw_model *K, int k, double u) { return swing_sampled(K->swing_progress[k], u); }

/* What taking the way early (early > 0: the way at u / (1 - early), whole from there) or late
 * (early < 0: at u to the power 1 / (1 + early), blended back to u by smoothstep(u): monotone, C1,
 * whole at landing) adds to it at u. Caught up only in the last frames (the power alone), a late
 * way rushed the foot down onto its tread (a landing pop as large as the lift-off's it took away). */
static double early_way(const gw_model *K, int k, double u, double early) {
    double c = clamp(u, 0.0, 1.0), late = pow(c, 1.0 / (1.0 + early));
    double taken = early >= 0.0 ? u / (1.0 - early) : late + (c - late) * smoothstep(c);
    return swing_way(K, k, taken) - swing_way(K, k, u);
}

/* need[j] for swing fractions at_u[j] (j = 1 .. n-1): the highest ground under the swing foot's
 * heel, toe and tip there, along the straight way from the lift-off ankle to the landing, its way
 * along it taken early (or late) by early, and whole once the clip's swing has come place_at of
 * its way (a closing foot is over its place sooner: step_end). The sole reaches ahead of and behind the ankle as far
 * as the clip's swing toe is ahead of it then (swing_reach): at lift-off, pitched toe down, the
 * foot is short over the ground, and a flat one would already stand over the riser ahead. Pitched
 * toe up (swing_pitch), as it comes down to land heel first, its heel swings forward under the
 * ankle by the ankle's height times the pitch's sine: counted where a flat foot's is, the heel of a
 * foot landing 2 cm past a nosing was over the higher tread until the last sample, and the foot
 * came down 16 cm in the frame before it landed (bandai1 musical down the 28 cm stairs).
 * heel[2 j], heel[2 j + 1]: where its heel is then (x, z). */
static void clearance_needs(const gw_model *K, int k, const double *at_u, int n, vec3 from_ankle, const foot_ground *land, double trailing_heading,
                            double start_pitch, double early, double place_at, double *need, double *heel) {
    int swing = 1 - k;
    double from = trailing_heading + K->toe_out[swing], to = land->heading + K->toe_out[swing];
    double from_x = sin(from), from_z = cos(from), to_x = sin(to), to_z = cos(to);
    double L = K->foot_length[swing];
    for (int j = 1; j < n; j++) {
        double p = pymin((swing_way(K, k, at_u[j]) + (early != 0.0 ? early_way(K, k, at_u[j], early) : 0.0)) / place_at, 1.0);
        double reach = L * swing_sampled(K->swing_reach[k], at_u[j]), pitch = swing_sampled(K->swing_pitch[k], at_u[j]);
        const double s[3] = {-HEEL_BACK * reach + K->foot_ankle[swing][1] * sin(pymax(pitch, 0.0)), reach, (1.0 + TIP_AHEAD) * reach};
        double fx = from_ankle.x + (land->pivot.x - from_ankle.x) * p, fz = from_ankle.z + (land->pivot.z - from_ankle.z) * p;
        /* The foot's direction turns from the trailing foot's to the landing's, and its pitch from
         * the one ground's to the other's, as far as it has come (a blend: this is where to look,
         * not the pose); the pitch is small enough (at most 25 degrees) that sin = x - x^3 / 6 within 0.02 %. */
        double dx = from_x + (to_x - from_x) * p, dz = from_z + (to_z - from_z) * p, d = 1.0 / pymax(sqrt(dx * dx + dz * dz), 1e-9);
        double th = start_pitch + (land->pitch - start_pitch) * p, rise = th - th * th * th / 6.0;
        double highest = -1e300;
        for (int q = 0; q < 3; q++) highest = pymax(highest, terrain_height(&K->terrain, fx + dx * d * s[q], fz + dz * d * s[q]) - s[q] * rise);
        need[j] = highest;
        heel[2 * j] = fx + dx * d * s[0], heel[2 * j + 1] = fz + dz * d * s[0];
    }
}

/* The mean acceleration (2 rise / time^2) a lift from start at w0 needs to be over the ground
 * need[j] asks for by sample j (or the next one's, as GROUND_Y keeps above it: ground_plan), at
 * the worst sample. */
static double steepest_lift(const double *need, int n, double start, double landing, double w0, double w_oc) {
    double worst = 0.0;
    for (int j = 1; j < n; j++) {
        double ahead = pymax(need[j], j + 1 < n ? need[j + 1] : landing), dt = (w_oc - w0) * j / n;
        worst = pymax(worst, 2.0 * (ahead - start) / (dt * dt));
    }
    return worst;
}

/* GROUND_X and GROUND_Z (two knots from w0 to w_oc) carry the swing foot early along its way
 * (dx, dz from the lift-off ankle to the landing) by early: at EARLY_KNOTS even swing fractions
 * between now (u0) and landing, what the curve was less what it already held of the early way
 * at u0 (fading as it does), plus the early way there, with its slope. */
static void early_reach(const gw_model *K, int k, double early, double u0, double w0, double w_oc, const curve_knots *tau, double dx, double dz,
                        curve_knots *out, candidates *cand) {
    const double(*ev)[4] = K->events;
    double span = ev[k][3] - ev[k][1], h = 0.5 / SWING_SAMPLES;
    double held = early_way(K, k, u0, early), held_rate = (early_way(K, k, u0 + h, early) - early_way(K, k, u0 - h, early)) / (2.0 * h);
    double rate0 = hermite_at(tau->t, tau->x, tau->dx, KNOTS, w0).slope / span;
    const double way[2] = {dx, dz};
    const int curves[2] = {GROUND_X, GROUND_Z};
    for (int c = 0; c < 2; c++) {
        curve_knots *g = &out[curves[c]];
        double x0 = g->x[0] - way[c] * held, dx0 = g->dx[0] - way[c] * held_rate * rate0;
        double end = g->x[last_valid_knot(g->t)]; /* where the curve ends at landing, kept */
        double bt[2] = {w0, w_oc}, bx[2] = {x0, end}, bd[2] = {dx0, 0.0};
        put_knot(cand, 0, w0, g->x[0], g->dx[0], 1);
        int count = 1;
        for (int q = 1; q <= EARLY_KNOTS; q++) {
            double u = u0 + (1.0 - u0) * q / (EARLY_KNOTS + 1);
            double w = hermite_invert(tau->t, tau->x, tau->dx, KNOTS, ev[k][1] + u * span);
            if (w - w0 < 2.0 * MIN_GAP || w_oc - w < 2.0 * MIN_GAP) continue;
            hermite_vs base = hermite_at(bt, bx, bd, 2, w);
            double rate = hermite_at(tau->t, tau->x, tau->dx, KNOTS, w).slope / span;
            double e = early_way(K, k, u, early), e_rate = (early_way(K, k, u + h, early) - early_way(K, k, u - h, early)) / (2.0 * h);
            put_knot(cand, count++, w, base.value + way[c] * e, base.slope + way[c] * e_rate * rate, 1);
        }
        put_knot(cand, count++, w_oc, end, 0.0, 1);
        pack_knots(cand, count, g);
    }
}

/* On flat ground the GROUND_* curves stay zero: one zero curve from w_c, copied (initial_one stores
 * them once; a re-plan neither plans nor stores them, model.h's walked_curves). */
void flat_ground_curves(curve_knots *out, double w_c) {
    two_knots(&out[FIRST_GROUND_CURVE], w_c, 0.0, 0.0, w_c + MIN_GAP, 0.0, 0.0);
    for (int c = FIRST_GROUND_CURVE + 1; c < NUM_CURVES; c++) out[c] = out[FIRST_GROUND_CURVE];
}

/* Down, a swing whose curve from its start to its landing (y, from start to landing) passes its
 * support foot (standing in the frame at origin, heading) high above the support's ground comes
 * down to pass it there: at the clearance sample nearest feet adjacent (of at_u at times at_w,
 * after w0), a knot (into kt, kx, kd, count, taken at it) no lower than PASS_ABOVE above the
 * support's ground and the hip's (the pelvis's ground then, raised by what the clip's swing is
 * below its highest lift: a clip whose foot is lower there than at its highest has that much more
 * room under its hip), its clearance need and its landing. The Hermite curve from the landing
 * above down to the floor passes a support three risers down at half the height (cmu's, 28 cm
 * treads, its knee folded 6 cm from its hip). A curve only a little higher is left (FOLD_FROM,
 * FOLD_FULL): lowered by 3 cm, bandai2 masculine's, past a nosing, came down 15 cm in a frame. */
static void feet_adjacent_knot(const gw_model *K, int k, int n, const double *at_u, const double *at_w, const double *need, double w0, double start,
                               ground origin, double heading, double landing, double *kt, double *kx, double *kd, int *count, int *taken, curve_knots *y,
                               candidates *cand) {
    const double(*ev)[4] = K->events;
    double u_adjacent = (ev[k][2] - ev[k][1]) / (ev[k][3] - ev[k][1]);
    int at = -1;
    for (int j = 1; j < n; j++)
        if (at_w[j] - w0 >= 2.0 * MIN_GAP && (at < 0 || fabs(at_u[j] - u_adjacent) < fabs(at_u[at] - u_adjacent))) at = j;
    if (at < 0) return;
    double base = hermite_at(y->t, y->x, y->dx, KNOTS, at_w[at]).value;
    if (!(base - pymax(need[at], landing) > FOLD_FROM)) return; /* (nothing to lower: the support's ground is not looked up) */
    double support = ground_under(K, origin, heading, k).lift, highest = 0.0;
    for (int q = 0; q <= SWING_SAMPLES; q++) highest = pymax(highest, K->swing_lift[k][q]);
    const double heights[3] = {start, support, landing};
    double hip = pelvis_ground(K, k, ev[k][1] + at_u[at] * (ev[k][3] - ev[k][1]), heights) + highest - swing_sampled(K->swing_lift[k], at_u[at]);
    double lower = pymax(base - pymax(pymax(pymax(support, hip) + PASS_ABOVE, need[at]), landing), 0.0);
    lower *= smoothstep((lower - FOLD_FROM) / (FOLD_FULL - FOLD_FROM));
    if (!(lower > 1e-3)) return;
    kt[2] = kt[1], kx[2] = kx[1], kd[2] = kd[1];
    kt[1] = at_w[at], kx[1] = base - lower, kd[1] = 0.0;
    *count = 3;
    taken[at] = 1;
    monotone_interior(kt, kx, kd, *count);
    for (int q = 0; q < *count; q++) put_knot(cand, q, kt[q], kx[q], kd[q], 1);
    pack_knots(cand, *count, y);
}

void ground_plan(const gw_model *K, int k, double w_c, const double *value, const double *slope, double w_ot, double w_oc, int before_ot,
                 const foot_ground *landing_on, vec3 landing_shift, ground origin, double heading, double place_at, ground trailing_origin, double trailing_heading, const curve_knots *trailing_flex, curve_knots *out,
                 candidates *cand) {
    int swing = 1 - k;
    const double(*ev)[4] = K->events;
    foot_ground land = *landing_on;
    /* Where the swing foot leaves the ground: the trailing foot at lift-off, flat and on the ground,
     * and how the difference moves then (a short clip-time step eps, as plan.c's swing_at_lift_off). */
    const curve_knots *tau = &out[TAU];
    hermite_vs flex = hermite_at(trailing_flex->t, trailing_flex->x, trailing_flex->dx, KNOTS, w_ot);
    double rate = pymax(hermite_at(tau->t, tau->x, tau->dx, KNOTS, w_ot).slope, 1e-3), eps = LIFT_OFF_EPS;
    yaw trailing = yaw_of(trailing_heading);
    foot lift = held_foot(K, K->held_lift_off[k][0], trailing_origin, trailing, flex.value, swing);
    double start_t[5], start_x[5], start_dx[5]; /* per GROUND_* curve: the first knot */
    if (before_ot) { /* (after lift-off the curves go on from where they are: the trailing ground is not needed) */
        foot_ground trail = ground_under(K, trailing_origin, trailing_heading, swing);
        foot later = held_foot(K, K->held_lift_off[k][1], trailing_origin, trailing, flex.value + flex.slope * eps / rate, swing);
        vec3 d0 = sub(kept_off_risers(K, &trail, trailing_origin, trailing_heading, swing, on_ground(&trail, lift.ankle), qmul(trail.rot, lift.rot)), lift.ankle);
        vec3 d1 = sub(kept_off_risers(K, &trail, trailing_origin, trailing_heading, swing, on_ground(&trail, later.ankle), qmul(trail.rot, later.rot)), later.ankle);
        vec3 d_rate = scale(sub(d1, d0), rate / eps);
        const double x0[5] = {d0.x, d0.y, d0.z, trail.pitch, trail.roll}, dx0[5] = {d_rate.x, d_rate.y, d_rate.z, 0.0, 0.0};
        for (int c = 0; c < 5; c++) start_t[c] = w_ot, start_x[c] = x0[c], start_dx[c] = dx0[c];
    } else {
        for (int c = 0; c < 5; c++) start_t[c] = w_c, start_x[c] = value[GROUND_X + c], start_dx[c] = slope[GROUND_X + c];
    }
    const double ends[5] = {landing_shift.x, landing_shift.y, landing_shift.z, land.pitch, land.roll};
    for (int c = 0; c < 5; c++) two_knots(&out[GROUND_X + c], start_t[c], start_x[c], start_dx[c], w_oc, ends[c], 0.0);

    /* Clearance: at even times over the rest of the swing, the highest ground under the foot's
     * heel, toe and tip (along a straight path from lift-off to landing, as far along as the clip's
     * own swing ankle is then), less what the ground's pitch already raises each by, and the
     * same one sample later (the ground rising ahead). GROUND_Y keeps above it, so the swing foot
     * keeps its own flat-ground clearance above the highest ground under it. As many samples as
     * the rest of the swing needs to be sampled SWING_SAMPLES times over the whole of it, so a
     * re-plan late in the swing looks at fewer. */
    double w0 = start_t[1], need[SWING_SAMPLES], at_u[SWING_SAMPLES], heel[2 * SWING_SAMPLES];
    double u0 = (hermite_at(tau->t, tau->x, tau->dx, KNOTS, w0).value - ev[k][1]) / (ev[k][3] - ev[k][1]);
    int n = (int)imax(2, imin(SWING_SAMPLES, (long long)ceil(SWING_SAMPLES * (1.0 - u0) - 1e-9)));
    for (int j = 1; j < n; j++)
        at_u[j] = clamp((hermite_at(tau->t, tau->x, tau->dx, KNOTS, w0 + (w_oc - w0) * j / n).value - ev[k][1]) / (ev[k][3] - ev[k][1]), 0.0, 1.0);
    clearance_needs(K, k, at_u, n, lift.ankle, &land, trailing_heading, start_x[3], 0.0, place_at, need, heel);
    /* Down over an edge (a stair nosing: ground under the way well above the straight line from
     * the foot's start down to its landing), a foot swung as the clip swings it on flat ground
     * passes the edge late and drops onto the lower tread at landing. It reaches over it early
     * instead (as people step down stairs): its way along the path taken early (swing_way at a
     * faster swing fraction), so it is over its landing that much before it lands and comes down
     * onto it; the clearance looks where it is. Up over one (a riser just ahead of the lifting
     * foot), it takes its way late instead (as people step up stairs: the foot rises before it goes
     * forward), as late as it must (up to LATE_MOST) for the lift the ground ahead asks for to need
     * no more than LIFT_ACCEL from lift-off. Taken late by a fixed amount, a trailing foot two
     * treads below, its toe 10 cm from the riser, rose 15 cm in the first two frames of its swing,
     * and the pelvis lowered for that stretched leg with it. Taken up to 0.75 late, bandai1 sad's
     * foot stepping up two 18 cm risers crossed the first while its lift was still planned over
     * the tread below (GROUND_Y 0.42 of the 0.54 it needed), 15 mm below its height. A foot that
     * lifts off at a riser (its first clearance sample, taken on time, is already over the riser's
     * top: KICK_RISE above where it starts) has no way forward to take before it is over it, and goes
     * up to LATE_AT_RISER late: at 0.5, bandai1 sad's right foot, lifting off 8 mm behind the riser
     * of the 40 cm stairs to step up three, had a frame to rise 18 cm in (GROUND_Y's first knot) and
     * its toe rose 17 cm in that frame and stalled (pop ratio 3.2, now 1.95). The bundled walk's
     * and CesiumMan's steps from the ground up four risers of the 28 cm stairs lift off short of the
     * first and stay at LATE_MOST: at 0.75 their swing ankles rise under their hips, and CesiumMan's
     * knee pop went from 3.3 to 5.7, the bundled walk's knee from 2.3 to 3.0. From a landing
     * EARLY_FROM lower to one as much higher, the one turns into the other. */
    double above = 0.0;
    for (int j = 1; j < n; j++) above = pymax(above, need[j] - (start_x[1] + (landing_shift.y - start_x[1]) * pymin(swing_way(K, k, at_u[j]) / place_at, 1.0)));
    double down = clamp((start_x[1] - landing_shift.y) / EARLY_FROM, -1.0, 1.0);
    double early = down > 0.0 ? EARLY_MOST * down * smoothstep((above - EARLY_FROM) / (EARLY_FULL - EARLY_FROM)) : 0.0;
    double late_most = n > 1 && need[1] > start_x[1] + KICK_RISE ? LATE_AT_RISER : LATE_MOST;
    for (double late = LATE_STEP; down < 0.0 && late < late_most + 0.5 * LATE_STEP; late += LATE_STEP) {
        if (steepest_lift(need, n, start_x[1], landing_shift.y, w0, w_oc) <= LIFT_ACCEL) break;
        early = late * down;
        clearance_needs(K, k, at_u, n, lift.ankle, &land, trailing_heading, start_x[3], early, place_at, need, heel);
    }
    if (early != 0.0) {
        if (down > 0.0) clearance_needs(K, k, at_u, n, lift.ankle, &land, trailing_heading, start_x[3], early, place_at, need, heel);
        early_reach(K, k, early, u0, w0, w_oc, tau, land.pivot.x - lift.ankle.x, land.pivot.z - lift.ankle.z, out, cand);
    }
    /* Each sample's time; but down over an edge between two samples (a stair nosing: the ground
     * under the heel's way from the one to the other falls KICK_RISE or more), the heel is over the
     * higher ground until it passes the edge, and the first sample's need is kept until then: at
     * the start of the piece of the grid the ground falls in. Kept only at the first sample, GROUND_Y
     * fell between them while the heel was still over the tread (bandai1 tired down the 35 cm
     * stairs: its ankle 13 mm below its height over the last nosing); kept to the next sample, the
     * foot came down later and faster (a pop ratio of 3.08 on the strip), as it did kept to the
     * end of that piece (cmu's down the 28 cm stairs 6.13, 4.84 kept to its start). */
    double at_w[SWING_SAMPLES];
    for (int j = 1; j < n; j++) at_w[j] = w0 + (w_oc - w0) * j / n;
    for (int j = 1; j + 1 < n; j++) {
        vec3 a = v3(heel[2 * j], 0.0, heel[2 * j + 1]), way = sub(v3(heel[2 * j + 2], 0.0, heel[2 * j + 3]), a);
        double length = norm(way), s[MAX_PIECES], g[MAX_PIECES];
        if (!(length > 1e-6)) continue;
        int pieces = ground_profile(&K->terrain, a, scale(way, 1.0 / length), 0.0, length, s, g);
        for (int q = 1; q < pieces; q++)
            if (g[0] - g[q] >= KICK_RISE) {
                at_w[j] = pymin(at_w[j] + (at_w[j + 1] - at_w[j]) * s[q - 1] / length, at_w[j + 1] - 2.0 * MIN_GAP);
                break;
            }
    }
    need[0] = -1e300;
    for (int j = 1; j < n; j++) need[j] = pymax(need[j], j + 1 < n ? need[j + 1] : landing_shift.y);
    /* Down, the clip's own lift clears the ground under the foot but SWING_KEEP of it: kept above
     * the ground as well, cmu's right foot, which lifts 31 cm on flat ground, was 60 cm above the
     * tread under it passing its support three risers down, and its knee folded against its hip. */
    int descending = start_x[1] > landing_shift.y;
    if (descending)
        for (int j = 1; j < n; j++) need[j] -= pymax(swing_sampled(K->swing_lift[k], at_u[j]) - SWING_KEEP, 0.0);
    /* Knots where the curve falls short, in two passes (each evaluates the curve once per sample):
     * first the worst shortfalls, no two at neighbouring samples, then any left between them. Up,
     * the knots of a pass spread the lift from the riser ahead over the swing. Down, each knot is
     * placed on the curve through the ones before it: else a sample the first curve fell short at
     * but the curve through the knot where the heel passes the nosing clears is pinned to its need,
     * and a foot stepping down two risers came down 12 cm in a frame (bandai1 tired, 28 cm stairs).
     * So is each knot of a swing over ground higher than its landing (over, by KICK_RISE: across
     * the top landing of a flight and down onto its first tread, as high as the start): the first
     * pass's four knots, at every other sample of the landing's height, went to the first eight
     * samples, the curve fell to the tread from the ninth, and RobotExpressive's left ankle passed
     * the nosing 3 mm above the landing (35 mm below its height). Spread as up steps spread them
     * (each pass's knots on the curve it started with), the bundled walk's up the strip's stairs
     * popped (3.04, against 2.01). */
    double kt[2 + CLEARANCE_KNOTS] = {w0, w_oc}, kx[2 + CLEARANCE_KNOTS] = {start_x[1], landing_shift.y}, kd[2 + CLEARANCE_KNOTS] = {start_dx[1], 0.0};
    int count = 2, taken[SWING_SAMPLES] = {0};
    curve_knots *y = &out[GROUND_Y];
    double over = -1e300;
    for (int j = 1; j < n; j++) over = pymax(over, need[j]);
    int one_by_one = descending || over > landing_shift.y + KICK_RISE;
    if (descending) feet_adjacent_knot(K, k, n, at_u, at_w, need, w0, start_x[1], origin, heading, landing_shift.y, kt, kx, kd, &count, taken, y, cand);
    for (int pass = 0; pass < 2 && count < 2 + CLEARANCE_KNOTS; pass++) {
        double short_by[SWING_SAMPLES];
        int added = 0;
        while (count < 2 + CLEARANCE_KNOTS) {
            if (added == 0 || one_by_one)
                for (int j = 1; j < n; j++)
                    short_by[j] = taken[j] || at_w[j] - w0 < 2.0 * MIN_GAP ? 0.0 : need[j] - hermite_at(y->t, y->x, y->dx, KNOTS, at_w[j]).value;
            int at = -1;
            for (int j = 1; j < n; j++)
                if (short_by[j] > 1e-3 && (at < 0 || short_by[j] > short_by[at])) at = j;
            if (at < 0) break;
            double w = at_w[at];
            int place = count - 1; /* before the landing knot, in time order */
            while (place > 1 && kt[place - 1] > w) place--;
            for (int q = count; q > place; q--) kt[q] = kt[q - 1], kx[q] = kx[q - 1], kd[q] = kd[q - 1];
            kt[place] = w, kx[place] = need[at], kd[place] = 0.0;
            count++, added++;
            taken[at] = 1;
            for (int j = imax(at - 1, 1); j <= imin(at + 1, n - 1); j++) short_by[j] = 0.0;
            if (one_by_one) {
                monotone_interior(kt, kx, kd, count);
                for (int q = 0; q < count; q++) put_knot(cand, q, kt[q], kx[q], kd[q], 1);
                pack_knots(cand, count, y);
            }
        }
        if (!added) break;
        monotone_interior(kt, kx, kd, count);
        for (int q = 0; q < count; q++) put_knot(cand, q, kt[q], kx[q], kd[q], 1);
        pack_knots(cand, count, y);
    }
}

/* The step frequency's scale for a step at speed from origin in direction (a unit vector),
 * pace_at_cadence's cadence: the profile's cadence change for the slope of the ground from there to
 * a flat-ground step ahead (on stairs, about their pitch), held beyond the steepest grade measured
 * (CADENCE_SLOPE). Uphill, quicker still where a step that long is longer than the clip's legs
 * reach up that slope (model.py's _uphill_reach), down to the profile's shortest_uphill_step of its
 * flat length. Exactly 1 on level ground. */
double ground_cadence(const gw_model *K, double speed, ground origin, ground direction) {
    pace flat = pace_at(K, speed);
    double ahead = 0.5 * (flat.step[0].length + flat.step[1].length);
    double here = terrain_height(&K->terrain, origin.x, origin.z);
    double rise = terrain_height(&K->terrain, origin.x + ahead * direction.x, origin.z + ahead * direction.z) - here;
    double slope = clamp(atan(rise / ahead), -CADENCE_SLOPE, CADENCE_SLOPE);
    double cadence = 1.0 + (slope > 0.0 ? K->cadence_uphill * slope : -K->cadence_downhill * slope);
    /* The legs reach back to the trailing foot, a step behind: the grade from there up to here, or
     * on to a step ahead, the steeper (at the top of a ramp the trailing foot is still below). */
    double below = here - terrain_height(&K->terrain, origin.x - ahead * direction.x, origin.z - ahead * direction.z);
    double degrees = clamp(atan(pymax(rise, below) / ahead), 0.0, CADENCE_SLOPE) / DEGREE;
    if (!(degrees > 0.0)) return cadence;
    int g = (int)imin((long long)degrees, UPHILL_GRADES - 2);
    double f = degrees - g;
    for (int k = 0; k < 2; k++) {
        /* Of a flat walk already longer than its legs reach on level ground, only the slope's part. */
        const double *reach = K->uphill_reach[k];
        double longest = reach[g] + (reach[g + 1] - reach[g]) * f, ratio = pymin(flat.step[k].length / K->step_length[k], reach[0]);
        cadence = pymax(cadence, pymin(ratio / longest, 1.0 / K->shortest_uphill_step));
    }
    return cadence;
}

void ground_pose(const gw_model *K, const gw_state *S, long long i, const double *value, const double *foot_value, int lifted, vec3 *support_ankle, quat *support_rot,
                 quat *support_base, vec3 *swing_ankle, quat *swing_rot, quat *swing_base, double swing_heading, vec3 *root, quat *root_rot) {
    const double *slot = S->ground + GROUND_STATE * i;
    foot_ground support = ground_get(slot + 2);
    int step = (int)S->step[i], swing = 1 - step;
    ground origin = {S->origin[2 * i], S->origin[2 * i + 1]}, trailing_origin = {S->trailing_origin[2 * i], S->trailing_origin[2 * i + 1]};
    *support_rot = qmul(support.rot, *support_rot);
    *support_ankle = kept_off_risers(K, &support, origin, S->heading[i], step, on_ground(&support, *support_ankle), *support_rot);
    *support_base = qmul(support.rot, *support_base);
    if (lifted) {
        *swing_ankle = add(*swing_ankle, v3(foot_value[GROUND_X], foot_value[GROUND_Y], foot_value[GROUND_Z]));
        double hd = swing_heading + foot_value[SWING_YAW] + K->toe_out[swing];
        quat tilt = ground_rotation(hd, foot_value[GROUND_PITCH], foot_value[GROUND_ROLL]);
        *swing_rot = qmul(tilt, *swing_rot);
        *swing_base = qmul(tilt, *swing_base);
    } else {
        foot_ground trailing = ground_get(slot + 12);
        *swing_rot = qmul(trailing.rot, *swing_rot);
        *swing_ankle = kept_off_risers(K, &trailing, trailing_origin, S->trailing_heading[i], swing, on_ground(&trailing, *swing_ankle), *swing_rot);
        *swing_base = qmul(trailing.rot, *swing_base);
    }
    /* The pelvis over the ground, leaning into the slope it climbs (or back from one it descends):
     * the slope is the filtered ground height's rate over the walking speed. */
    root->y += slot[0];
    double slope = atan(slot[1] / pymax(S->plan_speed[i], 0.1));
    double lean = slope * (slope > 0.0 ? K->lean_uphill : K->lean_downhill);
    double h = S->heading[i] + value[TURN_ALPHA];
    *root_rot = qmul(qaxis(v3(cos(h), 0.0, -sin(h)), lean), *root_rot);
}
