/* The steady-state gait of a step at a speed (Table 2), from the gait functions (section 3.1). */
#ifndef GAITWALK_GAIT_H
#define GAITWALK_GAIT_H

#include "model.h"

/* The factor (at most 1) by which step frequency freq at speed is to be divided so that neither
 * step, stretched by stretch (a turn's reach: turn_stretch), is longer than the legs can take
 * (model.py's _max_step_length). */
static inline double reach_factor(const gw_model *K, double speed, double freq, double stretch) {
    double factor = 1.0;
    for (int k = 0; k < 2; k++) {
        double length = stretch * speed * K->duration_ratio[k] / freq * K->length_ratio[k];
        if (length > K->max_step_length[k]) factor = pymin(factor, K->max_step_length[k] / length);
    }
    return factor;
}

/* Step duration, double-support fraction and step length of both steps at speed. Past the
 * longest steps the legs can take, quicker steps, not a crouch: both steps shortened by one
 * factor (reach_factor), their durations with them, so the two together still keep pace with the
 * ideal position (an uneven clip's steps shortened apart would not, and the walker would stride
 * long and short in turn to catch up). Both at once: a re-plan needs both, and the gait functions
 * they share are most of the cost. cadence scales the step frequency of the walk on flat ground
 * (1 there; terrain.c's ground_cadence on a slope), the step lengths inversely since the path sets
 * the speed; slower steps no longer than the legs can take. asked: the profile's step frequency at
 * speed (gait(K, GAIT_FREQ, speed)), which a walker's frame has at hand. */
static inline pace pace_turning(const gw_model *K, double speed, double asked, double cadence, double stretch) {
    double freq = asked / reach_factor(K, speed, asked, 1.0);
    /* A turn quickens the steps no further than the profile's quickest, at its top speed. */
    if (stretch > 1.0) freq = pymax(freq, pymin(asked / reach_factor(K, speed, asked, stretch), K->quickest_freq));
    freq *= cadence;
    if (cadence < 1.0) freq /= reach_factor(K, speed, freq, 1.0);
    /* Scaled, not shifted, per step: a clip whose one step has almost no double support keeps
     * some at every speed (shifted, it went below zero and broke the time warp). */
    double ds = gait(K, GAIT_DS, freq);
    pace p;
    for (int step = 0; step < 2; step++) {
        steady_gait *g = &p.step[step];
        g->ds = ds * K->ds_ratio[step];
        g->duration = K->duration_ratio[step] / freq;
        g->length = speed * g->duration * K->length_ratio[step];
    }
    return p;
}

static inline pace pace_at_cadence(const gw_model *K, double speed, double cadence) {
    return pace_turning(K, speed, gait(K, GAIT_FREQ, speed), cadence, 1.0);
}

static inline pace pace_at(const gw_model *K, double speed) { return pace_at_cadence(K, speed, 1.0); }

/* How much further the outer leg reaches on a turn than on a straight line at the same speed and
 * step, to first order in the turn's curvature (from the lean into it: tan(lean) = v^2 k / g): its
 * foot is outside the pelvis's path by the lean's sway and half the stance width, so its circle is
 * wider by as much, and the pelvis turning over the trailing foot carries that leg's hip forward
 * by its half-width per radian, against a trailing reach of about half a step. */
static inline double turn_stretch(const gw_model *K, double speed, yaw lean) {
    if (lean.s == 0.0) return 1.0;
    double curvature = GRAVITY * fabs(lean.s) / lean.c / pymax(speed * speed, 1e-6);
    double hips = 0.5 * fabs(K->step_hips[0][1][0][0] - K->step_hips[0][1][1][0]);
    return pymin(1.0 + curvature * (K->root_end[0][1] * fabs(lean.s) + 0.5 * K->stance_width + 2.0 * hips), 1.1);
}

static inline steady_gait steady(const gw_model *K, double speed, int step) { return pace_at(K, speed).step[step]; }

/* Knots (world, clip, slope) of a fresh step's time warp whose steady gait is now and the next
 * step's next: T_IC at 0, T_OT after the double support, T_OC at the step's end. */
static inline knots3 steady_tau(const gw_model *K, int step, steady_gait now, steady_gait next) {
    const double(*ev)[4] = K->events;
    double w_ot = now.ds * now.duration;
    double first = (ev[step][1] - ev[step][0]) / w_ot;
    double last = (ev[step][3] - ev[step][1]) / (now.duration - w_ot);
    double next_first = (ev[1 - step][1] - ev[1 - step][0]) / (next.ds * next.duration);
    double prev_last = (ev[1 - step][3] - ev[1 - step][1]) / (next.duration * (1.0 - next.ds));
    knots3 r = {
        {0.0, w_ot, now.duration},
        {ev[step][0], ev[step][1], ev[step][3]},
        {harmonic(prev_last, first), harmonic(first, last), harmonic(last, next_first)},
    };
    return r;
}

#endif
