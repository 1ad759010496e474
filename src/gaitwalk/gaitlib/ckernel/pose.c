/* A walker's pose: the warped clip, the turn, the lean and the legs' IK (sections 4.2-4.5).
 *
 * clip_foot()       the clip's foot at a clip time, aimed at its toe.
 * flex_axis()       the level axis a foot's flexion pitches it about.
 * heel_kept_foot()  a rolling foot's heel kept off the floor (model.h flexes the feet, inline:
 *                   flex_foot() pitches a rigid foot about the joint in contact, Table 3, and
 *                   trailing_foot() holds the old support foot in the previous step's frame).
 * reach_drop()      the reach limit: how far to lower the pelvis so both legs reach.
 * solve_skeleton()  the upper body from the clip, the legs by two-bone IK (ik.h).
 * walk_targets()    what the IK is asked for: root (equation 2), support and swing foot (equation 3),
 *                   on terrain carried onto the ground (terrain.c).
 * solve_targets()   the IK of them (stand.c mixes the standing pose's upper body in).
 * walk_contacts()   which joints the clip plants at a clip time.
 * pose_one()        all of it for one walking walker. */
#include <string.h>

#include "ik.h"
#include "model.h"

/* The clip's ankle position, orientation and toe position of leg, from its channels CH_ROOT to
 * CH_BEND sampled at one clip time, in segment g (clip_foot; walk_targets samples them once for
 * both feet and the root). The orientation is aimed, by the smallest rotation, at the sampled toe:
 * channel by channel interpolation keeps the ankle and toe positions of a planted foot exactly
 * still, but not the orientation that joins them, which would let the toe joint drift between
 * frames. Nor the foot's length: between two frames of a heel rising about a planted toe, the
 * interpolated ankle cuts inside its arc about the toe, and the toe joint, a foot's length from the
 * ankle, went past the planted toe, down into the floor (CesiumMan's, whose heel turns 14 degrees
 * in the frame before it lifts its toe: 0.9 mm). So where the clip plants the toe on both frames
 * of g and not the ankle, the ankle is put a foot's length from the toe; elsewhere the toe is the
 * ankle's (the frames themselves keep both, so the two meet there). */
static foot foot_of_channels(const gw_model *K, const double *clip, segment g, int leg) {
    foot f;
    f.ankle = v3_at(clip + CH_ANKLE + 3 * leg);
    quat rot = qnormalize(q4_at(clip + CH_ANKLE_ROT + 4 * leg));
    f.toe = v3_at(clip + CH_TOE + 3 * leg);
    quat aim = qbetween(qrot(rot, v3_at(K->toe_offset[leg])), sub(f.toe, f.ankle));
    f.rot = f.base = qmul(aim, rot);
    const unsigned char *now = K->contacts + 4 * g.j + 2 * leg, *next = K->contacts + 4 * g.nxt + 2 * leg;
    if (now[1] && next[1] && !(now[0] && next[0])) f.ankle = sub(f.toe, qrot(f.rot, v3_at(K->toe_offset[leg])));
    return f;
}

/* The clip's foot of leg at g (foot_of_channels). */
foot clip_foot(const gw_model *K, segment g, int leg) {
    double clip[CH_BEND];
    channels_at(&K->clip, g, 4 * K->joints, CH_BEND, clip);
    return foot_of_channels(K, clip, g, leg);
}

/* The axis a foot's flexion pitches it about: leg's lateral axis carried by the foot's rotation,
 * laid level. Square to the toe-to-ankle arm and up instead, it turned round where a foot pitched
 * past vertical at push-off has its toe under its ankle (CesiumMan's and bandai1 sad's at lift-off):
 * the same flexion pitched the trailing foot one way and, from lift-off, the swing foot the other,
 * whose ankle the clearance then raised 4.4 cm in a frame (CesiumMan at 0.6x its speed). */
vec3 flex_axis(const gw_model *K, int leg, foot f) {
    vec3 lateral = qrot(f.rot, K->foot_lateral[leg]);
    return unit(v3(lateral.x, 0.0, lateral.z));
}

/* rolled_foot's heel kept off the floor (model.h), the flexion delta lowering it short_by (below 0)
 * under keep above standing: the pitch about the toe that puts the ankle there. About a level axis
 * the toe-to-ankle arm's height pitched by t is A cos t + B sin t (Rodrigues); of its two roots,
 * the one nearer delta. Rare (a flexion that lowers a lifted heel), so out of line. */
foot heel_kept_foot(foot f, vec3 axis, double delta, double standing, double keep, double short_by) {
    double wanted = standing + keep - HEEL_SOFTNESS * (1.0 - exp(short_by / HEEL_SOFTNESS));
    vec3 arm = sub(f.ankle, f.toe);
    double a = arm.y, b = cross(axis, arm).y;
    double phase = atan2(b, a), spread = acos(clamp((wanted - f.toe.y) / sqrt(a * a + b * b), -1.0, 1.0));
    double up = wrap_angle(phase + spread - delta), down = wrap_angle(phase - spread - delta);
    return flex_foot(f, axis, delta + (fabs(up) <= fabs(down) ? up : down), 1);
}

/* The clip's own hip-ankle distance of leg at g: its knee's bend (CH_BEND) off the hip-ankle axis. */
static double clip_reach_at(const gw_model *K, segment g, int leg) {
    double bend[2];
    channels_at(&K->clip, g, 4 * K->joints + CH_BEND + 2 * leg, 2, bend);
    return hip_ankle_distance(&K->bones[leg], sqrt(bend[0] * bend[0] + bend[1] * bend[1]));
}

