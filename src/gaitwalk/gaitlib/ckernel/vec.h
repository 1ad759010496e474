/* Vectors and quaternions over plain structs: the arithmetic every other file of the kernel uses.
 *
 * Conventions (gaitwalk.gaitlib.quat's): Y up, metres, right-handed; quaternions are xyzw and
 * qmul(a, b) applies b first. Every function is small, pure and static inline. min and max follow
 * Python's min(a, b) and max(a, b) (the first argument wins ties and NaN comparisons), and the
 * expressions keep the order of the numba kernel they replace, so results agree to the last bit
 * (the build turns off floating-point contraction: no fused multiply-adds). */
#ifndef GAITWALK_VEC_H
#define GAITWALK_VEC_H

#include <math.h>

/* For the small functions that take or return a quat or a vec3 (and the kernel's Hermite curves
 * and IK) and that GCC at some calls left out of line, where those structs go through memory:
 * inlined, 800 walkers' frame takes 4.9 % fewer instructions and 8-11 % less time. */
#if defined(__GNUC__)
#define ALWAYS_INLINE static inline __attribute__((always_inline))
#else
#define ALWAYS_INLINE static inline
#endif

typedef struct { double x, y, z; } vec3;
typedef struct { double x, y, z, w; } quat;

static inline double pymin(double a, double b) { return b < a ? b : a; }
static inline double pymax(double a, double b) { return b > a ? b : a; }
static inline double clamp(double v, double lo, double hi) { return pymin(pymax(v, lo), hi); }
/* 0 below 0, 1 above 1, the C1 cubic 3u^2 - 2u^3 in between. */
static inline double smoothstep(double u) {
    u = clamp(u, 0.0, 1.0);
    return u * u * (3.0 - 2.0 * u);
}
static inline long long imin(long long a, long long b) { return b < a ? b : a; }
static inline long long imax(long long a, long long b) { return b > a ? b : a; }

/* Python's float modulo: the result takes the sign of the divisor. An a already within (0, b) is
 * its own remainder: most of wrap_angle's angles are, and fmod is most of its cost. */
static inline double pymod(double a, double b) {
    if (a > 0.0 && a < b) return a;
    double m = fmod(a, b);
    if (m != 0.0) {
        if ((b < 0.0) != (m < 0.0)) m += b;
    } else {
        m = copysign(0.0, b);
    }
    return m;
}

/* An angle into [-pi, pi). */
static inline double wrap_angle(double angle) {
    const double pi = 3.141592653589793;
    return pymod(angle + pi, 2.0 * pi) - pi;
}

/* Whether hypot(x, z) <= limit: decided by x^2 + z^2 where that is clear of limit^2 by far more
 * than either's rounding, by hypot itself only within 1e-9 of it (the same answer, mostly without
 * hypot's 50-odd instructions). */
static inline int within_distance(double x, double z, double limit) {
    double d2 = x * x + z * z, l2 = limit * limit;
    if (limit >= 0.0 && d2 < l2 * (1.0 - 1e-9)) return 1;
    if (d2 > l2 * (1.0 + 1e-9)) return 0;
    return hypot(x, z) <= limit;
}

static inline double harmonic(double a, double b) { return 2.0 * a * b / pymax(a + b, 1e-12); }

static inline vec3 v3(double x, double y, double z) { vec3 r = {x, y, z}; return r; }
static inline quat q4(double x, double y, double z, double w) { quat r = {x, y, z, w}; return r; }
static inline vec3 v3_at(const double *a) { return v3(a[0], a[1], a[2]); }
static inline quat q4_at(const double *a) { return q4(a[0], a[1], a[2], a[3]); }
static inline void v3_put(double *a, vec3 v) { a[0] = v.x; a[1] = v.y; a[2] = v.z; }
static inline void q4_put(double *a, quat q) { a[0] = q.x; a[1] = q.y; a[2] = q.z; a[3] = q.w; }

