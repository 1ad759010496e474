/* Analytic two-bone leg IK with a swivel (pole) value (paper section 4.5; gaitwalk.gaitlib.ik). */
#ifndef GAITWALK_IK_H
#define GAITWALK_IK_H

#include "vec.h"

typedef struct { quat thigh, knee; } leg_rotations;
/* A leg's bones: the knee's offset in the thigh, the ankle's in the knee, and their lengths. */
typedef struct { vec3 knee_offset, ankle_offset; double thigh_length, shin_length; } leg_bones;

static inline leg_bones bones_of(vec3 knee_offset, vec3 ankle_offset) {
    leg_bones b = {knee_offset, ankle_offset, norm(knee_offset), norm(ankle_offset)};
    return b;
}

/* World rotations of thigh and knee that put the ankle at target with the knee at a swivel (the
 * angle whose cosine and sine are swivel_cos and swivel_sin) about the hip-target axis from forward.
 *
 * The knee position is unique given the swivel; the rotations are the smallest ones carrying the
 * reference pose's bones (thigh_ref: the thigh's world rotation, knee_local: the knee's local
 * rotation under it) onto the solved ones, so bone twist comes from the reference. Out of reach, the leg points straight at the target. A leg pointing along
 * forward has no swivel: the knee then bends any way that reaches. */
/* The leg's reach toward a target dist from the hip (within what its bones can do) and the cosine
 * of the hip's angle between the thigh and the hip-target axis. */
static inline double leg_triangle(double thigh_length, double shin_length, double dist, double *cos_hip) {
    double reach = pymin(pymax(dist, fabs(thigh_length - shin_length) + 1e-9), (thigh_length + shin_length) * (1.0 - 1e-9));
    *cos_hip = clamp((thigh_length * thigh_length + reach * reach - shin_length * shin_length) / (2.0 * thigh_length * reach), -1.0, 1.0);
    return reach;
}

/* How far off the hip-target axis the knee stands when the target is dist from the hip. */
/* The inverse: the hip-ankle distance of a leg whose knee is off_axis from the hip-ankle axis. */
static inline double hip_ankle_distance(const leg_bones *bones, double off_axis) {
    double r2 = off_axis * off_axis;
    return sqrt(pymax(bones->thigh_length * bones->thigh_length - r2, 0.0)) + sqrt(pymax(bones->shin_length * bones->shin_length - r2, 0.0));
}

static inline double knee_off_axis(const leg_bones *bones, double dist) {
    double cos_hip;
    leg_triangle(bones->thigh_length, bones->shin_length, dist, &cos_hip);
    return bones->thigh_length * sqrt(1.0 - cos_hip * cos_hip);
}

/* sin 15 and sin 5 degrees: a leg within this of level, and from this on, measures its swivel from the sagittal reference */
#define LEVEL_FROM 0.25881904510252074
#define LEVEL_FULL 0.08715574274765817

/* The direction a knee's swivel is measured from, about a leg along axis (unit, hip to ankle):
 * forward's part normal to the axis. Within LEVEL_FROM of level, that turns into axis x lateral
 * (lateral = up x forward: the same direction for a leg in its sagittal plane below the hip),
 * which does not turn over where the leg passes level along forward: forward's part vanishes
 * there and comes back the other way, and a knee kicked back to its hip's height turned over from
 * below the leg to above it in a frame (CesiumMan down the made 28 and 40 cm stairs, 47 cm). Its
 * zero is a leg pointing straight aside at its hip's height instead. A walk on flat ground keeps
 * its legs further from level (at most 65 degrees from down on the test_walker paths and speed
 * steps at 60 fps): forward's part alone, as before. gaitwalk.gaitlib.ik's _swivel_frame is the same. */
static inline vec3 swivel_reference(vec3 axis, vec3 forward) {
    vec3 along = sub(forward, scale(axis, dot(forward, axis)));
    if (axis.y > -LEVEL_FROM) { /* (a walk's legs are nearly always further from level: one compare) */
        double level = smoothstep((axis.y + LEVEL_FROM) / (LEVEL_FROM - LEVEL_FULL));
        along = add(scale(along, 1.0 - level), scale(cross(axis, cross(v3(0.0, 1.0, 0.0), forward)), level));
    }
    if (norm(along) < 1e-9) /* the leg points along forward (or, level, aside): the swivel means nothing, any knee will do */
        along = cross(axis, fabs(axis.x) < 0.9 ? v3(1.0, 0.0, 0.0) : v3(0.0, 1.0, 0.0));
    return unit(along);
}

ALWAYS_INLINE leg_rotations two_bone_ik(vec3 hip, vec3 target, double swivel_cos, double swivel_sin, vec3 forward, quat thigh_ref, quat knee_local, const leg_bones *bones) {
    double thigh_length = bones->thigh_length, shin_length = bones->shin_length;
    vec3 knee_offset = bones->knee_offset, ankle_offset = bones->ankle_offset;
    vec3 u = sub(target, hip);
    double dist = norm(u);
    double d = pymax(dist, 1e-12);
    vec3 axis = v3(u.x / d, u.y / d, u.z / d);
    double cos_hip;
    double reach = leg_triangle(thigh_length, shin_length, dist, &cos_hip);
    double sin_hip = sqrt(1.0 - cos_hip * cos_hip);
    vec3 ref = swivel_reference(axis, forward);
    vec3 side = cross(axis, ref);
    vec3 bend = add(scale(ref, swivel_cos), scale(side, swivel_sin));
    vec3 knee = add(hip, scale(add(scale(axis, cos_hip), scale(bend, sin_hip)), thigh_length));
    vec3 ankle = add(hip, scale(axis, reach));
    leg_rotations r;
    r.thigh = qmul(qbetween(qrot(thigh_ref, knee_offset), sub(knee, hip)), thigh_ref);
    /* Keep the reference's knee local rotation, then swing the shin onto the solved direction. */
    quat knee_carried = qmul(r.thigh, knee_local);
    r.knee = qmul(qbetween(qrot(knee_carried, ankle_offset), sub(ankle, knee)), knee_carried);
    return r;
}

#endif
