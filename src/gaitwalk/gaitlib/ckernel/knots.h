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

/* KNOTS knots from width candidates in time order, keeping the valid ones. Knots closer than
 * MIN_GAP to the previous one are pushed later; unused trailing slots continue the curve's last
 * tangent 1 s apart, so evaluating past the last knot is the same either way. The invalid
 * candidates are left out (after the valid ones, the padding overwrote them); at least one
 * candidate is valid (every curve has a knot now). */
static inline void pack_knots(const candidates *cand, int width, curve_knots *out) {
    double *out_t = out->t, *out_x = out->x, *out_dx = out->dx;
    int used = 0;
    for (int c = 0; c < width; c++) {
        if (cand->valid[c]) {
            out_t[used] = cand->t[c];
            out_x[used] = cand->x[c];
            out_dx[used] = cand->dx[c];
            used++;
        }
    }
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

/* Index of the last real knot: padding knots sit exactly 1 s apart after it. */
static inline int last_valid_knot(const double *knot_t) {
    for (int g = 0; g < KNOTS - 1; g++)
        if (fabs(knot_t[g + 1] - knot_t[g] - 1.0) <= 1e-12) return g;
    return KNOTS - 1;
}

#endif