static inline vec3 add(vec3 a, vec3 b) { return v3(a.x + b.x, a.y + b.y, a.z + b.z); }
static inline vec3 sub(vec3 a, vec3 b) { return v3(a.x - b.x, a.y - b.y, a.z - b.z); }
static inline vec3 scale(vec3 a, double s) { return v3(a.x * s, a.y * s, a.z * s); }
static inline double dot(vec3 a, vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline vec3 cross(vec3 a, vec3 b) { return v3(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x); }
static inline double norm(vec3 a) { return sqrt(a.x * a.x + a.y * a.y + a.z * a.z); }

static inline vec3 unit(vec3 a) {
    double n = pymax(norm(a), 1e-12);
    return v3(a.x / n, a.y / n, a.z / n);
}

ALWAYS_INLINE quat qmul(quat a, quat b) {
    return q4(a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
              a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
              a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
              a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z);
}

static inline quat qinv(quat q) { return q4(-q.x, -q.y, -q.z, q.w); }

ALWAYS_INLINE vec3 qrot(quat q, vec3 v) {
    vec3 u = v3(q.x, q.y, q.z);
    vec3 t = scale(cross(u, v), 2.0);
    return add(add(v, scale(t, q.w)), cross(u, t));
}

ALWAYS_INLINE quat qnormalize(quat q) {
    double n = sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
    return q4(q.x / n, q.y / n, q.z / n, q.w / n);
}

/* The sine and cosine of one angle in one call: GCC merges a sin and a cos into it only where it
 * sees both together, and glibc's sincos returns sin's and cos's results to the last bit. */
static inline void sin_cos(double angle, double *s, double *c) {
#if defined(__GNUC__)
    __builtin_sincos(angle, s, c);
#else
    *s = sin(angle);
    *c = cos(angle);
#endif
}

/* Rotation by angle about a unit axis. */
static inline quat qaxis(vec3 axis, double angle) {
    double s, c;
    sin_cos(0.5 * angle, &s, &c);
    return q4(axis.x * s, axis.y * s, axis.z * s, c);
}

static inline quat qabout_y(double angle) {
    double s, c;
    sin_cos(0.5 * angle, &s, &c);
    return q4(0.0, s, 0.0, c);
}

/* Heading of a rotation: the angle of its +Z about +Y (+Z turning toward +X). */
static inline double qheading(quat q) {
    vec3 f = qrot(q, v3(0.0, 0.0, 1.0));
    return atan2(f.x, f.z);
}

/* The shortest rotation taking direction u onto direction v (quat.between). The quaternion
 * (u x v, |u||v| + u.v) normalised is the one the unit vectors give, (u x v, 1 + u.v) over their
 * lengths: u and v need not be normalised first. */
ALWAYS_INLINE quat qbetween(vec3 u, vec3 v) {
    double lengths = sqrt(dot(u, u) * dot(v, v));
    vec3 c = cross(u, v);
    double d = dot(u, v);
    if (lengths + d < 1e-9 * lengths) {
        /* Nearly opposite: 1 + d has lost its digits, so the half angle's cosine and sine come
         * from |u + v| and |u - v|, about the axis u x v (any axis normal to u when that is 0). */
        u = scale(u, 1.0 / norm(u));
        v = scale(v, 1.0 / norm(v));
        c = cross(u, v);
        double cn = norm(c);
        vec3 axis = cn > 1e-300 ? scale(c, 1.0 / cn) : unit(cross(u, fabs(u.x) < 0.9 ? v3(1.0, 0.0, 0.0) : v3(0.0, 1.0, 0.0)));
        double half_cos = 0.5 * norm(add(u, v)), half_sin = 0.5 * norm(sub(u, v));
        return qnormalize(q4(axis.x * half_sin, axis.y * half_sin, axis.z * half_sin, half_cos));
    }
    return qnormalize(q4(c.x, c.y, c.z, lengths + d));
}

/* The angle of d above the ground plane. */
static inline double elevation(vec3 d) { return atan2(d.y, sqrt(d.x * d.x + d.z * d.z)); }

/* The direction on the ground of a heading: +Z turned toward +X by angle. */
static inline vec3 heading_direction(double angle) {
    double s, c;
    sin_cos(angle, &s, &c);
    return v3(s, 0.0, c);
}

/* A turn about +Y by an angle, as rotate_y, qabout_y and heading_direction take it: the sine and
 * cosine of the angle and of half of it, for a heading kept over many frames (model.h's heading_yaw).
 * The whole angle's from the half's (the double-angle formulas): one sincos, not two. */
typedef struct { double s, c, half_s, half_c; } yaw;
static inline yaw yaw_of(double angle) {
    yaw y;
    sin_cos(0.5 * angle, &y.half_s, &y.half_c);
    y.s = 2.0 * y.half_s * y.half_c;
    y.c = 1.0 - 2.0 * y.half_s * y.half_s;
    return y;
}
/* The yaw of the sum of two angles, from theirs (the angle-addition formulas, halves and wholes). */
static inline yaw yaw_add(yaw a, yaw b) {
    yaw y = {a.s * b.c + a.c * b.s, a.c * b.c - a.s * b.s, a.half_s * b.half_c + a.half_c * b.half_s, a.half_c * b.half_c - a.half_s * b.half_s};
    return y;
}
static inline vec3 yaw_rotate(yaw y, vec3 v) { return v3(y.c * v.x + y.s * v.z, v.y, -y.s * v.x + y.c * v.z); }
static inline quat yaw_quat(yaw y) { return q4(0.0, y.half_s, 0.0, y.half_c); }
static inline vec3 yaw_direction(yaw y) { return v3(y.s, 0.0, y.c); }

/* An angle's sine and cosine, for a turn about +Y applied more than once (rotate_y_by). */
typedef struct { double s, c; } sin_cos_pair;
static inline sin_cos_pair sin_cos_of(double angle) {
    sin_cos_pair r;
    sin_cos(angle, &r.s, &r.c);
    return r;
}
static inline vec3 rotate_y_by(sin_cos_pair r, vec3 v) { return v3(r.c * v.x + r.s * v.z, v.y, -r.s * v.x + r.c * v.z); }

/* Rotate v about +Y by angle: +Z turns toward +X. */
static inline vec3 rotate_y(double angle, vec3 v) { return rotate_y_by(sin_cos_of(angle), v); }

#endif