/* What gw_model derives from its fields once (its last members), at Model(). */
void derive_model(gw_model *K) {
    for (int k = 0; k < 2; k++) {
        for (int later = 0; later < 2; later++) K->lift_off_feet[k][later] = clip_foot(K, seg_at(K, K->events[k][1] + later * LIFT_OFF_EPS), 1 - k);
        segment landing = seg_at(K, K->events[k][3]), extreme = seg_at(K, K->extremes[k][0]);
        for (int leg = 0; leg < 2; leg++) {
            K->landing_feet[k][leg] = clip_foot(K, landing, leg);
            K->extreme_feet[k][leg] = clip_foot(K, extreme, leg);
        }
        long long root = 4 * K->joints + CH_ROOT;
        for (int axis = 0; axis < 3; axis++) K->extreme_root[k][axis] = ch(K, extreme, root + axis);
    }
    for (int leg = 0; leg < 2; leg++) {
        K->flat_feet[leg] = foot_minus(clip_foot(K, seg_at(K, K->flat_time[leg]), leg), v3_at(K->anchor[leg]));
        vec3 along = sub(K->flat_feet[leg].toe, K->flat_feet[leg].ankle);
        K->flat_headings[leg] = atan2(along.x, along.z);
        K->foot_lateral[leg] = qrot(qinv(K->flat_feet[leg].rot), unit(cross(v3(0.0, 1.0, 0.0), along)));
    }
    for (int k = 0; k < 2; k++) {
        for (int later = 0; later < 2; later++) K->held_lift_off[k][later] = held_clip_foot(K, k, K->lift_off_feet[k][later], 1 - k);
        K->held_extreme[k] = held_clip_foot(K, k, K->extreme_feet[k][1 - k], 1 - k);
        K->support_landed[k].at = foot_minus(K->landing_feet[k][k], v3_at(K->anchor[k]));
        K->support_landed[k].axis = flex_axis(K, k, K->support_landed[k].at);
        K->landed_ankle[k] = sub(K->landing_feet[k][1 - k].ankle, v3_at(K->anchor[k]));
    }
    /* Sampled as the walker samples the clip: from canonical.py's foot pitch, interpolated linearly
     * between frames, a closing foot landed up to 0.4 degrees off flat (sad's toe up 1.2-1.7 mm)
     * and rolled flat about its ankle as it settled into standing. */
    for (int k = 0; k < 2; k++)
        for (int n = 0; n < 2; n++) {
            int leg = n == 0 ? k : 1 - k;
            const foot *landed = &K->landing_feet[k][leg], *flat = &K->flat_feet[leg];
            K->closing_pitch[k][n] = elevation(sub(flat->toe, flat->ankle)) - elevation(sub(landed->toe, landed->ankle));
        }
    /* The closing foot's flexion at its landing, about its flex_axis, found so that its toe line
     * lies at the foot-flat elevation: that axis is not square to the toe line, so the elevation's
     * difference (closing_pitch) flexes it short, and it landed up to 0.06 degrees off flat
     * (bandai2 active's, CMU 131's), which standing then flattened about the ankle, the toe moving
     * 0.13 mm as the pelvis came to rest. Each round leaves the axis's misalignment squared. */
    for (int k = 0; k < 2; k++) {
        const foot *landed = &K->landing_feet[k][1 - k];
        vec3 axis = flex_axis(K, 1 - k, *landed), line = qrot(landed->rot, v3_at(K->toe_offset[1 - k]));
        double flat = elevation(sub(K->flat_feet[1 - k].toe, K->flat_feet[1 - k].ankle));
        double flex = -K->closing_pitch[k][1];
        for (int round = 0; round < 8; round++) flex += elevation(qrot(qaxis(axis, flex), line)) - flat;
        K->closing_flex[k] = flex;
    }
    /* The heel a closing foot lands on: the point on the floor, d behind the ankle of the foot at its
     * mid foot-flat (its ankle h up), about which that foot pitched toe up by the landing's pitch
     * theta stands as the clip's does at T_OC, its ankle at h cos(theta) + d sin(theta) (within the
     * foot's length, for a landing all but flat). */
    for (int k = 0; k < 2; k++) {
        const foot *landed = &K->landing_feet[k][1 - k], *flat = &K->flat_feet[1 - k];
        double theta = -K->closing_pitch[k][1], h = flat->ankle.y;
        vec3 along = sub(flat->toe, flat->ankle);
        double length = norm(along);
        K->closing_heel[k] = fabs(sin(theta)) > 1e-3 ? clamp((landed->ankle.y - h * cos(theta)) / sin(theta), -length, length) : 0.0;
    }
    for (int leg = 0; leg < 2; leg++)
        K->bones[leg] = bones_of(v3_at(K->rest_offsets + 3 * K->legs[leg][1]), v3_at(K->rest_offsets + 3 * K->legs[leg][2]));
    for (int k = 0; k < 2; k++)
        for (int at = 0; at < 2; at++) {
            segment g = seg_at(K, at == 0 ? K->extremes[k][0] : K->events[k][3]);
            for (int leg = 0; leg < 2; leg++) support_ease(K, leg, clip_reach_at(K, g, leg), K->clip_ease[k][at][leg]);
        }
    /* The swing toe is kept as high as the clip's (walk_targets' clearance) until half way from
     * the clearance that counts (the last trough of its swing, a heel-strike walk's minimum toe
     * clearance, or without one its apex: a swing lifted once and set down; not before feet
     * adjacent) to the landing; from there the raise that keeps it so fades out by the landing. */
    for (int k = 0; k < 2; k++) {
        double y[TOE_CLEAR_SAMPLES + 1], span = K->events[k][3] - K->events[k][1];
        for (int n = 0; n <= TOE_CLEAR_SAMPLES; n++) y[n] = clip_foot(K, seg_at(K, K->events[k][1] + span * n / TOE_CLEAR_SAMPLES), 1 - k).toe.y;
        int trough = 0, apex = 0;
        for (int n = 1; n < TOE_CLEAR_SAMPLES; n++) {
            if (y[n] <= y[n - 1] && y[n] < y[n + 1]) trough = n;
            if (y[n] >= y[n - 1] && y[n] > y[n + 1]) apex = n;
        }
        double cleared = pymax(K->events[k][2], K->events[k][1] + span * (trough ? trough : apex) / TOE_CLEAR_SAMPLES);
        K->toe_down[k] = 0.5 * (cleared + K->events[k][3]);
    }
    K->quickest_freq = gait(K, GAIT_FREQ, K->speed_hi);
    derive_landings(K);
}

