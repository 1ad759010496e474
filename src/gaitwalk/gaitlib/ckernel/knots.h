/* The knots of a warp curve: KNOTS per curve, gathered as candidates (some valid only before an
 * event) and packed in time order. */
#ifndef GAITWALK_KNOTS_H
#define GAITWALK_KNOTS_H

#include "vec.h"

#define KNOTS 6
#define MIN_GAP 1e-3 /* seconds between two knots of a re-planned curve */

/* One curve's knots, and knots before packing (put_knot, pack_knots). */
typedef struct { double t[KNOTS], x[KNOTS], dx[KNOTS]; } curve_knots;
typedef struct { double t[KNOTS], x[KNOTS], dx[KNOTS]; int valid[KNOTS]; } candidates;

static inline void put_knot(candidates *cand, int i, double t, double x, double dx, int valid) {
    cand->t[i] = t;
    cand->x[i] = x;
    cand->dx[i] = dx;
    cand->valid[i] = valid;
}

/* The knots after out's first used ones (in time order, at least one): each of those later than
 * the one before by MIN_GAP at least (pushed later if closer), and the unused trailing slots
 * continuing the curve's last tangent 1 s apart, so evaluating past the last knot is the same
 * either way. */
static inline void pad_knots(curve_knots *out, int used) {
    double *out_t = out->t, *out_x = out->x, *out_dx = out->dx;
    /* The last knot's time, value and slope are held here for the padding rather than read back
     * through out, which the stores before might alias for all the compiler knows. */
    double t = out_t[0], t_last = t, x_last = out_x[used - 1], dx_last = out_dx[used - 1];
    for (int i = 1; i < KNOTS; i++) {
        if (i < used) {
            out_t[i] = t = t_last = pymax(out_t[i], t + MIN_GAP);
        } else {
            out_t[i] = t = t + 1.0;
            out_x[i] = x_last + dx_last * (t - t_last);
            out_dx[i] = dx_last;
        }
    }
}

/* KNOTS knots from width candidates in time order, keeping the valid ones, padded (pad_knots).
 * The invalid candidates are left out (after the valid ones, the padding overwrote them); at
 * least one candidate is valid (every curve has a knot now). */
static inline void pack_knots(const candidates *cand, int width, curve_knots *out) {
    int used = 0;
    for (int c = 0; c < width; c++) {
        if (cand->valid[c]) {
            out->t[used] = cand->t[c];
            out->x[used] = cand->x[c];
            out->dx[used] = cand->dx[c];
            used++;
        }
    }
    pad_knots(out, used);
}

/* A curve of two knots, both valid: pack_knots of them without gathering candidates. */
static inline void two_knots(curve_knots *out, double t0, double x0, double dx0, double t1, double x1, double dx1) {
    out->t[0] = t0, out->x[0] = x0, out->dx[0] = dx0;
    out->t[1] = t1, out->x[1] = x1, out->dx[1] = dx1;
    pad_knots(out, 2);
}

/* Index of the last real knot: padding knots sit exactly 1 s apart after it. */
static inline int last_valid_knot(const double *knot_t) {
    for (int g = 0; g < KNOTS - 1; g++)
        if (fabs(knot_t[g + 1] - knot_t[g] - 1.0) <= 1e-12) return g;
    return KNOTS - 1;
}

#endif
