/* Cubic Hermite curves from knots (t_i, x_i, xdot_i) (paper section 3.2): evaluate and invert.
 * gaitwalk.gaitlib.hermite documents the curves; its evaluate() runs hermite_at over batches. */
#ifndef GAITWALK_HERMITE_H
#define GAITWALK_HERMITE_H

#include "vec.h"

typedef struct { double value, slope; } hermite_vs;

/* The cubic of one segment h long from (x0, slope m0) to (x1, m1), u of the way along it (0 to 1),
 * in powers of u: x0 + (h m0 + (b + a u) u) u (segment_powers gives a and b); its value and its
 * slope by Horner's rule. */
static inline void segment_powers(double h, double x0, double x1, double m0, double m1, double *a, double *b) {
    *a = 2.0 * (x0 - x1) + h * (m0 + m1);
    *b = 3.0 * (x1 - x0) - h * (2.0 * m0 + m1);
}

static inline double segment_value(double u, double h, double x0, double m0, double a, double b) { return ((a * u + b) * u + h * m0) * u + x0; }

/* The cubic's derivative in u; over h, its slope. */
static inline double segment_rate(double u, double h, double m0, double a, double b) { return (3.0 * a * u + 2.0 * b) * u + h * m0; }

static inline double segment_slope(double u, double h, double m0, double a, double b) { return segment_rate(u, h, m0, a, b) / h; }

/* Value and slope at s of the curve through the first k knots of t, x, dx; past either end the
 * curve continues along the end tangent. */
ALWAYS_INLINE hermite_vs hermite_at(const double *t, const double *x, const double *dx, long long k, double s) {
    hermite_vs r;
    if (k == 1) {
        r.value = x[0] + dx[0] * (s - t[0]);
        r.slope = dx[0];
        return r;
    }
    long long i = 0; /* the segment: the last interior knot at or before s */
    for (long long j = 1; j < k - 1; j++)
        if (t[j] <= s) i = j;
    double t0 = t[i], t1 = t[i + 1], x0 = x[i], x1 = x[i + 1], m0 = dx[i], m1 = dx[i + 1];
    if (s < t0) {
        r.value = x0 + m0 * (s - t0);
        r.slope = m0;
        return r;
    }
    if (s > t1) {
        r.value = x1 + m1 * (s - t1);
        r.slope = m1;
        return r;
    }
    /* t0 <= s <= t1 here (or s is NaN), so u is within [0, 1] as it is: rounding keeps s - t0
     * within 0 .. h, and their quotient within 0 .. 1. */
    double h = t1 - t0;
    double u = (s - t0) / h, a, b;
    segment_powers(h, x0, x1, m0, m1, &a, &b);
    r.value = segment_value(u, h, x0, m0, a, b);
    r.slope = segment_slope(u, h, m0, a, b);
    return r;
}

/* The first parameter at which a non-decreasing curve (first k knots) reaches target. Below the
 * first knot's value: the first knot's time; past the last: along the end tangent. Inside, the
 * crossing segment's cubic is solved by Newton's method kept inside a shrinking bracket
 * (bisection where a Newton step would leave it), to about 1e-15 of the segment. */
static inline double hermite_invert(const double *t, const double *x, const double *dx, long long k, double target) {
    if (!(target > x[0])) return t[0];
    for (long long i = 0; i < k - 1; i++) {
        if (!(x[i + 1] >= target)) continue;
        double t0 = t[i], h = t[i + 1] - t[i], x0 = x[i], x1 = x[i + 1], m0 = dx[i], a, b;
        segment_powers(h, x0, x1, m0, dx[i + 1], &a, &b);
        double lo = 0.0, hi = 1.0;
        double u = (target - x0) / (x1 - x0);
        for (int n = 0; n < 60; n++) {
            double f = segment_value(u, h, x0 - target, m0, a, b);
            if (f < 0.0)
                lo = u;
            else
                hi = u;
            double d = segment_rate(u, h, m0, a, b);
            double step = d > 0.0 ? u - f / d : -1.0;
            if (fabs(step - u) < 1e-15 || hi - lo < 1e-15) {
                u = clamp(step, lo, hi);
                break;
            }
            /* Bisect only where Newton would leave the bracket: a converged step that lands on an
             * end of the bracket must not be thrown back to its middle. */
            u = (lo < step && step < hi) ? step : 0.5 * (lo + hi);
        }
        return t0 + u * h;
    }
    return t[k - 1] + (target - x[k - 1]) / pymax(dx[k - 1], 1e-6);
}

#endif