/* How much a leg whose clip foot is f (in its own step's space, less its anchor) bears: fully
 * while the lower of its ankle and toe is within AIRBORNE_LOW of where it stands flat, nothing by
 * AIRBORNE_SPAN higher (C1). A take with flight phases (RobotExpressive's) has a step's support
 * foot in the air well before the step ends; held as bearing, on a turn the pelvis came down 90 cm
 * (to 25 cm off the floor) for the leg to reach a foot the clip had already lifted 60 cm. */
double foot_bearing(const gw_model *K, int leg, foot f) {
    double off = pymin(f.ankle.y - K->flat_feet[leg].ankle.y, f.toe.y - K->flat_feet[leg].toe.y);
    double scale = K->leg_reach[leg][0];
    return 1.0 - smoothstep((off - AIRBORNE_LOW * scale) / (AIRBORNE_SPAN * scale));
}

/* dist up to start, beyond it eased C1 toward end. */
double eased_toward(double dist, double start, double end) {
    double span = end - start;
    return dist > start ? start + span * (1.0 - exp(-(dist - start) / span)) : dist;
}

/* The hip-ankle distance a leg asked for dist is given: dist up to start, beyond it eased C1
 * toward the most a bearing leg may take (leg_reach), never a straight knee. */
static double eased_from(const gw_model *K, int leg, double dist, double start) { return eased_toward(dist, start, K->leg_reach[leg][1]); }

/* Where a leg's reach begins to ease, the clip's own hip-ankle distance at this point being
 * clip_dist: there, but no more than within short of the clip's longest. */
static double reach_start(const gw_model *K, int leg, double clip_dist, double within) {
    double longest = K->leg_reach[leg][0];
    return pymax(pymin(clip_dist, longest), longest - within);
}

/* What a leg bearing weight is given, asked for dist where the clip's own leg is clip_dist: dist
 * up to the clip's (within SUPPORT_EASE of its longest), beyond it eased C1 toward no more than
 * SUPPORT_SHARE of the way left to a straight leg (nor past leg_reach's most), the pelvis lowered
 * for the rest. Eased from the clip's longest reach alone, a turn (its lean and the pelvis turning
 * over the support foot carry the hip a few cm aside) asked CesiumMan's support leg 1.3 mm more
 * than its clip's where the clip's knee is 7 degrees bent, and took it in the leg: straightened
 * to 0.8 degrees in a frame, where a millimetre is degrees (and the whole way to a straight knee
 * where the clip's is bent, bandai1 musical's at heel-off 28 degrees). */
double eased_reach(const gw_model *K, int leg, double dist, double clip_dist) {
    double ease[2];
    support_ease(K, leg, clip_dist, ease);
    return eased_toward(dist, ease[0], ease[1]);
}

/* Where eased_reach eases a leg's reach from and toward (ease[0], ease[1]) where the clip's own
 * leg is clip_dist. */
void support_ease(const gw_model *K, int leg, double clip_dist, double ease[2]) {
    double start = reach_start(K, leg, clip_dist, SUPPORT_EASE);
    double straight = K->bones[leg].thigh_length + K->bones[leg].shin_length;
    double end = pymin(K->leg_reach[leg][1], start + SUPPORT_SHARE * (straight - start));
    ease[0] = start;
    ease[1] = pymax(end, start + 1e-9);
}

/* Where the IK reaches for a swinging foot asked for ankle, the clip's own hip-ankle distance at
 * this point of the swing being clip_dist: as far as the eased reach allows, blended by exact (0
 * to 1, pose_one) to the foot itself by the time it lands, when the pelvis has come down for it
 * (reach_drop's weight is 1 by then). The ease starts at the clip's own distance, but no more than
 * SWING_EASE short of its longest: a clip that straightens its knee only at heel strike has room
 * to ease a longer step's foot, which reaching forward early in the last frames of its swing
 * snapped the knee straight (the IK's hard stop) where the clip's was still bending. */
static vec3 swing_target(const gw_model *K, int leg, vec3 hip, vec3 ankle, double exact, double clip_dist) {
    vec3 delta = sub(ankle, hip);
    double dist = norm(delta);
    double start = reach_start(K, leg, clip_dist, SWING_EASE);
    if (exact >= 1.0 || dist <= start) return ankle;
    double kept = dist - (1.0 - exact) * (dist - eased_from(K, leg, dist, start));
    /* A leg bearing part of its weight (a heel rising, a foot coming down to land) is lowered for
     * in part and eased in part, and the two together left it reaching past its length: its knee
     * locked straight (CesiumMan at 1.5x its speed, 8 % of frames). A bearing leg is within the
     * eased reach; beyond it the distance eases to the most the IK is asked for. */
    kept = eased_toward(kept, K->leg_reach[leg][1], K->leg_reach[leg][2]);
    return add(hip, scale(delta, kept / dist));
}

/* How far to lower the pelvis so the legs reach their ankles: warps that lengthen the step would
 * otherwise straighten a leg past its length and pull a planted foot. Up to the clip's own
 * hip-ankle distance at this point (clip_dist) nothing changes (so the clip comes back exactly);
 * beyond it the distance is eased, C1 (eased_reach), and the pelvis drops to match. weights say how much each leg's need counts:
 * a planted leg's fully, a swinging one's not until it comes down to land (pose_one), so the
 * pelvis never sinks to let a foot in the air reach further. The larger need of the two is taken
 * by a smooth maximum, so the drop stays C1 where the leg that limits it changes. ease (per leg:
 * on terrain ground_heel_shares', and no less than the pelvis's raise, walk_targets) has the drop
 * set in earlier: from ease short of the clip's longest reach, growing C1 to all of the excess
 * ease past it, so a pelvis rising fast to higher ground slows before a leg to the lower ground is
 * straight, and a leg a raised pelvis stretches is handed back over frames, not within one. */
