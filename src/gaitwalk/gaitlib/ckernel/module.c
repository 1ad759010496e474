/* gaitwalk.gaitlib._kernel: the Python side of the C kernel.
 *
 * setup.py builds it twice from the same sources, as _kernel_generic (any CPU of the platform) and,
 * on x86-64, as _kernel_avx2 (KERNEL_MODULE names it); gaitlib/_kernel.py imports the one the CPU runs.
 *
 * Arrays come in through the buffer protocol as plain pointers (no numpy headers). The Python
 * layer (gaitwalk/gaitlib/kernel.py, hermite.py, sampling.py, ik.py) checks shapes, dtypes and
 * contiguity; this layer checks only that each buffer is C-contiguous and large enough, then
 * trusts it and releases the GIL for the loop, so crowds spread over threads.
 *
 *   Model(fields)                 the model's constants (a dict of arrays and numbers), held
 *   Model.playback                the clip played back and FK: the benchmarks' baseline
 *   State(model, fields)          N walkers' state arrays (a dict), bound once
 *   State.initial / frame / pose / run   loops over walkers (advance.c, pose.c)
 *   evaluate, sample, two_bone_ik, terrain_sample  batched forms of hermite.h, sampler.h, ik.h, terrain.h
 *   scalar(name, args)            one vector or quaternion helper of vec.h, for tests
 *   cpu_has_avx2()                whether this CPU and OS run the _kernel_avx2 build */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stddef.h>
#include <string.h>

#include "ik.h"
#include "model.h"
#include "terrain.h"

/* --- buffers ---------------------------------------------------------------------------------- */

static int get_buffer(PyObject *obj, Py_buffer *view, int writable, Py_ssize_t min_bytes, const char *name) {
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0)) < 0) {
        PyErr_Format(PyExc_ValueError, "%s: expected a%s C-contiguous array", name, writable ? " writeable" : "");
        return -1;
    }
    if (view->len < min_bytes) {
        PyErr_Format(PyExc_ValueError, "%s: %zd bytes, expected at least %zd", name, view->len, min_bytes);
        PyBuffer_Release(view);
        view->obj = NULL;
        return -1;
    }
    return 0;
}

/* Up to 16 buffers of one call, released together. */
typedef struct {
    Py_buffer views[16];
    int count;
} buffers;

static void *take(buffers *b, PyObject *obj, int writable, Py_ssize_t min_bytes, const char *name) {
    Py_buffer *view = &b->views[b->count];
    if (get_buffer(obj, view, writable, min_bytes, name) < 0) return NULL;
    b->count++;
    return view->buf;
}

static void release(buffers *b) {
    for (int i = 0; i < b->count; i++) PyBuffer_Release(&b->views[i]);
    b->count = 0;
}

/* --- Model ------------------------------------------------------------------------------------ */

/* How each field of the dict fills gw_model: a pointer into the array (kept alive; OPTIONAL: None
 * leaves it NULL), a copy of a small fixed-size array, or a number. */
enum field_kind { POINTER, OPTIONAL, COPY, REAL, INTEGER };
typedef struct {
    const char *name;
    enum field_kind kind;
    size_t offset;
    Py_ssize_t bytes; /* COPY: exact size */
} field;

#define M(f) offsetof(gw_model, f)
#define COPIED(f) #f, COPY, M(f), (Py_ssize_t)sizeof(((gw_model *)0)->f)
static const field MODEL_FIELDS[] = {
    {"values", POINTER, M(clip.values), 0},
    {"slopes", POINTER, M(clip.slopes), 0},
    {"shift", POINTER, M(clip.shift), 0},
    {"period", INTEGER, M(clip.period), 0},
    {"channels", INTEGER, M(clip.channels), 0},
    {"fps", REAL, M(clip.fps), 0},
    {"joints", INTEGER, M(joints), 0},
    {COPIED(events)},
    {COPIED(foot_flat)},
    {COPIED(extremes)},
    {COPIED(is_apex)},
    {COPIED(step_length)},
    {COPIED(beta_p)},
    {COPIED(beta_w)},
    {COPIED(anchor)},
    {COPIED(next_anchor)},
    {COPIED(trailing_anchor)},
    {COPIED(root_end)},
    {COPIED(step_hips)},
    {COPIED(end_offset)},
    {COPIED(line_x)},
    {COPIED(duration_ratio)},
    {COPIED(length_ratio)},
    {COPIED(ds_ratio)},
    {COPIED(flexion_ratio)},
    {COPIED(flexion_at_clip)},
    {COPIED(landing_turn)},
    {COPIED(swivel_at_clip)},
    {COPIED(apex_at_clip)},
    {COPIED(nadir_at_clip)},
    {COPIED(anc_rot)},
    {COPIED(anc_pos)},
    {"hip_chain", POINTER, M(hip_chain), 0},
    {"hip_chain_length", INTEGER, M(hip_chain_length), 0},
    {"chain_slot", POINTER, M(chain_slot), 0},
    {"parents", POINTER, M(parents), 0},
    {"rest_offsets", POINTER, M(rest_offsets), 0},
    {COPIED(root_t0)},
    {COPIED(root0)},
    {COPIED(legs)},
    {"pelvis", INTEGER, M(pelvis), 0},
    {COPIED(toe_offset)},
    {COPIED(leg_reach)},
    {COPIED(max_step_length)},
    {"contacts", POINTER, M(contacts), 0},
    {"clip_fps", REAL, M(clip_fps), 0},
    {"num_frames", INTEGER, M(num_frames), 0},
    {"speed_lo", REAL, M(speed_lo), 0},
    {"speed_hi", REAL, M(speed_hi), 0},
    {"lean_stiffness", REAL, M(lean_stiffness), 0},
    {"max_turn", REAL, M(max_turn), 0},
    {"gait_t", POINTER, M(gait_t), 0},
    {"gait_x", POINTER, M(gait_x), 0},
    {"gait_dx", POINTER, M(gait_dx), 0},
    {COPIED(gait_k)},
    {"gait_width", INTEGER, M(gait_width), 0},
    {"terrain_heights", OPTIONAL, M(terrain.heights), 0},
    {"terrain_nx", INTEGER, M(terrain.nx), 0},
    {"terrain_nz", INTEGER, M(terrain.nz), 0},
    {"terrain_x0", REAL, M(terrain.x0), 0},
    {"terrain_z0", REAL, M(terrain.z0), 0},
    {"terrain_cell", REAL, M(terrain.cell), 0},
    {COPIED(foot_pivot)},
    {COPIED(foot_ankle)},
    {COPIED(foot_toe)},
    {COPIED(toe_out)},
    {COPIED(toe_out_cos)},
    {COPIED(toe_out_sin)},
    {COPIED(foot_length)},
    {COPIED(swing_progress)},
    {COPIED(swing_reach)},
    {COPIED(swing_pitch)},
    {COPIED(swing_lift)},
    {COPIED(stance_back)},
    {COPIED(stance_rise)},
    {"pelvis_stiffness", REAL, M(pelvis_stiffness), 0},
    {"heel_lift_ratio", REAL, M(heel_lift_ratio), 0},
    {"lean_uphill", REAL, M(lean_uphill), 0},
    {"lean_downhill", REAL, M(lean_downhill), 0},
    {"cadence_uphill", REAL, M(cadence_uphill), 0},
    {"cadence_downhill", REAL, M(cadence_downhill), 0},
    {COPIED(uphill_reach)},
    {"shortest_uphill_step", REAL, M(shortest_uphill_step), 0},
    {"stand_rotations", POINTER, M(stand_rotations), 0},
    {COPIED(stand_root_rot)},
    {"stand_height", REAL, M(stand_height), 0},
    {COPIED(stand_hips)},
    {COPIED(stand_reach)},
    {COPIED(stand_bend)},
    {"stance_width", REAL, M(stance_width), 0},
    {COPIED(flat_time)},
    {"left_leg", INTEGER, M(left_leg), 0},
    {"max_acceleration", REAL, M(max_acceleration), 0},
    {"max_deceleration", REAL, M(max_deceleration), 0},
    {"stand_speed", REAL, M(stand_speed), 0},
    {"heel_clear", REAL, M(heel_clear), 0},
    {"idle", REAL, M(idle), 0},
};
#define NUM_MODEL_FIELDS (sizeof(MODEL_FIELDS) / sizeof(MODEL_FIELDS[0]))
#define MAX_POINTERS 16

