/* C1 sampling of a looping clip's channels at any clip time (gaitwalk.gaitlib.sampling): per
 * channel a cubic Hermite curve through every frame with per-frame slopes; a period later every
 * channel equals its value plus its shift (the travel of position channels). */
#ifndef GAITWALK_SAMPLER_H
#define GAITWALK_SAMPLER_H

#include "vec.h"

typedef struct {
    const double *values, *slopes, *shift; /* (P, C), (P, C), (C,) */
    long long period, channels;
    double fps;
} sampler;

/* Where a clip time falls: frame j, the next frame nxt (wrapping), the laps completed at each
 * (how many shifts to add) and the fraction u between them. */
typedef struct {
    long long j, nxt;
    double laps, laps_next, u;
} segment;

static inline segment segment_at(const sampler *c, double t) {
    segment g;
    double s = t * c->fps;
    if (!(fabs(s) < 1e12)) s = 0.0; /* NaN or absurd: frame 0 rather than outside the arrays */
    double i = floor(s);
    g.u = s - i;
    g.laps = floor(i / (double)c->period);
    g.j = imin(imax((long long)(i - g.laps * (double)c->period), 0), c->period - 1);
    g.nxt = g.j + 1;
    g.laps_next = g.laps;
    if (g.nxt == c->period) {
        g.nxt = 0;
        g.laps_next = g.laps + 1.0;
    }
    return g;
}

/* Channels first .. first + count at g into out: the Hermite basis once, then one loop over
 * contiguous channels that the compiler vectorises. */
static inline void channels_at(const sampler *c, segment g, long long first, long long count, double *out) {
    const long long C = c->channels;
    const double *v0 = c->values + g.j * C + first, *v1 = c->values + g.nxt * C + first;
    const double *m0 = c->slopes + g.j * C + first, *m1 = c->slopes + g.nxt * C + first, *shift = c->shift + first;
    double u = g.u, u2 = u * u, u3 = u2 * u;
    double h00 = 2 * u3 - 3 * u2 + 1, h10 = u3 - 2 * u2 + u, h01 = -2 * u3 + 3 * u2, h11 = u3 - u2;
    for (long long k = 0; k < count; k++) {
        double p0 = v0[k] + g.laps * shift[k];
        double p1 = v1[k] + g.laps_next * shift[k];
        out[k] = h00 * p0 + h10 * m0[k] + h01 * p1 + h11 * m1[k];
    }
}

/* The first joints quaternion channels at g (4 channels each), each normalised (qnormalize): the
 * clip's local rotations. Where the compiler has vector types (GCC, clang) each quaternion is
 * sampled and normalised in one vector of 4, never stored unnormalised and read back: the same
 * operations per channel as channels_at's and qnormalize's (800 turning walkers' frame: 1.3 %
 * fewer instructions). */
static inline void rotations_at(const sampler *c, segment g, long long joints, double *out) {
#if defined(__GNUC__)
    typedef double quad __attribute__((vector_size(32), aligned(8), may_alias));
    const long long C = c->channels;
    const double *v0 = c->values + g.j * C, *v1 = c->values + g.nxt * C, *m0 = c->slopes + g.j * C, *m1 = c->slopes + g.nxt * C;
    double u = g.u, u2 = u * u, u3 = u2 * u;
    double h00 = 2 * u3 - 3 * u2 + 1, h10 = u3 - 2 * u2 + u, h01 = -2 * u3 + 3 * u2, h11 = u3 - u2;
    for (long long k = 0; k < 4 * joints; k += 4) {
        quad shift = *(const quad *)(c->shift + k);
        quad p0 = *(const quad *)(v0 + k) + g.laps * shift;
        quad p1 = *(const quad *)(v1 + k) + g.laps_next * shift;
        quad q = h00 * p0 + h10 * *(const quad *)(m0 + k) + h01 * p1 + h11 * *(const quad *)(m1 + k);
        quad q2 = q * q;
        *(quad *)(out + k) = q / sqrt(q2[0] + q2[1] + q2[2] + q2[3]);
    }
#else
    channels_at(c, g, 0, 4 * joints, out);
    for (long long j = 0; j < joints; j++) q4_put(out + 4 * j, qnormalize(q4_at(out + 4 * j)));
#endif
}

static inline double channel_at(const sampler *c, segment g, long long ch) {
    double value;
    channels_at(c, g, ch, 1, &value);
    return value;
}

/* Time derivative (per second) of a channel. */
static inline double channel_rate(const sampler *c, segment g, long long ch) {
    const long long C = c->channels;
    double p0 = c->values[g.j * C + ch] + g.laps * c->shift[ch];
    double p1 = c->values[g.nxt * C + ch] + g.laps_next * c->shift[ch];
    double u = g.u, u2 = u * u;
    double d = (6 * u2 - 6 * u) * p0 + (3 * u2 - 4 * u + 1) * c->slopes[g.j * C + ch] + (-6 * u2 + 6 * u) * p1 +
               (3 * u2 - 2 * u) * c->slopes[g.nxt * C + ch];
    return d * c->fps;
}

#endif