static double reach_drop(const gw_model *K, const vec3 hips[2], const vec3 ankles[2], const double weights[2], const double *ease, const double clip_dist[2]) {
    double need[2];
    for (int leg = 0; leg < 2; leg++) {
        vec3 delta = sub(hips[leg], ankles[leg]);
        double horizontal2 = delta.x * delta.x + delta.z * delta.z;
        double dist = sqrt(horizontal2 + delta.y * delta.y);
        double wanted = eased_reach(K, leg, dist, clip_dist[leg]);
        need[leg] = pymax(delta.y - sqrt(pymax(wanted * wanted - horizontal2, 0.0)), 0.0);
        if (ease[leg] > 0.0) {
            /* The drop for the hip's height above the clip's longest reach (beyond), from ease
             * before it, growing C1 (quadratically) to the whole of it ease after it. */
            double w = ease[leg], beyond = delta.y - sqrt(pymax(K->leg_reach[leg][0] * K->leg_reach[leg][0] - horizontal2, 0.0));
            if (beyond > -w && beyond < w) need[leg] += (beyond + w) * (beyond + w) / (4.0 * w) - pymax(beyond, 0.0);
        }
        need[leg] *= weights[leg];
    }
    /* Never below the larger need, and the larger need itself where the other is zero: offset by
     * the whole SMOOTH_MAX, the smooth maximum came up to half of it short there (0.25 mm), and
     * a leg the clip has within 0.03 mm of straight (CesiumMan's) was pulled straight by it. */
    double sum = need[0] + need[1], gap = need[0] - need[1];
    if (sum == 0.0) return 0.0; /* most frames: neither leg needs a drop */
    return 0.5 * (sum + sqrt(gap * gap + SMOOTH_MAX * SMOOTH_MAX) - SMOOTH_MAX * exp(-sum / SMOOTH_MAX));
}

/* Still out of reach after the drop (wild input ran the pelvis ahead of a planted foot, further
 * than lowering it can make up): pull the pelvis toward that ankle along the ground until the leg
 * reaches, so the planted foot stays planted. Normal walking never gets here; a foot in the air
 * (weight below 1) is never a reason to. */
static vec3 reach_pull(const gw_model *K, const vec3 hips[2], const vec3 ankles[2], const double weights[2]) {
    vec3 pull = v3(0.0, 0.0, 0.0);
    for (int pass = 0; pass < 2; pass++) {
        for (int leg = 0; leg < 2; leg++) {
            if (weights[leg] < 1.0) continue;
            vec3 delta = sub(add(hips[leg], pull), ankles[leg]);
            double limit = K->leg_reach[leg][1];
            double horizontal = sqrt(delta.x * delta.x + delta.z * delta.z);
            if (norm(delta) > limit && horizontal > 0.0) {
                double excess = horizontal - sqrt(pymax(limit * limit - delta.y * delta.y, 0.0));
                pull = sub(pull, v3(delta.x * excess / horizontal, 0.0, delta.z * excess / horizontal));
            }
        }
    }
    return pull;
}

/* q and r mixed by weight w: r's sign flipped onto q's hemisphere, normalised (the angles between
 * the clip's and the standing pose's rotations are small, where this is slerp to within 1e-3). */
static quat nlerp(quat q, quat r, double w) {
    double s = q.x * r.x + q.y * r.y + q.z * r.z + q.w * r.w < 0.0 ? -w : w;
    return qnormalize(q4((1.0 - w) * q.x + s * r.x, (1.0 - w) * q.y + s * r.y, (1.0 - w) * q.z + s * r.z, (1.0 - w) * q.w + s * r.w));
}

/* How fast a knee the walker bends more than the clip's leaves the clip's swivel for forward (per
 * bend of the clip's). 1.5 keeps CesiumMan's right knee, hyperextended 19 mm where the walker at
 * 0.6 m/s bends it 40, within 39 degrees of forward. Faster turns the knee more for the few mm a
 * turn at the clip's speed asks of a hyperextended knee: 1.75 took CesiumMan's knees on the 2.5 m
 * turn to 22.3 m/s^2, past 1.5 times its take's 14.7 (test_fidelity). */
#define SWIVEL_FADE 1.5

/* Local rotations and translations of the whole skeleton: the clip's upper body under the
 * synthesised root (mixed with the standing pose's by mix, when given), and the legs by two-bone
 * IK to the ankle targets (section 4.5). */