typedef struct {
    PyObject_HEAD
    gw_model model;
    Py_buffer held[MAX_POINTERS];
    int num_held;
} ModelObject;

static void Model_dealloc(ModelObject *self) {
    for (int i = 0; i < self->num_held; i++) PyBuffer_Release(&self->held[i]);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int Model_init(ModelObject *self, PyObject *args, PyObject *kwds) {
    PyObject *fields;
    if (!PyArg_ParseTuple(args, "O!", &PyDict_Type, &fields)) return -1;
    if (self->num_held) {
        PyErr_SetString(PyExc_RuntimeError, "Model: already initialised");
        return -1;
    }
    for (size_t f = 0; f < NUM_MODEL_FIELDS; f++) {
        const field *spec = &MODEL_FIELDS[f];
        PyObject *value = PyDict_GetItemString(fields, spec->name);
        if (value == NULL) {
            PyErr_Format(PyExc_KeyError, "Model: missing field %s", spec->name);
            return -1;
        }
        char *target = (char *)&self->model + spec->offset;
        if (spec->kind == REAL) {
            double x = PyFloat_AsDouble(value);
            if (x == -1.0 && PyErr_Occurred()) return -1;
            *(double *)target = x;
        } else if (spec->kind == INTEGER) {
            long long x = PyLong_AsLongLong(value);
            if (x == -1 && PyErr_Occurred()) return -1;
            *(long long *)target = x;
        } else if (spec->kind == OPTIONAL && value == Py_None) {
            *(const void **)target = NULL;
        } else {
            Py_buffer view;
            if (get_buffer(value, &view, 0, spec->kind == COPY ? spec->bytes : 0, spec->name) < 0) return -1;
            if (spec->kind == COPY) {
                if (view.len != spec->bytes) {
                    PyErr_Format(PyExc_ValueError, "Model.%s: %zd bytes, expected %zd", spec->name, view.len, spec->bytes);
                    PyBuffer_Release(&view);
                    return -1;
                }
                memcpy(target, view.buf, (size_t)spec->bytes);
                PyBuffer_Release(&view);
            } else {
                if (self->num_held == MAX_POINTERS) {
                    PyBuffer_Release(&view);
                    PyErr_SetString(PyExc_RuntimeError, "Model: too many arrays");
                    return -1;
                }
                self->held[self->num_held++] = view;
                *(const void **)target = view.buf;
            }
        }
    }
    if (self->model.hip_chain_length + 1 > MAX_CHAIN) {
        PyErr_Format(PyExc_ValueError, "Model: %lld joints between the pelvis and the thighs, at most %d", self->model.hip_chain_length, MAX_CHAIN - 1);
        return -1;
    }
    const gw_terrain *T = &self->model.terrain;
    if (T->heights != NULL) {
        Py_ssize_t bytes = 0;
        for (int h = 0; h < self->num_held; h++)
            if (self->held[h].buf == T->heights) bytes = self->held[h].len;
        if (T->nx < 2 || T->nz < 2 || !(T->cell > 0.0) || bytes < 8 * T->nx * T->nz) {
            PyErr_Format(PyExc_ValueError, "Model: terrain of %lld x %lld points (cell %g) in %zd bytes", T->nx, T->nz, T->cell, bytes);
            return -1;
        }
    }
    derive_model(&self->model);
    return 0;
}

/* playback(lo, hi, times (N,), world_rotations (N, J, 4), world_positions (N, J, 3)): the clip
 * played back at each walker's clip time, the baseline of benchmarks/bench_crowd.py. */
static PyObject *Model_playback(ModelObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 5) return PyErr_Format(PyExc_TypeError, "Model.playback(lo, hi, times, world_rotations, world_positions): expected 5 arguments");
    const gw_model *K = &self->model;
    long long j = K->joints, lo = PyLong_AsLongLong(args[0]), hi = PyLong_AsLongLong(args[1]);
    if (PyErr_Occurred()) return NULL;
    if (lo < 0 || lo > hi) return PyErr_Format(PyExc_ValueError, "walkers %lld..%lld", lo, hi);
    buffers b = {.count = 0};
    const double *times = take(&b, args[2], 0, 8 * hi, "times");
    double *rot = times ? take(&b, args[3], 1, 32 * j * hi, "world_rotations") : NULL;
    double *pos = rot ? take(&b, args[4], 1, 24 * j * hi, "world_positions") : NULL;
    if (pos == NULL) {
        release(&b);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS;
    for (long long i = lo; i < hi; i++) play_one(K, times[i], rot + 4 * j * i, pos + 3 * j * i);
    Py_END_ALLOW_THREADS;
    release(&b);
    Py_RETURN_NONE;
}

static PyMethodDef Model_methods[] = {
    {"playback", (PyCFunction)(void (*)(void))Model_playback, METH_FASTCALL, "playback(lo, hi, times, world_rotations, world_positions)"},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject ModelType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "gaitwalk.gaitlib._kernel.Model",
    .tp_basicsize = sizeof(ModelObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "The gait model's constants as the kernel reads them: Model(fields: dict).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Model_init,
    .tp_dealloc = (destructor)Model_dealloc,
    .tp_methods = Model_methods,
};

/* --- State ------------------------------------------------------------------------------------ */

#define S(f) offsetof(gw_state, f)
static const struct {
    const char *name;
    size_t offset;
    Py_ssize_t per_walker; /* bytes */
} STATE_FIELDS[] = {
    {"step", S(step), 8},
    {"time", S(time), 8},
    {"origin", S(origin), 16},
    {"heading", S(heading), 8},
    {"trailing_origin", S(trailing_origin), 16},
    {"trailing_heading", S(trailing_heading), 8},
    {"knots", S(knots), sizeof(curve_knots) * NUM_CURVES},
    {"step_end", S(step_end), 8},
    {"ideal", S(ideal), 16},
    {"plan_speed", S(plan_speed), 8},
    {"plan_heading", S(plan_heading), 8},
    {"velocity_heading", S(velocity_heading), 8},
    {"lean", S(lean), 8},
    {"lean_rate", S(lean_rate), 8},
    {"clamped", S(clamped), 1},
    {"ground", S(ground), 8 * GROUND_STATE},
    {"mode", S(mode), 8},
    {"follow", S(follow), 8},
    {"stop_point", S(stop_point), 16},
    {"blend", S(blend), 32},
    {"stand_feet", S(stand_feet), 8 * 2 * STAND_FOOT},
    {"stand_time", S(stand_time), 8},
    {"pivot", S(pivot), 48},
    {"hold", S(hold), 16},
    {"ideal_path", S(ideal_path), 80},
    {"input_ideal", S(input_ideal), 16},
    {"heading_yaw", S(heading_yaw), 64},
    {"lean_yaw", S(lean_yaw), 32},
};
#define NUM_STATE_FIELDS (sizeof(STATE_FIELDS) / sizeof(STATE_FIELDS[0]))

typedef struct {
    PyObject_HEAD
    ModelObject *model;
    gw_state state;
    Py_buffer held[NUM_STATE_FIELDS];
    int num_held;
} StateObject;

static void State_dealloc(StateObject *self) {
    for (int i = 0; i < self->num_held; i++) PyBuffer_Release(&self->held[i]);
    Py_XDECREF(self->model);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int State_init(StateObject *self, PyObject *args, PyObject *kwds) {
    PyObject *model, *fields;
    long long n;
    if (!PyArg_ParseTuple(args, "O!O!L", &ModelType, &model, &PyDict_Type, &fields, &n)) return -1;
    if (self->model != NULL) {
        PyErr_SetString(PyExc_RuntimeError, "State: already initialised");
        return -1;
    }
    for (size_t f = 0; f < NUM_STATE_FIELDS; f++) {
        PyObject *value = PyDict_GetItemString(fields, STATE_FIELDS[f].name);
        if (value == NULL) {
            PyErr_Format(PyExc_KeyError, "State: missing field %s", STATE_FIELDS[f].name);
            return -1;
        }
        Py_buffer *view = &self->held[self->num_held];
        if (get_buffer(value, view, 1, n * STATE_FIELDS[f].per_walker, STATE_FIELDS[f].name) < 0) return -1;
        self->num_held++;
        *(void **)((char *)&self->state + STATE_FIELDS[f].offset) = view->buf;
    }
    self->state.size = n;
    Py_INCREF(model);
    self->model = (ModelObject *)model;
    return 0;
}

static gw_pose pose_at(const gw_model *K, double *rot, double *trans, unsigned char *contacts, double *root, long long index) {
    gw_pose p = {rot + index * K->joints * 4, trans + index * K->joints * 3, contacts + index * 4, root + index * 3};
    return p;
}

/* Ask for what walker i's frame reads and writes most, its curves' knots and its pose, ahead of
 * it: a crowd's walkers are laid out one after another in a dozen arrays, and 10,000 of them
 * (34 MB a frame) do not stay in the caches from one frame to the next. A hint only. */
static void prefetch_walker(const gw_model *K, const gw_state *S, gw_pose p, long long i) {
#if defined(__GNUC__)
    const char *knots = (const char *)walker_curves(S, i);
    for (size_t at = 0; at < walked_curves(K) * sizeof(curve_knots); at += 64) __builtin_prefetch(knots + at, 0);
    for (size_t at = 0; at < sizeof(double) * 4 * K->joints; at += 64) __builtin_prefetch((char *)p.rot + at, 1);
    for (size_t at = 0; at < sizeof(double) * 3 * K->joints; at += 64) __builtin_prefetch((char *)p.trans + at, 1);
#else
    (void)K, (void)S, (void)p, (void)i;
#endif
}

/* Arguments of the loops: integers, reals and arrays in a fixed order. */
static int as_index(PyObject *obj, long long *out) {
    *out = PyLong_AsLongLong(obj);
    return (*out == -1 && PyErr_Occurred()) ? -1 : 0;
}

static int as_real(PyObject *obj, double *out) {
    *out = PyFloat_AsDouble(obj);
    return (*out == -1.0 && PyErr_Occurred()) ? -1 : 0;
}

static int check_range(long long lo, long long hi, long long n) {
    if (lo < 0 || hi > n || lo > hi) {
        PyErr_Format(PyExc_ValueError, "walkers %lld..%lld outside 0..%lld", lo, hi, n);
        return -1;
    }
    return 0;
}

#define EXPECT_ARGS(count, signature)                                                       \
    if (nargs != (count)) {                                                                 \
        PyErr_Format(PyExc_TypeError, "State." signature ": expected %d arguments", (count)); \
        return NULL;                                                                        \
    }

/* initial(positions (N, 2), headings (N,), speeds (N,)): walking at a speed, or standing below the
 * model's stand_speed. */
static PyObject *State_initial(StateObject *self, PyObject *const *args, Py_ssize_t nargs) {
    EXPECT_ARGS(3, "initial(positions, headings, speeds)");
    const gw_model *K = &self->model->model;
    gw_state *S = &self->state;
    long long n = S->size;
    buffers b = {.count = 0};
    const double *positions = take(&b, args[0], 0, 16 * n, "positions");
    const double *headings = positions ? take(&b, args[1], 0, 8 * n, "headings") : NULL;
    const double *speeds = headings ? take(&b, args[2], 0, 8 * n, "speeds") : NULL;
    if (speeds == NULL) {
        release(&b);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS;
    gw_scratch work = {.lean_dt = NAN}; /* no lean decay computed yet (advance.c's lean_spring) */
    for (long long i = 0; i < n; i++) {
        if (speeds[i] < K->stand_speed)
            initial_standing(K, S, &work, i, positions[2 * i], positions[2 * i + 1], headings[i]);
        else
            initial_one(K, S, &work, i, positions[2 * i], positions[2 * i + 1], headings[i], speeds[i]);
    }
    Py_END_ALLOW_THREADS;
    release(&b);
    Py_RETURN_NONE;
}

/* frame(lo, hi, dt, velocity (N, 2), rotations (N, J, 4), translations (N, J, 3), contacts (N, 2, 2),
 * root (N, 3), switched (N,), rests (N, 2) or None): advance walkers lo..hi one frame and pose them;
 * rests: where each walker is to come to rest (NaN: nowhere known). */
static PyObject *State_frame(StateObject *self, PyObject *const *args, Py_ssize_t nargs) {
    EXPECT_ARGS(10, "frame(lo, hi, dt, velocity, rotations, translations, contacts, root, switched, rests)");
    const gw_model *K = &self->model->model;
    gw_state *S = &self->state;
    long long n = S->size, j = K->joints, lo, hi;
    double dt;
    if (as_index(args[0], &lo) < 0 || as_index(args[1], &hi) < 0 || as_real(args[2], &dt) < 0 || check_range(lo, hi, n) < 0) return NULL;
    buffers b = {.count = 0};
    const double *v = take(&b, args[3], 0, 16 * n, "velocity");
    double *rot = v ? take(&b, args[4], 1, 32 * j * n, "rotations") : NULL;
    double *trans = rot ? take(&b, args[5], 1, 24 * j * n, "translations") : NULL;
    unsigned char *contacts = trans ? take(&b, args[6], 1, 4 * n, "contacts") : NULL;
    double *root = contacts ? take(&b, args[7], 1, 24 * n, "root") : NULL;
    unsigned char *switched = root ? take(&b, args[8], 1, n, "switched") : NULL;
    const double *rests = NULL;
    if (switched != NULL && args[9] != Py_None) rests = take(&b, args[9], 0, 16 * n, "rests");
    if (switched == NULL || (args[9] != Py_None && rests == NULL)) {
        release(&b);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS;
    gw_scratch work = {.lean_dt = NAN}; /* no lean decay computed yet (advance.c's lean_spring) */
    for (long long i = lo; i < hi; i++) {
        if (i + 1 < hi) prefetch_walker(K, S, pose_at(K, rot, trans, contacts, root, i + 1), i + 1);
        switched[i] = (unsigned char)walker_frame(K, S, &work, i, dt, v[2 * i], v[2 * i + 1], rests ? rests + 2 * i : NULL, 0.0);
        walker_pose(K, S, &work, i, pose_at(K, rot, trans, contacts, root, i));
    }
    Py_END_ALLOW_THREADS;
    release(&b);
    Py_RETURN_NONE;
}

/* pose(rotations, translations, contacts, root): every walker's pose now. */
static PyObject *State_pose(StateObject *self, PyObject *const *args, Py_ssize_t nargs) {
    EXPECT_ARGS(4, "pose(rotations, translations, contacts, root)");
    const gw_model *K = &self->model->model;
    gw_state *S = &self->state;
    long long n = S->size, j = K->joints;
    buffers b = {.count = 0};
    double *rot = take(&b, args[0], 1, 32 * j * n, "rotations");
    double *trans = rot ? take(&b, args[1], 1, 24 * j * n, "translations") : NULL;
    unsigned char *contacts = trans ? take(&b, args[2], 1, 4 * n, "contacts") : NULL;
    double *root = contacts ? take(&b, args[3], 1, 24 * n, "root") : NULL;
    if (root == NULL) {
        release(&b);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS;
    gw_scratch work = {.lean_dt = NAN}; /* no lean decay computed yet (advance.c's lean_spring) */
    for (long long i = 0; i < n; i++) walker_pose(K, S, &work, i, pose_at(K, rot, trans, contacts, root, i));
    Py_END_ALLOW_THREADS;
    release(&b);
    Py_RETURN_NONE;
}

/* A walker stands still: settled into the standing pose, not pivoting. */
static int settled(const gw_state *S, long long i) {
    return S->mode[i] == MODE_STAND && S->blend[4 * i + 3] < 0.0 && S->pivot[6 * i] < 0.0;
}

/* run(lo, hi, dt, velocities (N, F, 2), driven (N,), rotations (N, T, J, 4), translations (N, T, J, 3),
 * contacts (N, T, 2, 2), ideal (N, T, 2), root (N, T, 3), step (N, T), clamped (N,), steps (N,),
 * length (N,), rests (N, F, 2) or None, leads (N, F) or None, stop): drive walkers lo..hi through
 * their velocities (walker.py's run explains). */
static PyObject *State_run(StateObject *self, PyObject *const *args, Py_ssize_t nargs) {
    EXPECT_ARGS(19, "run(lo, hi, dt, frames, total, velocities, driven, rotations, translations, contacts, ideal, root, step, clamped, steps, length, rests, leads, stop)");
    const gw_model *K = &self->model->model;
    gw_state *S = &self->state;
    long long n = S->size, j = K->joints, lo, hi, F, T;
    double dt;
    if (as_index(args[0], &lo) < 0 || as_index(args[1], &hi) < 0 || as_real(args[2], &dt) < 0 || as_index(args[3], &F) < 0 ||
        as_index(args[4], &T) < 0 || check_range(lo, hi, n) < 0)
        return NULL;
    buffers b = {.count = 0};
    const double *v = take(&b, args[5], 0, 16 * n * F, "velocities");
    const int64_t *driven = v ? take(&b, args[6], 0, 8 * n, "driven") : NULL;
    double *rot = driven ? take(&b, args[7], 1, 32 * j * n * T, "rotations") : NULL;
    double *trans = rot ? take(&b, args[8], 1, 24 * j * n * T, "translations") : NULL;
    unsigned char *contacts = trans ? take(&b, args[9], 1, 4 * n * T, "contacts") : NULL;
    double *ideal = contacts ? take(&b, args[10], 1, 16 * n * T, "ideal") : NULL;
    double *root = ideal ? take(&b, args[11], 1, 24 * n * T, "root") : NULL;
    int64_t *step = root ? take(&b, args[12], 1, 8 * n * T, "step") : NULL;
    int64_t *clamped = step ? take(&b, args[13], 1, 8 * n, "clamped") : NULL;
    int64_t *steps = clamped ? take(&b, args[14], 1, 8 * n, "steps") : NULL;
    int64_t *length = steps ? take(&b, args[15], 1, 8 * n, "length") : NULL;
    const double *rests = NULL;
    if (length != NULL && args[16] != Py_None) rests = take(&b, args[16], 0, 16 * n * F, "rests");
    const double *leads = NULL;
    if (length != NULL && args[17] != Py_None) leads = take(&b, args[17], 0, 8 * n * F, "leads");
    int stop = PyObject_IsTrue(args[18]);
    if (length == NULL || (args[16] != Py_None && rests == NULL) || (args[17] != Py_None && leads == NULL) || stop < 0) {
        release(&b);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS;
    gw_scratch work = {.lean_dt = NAN}; /* no lean decay computed yet (advance.c's lean_spring) */
    for (long long i = lo; i < hi; i++) {
        long long frames = driven[i], first = i * T; /* frame f of walker i is row first + f */
        walker_pose(K, S, &work, i, pose_at(K, rot, trans, contacts, root, first));
        ideal[2 * first] = S->ideal[2 * i];
        ideal[2 * first + 1] = S->ideal[2 * i + 1];
        step[first] = S->step[i];
        length[i] = T;
        for (long long f = 1; f < T; f++) {
            long long row = first + f;
            if (f >= length[i]) { /* finished: hold the pose where both feet came down */
                memcpy(rot + 4 * j * row, rot + 4 * j * (row - 1), sizeof(double) * 4 * j);
                memcpy(trans + 3 * j * row, trans + 3 * j * (row - 1), sizeof(double) * 3 * j);
                memcpy(contacts + 4 * row, contacts + 4 * (row - 1), 4);
                memcpy(ideal + 2 * row, ideal + 2 * (row - 1), sizeof(double) * 2);
                memcpy(root + 3 * row, root + 3 * (row - 1), sizeof(double) * 3);
                step[row] = step[row - 1];
                continue;
            }
            /* Past its input a walker holds its last velocity, or with stop asks for none. */
            long long g = imin(f, frames) - 1;
            int finishing = f > frames;
            double vx = finishing && stop ? 0.0 : v[2 * (i * F + g)], vz = finishing && stop ? 0.0 : v[2 * (i * F + g) + 1];
            const double *rest = rests != NULL ? rests + 2 * (i * F + g) : NULL;
            int switched = walker_frame(K, S, &work, i, dt, vx, vz, rest, leads != NULL ? leads[i * F + g] : 0.0);
            walker_pose(K, S, &work, i, pose_at(K, rot, trans, contacts, root, row));
            ideal[2 * row] = S->ideal[2 * i];
            ideal[2 * row + 1] = S->ideal[2 * i + 1];
            step[row] = S->step[i];
            if (f <= frames) clamped[i] += S->clamped[i];
            steps[i] += switched;
            /* Finished where both feet are down: standing still, or (without stop) at an initial contact. */
            if (finishing && (settled(S, i) || (switched && !stop && S->mode[i] != MODE_STAND))) length[i] = f + 1;
        }
    }
    Py_END_ALLOW_THREADS;
    release(&b);
    Py_RETURN_NONE;
}

static PyMethodDef State_methods[] = {
    {"initial", (PyCFunction)(void (*)(void))State_initial, METH_FASTCALL, "initial(positions, headings, speeds)"},
    {"frame", (PyCFunction)(void (*)(void))State_frame, METH_FASTCALL,
     "frame(lo, hi, dt, velocity, rotations, translations, contacts, root, switched, rests)"},
    {"pose", (PyCFunction)(void (*)(void))State_pose, METH_FASTCALL, "pose(rotations, translations, contacts, root)"},
    {"run", (PyCFunction)(void (*)(void))State_run, METH_FASTCALL,
     "run(lo, hi, dt, frames, total, velocities, driven, rotations, translations, contacts, ideal, root, step, clamped, steps, length, rests, leads, stop)"},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject StateType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "gaitwalk.gaitlib._kernel.State",
    .tp_basicsize = sizeof(StateObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "N walkers' state arrays bound for the kernel: State(model, fields: dict, n).",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)State_init,
    .tp_dealloc = (destructor)State_dealloc,
    .tp_methods = State_methods,
};

/* --- batched helpers -------------------------------------------------------------------------- */

/* evaluate(t, x, dx (R, K), k, s (R,), value (R,), slope (R,)) */
static PyObject *evaluate(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 7) return PyErr_Format(PyExc_TypeError, "evaluate(t, x, dx, k, s, value, slope): expected 7 arguments");
    long long k;
    if (as_index(args[3], &k) < 0) return NULL;
    buffers b = {.count = 0};
    Py_buffer *sv = &b.views[0];
    const double *s = take(&b, args[4], 0, 0, "s");
    if (s == NULL) return NULL;
    long long rows = sv->len / 8;
    const double *t = take(&b, args[0], 0, 8 * rows * k, "t");
    const double *x = t ? take(&b, args[1], 0, 8 * rows * k, "x") : NULL;
    const double *dx = x ? take(&b, args[2], 0, 8 * rows * k, "dx") : NULL;
    double *value = dx ? take(&b, args[5], 1, 8 * rows, "value") : NULL;
    double *slope = value ? take(&b, args[6], 1, 8 * rows, "slope") : NULL;
    if (slope == NULL || k < 1) {
        if (slope != NULL) PyErr_SetString(PyExc_ValueError, "evaluate: k must be at least 1");
        release(&b);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS;
    for (long long r = 0; r < rows; r++) {
        hermite_vs vs = hermite_at(t + r * k, x + r * k, dx + r * k, k, s[r]);
        value[r] = vs.value;
        slope[r] = vs.slope;
    }
    Py_END_ALLOW_THREADS;
    release(&b);
    Py_RETURN_NONE;
}

/* sample(values (P, C), slopes (P, C), shift (C,), fps, t (R,), derivative, out (R, C)) */
static PyObject *sample(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 7) return PyErr_Format(PyExc_TypeError, "sample(values, slopes, shift, fps, t, derivative, out): expected 7 arguments");
    double fps;
    int derivative = PyObject_IsTrue(args[5]);
    if (as_real(args[3], &fps) < 0 || derivative < 0) return NULL;
    buffers b = {.count = 0};
    sampler c;
    c.shift = take(&b, args[2], 0, 8, "shift");
    if (c.shift == NULL) return NULL;
    c.channels = b.views[0].len / 8;
    c.values = take(&b, args[0], 0, 8 * c.channels, "values");
    if (c.values == NULL) {
        release(&b);
        return NULL;
    }
    c.period = b.views[1].len / (8 * c.channels);
    c.slopes = take(&b, args[1], 0, 8 * c.channels * c.period, "slopes");
    const double *t = c.slopes ? take(&b, args[4], 0, 0, "t") : NULL;
    long long rows = t ? b.views[3].len / 8 : 0;
    double *out = t ? take(&b, args[6], 1, 8 * rows * c.channels, "out") : NULL;
    if (out == NULL) {
        release(&b);
        return NULL;
    }
    c.fps = fps;
    Py_BEGIN_ALLOW_THREADS;
    for (long long r = 0; r < rows; r++) {
        segment g = segment_at(&c, t[r]);
        double *row = out + r * c.channels;
        for (long long ch = 0; ch < c.channels; ch++) row[ch] = derivative ? channel_rate(&c, g, ch) : channel_at(&c, g, ch);
    }
    Py_END_ALLOW_THREADS;
    release(&b);
    Py_RETURN_NONE;
}

/* two_bone_ik(hip, target (R, 3), swivel (R,), forward (R, 3), thigh_ref, knee_ref (R, 4),
 * offsets (2, 3), thigh, knee (R, 4)) */
static PyObject *batched_ik(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 9)
        return PyErr_Format(PyExc_TypeError, "two_bone_ik(hip, target, swivel, forward, thigh_ref, knee_ref, offsets, thigh, knee): expected 9 arguments");
    buffers b = {.count = 0};
    const double *swivel = take(&b, args[2], 0, 0, "swivel");
    if (swivel == NULL) return NULL;
    long long rows = b.views[0].len / 8;
    const double *hip = take(&b, args[0], 0, 24 * rows, "hip");
    const double *target = hip ? take(&b, args[1], 0, 24 * rows, "target") : NULL;
    const double *forward = target ? take(&b, args[3], 0, 24 * rows, "forward") : NULL;
    const double *thigh_ref = forward ? take(&b, args[4], 0, 32 * rows, "thigh_ref") : NULL;
    const double *knee_ref = thigh_ref ? take(&b, args[5], 0, 32 * rows, "knee_ref") : NULL;
    const double *offsets = knee_ref ? take(&b, args[6], 0, 48, "offsets") : NULL;
    double *thigh = offsets ? take(&b, args[7], 1, 32 * rows, "thigh") : NULL;
    double *knee = thigh ? take(&b, args[8], 1, 32 * rows, "knee") : NULL;
    if (knee == NULL) {
        release(&b);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS;
    for (long long r = 0; r < rows; r++) {
        leg_bones bones = bones_of(v3_at(offsets), v3_at(offsets + 3));
        double swivel_sin, swivel_cos;
        sin_cos(swivel[r], &swivel_sin, &swivel_cos);
        quat thigh_r = q4_at(thigh_ref + 4 * r), knee_local = qmul(qinv(thigh_r), q4_at(knee_ref + 4 * r));
        leg_rotations w = two_bone_ik(v3_at(hip + 3 * r), v3_at(target + 3 * r), swivel_cos, swivel_sin, v3_at(forward + 3 * r), thigh_r, knee_local, &bones);
        q4_put(thigh + 4 * r, w.thigh);
        q4_put(knee + 4 * r, w.knee);
    }
    Py_END_ALLOW_THREADS;
    release(&b);
    Py_RETURN_NONE;
}

/* terrain_sample(heights (nz, nx), nx, nz, x0, z0, cell, x (R,), z (R,), out (R, 3)): height and
 * slopes along x and z at each point, as walkers read the ground. */
static PyObject *batched_terrain(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 9) return PyErr_Format(PyExc_TypeError, "terrain_sample(heights, nx, nz, x0, z0, cell, x, z, out): expected 9 arguments");
    gw_terrain T;
    if (as_index(args[1], &T.nx) < 0 || as_index(args[2], &T.nz) < 0 || as_real(args[3], &T.x0) < 0 || as_real(args[4], &T.z0) < 0 ||
        as_real(args[5], &T.cell) < 0)
        return NULL;
    if (T.nx < 2 || T.nz < 2 || !(T.cell > 0.0)) return PyErr_Format(PyExc_ValueError, "terrain_sample: a grid of at least 2 x 2 points, cell > 0");
    buffers b = {.count = 0};
    const double *x = take(&b, args[6], 0, 0, "x");
    if (x == NULL) return NULL;
    long long rows = b.views[0].len / 8;
    T.heights = take(&b, args[0], 0, 8 * T.nx * T.nz, "heights");
    const double *z = T.heights ? take(&b, args[7], 0, 8 * rows, "z") : NULL;
    double *out = z ? take(&b, args[8], 1, 24 * rows, "out") : NULL;
    if (out == NULL) {
        release(&b);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS;
    for (long long r = 0; r < rows; r++) {
        terrain_sample s = terrain_at(&T, x[r], z[r]);
        out[3 * r] = s.height;
        out[3 * r + 1] = s.dx;
        out[3 * r + 2] = s.dz;
    }
    Py_END_ALLOW_THREADS;
    release(&b);
    Py_RETURN_NONE;
}

/* rasterise(triangles (M, 3, 3), x0, z0, cell, nx, nz, heights (nz * nx)): raise each grid point's
 * height to that of every triangle above it (barycentric in the ground plane, a hair of tolerance
 * so shared edges leave no crack); triangles with no area over the ground plane cover nothing. */
static PyObject *rasterise(PyObject *module, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 7) return PyErr_Format(PyExc_TypeError, "rasterise(triangles, x0, z0, cell, nx, nz, heights): expected 7 arguments");
    double x0, z0, cell;
    long long nx, nz;
    if (as_real(args[1], &x0) < 0 || as_real(args[2], &z0) < 0 || as_real(args[3], &cell) < 0 || as_index(args[4], &nx) < 0 ||
        as_index(args[5], &nz) < 0)
        return NULL;
    if (nx < 1 || nz < 1 || !(cell > 0.0)) return PyErr_Format(PyExc_ValueError, "rasterise: nx, nz >= 1 and cell > 0");
    buffers b = {.count = 0};
    const double *tri = take(&b, args[0], 0, 0, "triangles");
    if (tri == NULL) return NULL;
    long long count = b.views[0].len / (9 * 8);
    double *heights = take(&b, args[6], 1, 8 * nx * nz, "heights");
    if (heights == NULL) {
        release(&b);
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS;
    const double tol = 1e-9;
    for (long long m = 0; m < count; m++) {
        const double *t = tri + 9 * m;
        double ax = t[0], ay = t[1], az = t[2];
        double e1x = t[3] - ax, e1y = t[4] - ay, e1z = t[5] - az, e2x = t[6] - ax, e2y = t[7] - ay, e2z = t[8] - az;
        double det = e1x * e2z - e1z * e2x;
        if (!(fabs(det) > 2e-12)) continue;
        double lo_x = pymin(ax, pymin(t[3], t[6])), hi_x = pymax(ax, pymax(t[3], t[6]));
        double lo_z = pymin(az, pymin(t[5], t[8])), hi_z = pymax(az, pymax(t[5], t[8]));
        long long i0 = imax((long long)ceil((lo_x - x0) / cell - 1e-7), 0), i1 = imin((long long)floor((hi_x - x0) / cell + 1e-7), nx - 1);
        long long j0 = imax((long long)ceil((lo_z - z0) / cell - 1e-7), 0), j1 = imin((long long)floor((hi_z - z0) / cell + 1e-7), nz - 1);
        for (long long j = j0; j <= j1; j++) {
            double dz = z0 + (double)j * cell - az;
            for (long long i = i0; i <= i1; i++) {
                double dx = x0 + (double)i * cell - ax;
                double b1 = (dx * e2z - dz * e2x) / det, b2 = (e1x * dz - e1z * dx) / det;
                if (b1 >= -tol && b2 >= -tol && b1 + b2 <= 1.0 + tol) {
                    double y = ay + b1 * e1y + b2 * e2y;
                    double *h = heights + j * nx + i;
                    if (y > *h) *h = y;
                }
            }
        }
    }
    Py_END_ALLOW_THREADS;
    release(&b);
    Py_RETURN_NONE;
}

/* --- one helper at a time, for tests ---------------------------------------------------------- */

static PyObject *tuple_of(const double *x, int n) {
    PyObject *t = PyTuple_New(n);
    if (t == NULL) return NULL;
    for (int i = 0; i < n; i++) {
        PyObject *f = PyFloat_FromDouble(x[i]);
        if (f == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, f);
    }
    return t;
}

/* scalar(name, args): vec.h's, ik.h's and model.h's rolled_foot (ankle, rotation, toe, delta, standing, heel_clear) on a flat tuple of floats (vectors as 3,
 * quaternions as 4, in the C signature's order); returns a flat tuple. */
static PyObject *scalar(PyObject *module, PyObject *args) {
    const char *name;
    PyObject *values;
    if (!PyArg_ParseTuple(args, "sO!", &name, &PyTuple_Type, &values)) return NULL;
    double a[32];
    Py_ssize_t n = PyTuple_GET_SIZE(values);
    if (n > 32) return PyErr_Format(PyExc_ValueError, "scalar: at most 32 numbers");
    for (Py_ssize_t i = 0; i < n; i++) {
        a[i] = PyFloat_AsDouble(PyTuple_GET_ITEM(values, i));
        if (a[i] == -1.0 && PyErr_Occurred()) return NULL;
    }
    double r[10];
    int count;
    vec3 v;
    quat q;
#define NEED(k)                                                                          \
    if (n != (k)) return PyErr_Format(PyExc_ValueError, "scalar %s: expected %d numbers", name, (k));
#define V(i) v3(a[i], a[(i) + 1], a[(i) + 2])
#define Q(i) q4(a[i], a[(i) + 1], a[(i) + 2], a[(i) + 3])
#define OUT_V(e) (v = (e), r[0] = v.x, r[1] = v.y, r[2] = v.z, count = 3)
#define OUT_Q(e) (q = (e), r[0] = q.x, r[1] = q.y, r[2] = q.z, r[3] = q.w, count = 4)
    if (!strcmp(name, "add")) { NEED(6); OUT_V(add(V(0), V(3))); }
    else if (!strcmp(name, "sub")) { NEED(6); OUT_V(sub(V(0), V(3))); }
    else if (!strcmp(name, "scale")) { NEED(4); OUT_V(scale(V(0), a[3])); }
    else if (!strcmp(name, "dot")) { NEED(6); r[0] = dot(V(0), V(3)); count = 1; }
    else if (!strcmp(name, "cross")) { NEED(6); OUT_V(cross(V(0), V(3))); }
    else if (!strcmp(name, "norm")) { NEED(3); r[0] = norm(V(0)); count = 1; }
    else if (!strcmp(name, "unit")) { NEED(3); OUT_V(unit(V(0))); }
    else if (!strcmp(name, "qmul")) { NEED(8); OUT_Q(qmul(Q(0), Q(4))); }
    else if (!strcmp(name, "qinv")) { NEED(4); OUT_Q(qinv(Q(0))); }
    else if (!strcmp(name, "qrot")) { NEED(7); OUT_V(qrot(Q(0), V(4))); }
    else if (!strcmp(name, "qnormalize")) { NEED(4); OUT_Q(qnormalize(Q(0))); }
    else if (!strcmp(name, "qaxis")) { NEED(4); OUT_Q(qaxis(V(0), a[3])); }
    else if (!strcmp(name, "qabout_y")) { NEED(1); OUT_Q(qabout_y(a[0])); }
    else if (!strcmp(name, "qheading")) { NEED(4); r[0] = qheading(Q(0)); count = 1; }
    else if (!strcmp(name, "qbetween")) { NEED(6); OUT_Q(qbetween(V(0), V(3))); }
    else if (!strcmp(name, "rotate_y")) { NEED(4); OUT_V(rotate_y(a[0], V(1))); }
    else if (!strcmp(name, "within_distance")) { NEED(3); r[0] = within_distance(a[0], a[1], a[2]); count = 1; }
    else if (!strcmp(name, "two_bone_ik")) {
        NEED(24);
        leg_bones bones = bones_of(V(18), V(21));
        double swivel_sin, swivel_cos;
        sin_cos(a[6], &swivel_sin, &swivel_cos);
        leg_rotations w = two_bone_ik(V(0), V(3), swivel_cos, swivel_sin, V(7), Q(10), qmul(qinv(Q(10)), Q(14)), &bones);
        r[0] = w.thigh.x, r[1] = w.thigh.y, r[2] = w.thigh.z, r[3] = w.thigh.w;
        r[4] = w.knee.x, r[5] = w.knee.y, r[6] = w.knee.z, r[7] = w.knee.w;
        count = 8;
    } else if (!strcmp(name, "rolled_foot")) {
        NEED(16);
        foot f = {.ankle = V(0), .rot = Q(3), .base = Q(3), .toe = V(7)};
        foot w = rolled_foot(f, V(10), a[13], a[14], a[15]);
        r[0] = w.ankle.x, r[1] = w.ankle.y, r[2] = w.ankle.z;
        r[3] = w.rot.x, r[4] = w.rot.y, r[5] = w.rot.z, r[6] = w.rot.w;
        r[7] = w.toe.x, r[8] = w.toe.y, r[9] = w.toe.z;
        count = 10;
    } else {
        return PyErr_Format(PyExc_ValueError, "scalar: no helper %s", name);
    }
    return tuple_of(r, count);
}

/* Asked of the generic build, whose own code runs on any CPU, before the AVX2 build is loaded. */
static PyObject *cpu_has_avx2(PyObject *module, PyObject *unused) {
#if defined(__GNUC__) && defined(__x86_64__)
    __builtin_cpu_init();
    return PyBool_FromLong(__builtin_cpu_supports("avx2")); /* also checks the OS saves the AVX registers */
#else
    Py_RETURN_FALSE;
#endif
}

static PyMethodDef module_methods[] = {
    {"evaluate", (PyCFunction)(void (*)(void))evaluate, METH_FASTCALL, "evaluate(t, x, dx, k, s, value, slope): Hermite curves, one per row"},
    {"sample", (PyCFunction)(void (*)(void))sample, METH_FASTCALL, "sample(values, slopes, shift, fps, t, derivative, out): a looping clip's channels"},
    {"two_bone_ik", (PyCFunction)(void (*)(void))batched_ik, METH_FASTCALL,
     "two_bone_ik(hip, target, swivel, forward, thigh_ref, knee_ref, offsets, thigh, knee): legs, one per row"},
    {"terrain_sample", (PyCFunction)(void (*)(void))batched_terrain, METH_FASTCALL,
     "terrain_sample(heights, nx, nz, x0, z0, cell, x, z, out): ground heights and slopes, one point per row"},
    {"rasterise", (PyCFunction)(void (*)(void))rasterise, METH_FASTCALL,
     "rasterise(triangles, x0, z0, cell, nx, nz, heights): the top surface of triangles on a height grid"},
    {"scalar", scalar, METH_VARARGS, "scalar(name, args): one vector, quaternion or IK helper on a tuple of floats"},
    {"cpu_has_avx2", cpu_has_avx2, METH_NOARGS, "cpu_has_avx2(): whether this CPU and OS run the _kernel_avx2 build"},
    {NULL, NULL, 0, NULL},
};

#ifndef KERNEL_MODULE
#define KERNEL_MODULE _kernel_generic
#endif
#define NAME_OF(name) #name
#define STRING_OF(name) NAME_OF(name)
#define INIT_OF(name) PyInit_##name
#define INIT_FUNCTION(name) INIT_OF(name)

static struct PyModuleDef kernel_module = {
    PyModuleDef_HEAD_INIT, STRING_OF(KERNEL_MODULE), "The synthesizer's compiled kernel (C): see gaitwalk/gaitlib/kernel.py.", -1, module_methods,
};

PyMODINIT_FUNC INIT_FUNCTION(KERNEL_MODULE)(void) {
    if (PyType_Ready(&ModelType) < 0 || PyType_Ready(&StateType) < 0) return NULL;
    PyObject *m = PyModule_Create(&kernel_module);
    if (m == NULL) return NULL;
    Py_INCREF(&ModelType);
    Py_INCREF(&StateType);
    if (PyModule_AddObject(m, "Model", (PyObject *)&ModelType) < 0 || PyModule_AddObject(m, "State", (PyObject *)&StateType) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    PyModule_AddIntConstant(m, "NUM_CURVES", NUM_CURVES);
    PyModule_AddIntConstant(m, "KNOTS", KNOTS);
    PyModule_AddIntConstant(m, "MAX_CHAIN", MAX_CHAIN);
    PyModule_AddIntConstant(m, "GROUND_STATE", GROUND_STATE);
    PyModule_AddIntConstant(m, "SWING_SAMPLES", SWING_SAMPLES);
    PyModule_AddIntConstant(m, "UPHILL_GRADES", UPHILL_GRADES);
    PyObject *heel = PyFloat_FromDouble(MAX_HEEL_ELEVATION);
    if (heel == NULL || PyModule_AddObject(m, "MAX_HEEL_ELEVATION", heel) < 0) {
        Py_XDECREF(heel);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