static void solve_skeleton(const gw_model *K, gw_scratch *work, segment g, vec3 root_pos, quat root_rot, vec3 ankles[2], quat ankle_rots[2],
                           const quat bases[2], const vec3 forwards[2], const double weights[2], const double exact[2], const double heel_lift[2], const double reach_ease[2], const upper_mix *mix,
                           double *rot, double *trans) {
    const long long n = K->joints;
    /* The clip's local rotations, sampled and normalised straight into rot (its channels come
     * first, in joint order). The pelvis's and the ankles' are solved below without
     * reading the clip's, which they overwrite: normalised with the rest, they need no test. */
    rotations_at(&K->clip, g, n, rot);
    if (mix != NULL)
        for (long long j = 0; j < n; j++) q4_put(rot + 4 * j, nlerp(q4_at(rot + 4 * j), q4_at(mix->rotations + 4 * j), mix->weight));
    memcpy(trans, K->rest_offsets, sizeof(double) * 3 * n);
    v3_put(trans, v3_at(K->root_t0));
    /* World transforms from the pelvis down to the thighs' parents. */
    const long long pelvis = K->pelvis;
    const int64_t *slot = K->chain_slot;
    work->world_rot[slot[pelvis]] = root_rot;
    work->world_pos[slot[pelvis]] = v3(0.0, 0.0, 0.0);
    for (long long c = 0; c < K->hip_chain_length; c++) {
        long long j = K->hip_chain[c], p = K->parents[j];
        quat parent_rot = work->world_rot[slot[p]];
        work->world_rot[slot[j]] = qmul(parent_rot, q4_at(rot + 4 * j));
        work->world_pos[slot[j]] = add(work->world_pos[slot[p]], qrot(parent_rot, v3_at(trans + 3 * j)));
    }
    vec3 hips[2];
    for (int leg = 0; leg < 2; leg++) {
        long long thigh = K->legs[leg][0], p = K->parents[thigh];
        hips[leg] = add(add(work->world_pos[slot[p]], qrot(work->world_rot[slot[p]], v3_at(trans + 3 * thigh))), root_pos);
    }
    if (K->terrain.heights) ground_heel_lift(K, hips, ankles, ankle_rots, heel_lift, work->heel_rise);
    /* Each knee's bend in the clip (CH_BEND, mixed with the standing pose's), sampled as a vector
     * so that a knee passing through straight does not swing round, and the hip-ankle distance it
     * gives the clip's leg, which the legs' reach eases from (reach_drop, swing_target). */
    double bends[4];
    channels_at(&K->clip, g, 4 * n + CH_BEND, 4, bends);
    double bend[2], clip_dist[2];
    for (int leg = 0; leg < 2; leg++) {
        if (mix != NULL) {
            bends[2 * leg] += mix->weight * (mix->bend[leg][0] - bends[2 * leg]);
            bends[2 * leg + 1] += mix->weight * (mix->bend[leg][1] - bends[2 * leg + 1]);
        }
        bend[leg] = sqrt(bends[2 * leg] * bends[2 * leg] + bends[2 * leg + 1] * bends[2 * leg + 1]);
        clip_dist[leg] = hip_ankle_distance(&K->bones[leg], bend[leg]);
    }
    double drop = reach_drop(K, hips, ankles, weights, reach_ease, clip_dist);
    for (int leg = 0; leg < 2; leg++) hips[leg].y = hips[leg].y - drop;
    vec3 pull = reach_pull(K, hips, ankles, weights);
    for (int leg = 0; leg < 2; leg++) hips[leg] = add(hips[leg], pull);
    root_pos = add(v3(root_pos.x, root_pos.y - drop, root_pos.z), pull);
    quat anc_inv = qinv(q4_at(K->anc_rot));
    q4_put(rot + 4 * pelvis, qmul(anc_inv, root_rot));
    v3_put(trans + 3 * pelvis, qrot(anc_inv, sub(root_pos, v3_at(K->anc_pos))));
    for (int leg = 0; leg < 2; leg++) {
        long long thigh = K->legs[leg][0], knee = K->legs[leg][1], ankle = K->legs[leg][2];
        quat parent_rot = work->world_rot[slot[K->parents[thigh]]];
        quat thigh_ref = qmul(parent_rot, q4_at(rot + 4 * thigh));
        double bend_cos = bends[2 * leg], bend_sin = bends[2 * leg + 1];
        vec3 target = swing_target(K, leg, hips[leg], ankles[leg], exact[leg], clip_dist[leg]);
        double wanted = knee_off_axis(&K->bones[leg], norm(sub(target, hips[leg])));
        /* The swivel: the clip's where the walker's knee bends no more than the clip's; where it bends
         * more, it turns from the clip's towards forward (the knee as far aside as the clip's, bent the
         * rest of the way ahead), the clip's part fading by e^-SWIVEL_FADE for each bend of the clip's
         * the walker's knee bends past it. So a knee straight or hyperextended in the clip that the
         * walker bends, bends the way knees do, and one the walker straightens onto the clip's
         * hyperextended bend comes round to it through the side over the frames the bends close in.
         * The bend the clip lacks added forward as a vector left a 7 mm vector to turn by where
         * CesiumMan's right knee, hyperextended 19 mm, bends 40 at 0.6 m/s: the knee swung 65 degrees
         * aside and back in 4 frames. */
        double swivel_cos = bend[leg] > 0.0 ? bend_cos / bend[leg] : 1.0, swivel_sin = bend[leg] > 0.0 ? bend_sin / bend[leg] : 0.0;
        if (wanted > bend[leg]) {
            double forward = atan2(bend_sin, sqrt(wanted * wanted - bend_sin * bend_sin));
            double clip_part = bend[leg] > 0.0 ? exp(-SWIVEL_FADE * (wanted / bend[leg] - 1.0)) : 0.0;
            double swivel = forward + (atan2(bend_sin, bend_cos) - forward) * clip_part;
            swivel_cos = cos(swivel);
            swivel_sin = sin(swivel);
        }
        leg_rotations w = two_bone_ik(hips[leg], target, swivel_cos, swivel_sin, forwards[leg], thigh_ref, q4_at(rot + 4 * knee), &K->bones[leg]);
        q4_put(rot + 4 * thigh, qmul(qinv(parent_rot), w.thigh));
        q4_put(rot + 4 * knee, qmul(qinv(w.thigh), w.knee));
        q4_put(rot + 4 * ankle, qmul(qinv(w.knee), ankle_rots[leg]));
        /* The toes keep the orientation they would have had without the foot's flexion: a foot
         * pitched further at push-off bends its toes on the floor rather than pressing them into it. */
        long long toe = K->legs[leg][3];
        quat toes = qmul(bases[leg], q4_at(rot + 4 * toe));
        q4_put(rot + 4 * toe, qnormalize(qmul(qinv(ankle_rots[leg]), toes)));
    }
}

quat clip_toes(const gw_model *K, segment g, int leg) {
    double q[4];
    channels_at(&K->clip, g, 4 * K->legs[leg][3], 4, q);
    return qnormalize(q4_at(q));
}

/* How far a closing foot's ankle rises, pitched toe up by phi from its mid foot-flat about step
 * k's closing heel (on the floor, closing_heel behind the ankle) rather than about the ankle. */
double heel_rise(const gw_model *K, int k, double phi) {
    double h = K->flat_feet[1 - k].ankle.y;
    return h * cos(phi) + K->closing_heel[k] * sin(phi) - h;
}

/* Curve c's value at the end of walker i's step: its last knot's. */
static double end_value(const gw_state *S, long long i, int c) { return knots_x(S, i, c)[last_valid_knot(knots_t(S, i, c))]; }

/* A closing foot's own time: the walker's, run ahead over the last CLOSE_LAND_EASE of the closing
 * step, so that the foot is down on its place CLOSE_LANDED of the step before the walker comes to
 * rest and still from there, while the pelvis settles. Its time warp, and every curve, come to
 * rest with the pelvis (slope 0 at its end): timed with them, CesiumMan's closing foot (whose
 * clip pitches it 44 degrees toe up at the landing, flexed out as it comes down) covered its last
 * 2.8 mm at 0.5-1.1 mm a frame, over the last 5 frames before it stood. The remaining time r maps
 * onto the foot's remaining r1 (a u + (1 - a) u^2), u = (r - r0) / (r1 - r0), a = 1 + r0 / r1:
 * 0 at r0 and r1 with slope 1 at r1, so the foot's time is C1 and runs up to (r1 + r0) / (r1 - r0)
 * times as fast. */
double closing_foot_time(const gw_state *S, long long i) {
    double w = S->time[i];
    if (S->mode[i] != MODE_CLOSE) return w;
    double w_oc = S->blend[4 * i + 3], r = w_oc - w;
    double r1 = CLOSE_LAND_EASE * w_oc, r0 = CLOSE_LANDED * w_oc;
    if (r >= r1) return w;
    if (r <= r0) return w_oc;
    double u = (r - r0) / (r1 - r0), a = 1.0 + r0 / r1;
    return w_oc - r1 * (a * u + (1.0 - a) * u * u);
}

/* How far a swing foot whose toe is deficit below the clip's is raised: nothing where it is not
 * below, all of it from CLEARANCE_SOFTNESS below, and a C1 cubic between (never more than the
 * deficit). The smooth positive part 0.5 (d + sqrt(d^2 + s^2) - s) it replaces fell s/2 short of
 * every deficit and lowered a toe above the clip's by up to s/2: RobotExpressive's swing top came
 * out 0.39 mm under its clip's, 2.0 mm under by its own flexion there. */
static double clearance_raise(double deficit) {
    if (deficit <= 0.0) return 0.0;
    if (deficit >= CLEARANCE_SOFTNESS) return deficit;
    double u = deficit / CLEARANCE_SOFTNESS;
    return CLEARANCE_SOFTNESS * u * u * (2.0 - u);
}

/* The IK's targets for walker i as the paper's walking puts them (sections 4.2-4.4). */
void walk_targets(const gw_model *K, const gw_state *S, gw_scratch *work, long long i, pose_targets *p) {
    int k = (int)S->step[i];
    double *value = work->value;
    curves_at(K, S, i, S->time[i], value, NULL);
    const double(*ev)[4] = K->events;
    double t_clip = clamp(value[TAU], ev[k][0], ev[k][3]);
    segment g = seg_at(K, t_clip);
    double heading = S->heading[i];
    yaw turn = heading_yaw(S, i, 0);
    vec3 place = v3(S->origin[2 * i], 0.0, S->origin[2 * i + 1]);
    vec3 anchor_k = v3_at(K->anchor[k]);
    /* The clip's root and feet channels (CH_ROOT to CH_BEND), sampled at once: one Hermite basis for all. */
    double clip[CH_BEND];
    channels_at(&K->clip, g, 4 * K->joints, CH_BEND, clip);

    /* Root: warps (Table 1), then lean about the line of travel, then the turn (equation 2). */
    vec3 root = sub(v3_at(clip + CH_ROOT), anchor_k);
    root = v3(root.x, root.y + value[ROOT_Y], root.z + value[ROOT_Z]);
    quat clip_rot = qnormalize(q4_at(clip + CH_ROOT + 3));
    quat root_rot = qmul(qabout_y((value[ROOT_RY] - 1.0) * qheading(clip_rot)), clip_rot);
    yaw lean = lean_yaw(S, i);
    quat lean_q = q4(0.0, 0.0, -lean.half_s, lean.half_c); /* about +Z by minus the lean */
    vec3 axis_point = v3(K->line_x[k], 0.0, root.z);
    root = add(axis_point, qrot(lean_q, sub(root, axis_point)));
    root_rot = qmul(lean_q, root_rot);
    /* The swing space turned by alpha from the step's heading: heading + alpha's yaw, composed. */
    yaw turned = yaw_add(turn, yaw_of(value[TURN_ALPHA]));
    vec3 root_world = add(place, yaw_rotate(turned, v3(root.x + value[TURN_D], root.y, root.z)));
    quat root_rot_world = qmul(yaw_quat(turned), root_rot);

    /* Support foot: planted in step space, pitched by its flexion about the joint in contact. */
    foot planted = foot_minus(foot_of_channels(K, clip, g, k), anchor_k);
    vec3 support_axis = flex_axis(K, k, planted);
    foot support = t_clip > K->foot_flat[k][1] ? rolled_foot(planted, support_axis, value[FLEX_SUPPORT], K->foot_ankle[k][1], K->heel_clear)
                                               : flex_foot(planted, support_axis, value[FLEX_SUPPORT], 0);
    vec3 support_ankle = add(place, yaw_rotate(turn, support.ankle));
    quat support_rot = qmul(yaw_quat(turn), support.rot);
    quat support_base = qmul(yaw_quat(turn), support.base);

    /* Swing foot: the trailing foot until lift-off, then the warped, turned clip foot (equation 3),
     * at the foot's own time (a closing foot's runs ahead: closing_foot_time). */
    int swing = 1 - k;
    vec3 swing_ankle;
    quat swing_rot, swing_base;
    double swing_heading;
    vec3 swing_forward;
    double w_foot = closing_foot_time(S, i), ahead[NUM_CURVES];
    const double *fv = value;
    double t_foot = t_clip;
    foot swing_clip;
    double closing_down = -1.0; /* how far a closing foot has come down onto its place (-1: none) */
    if (w_foot > S->time[i]) {
        curves_at(K, S, i, w_foot, ahead, NULL);
        fv = ahead;
        t_foot = clamp(fv[TAU], ev[k][0], ev[k][3]);
        segment g_foot = seg_at(K, t_foot);
        double clip_foot_channels[CH_BEND];
        channels_at(&K->clip, g_foot, 4 * K->joints, CH_BEND, clip_foot_channels);
        swing_clip = foot_of_channels(K, clip_foot_channels, g_foot, swing);
    } else {
        swing_clip = foot_of_channels(K, clip, g, swing);
    }
    double foot_alpha = fv[TURN_ALPHA];
    if (t_foot >= ev[k][1]) {
        foot f = swing_clip;
        vec3 w_ankle = sub(f.ankle, anchor_k);
        w_ankle = v3(w_ankle.x + fv[SWING_X] + fv[TURN_D], w_ankle.y + fv[SWING_Y], w_ankle.z + fv[SWING_Z]);
        if (S->mode[i] == MODE_CLOSE || S->mode[i] == MODE_STAND) { /* a closing foot comes straight down onto its place (stand.c) */
            long long a = 4 * K->joints + CH_ANKLE + 3 * swing;
            segment g_oc = seg_at(K, ev[k][3]);
            double place_x = ch(K, g_oc, a) - anchor_k.x + end_value(S, i, SWING_X) + end_value(S, i, TURN_D);
            double place_z = ch(K, g_oc, a + 2) - anchor_k.z + end_value(S, i, SWING_Z);
            double down = smoothstep(((t_foot - ev[k][2]) / (ev[k][3] - ev[k][2]) - CLOSE_DOWN) / (1.0 - CLOSE_DOWN));
            w_ankle.x += down * (place_x - w_ankle.x);
            w_ankle.z += down * (place_z - w_ankle.z);
            /* It comes down on its heel as the clip's does, and its flexion turns it flat about
             * that heel as it comes down onto its place: its ankle goes down with the pitch it
             * loses. Turned about the ankle, the whole way lowered by what the clip's landing
             * pitch lifts it, the ankle went 1.3 mm under where it stands as the clip's heel
             * struck (bandai-on-robot: the clip's ankle is lowest there, before T_OC, its toe
             * still rising, 9 mm above where it stands at T_OC). */
            double clip_pitch = elevation(sub(f.toe, f.ankle)) - elevation(sub(K->flat_feet[swing].toe, K->flat_feet[swing].ankle));
            w_ankle.y += down * (heel_rise(K, k, clip_pitch - fv[FLEX_SWING]) - heel_rise(K, k, clip_pitch));
            closing_down = down;
        }
        /* Its flexion pitches it about flex_axis, as the support and trailing feet's do. An axis
         * square to its toe and up turned round as the toe passed under the ankle in early swing,
         * and a slower step's flexion flipped the foot (bandai1 musical at 0.5 m/s: the toe 6 cm back
         * in a frame). */
        vec3 axis = flex_axis(K, swing, f);
        yaw swing_yaw = yaw_of(fv[SWING_YAW]);
        quat w_rot = qmul(yaw_quat(swing_yaw), qmul(qaxis(axis, fv[FLEX_SWING]), f.rot));
        /* Clearance: the swing foot's flexion pitches it about the ankle; where that would carry
         * the toe lower than the clip's toe is at this point of the swing, the foot is raised by
         * the difference (clearance_raise, eased in C1, so nothing pops where it starts). The toes
         * keep their own orientation (solve_skeleton), so their tips clear as the clip's do. */
        double clear_y = f.toe.y - anchor_k.y;
        int closing = S->mode[i] == MODE_CLOSE || S->mode[i] == MODE_STAND;
        if (closing) /* a closing foot lands flat, not on the clip's heel strike (stand.c) */
            clear_y -= smoothstep((t_foot - ev[k][2]) / (ev[k][3] - ev[k][2])) * (clear_y - K->flat_feet[swing].toe.y);
        double deficit = clear_y - (w_ankle.y + qrot(w_rot, v3_at(K->toe_offset[swing])).y);
        double raise = clearance_raise(deficit);
        /* A walking foot's raise is gone by its landing, where the support foot takes over without
         * one: kept to the end, a slower step's foot (flexed 27 degrees flatter than the clip's for
         * the landing, bandai2 masculine at 0.5 m/s) hung 55 mm up in the frame before it landed. */
        if (!closing) raise *= 1.0 - smoothstep((t_foot - K->toe_down[k]) / (ev[k][3] - K->toe_down[k]));
        w_ankle.y += raise;
        yaw foot_turned = fv == value ? turned : yaw_add(turn, yaw_of(foot_alpha)); /* heading + foot_alpha */
        swing_ankle = add(place, yaw_rotate(foot_turned, w_ankle));
        swing_rot = qmul(yaw_quat(foot_turned), w_rot);
        swing_base = qmul(yaw_quat(foot_turned), qmul(yaw_quat(swing_yaw), f.base));
        if (closing_down >= 0.0) {
            /* A closing foot's toes come down with it: from the clip's at the foot's own time on
             * its unflexed base (as any swing foot's) to the clip's at its mid foot flat on the
             * foot itself, flat, where they lie on the floor; standing keeps them as they came
             * down. solve_skeleton puts the clip's toes at t_clip on the base, which carries the
             * turn. Left at t_clip, they turned on after the foot was down (CesiumMan's tip 0.12 mm
             * standing); on the unflexed base, they stood as the clip's heel strike holds them, the
             * tip 11-20 mm above where the walk's rest (the bundled walk's, CMU 131's). */
            quat on_base = qmul(f.base, clip_toes(K, seg_at(K, t_foot), swing));
            quat on_foot = qmul(qmul(qaxis(axis, fv[FLEX_SWING]), f.rot), clip_toes(K, seg_at(K, K->flat_time[swing]), swing));
            quat toes = qmul(nlerp(on_base, on_foot, closing_down), qinv(clip_toes(K, g, swing)));
            swing_base = qmul(yaw_quat(foot_turned), qmul(yaw_quat(swing_yaw), toes));
        }
        swing_heading = heading + foot_alpha;
        /* The knee's plane turns with the swing foot (SWING_YAW from the trailing foot's heading at
         * lift-off), as it turned with the trailing foot until then: taken from the step's heading,
         * it swung by the foot's whole yaw in the lift-off frame (after a late corner the knee went
         * 12 cm in a frame). */
        swing_forward = yaw_direction(yaw_add(foot_turned, swing_yaw));
    } else {
        ground trailing = {S->trailing_origin[2 * i], S->trailing_origin[2 * i + 1]};
        foot f = trailing_foot(K, k, swing_clip, trailing, heading_yaw(S, i, 1), fv[FLEX_TRAILING], swing);
        swing_ankle = f.ankle;
        swing_rot = f.rot;
        swing_base = f.base;
        swing_heading = S->trailing_heading[i];
        swing_forward = yaw_direction(heading_yaw(S, i, 1));
    }
    if (K->terrain.heights)
        ground_pose(K, S, i, value, fv, t_foot >= ev[k][1], &support_ankle, &support_rot, &support_base, &swing_ankle, &swing_rot, &swing_base,
                    swing_heading, &root_world, &root_rot_world);
    /* How much each leg's reach counts for the pelvis (reach_drop): the support leg's and the
     * trailing leg's until lift-off fully, while the clip has their feet on the floor
     * (foot_bearing); the swing leg's fading to nothing over the first half of the way to feet
     * adjacent (C1 across lift-off, where the trailing leg is longest), then
     * from feet adjacent back to fully at SWING_DROP_END of the way to landing, where it takes the
     * weight. While it counts for less, the swing leg reaches only as far as its eased reach
     * (swing_target); by landing, for the foot itself. */
    p->weights[k] = p->exact[k] = foot_bearing(K, k, planted);
    double lifted = (t_foot - ev[k][1]) / (0.5 * (ev[k][2] - ev[k][1]));
    double late = (t_foot - ev[k][2]) / (ev[k][3] - ev[k][2]);
    /* The trailing foot bears as the clip's does up to lift-off, and what it bears then fades. */
    foot trailing_clip = t_foot < ev[k][1] ? swing_clip : K->lift_off_feet[k][0];
    double leaving = (1.0 - smoothstep(lifted)) * foot_bearing(K, swing, foot_minus(trailing_clip, v3_at(K->anchor[swing])));
    p->weights[swing] = pymax(leaving, smoothstep(late / SWING_DROP_END));
    p->exact[swing] = pymax(leaving, smoothstep((late - SWING_DROP_END) / (1.0 - SWING_DROP_END)));
    if (K->terrain.heights) ground_heel_shares(K, S, i, k, t_clip, p->heel_lift, p->reach_ease);
    else p->heel_lift[0] = p->heel_lift[1] = p->reach_ease[0] = p->reach_ease[1] = 0.0;
    /* A pelvis the warps raise above the clip's (a slower step's) stretches a leg the clip has
     * all but straight, and the reach limit, easing from the clip's own leg to no more than 0.1 mm
     * past it (CesiumMan's at heel rise), pinned the knee at 1.3 degrees while the drop took the
     * excess; as the heel rose the excess ran out at 1.8 mm a frame, and the knee went from pinned
     * to 8.9 degrees in a frame (0.6x its speed). The limit sets in as far short as the pelvis is
     * raised, so the drop hands the leg back over a few frames; none at the clip's own speed. The
     * support leg's and the trailing leg's (the swing leg's until feet adjacent, where it bears
     * nothing): a landing's reach is planned into ROOT_Y (plan.c's drop_for_reach). */
    double raised = pymax(value[ROOT_Y], 0.0);
    p->reach_ease[k] = pymax(p->reach_ease[k], raised);
    if (t_foot < ev[k][2]) p->reach_ease[swing] = pymax(p->reach_ease[swing], raised);
    p->ankles[k] = support_ankle;
    p->ankle_rots[k] = support_rot;
    p->bases[k] = support_base;
    p->forwards[k] = yaw_direction(turn);
    p->ankles[swing] = swing_ankle;
    p->ankle_rots[swing] = swing_rot;
    p->bases[swing] = swing_base;
    p->forwards[swing] = swing_forward;
    p->root = root_world;
    p->root_rot = root_rot_world;
    p->g = g;
    p->t_clip = t_clip;
}

void solve_targets(const gw_model *K, gw_scratch *work, const pose_targets *p, const upper_mix *mix, double *rot, double *trans) {
    vec3 ankles[2] = {p->ankles[0], p->ankles[1]}; /* the IK may lift a heel on terrain */
    quat ankle_rots[2] = {p->ankle_rots[0], p->ankle_rots[1]};
    solve_skeleton(K, work, p->g, p->root, p->root_rot, ankles, ankle_rots, p->bases, p->forwards, p->weights, p->exact, p->heel_lift, p->reach_ease, mix, rot, trans);
}

/* Planted only where the clip is planted on both frames around the sampled time. */
void walk_contacts(const gw_model *K, const gw_scratch *work, double t_clip, unsigned char *contacts) {
    double s = t_clip * K->clip_fps;
    long long last = K->num_frames - 1;
    s = s == s ? clamp(s, 0.0, (double)last) : 0.0;
    long long below = imin(imax((long long)floor(s + 1e-9), 0), last);
    long long above = imin(imax((long long)ceil(s - 1e-9), 0), last);
    for (int leg = 0; leg < 2; leg++)
        for (int joint = 0; joint < 2; joint++)
            contacts[2 * leg + joint] = K->contacts[4 * below + 2 * leg + joint] && K->contacts[4 * above + 2 * leg + joint];
    if (K->terrain.heights) ground_contacts(work, contacts);
}

void pose_one(const gw_model *K, const gw_state *S, gw_scratch *work, long long i, gw_pose out) {
    pose_targets p;
    walk_targets(K, S, work, i, &p);
    solve_targets(K, work, &p, NULL, out.rot, out.trans);
    v3_put(out.root, p.root);
    walk_contacts(K, work, p.t_clip, out.contacts);
}

/* Playing the clip back, the baseline the synthesizer's cost is measured against
 * (benchmarks/bench_crowd.py): the clip's local rotations at clip time t_clip, normalised, and FK
 * over the rest offsets to world rotations (J, 4) and positions (J, 3). */
void play_one(const gw_model *K, double t_clip, double *world_rot, double *world_pos) {
    /* Sampled as the synthesizer samples them (solve_skeleton): the local rotations into world_rot,
     * each replaced by its world rotation in joint order (parents come before their children). */
    rotations_at(&K->clip, seg_at(K, t_clip), K->joints, world_rot);
    for (long long j = 0; j < K->joints; j++) {
        quat local = q4_at(world_rot + 4 * j);
        vec3 offset = v3_at(K->rest_offsets + 3 * j);
        long long p = K->parents[j];
        if (p < 0) {
            q4_put(world_rot + 4 * j, local);
            v3_put(world_pos + 3 * j, offset);
        } else {
            quat parent_rot = q4_at(world_rot + 4 * p);
            q4_put(world_rot + 4 * j, qmul(parent_rot, local));
            v3_put(world_pos + 3 * j, add(v3_at(world_pos + 3 * p), qrot(parent_rot, offset)));
        }
    }
}
