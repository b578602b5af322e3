/* The 200 Hz step in C: the same observation, gait, controllers and fall test as the Python
 * reference (repro/sim/episode.py observe, repro/control/{gait,swing,kinematics,vmc,controllers}.py),
 * written expression for expression so that the results are bit-identical (tests/test_native.py runs
 * both on whole episodes). Why: the Python controller cost ~30 us per control step against ~22 us of
 * mj_step; here a step costs well under a microsecond. The Python code stays the reference: it is
 * what the equations are cited in, and what a step falls back to where this file says "python".
 *
 * Built with -ffp-contract=off (no fused multiply-add) and no fast-math, so every + and * rounds as
 * in Python; libm's sin/cos/asin/atan2/fmod are the ones Python's math module calls.
 *
 * What it reads (the Ctx struct and its parser) and the constants it shares with Python (g, the
 * damping, the singular tolerance, eq. 10's signs) are generated from repro/native_table.py
 * into _native_table.h by setup.py; the module's SOURCE_HASH is native_table.source_hash() of this
 * file, that header and the compiler flags, and repro/sim/steppers.py refuses a build whose hash is
 * not the one of the sources (tests/test_native_kernels.py compares every kernel with its reference).
 *
 * step(ctx, k) returns STEP_OK, STEP_FELL, or STEP_PYTHON (the stance solve needs the least-squares
 * fallback of vmc.foot_forces: not two stance feet, or a singular Q) *before* changing any state.
 *
 * run(ctx, loop, k0, k1) is the episode loop of repro/sim/episode.py for control steps k0..k1-1, in
 * the same order (control step, pushes, latency, the period's physics steps with libmujoco's own mj_step,
 * the inner steps' sensors, the divergence test); replay(...) is timeseries_arrays' mj_kinematics
 * replay of the log. Why: the Python loop around mj_step cost ~10 % of a 20 s episode's time.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifndef NATIVE_SOURCE_HASH
#error "build with setup.py: it generates _native_table.h and defines NATIVE_SOURCE_HASH"
#endif

/* ---- reading the parameter dict (used by the generated parse_params) ----------------------- */

static int get_doubles(PyObject *d, const char *key, double *out, Py_ssize_t n) {
    PyObject *v = PyDict_GetItemString(d, key); /* borrowed */
    if (v == NULL) { PyErr_Format(PyExc_KeyError, "native controller: missing parameter %s", key); return -1; }
    if (n == 1 && !PySequence_Check(v)) {
        out[0] = PyFloat_AsDouble(v);
        return PyErr_Occurred() ? -1 : 0;
    }
    PyObject *seq = PySequence_Fast(v, key);
    if (seq == NULL) return -1;
    if (PySequence_Fast_GET_SIZE(seq) != n) {
        PyErr_Format(PyExc_ValueError, "native controller: %s needs %zd values", key, n);
        Py_DECREF(seq);
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) out[i] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(seq, i));
    Py_DECREF(seq);
    return PyErr_Occurred() ? -1 : 0;
}

static int get_ptr(PyObject *d, const char *key, void **out) {
    PyObject *v = PyDict_GetItemString(d, key);
    if (v == NULL) { PyErr_Format(PyExc_KeyError, "native controller: missing pointer %s", key); return -1; }
    *out = PyLong_AsVoidPtr(v);
    return PyErr_Occurred() ? -1 : 0;
}

/* the Ctx struct, the constants shared with Python, parse_params: all from native_table.py */
#include "_native_table.h"

/* ---- the Python reference's operations, one by one ---------------------------------------- */
/* Each kernel takes plain numbers (not Ctx), so that tests/test_native_kernels.py can call it
 * through the `kernel_*` functions below against its Python reference on random inputs. */

static inline double py_min(double a, double b) { return b < a ? b : a; } /* min(a, b) */
static inline double py_max(double a, double b) { return b > a ? b : a; } /* max(a, b) */

static inline double py_mod1(double x) { /* x % 1.0, Python's float modulo */
    double m = fmod(x, 1.0);
    if (m != 0.0) {
        if (m < 0.0) m += 1.0;
    } else {
        m = copysign(0.0, 1.0);
    }
    return m;
}

static inline void quat_to_rpy(const double *qp, double *roll, double *pitch, double *yaw) { /* physics.quat_to_rpy */
    double w = qp[0], x = qp[1], y = qp[2], z = qp[3];
    *roll = atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y));
    *pitch = asin(py_min(1.0, py_max(-1.0, 2.0 * (w * y - z * x))));
    *yaw = atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
}

static inline void fk(double l1, double l2, double q1, double q2, double *x, double *z) { /* kinematics.forward */
    double q12 = q1 + q2;
    *x = -l1 * sin(q1) - l2 * sin(q12);
    *z = -l1 * cos(q1) - l2 * cos(q12);
}

static inline void jacobian(double l1, double l2, double q1, double q2, double j[4]) { /* kinematics.jacobian */
    double q12 = q1 + q2;
    double c1 = cos(q1), s1 = sin(q1), c12 = cos(q12), s12 = sin(q12);
    j[0] = -l1 * c1 - l2 * c12;
    j[1] = -l2 * c12;
    j[2] = l1 * s1 + l2 * s12;
    j[3] = l2 * s12;
}

/* kinematics.inverse */
static inline void ik(double l1, double l2, double eps, double theta_h, double x, double z, double *q1, double *q2) {
    double r2 = x * x + z * z;
    double d = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    double phi = asin(py_min(1.0, py_max(-1.0, d)));
    double theta2 = eps * phi - theta_h;
    double c2 = cos(phi), s2 = sin(phi);
    double c1 = (eps * l2 * c2 * x - (l1 + l2 * s2) * z) / r2;
    double s1 = (-eps * (l1 + l2 * s2) * x - l2 * c2 * z) / r2;
    double theta1 = atan2(s1, c1);
    *q1 = eps * theta1;
    *q2 = theta2 + theta_h - eps * (0.5 * REPRO_PI);
}

/* kinematics.damped_inverse_velocity */
static inline void damped_inverse_velocity(const double j[4], double dx, double dz, double *u_out, double *v_out) {
    double a = j[0], b = j[1], cc = j[2], d = j[3];
    double damping = REPRO_DAMPING, lam2 = damping * damping;
    double p = a * a + b * b + lam2, r = a * cc + b * d, s = cc * cc + d * d + lam2;
    double det = p * s - r * r;
    double u = (s * dx - r * dz) / det;
    double v = (-r * dx + p * dz) / det;
    *u_out = a * u + cc * v;
    *v_out = b * u + d * v;
}

/* kinematics.body_from_foot_frame */
static inline void body_from_foot_frame(double x_f, double z_f, double pitch, double h, double *px, double *pz) {
    double zz = z_f - h, cp = cos(pitch), sp = sin(pitch);
    *px = cp * x_f - sp * zz;
    *pz = sp * x_f + cp * zz;
}

/* vmc.solve_pair: f_u, f_v from eq. 17's right-hand side; 0 where Q is singular */
static inline int solve_pair(const double rhs[6], const double pu[3], const double pv[3], double fu[3], double fv[3]) {
    double f1 = rhs[0], f2 = rhs[1], f3 = rhs[2], tx = rhs[3], ty = rhs[4], tz = rhs[5];
    double xu = pu[0], yu = pu[1], zu = pu[2], xv = pv[0], yv = pv[1], zv = pv[2];
    double dx = xu - xv, dy = yu - yv, dz = zu - zv, sx = xu + xv, sz = zu + zv;
    double det = dy * (dz * sx - sz * dx);
    if (fabs(det) <= REPRO_SINGULAR_TOL) return 0;
    double r1 = tx - yv * f3 - zv * f2;
    double r2 = ty - zv * f1 + xv * f3;
    double r3 = tz + yv * f1 + xv * f2;
    double a = (dx * sx * r1 + dy * sx * r2 + sz * dx * r3) / det;
    double b = (dx * dy * r1 + dy * dy * r2 + dy * dz * r3) / det;
    double cz = (dz * sx * r1 + sz * dy * r2 + sz * dz * r3) / det;
    fu[0] = a; fu[1] = b; fu[2] = cz;
    fv[0] = f1 - a; fv[1] = b - f2; fv[2] = f3 - cz;
    return 1;
}

/* gait.GaitScheduler: phase, in swing, swing time, stance time of each leg at time t */
static inline void gait_state(double cyc, double frac, const double offsets[4], double t, double phase[4], int swing[4],
                              double swing_time[4], double stance_time[4]) {
    double cc = t / cyc;
    for (int i = 0; i < 4; i++) {
        phase[i] = py_mod1(cc - offsets[i]);
        swing[i] = phase[i] < frac;
        swing_time[i] = phase[i] * cyc;
        stance_time[i] = (phase[i] - frac) * cyc;
    }
}

/* vmc.virtual_wrench (eq. 23); gains: k_vx, k_h, k_vz, k_phi_x, k_omega_x, k_psi_y, k_omega_y, k_omega_z */
static inline void virtual_wrench(const double k[8], double v_x, double v_z, double h, double roll, double pitch,
                                  const double omega[3], double v_xd, double h_d, double wrench[5]) {
    wrench[0] = k[0] * (v_xd - v_x);
    wrench[1] = k[1] * (h_d - h) - k[2] * v_z;
    wrench[2] = -k[3] * roll - k[4] * omega[0];
    wrench[3] = -k[5] * pitch - k[6] * omega[1];
    wrench[4] = -k[7] * omega[2];
}

/* vmc.gravity_term + vmc.wrench_vector: eq. 17's right-hand side */
static inline void wrench_rhs(const double wrench[5], double mass, double pitch, double rhs[6]) {
    double g_x = mass * REPRO_G * sin(pitch), g_z = -mass * REPRO_G * cos(pitch); /* eq. 21 */
    rhs[0] = wrench[0] - g_x; rhs[1] = 0.0; rhs[2] = wrench[1] - g_z;
    rhs[3] = wrench[2]; rhs[4] = wrench[3]; rhs[5] = wrench[4];
}

/* vmc.stance_torques: tau = -J^T f */
static inline void stance_torques(const double j[4], double f_x, double f_z, double *t1, double *t2) {
    *t1 = -(j[0] * f_x + j[2] * f_z);
    *t2 = -(j[1] * f_x + j[3] * f_z);
}

static inline void pd(double *tau, const double *q, const double *dq, int i, double q0, double q1, double dq0,
                      double dq1, double kp, double kd) { /* controllers._pd */
    int j = 2 * i;
    tau[j] = kp * (q0 - q[j]) + kd * (dq0 - dq[j]);
    tau[j + 1] = kp * (q1 - q[j + 1]) + kd * (dq1 - dq[j + 1]);
}

/* controllers._track_foot_frame */
static void track_foot_frame(const Ctx *c, const double *q, const double *dq, double pitch, int i, double h,
                             double x_f, double z_f, double dx_f, double dz_f, double kp, double kd, double *tau,
                             double *plan) {
    double px, pz;
    body_from_foot_frame(x_f, z_f, pitch, h, &px, &pz);
    double cs = cos(pitch), sn = sin(pitch);
    double q1, q2, j[4], dq1, dq2;
    ik(c->l1, c->l2, EPS[i], c->theta_h[i], px, pz, &q1, &q2);
    jacobian(c->l1, c->l2, q1, q2, j);
    damped_inverse_velocity(j, cs * dx_f - sn * dz_f, sn * dx_f + cs * dz_f, &dq1, &dq2);
    pd(tau, q, dq, i, q1, q2, dq1, dq2, kp, kd);
    plan[2 * i] = px;
    plan[2 * i + 1] = pz;
}

static inline void swing_x(double so, double ty, double mu, double t, double *x, double *dx) { /* swing.swing_x */
    double tp = mu * ty, span = ty - 2.0 * tp;
    if (t < tp) { *x = -0.5 * so; *dx = 0.0; return; }
    if (t >= ty - tp) { *x = 0.5 * so; *dx = 0.0; return; }
    double s = (t - tp) / span, w = 2.0 * REPRO_PI;
    *x = so * (s - sin(w * s) / w) - 0.5 * so;
    *dx = so * (1.0 - cos(w * s)) / span;
}

static inline void swing_z(double ho, double ty, double t, double *z, double *dz) { /* swing.swing_z */
    double s = t / ty, w = 4.0 * REPRO_PI;
    if (t < 0.5 * ty) {
        *z = 2.0 * ho * (s - sin(w * s) / w);
        *dz = 2.0 * ho * (1.0 - cos(w * s)) / ty;
    } else {
        *z = 2.0 * ho * (1.0 - s + sin(w * s) / w);
        *dz = 2.0 * ho * (-1.0 + cos(w * s)) / ty;
    }
}

/* terrain.TerrainSurface.height_at; nrow == 0: flat */
static double height_at(const double *h, long nrow, long ncol, double size_x, double size_y, double plane_height,
                        double x, double y) {
    if (nrow == 0 || fabs(x) > 0.5 * size_x || fabs(y) > 0.5 * size_y) return plane_height;
    double fx = py_min(py_max((x + 0.5 * size_x) * (double)(ncol - 1) / size_x, 0.0), (double)ncol - 1.0);
    double fy = py_min(py_max((y + 0.5 * size_y) * (double)(nrow - 1) / size_y, 0.0), (double)nrow - 1.0);
    long cc = (long)fx, r = (long)fy;
    if (cc > ncol - 2) cc = ncol - 2;
    if (r > nrow - 2) r = nrow - 2;
    double u = fx - (double)cc, v = fy - (double)r;
    double h00 = h[r * ncol + cc], h10 = h[r * ncol + cc + 1], h01 = h[(r + 1) * ncol + cc], h11 = h[(r + 1) * ncol + cc + 1];
    if (u >= v) return h00 + u * (h10 - h00) + v * (h11 - h10);
    return h00 + v * (h01 - h00) + u * (h11 - h01);
}

/* ---- one control step ---------------------------------------------------------------------- */

static int control_step(Ctx *c, long k) {
    const double *qp = c->qpos, *qv = c->qvel;
    double t = (double)k * c->dt_ctrl;

    /* observe() with quat_to_rpy */
    double roll, pitch, yaw;
    quat_to_rpy(qp + 3, &roll, &pitch, &yaw);
    double cy = cos(yaw), sy = sin(yaw);
    double v_x = cy * qv[0] + sy * qv[1], v_z = qv[2];
    double omega[3] = {qv[3], qv[4], qv[5]};
    double q[8], dq[8];
    for (int i = 0; i < 8; i++) { q[i] = qp[c->qpos_idx[i]]; dq[i] = qv[c->dof_idx[i]]; }

    /* GaitScheduler */
    double phase[4], swing_time[4], stance_time[4];
    int swing[4], n_stance = 0, stance_legs[4];
    gait_state(c->cycle, c->swing_fraction, c->offsets, t, phase, swing, swing_time, stance_time);
    for (int i = 0; i < 4; i++)
        if (!swing[i]) stance_legs[n_stance++] = i;

    /* Leg.stance_height: h_b, also eq. 1's h */
    double depth = 0.0, fx[4], fz[4];
    int n = 0;
    for (int i = 0; i < 4; i++) {
        fk(c->l1, c->l2, q[2 * i], q[2 * i + 1], &fx[i], &fz[i]);
        if (!swing[i]) { depth -= fz[i]; n++; }
    }
    double h = n ? depth / (double)n : c->hip_height;

    double tau[8] = {0, 0, 0, 0, 0, 0, 0, 0}, plan[8], wrench[5];
    for (int i = 0; i < 8; i++) plan[i] = NAN;
    for (int i = 0; i < 5; i++) wrench[i] = NAN;

    /* Stance first (it has no state), so a step that needs Python leaves the state untouched. */
    if (c->stance_kind == STANCE_VMC && n_stance > 0) {
        if (n_stance != 2) return STEP_PYTHON;
        const double gains[8] = {c->k_vx, c->k_h, c->k_vz, c->k_phi_x, c->k_omega_x, c->k_psi_y, c->k_omega_y, c->k_omega_z};
        double rhs[6];
        virtual_wrench(gains, v_x, v_z, h, roll, pitch, omega, c->v_xd, c->h_d, wrench); /* eq. 23 */
        wrench_rhs(wrench, c->mass, pitch, rhs); /* eqs. 17, 21 */
        int iu = stance_legs[0], iv = stance_legs[1];
        const double *hu = c->hips + 3 * iu, *hv = c->hips + 3 * iv;
        double pu[3] = {hu[0] + fx[iu], hu[1], hu[2] + fz[iu]}, pv[3] = {hv[0] + fx[iv], hv[1], hv[2] + fz[iv]};
        double f[2][3];
        if (!solve_pair(rhs, pu, pv, f[0], f[1])) return STEP_PYTHON; /* singular Q: least squares in Python */
        for (int s = 0; s < 2; s++) { /* vmc.stance_torques */
            int i = stance_legs[s], j = 2 * i;
            double jac[4];
            jacobian(c->l1, c->l2, q[j], q[j + 1], jac);
            stance_torques(jac, f[s][0], f[s][2], &tau[j], &tau[j + 1]);
        }
    }

    /* swing policy (CycloidSwing | FixedSwing) */
    for (int i = 0; i < 4; i++) {
        if (c->swing_kind == SWING_FIXED) {
            if (swing[i]) {
                pd(tau, q, dq, i, c->fixed_q[2 * i], c->fixed_q[2 * i + 1], 0.0, 0.0, c->swing_kp, c->swing_kd);
                plan[2 * i] = c->fixed_foot[0];
                plan[2 * i + 1] = c->fixed_foot[1];
            }
            continue;
        }
        double *liftoff_offset = c->state, *was_swing = c->state + 4;
        if (!swing[i]) { was_swing[i] = 0.0; continue; }
        if (c->blend && was_swing[i] == 0.0) {
            double cp = cos(pitch), sp = sin(pitch); /* kinematics.foot_frame_from_body */
            liftoff_offset[i] = cp * fx[i] + sp * fz[i] + 0.5 * c->so;
        }
        was_swing[i] = 1.0;
        double ts = py_min(swing_time[i], c->ty), x_f, dx_f, z_f, dz_f;
        swing_x(c->so, c->ty, c->mu, ts, &x_f, &dx_f);
        swing_z(c->ho, c->ty, ts, &z_f, &dz_f);
        if (c->blend) {
            double off = liftoff_offset[i];
            double x_new = x_f + off * (0.5 - x_f / c->so);
            dx_f = dx_f - off * dx_f / c->so;
            x_f = x_new;
        }
        track_foot_frame(c, q, dq, pitch, i, h, x_f, z_f, dx_f, dz_f, c->swing_kp, c->swing_kd, tau, plan);
    }

    /* PlannedStance (baseline i) */
    if (c->stance_kind == STANCE_PLANNED) {
        double v = -c->so / c->t_st;
        for (int i = 0; i < 4; i++) {
            if (swing[i]) continue;
            double ts = py_min(py_max(stance_time[i], 0.0), c->t_st);
            track_foot_frame(c, q, dq, pitch, i, c->hip_height, 0.5 * c->so + v * ts, 0.0, v, 0.0, c->stance_kp,
                             c->stance_kd, tau, plan);
        }
    }

    /* d.ctrl[:] = cmd.tau; log.record(...): the control columns as timeseries.control_row lays them out */
    for (int i = 0; i < 8; i++) c->ctrl[i] = tau[i];
    double *row = c->log + k * c->row;
    memcpy(row, qp, sizeof(double) * c->nq);
    memcpy(row + c->nq, qv, sizeof(double) * c->nv);
    memcpy(row + c->nq + c->nv, c->sensordata, sizeof(double) * c->nsensor);
    double *ctl = row + c->nq + c->nv + c->nsensor;
    memcpy(ctl, tau, sizeof tau);
    memcpy(ctl + 8, plan, sizeof plan);
    for (int i = 0; i < 4; i++) { ctl[16 + i] = phase[i]; ctl[20 + i] = swing[i] ? 1.0 : 0.0; }
    memcpy(ctl + 24, wrench, sizeof wrench);

    /* the fall test of run_episode */
    double ground = height_at(c->heights, c->nrow, c->ncol, c->size_x, c->size_y, c->plane_height, qp[0], qp[1]);
    if (fabs(roll) > c->max_roll || fabs(pitch) > c->max_pitch || qp[2] - ground < c->min_height) return STEP_FELL;
    return STEP_OK;
}

/* ---- Python glue --------------------------------------------------------------------------- */

static const char *CAPSULE = "repro.control._native.Ctx";

static void ctx_free(PyObject *capsule) { PyMem_Free(PyCapsule_GetPointer(capsule, CAPSULE)); }

/* A capsule owning `p` (NULL: the parse failed, the error is set); `mem` is freed whenever no capsule owns it. */
static PyObject *owned_capsule(void *p, void *mem, const char *name, PyCapsule_Destructor destructor) {
    PyObject *capsule = p == NULL ? NULL : PyCapsule_New(p, name, destructor);
    if (capsule == NULL) PyMem_Free(mem);
    return capsule;
}

/* create(params: dict) -> capsule. Pointers are ints (ndarray.ctypes.data) the caller keeps alive. */
static PyObject *create(PyObject *self, PyObject *params) {
    if (!PyDict_Check(params)) { PyErr_SetString(PyExc_TypeError, "create() takes a dict"); return NULL; }
    Ctx *c = PyMem_Calloc(1, sizeof(Ctx));
    if (c == NULL) return PyErr_NoMemory();
    int bad = parse_params(params, c);
    if (!bad && (c->n_unstable < 0 || c->n_unstable > MAX_UNSTABLE)) {
        PyErr_SetString(PyExc_ValueError, "native controller: too many unstable-warning codes");
        bad = 1;
    }
    if (!bad && c->row < c->nq + c->nv + c->nsensor + 29) {
        PyErr_SetString(PyExc_ValueError, "native controller: a log row is shorter than the state and 29 control columns");
        bad = 1;
    }
    return owned_capsule(bad ? NULL : c, c, CAPSULE, ctx_free);
}

static PyObject *step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 2) { PyErr_SetString(PyExc_TypeError, "step(ctx, k)"); return NULL; }
    Ctx *c = PyCapsule_GetPointer(args[0], CAPSULE);
    if (c == NULL) return NULL;
    long k = PyLong_AsLong(args[1]);
    if (k == -1 && PyErr_Occurred()) return NULL;
    if (k < 0 || k >= c->n_rows) { PyErr_Format(PyExc_IndexError, "step %ld outside the log's %ld rows", k, c->n_rows); return NULL; }
    return PyLong_FromLong(control_step(c, k));
}

/* an unstable-simulation warning has been raised, or the trunk height is not finite */
static int is_diverged(const Ctx *c) {
    int bad = !isfinite(c->qpos[2]);
    for (int i = 0; i < c->n_unstable; i++) bad |= c->warning_number[c->unstable[i] * c->warning_stride] > 0;
    return bad;
}

/* diverged(ctx): is_diverged */
static PyObject *diverged(PyObject *self, PyObject *capsule) {
    Ctx *c = PyCapsule_GetPointer(capsule, CAPSULE);
    if (c == NULL) return NULL;
    return PyBool_FromLong(is_diverged(c));
}

/* ---- the episode loop ---------------------------------------------------------------------- */

static const char *LOOP_CAPSULE = "repro.control._native.Loop";

typedef void (*MjFunction)(const void *m, void *d); /* mj_step, mj_kinematics */
typedef void (*ErrorHandler)(const char *);

typedef struct {
    Loop p;         /* the table's fields (native_table.LOOP_FIELDS) */
    long k;         /* the control step the loop is at */
    double physics; /* seconds inside the physics steps, as the Python loop's perf_counter measures them */
} LoopState;

static void loop_free(PyObject *capsule) { PyMem_Free(PyCapsule_GetPointer(capsule, LOOP_CAPSULE)); }

static MjFunction mj_function(void *address) {
    MjFunction f;
    memcpy(&f, &address, sizeof f); /* an object pointer to a function pointer, as POSIX dlsym allows */
    return f;
}

/* An mju_error inside libmujoco (MuJoCo's handler must not return) comes back here by longjmp, with
 * its message: the call that raised it returns LOOP_ERROR and Python raises mujoco.FatalError, as the
 * bindings do. The handler is installed only around our calls and restored after. */
static _Thread_local jmp_buf *loop_escape;
static _Thread_local char loop_message[1024];
static ErrorHandler loop_previous; /* the handler ours replaced (process-wide, as mju_user_error is) */

static void loop_error(const char *msg) {
    if (loop_escape == NULL) { /* an error on a thread that is not in one of our calls: not ours to catch */
        if (loop_previous != NULL) loop_previous(msg);
        fprintf(stderr, "MuJoCo error outside repro's C loop: %s\n", msg);
        abort(); /* MuJoCo's handler must not return */
    }
    snprintf(loop_message, sizeof loop_message, "%s", msg);
    longjmp(*loop_escape, 1);
}

/* Our handler and escape point for the length of one call into libmujoco (setjmp stays in the caller,
 * whose frame must live while the escape point is set). The escape point is the thread's own; the handler
 * (mju_user_error) is the process's: installed by the first of our calls in flight, on any thread, and
 * restored by the last. guard_on and guard_off run with the GIL held, which keeps the count; the loop
 * between them may run without it, beside another thread's call. */
typedef struct {
    ErrorHandler *handler;
    jmp_buf *outer;
} Guard;

static long guard_depth;          /* our calls in flight, all threads (read and changed with the GIL) */
static ErrorHandler guard_saved;  /* the handler the first of them replaced */

static void guard_on(Guard *g, const LoopState *s, jmp_buf *escape) {
    g->handler = (ErrorHandler *)s->p.user_error;
    g->outer = loop_escape;
    loop_escape = escape;
    if (guard_depth++ == 0) {
        guard_saved = *g->handler;
        if (guard_saved != loop_error) loop_previous = guard_saved;
        *g->handler = loop_error;
    }
}

static void guard_off(const Guard *g) {
    if (--guard_depth == 0) *g->handler = guard_saved;
    loop_escape = g->outer;
}

static double monotonic_seconds(void) { /* time.perf_counter's clock */
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* control steps s->k .. k1-1 of run_episode's loop; returns a LOOP_ code with s->k at the step it ends on */
static int loop_steps(Ctx *c, LoopState *s, long k1) {
    Loop *L = &s->p;
    MjFunction mj_step = mj_function(L->mj_step);
    double *ctrl = c->ctrl, previous[MAX_NU], command[MAX_NU];
    size_t nu = (size_t)L->nu * sizeof(double), nsd = (size_t)c->nsensor * sizeof(double);
    for (; s->k < k1; s->k++) {
        long k = s->k;
        if (L->late) memcpy(previous, ctrl, nu);
        int code = control_step(c, k); /* observe, control, set ctrl, record row k, fall test */
        if (code == STEP_PYTHON) return LOOP_PYTHON; /* nothing changed: Python runs step k */
        if (code == STEP_FELL) return LOOP_FELL;
        if (L->pushes != NULL) memcpy(L->trunk_force, L->pushes + 3 * k, 3 * sizeof(double));
        if (L->late) { memcpy(command, ctrl, nu); memcpy(ctrl, previous, nu); }
        double t0 = monotonic_seconds();
        for (long i = 0; i < L->substeps; i++) {
            if (i == L->switch_at) memcpy(ctrl, command, nu);
            mj_step(L->model, L->data);
            if (i < L->inner) memcpy(L->inner_rows + (k * L->inner + i) * c->nsensor, c->sensordata, nsd);
            if (i == 0 && L->kinematics != NULL) { /* row k's state, as mj_step's mj_forward posed it */
                double *row = L->kinematics + k * (3 * L->nsite + 9);
                memcpy(row, L->site_xpos, (size_t)(3 * L->nsite) * sizeof(double));
                memcpy(row + 3 * L->nsite, L->frame_xmat, 9 * sizeof(double));
                L->captured[k] = 1;
            }
        }
        s->physics += monotonic_seconds() - t0;
        if (L->late) memcpy(ctrl, command, nu); /* a latency of a whole period: the command acts from the next */
        if (is_diverged(c)) return LOOP_DIVERGED;
    }
    return LOOP_DONE;
}

/* loop_create(params: dict) -> capsule */
static PyObject *loop_create(PyObject *self, PyObject *params) {
    if (!PyDict_Check(params)) { PyErr_SetString(PyExc_TypeError, "loop_create() takes a dict"); return NULL; }
    LoopState *s = PyMem_Calloc(1, sizeof(LoopState));
    if (s == NULL) return PyErr_NoMemory();
    int bad = parse_loop(params, &s->p);
    if (!bad && (s->p.nu < 0 || s->p.nu > MAX_NU)) {
        PyErr_Format(PyExc_ValueError, "native loop: %ld actuators, at most %d", s->p.nu, MAX_NU);
        bad = 1;
    }
    if (!bad && (s->p.mj_step == NULL || s->p.mj_kinematics == NULL || s->p.user_error == NULL ||
                 s->p.model == NULL || s->p.data == NULL ||
                 (s->p.kinematics != NULL && (s->p.captured == NULL || s->p.site_xpos == NULL ||
                                              s->p.frame_xmat == NULL || s->p.nsite < 0)))) {
        PyErr_SetString(PyExc_ValueError, "native loop: a MuJoCo function, the model or the data is missing");
        bad = 1;
    }
    return owned_capsule(bad ? NULL : s, s, LOOP_CAPSULE, loop_free);
}

/* run(ctx, loop, k0, k1) -> (k, code, physics seconds of this call, error message or None) */
static PyObject *run(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 4) { PyErr_SetString(PyExc_TypeError, "run(ctx, loop, k0, k1)"); return NULL; }
    Ctx *c = PyCapsule_GetPointer(args[0], CAPSULE);
    LoopState *s = c ? PyCapsule_GetPointer(args[1], LOOP_CAPSULE) : NULL;
    if (s == NULL) return NULL;
    long k0 = PyLong_AsLong(args[2]), k1 = PyLong_AsLong(args[3]);
    if (PyErr_Occurred()) return NULL;
    if (k0 < 0 || k1 > c->n_rows || k0 > k1) {
        PyErr_Format(PyExc_IndexError, "steps %ld..%ld outside the log's %ld rows", k0, k1, c->n_rows);
        return NULL;
    }
    Guard guard;
    jmp_buf escape;
    s->k = k0;
    s->physics = 0.0;
    int code;
    /* The loop calls no Python (its step hands a period to Python by returning): other threads run
     * meanwhile (the first run's provenance, repro.store.runstore.prepare_provenance). The guard is
     * set and restored with the GIL held (see Guard). */
    guard_on(&guard, s, &escape);
    Py_BEGIN_ALLOW_THREADS
    if (setjmp(escape) == 0) code = loop_steps(c, s, k1);
    else code = LOOP_ERROR;
    Py_END_ALLOW_THREADS
    guard_off(&guard);
    if (code == LOOP_ERROR) return Py_BuildValue("(lids)", s->k, code, s->physics, loop_message);
    return Py_BuildValue("(lidO)", s->k, code, s->physics, Py_None);
}

/* replay(ctx, loop, n, data, qpos, site_xpos, nsite, xmat, out, captured) -> error message or None: for
 * each of the log's first n rows not captured by the loop (captured[k] == 0; captured 0: every row), its
 * qpos into `data`, mj_kinematics, then every site's position and the 9 doubles at xmat into its row of
 * out (n x (3 nsite + 9), the loop's kinematics layout). */
static PyObject *replay(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 10) { PyErr_SetString(PyExc_TypeError, "replay(ctx, loop, n, data, qpos, site_xpos, nsite, xmat, out, captured)"); return NULL; }
    Ctx *c = PyCapsule_GetPointer(args[0], CAPSULE);
    LoopState *s = c ? PyCapsule_GetPointer(args[1], LOOP_CAPSULE) : NULL;
    if (s == NULL) return NULL;
    long n = PyLong_AsLong(args[2]), nsite = PyLong_AsLong(args[6]);
    void *data = PyLong_AsVoidPtr(args[3]);
    double *qpos = PyLong_AsVoidPtr(args[4]), *site_xpos = PyLong_AsVoidPtr(args[5]), *xmat = PyLong_AsVoidPtr(args[7]);
    double *out = PyLong_AsVoidPtr(args[8]);
    const int *captured = PyLong_AsVoidPtr(args[9]);
    if (PyErr_Occurred()) return NULL;
    if (n < 0 || n > c->n_rows || nsite < 0) { PyErr_Format(PyExc_IndexError, "replay of %ld rows, the log has %ld", n, c->n_rows); return NULL; }
    if (!data || !qpos || !site_xpos || !xmat || (n && !out)) {
        PyErr_SetString(PyExc_ValueError, "replay: a null pointer");
        return NULL;
    }
    MjFunction kinematics = mj_function(s->p.mj_kinematics);
    Guard guard;
    jmp_buf escape;
    int failed = 0;
    guard_on(&guard, s, &escape);
    if (setjmp(escape) == 0) {
        for (long k = 0; k < n; k++) {
            if (captured != NULL && captured[k]) continue;
            double *row = out + k * (3 * nsite + 9);
            memcpy(qpos, c->log + k * c->row, (size_t)c->nq * sizeof(double));
            kinematics(s->p.model, data);
            memcpy(row, site_xpos, (size_t)nsite * 3 * sizeof(double));
            memcpy(row + 3 * nsite, xmat, 9 * sizeof(double));
        }
    } else failed = 1;
    guard_off(&guard);
    if (failed) return PyUnicode_FromString(loop_message);
    Py_RETURN_NONE;
}

/* TerrainSurface.heights_at (terrain._triangulated, the array version: its own arithmetic, not height_at's) on a
 * grid of nrow x ncol heights, one point at a time; grid_of sets up what is the same for every point. */
typedef struct {
    const double *h;
    long nrow, ncol;
    double rx, ry, dx, dy, hx, hy, plane;
} Grid;

static Grid grid_of(const double *h, long nrow, long ncol, double size_x, double size_y, double plane) {
    Grid g = {h, nrow, ncol, 0.5 * size_x, 0.5 * size_y, 0.0, 0.0, 0.5 * size_x, 0.5 * size_y, plane};
    g.dx = 2.0 * g.rx / (double)(ncol - 1);
    g.dy = 2.0 * g.ry / (double)(nrow - 1);
    return g;
}

static inline double grid_height(const Grid *g, double xi, double yi) {
    if (!(fabs(xi) <= g->hx && fabs(yi) <= g->hy)) return g->plane; /* outside, or NaN */
    long nrow = g->nrow, ncol = g->ncol;
    double fx = (xi + g->rx) / g->dx, fy = (yi + g->ry) / g->dy; /* np.clip(., 0, n - 1) */
    fx = fx < 0.0 ? 0.0 : (fx > (double)(ncol - 1) ? (double)(ncol - 1) : fx);
    fy = fy < 0.0 ? 0.0 : (fy > (double)(nrow - 1) ? (double)(nrow - 1) : fy);
    long c = (long)floor(fx), r = (long)floor(fy);
    c = c < 0 ? 0 : (c > ncol - 2 ? ncol - 2 : c);
    r = r < 0 ? 0 : (r > nrow - 2 ? nrow - 2 : r);
    double u = fx - (double)c, v = fy - (double)r;
    const double *h = g->h;
    double h00 = h[r * ncol + c], h10 = h[r * ncol + c + 1], h01 = h[(r + 1) * ncol + c], h11 = h[(r + 1) * ncol + c + 1];
    return u >= v ? h00 + u * (h10 - h00) + v * (h11 - h10) : h00 + v * (h01 - h00) + u * (h11 - h01);
}

/* heights(heights, nrow, ncol, size_x, size_y, plane_height, x, y, out, n): grid_height at n points. */
static PyObject *heights(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 10) { PyErr_SetString(PyExc_TypeError, "heights(heights, nrow, ncol, size_x, size_y, plane_height, x, y, out, n)"); return NULL; }
    const double *h = PyLong_AsVoidPtr(args[0]), *x = PyLong_AsVoidPtr(args[6]), *y = PyLong_AsVoidPtr(args[7]);
    double *out = PyLong_AsVoidPtr(args[8]);
    long nrow = PyLong_AsLong(args[1]), ncol = PyLong_AsLong(args[2]), n = PyLong_AsLong(args[9]);
    double size_x = PyFloat_AsDouble(args[3]), size_y = PyFloat_AsDouble(args[4]), plane = PyFloat_AsDouble(args[5]);
    if (PyErr_Occurred()) return NULL;
    if (nrow < 2 || ncol < 2 || n < 0 || (n && (!h || !x || !y || !out))) {
        PyErr_SetString(PyExc_ValueError, "heights: a grid of at least 2 x 2 and non-null arrays");
        return NULL;
    }
    Grid g = grid_of(h, nrow, ncol, size_x, size_y, plane);
    for (long i = 0; i < n; i++) out[i] = grid_height(&g, x[i], y[i]);
    Py_RETURN_NONE;
}

/* falloff(dist, n, e5, e4, e3, out): terrain's 1 - 6 d^e5 + 15 d^e4 - 10 d^e3 (e5, e4, e3 = 5, 4, 3, passed
 * in so that the compiler cannot turn pow into products) with the C library's pow, in numpy's order of the
 * array expression: repro/model/libm.quintic_falloff, element by element. */
static PyObject *falloff(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 6) { PyErr_SetString(PyExc_TypeError, "falloff(dist, n, e5, e4, e3, out)"); return NULL; }
    const double *d = PyLong_AsVoidPtr(args[0]);
    long n = PyLong_AsLong(args[1]);
    double e5 = PyFloat_AsDouble(args[2]), e4 = PyFloat_AsDouble(args[3]), e3 = PyFloat_AsDouble(args[4]);
    double *out = PyLong_AsVoidPtr(args[5]);
    if (PyErr_Occurred()) return NULL;
    if (n < 0 || (n && (!d || !out))) { PyErr_SetString(PyExc_ValueError, "falloff: non-null arrays"); return NULL; }
    for (long i = 0; i < n; i++) out[i] = 1 - 6 * pow(d[i], e5) + 15 * pow(d[i], e4) - 10 * pow(d[i], e3);
    Py_RETURN_NONE;
}

/* foot_hip(sites, sstride, nsite, feet, qpos, qstride, frames, fstride, hip, n, out): the timeseries' feet
 * in the hip frames,
 * timeseries_arrays' foot_h (timeseries.in_trunk_axes of each foot site's world position less the trunk's,
 * less the leg's hip offset), in numpy's order of operations: out (n, 4, 3) row-major,
 * out[k][l][j] = (((r0 * R[0][j] + 0.0) + r1 * R[1][j]) + r2 * R[2][j]) - hip[l][j], where
 * r = sites[k * sstride + 3 * feet[l] + 0..2] - qpos[k * qstride + 0..2] (the trunk's position) and R the 9
 * doubles at frames + k * fstride (body to world, row-major): each row's values adjacent, rows of any stride.
 * Where both operands of a product or sum are NaN, x86's result is the first operand's NaN, as numpy's is
 * (its operands in the expression's order); the compiler may swap the operands of * and +, so on x86-64 they
 * are written as instructions (first_mul, first_add) and the NaNs' signs come out as numpy's too. */
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
static inline double first_mul(double a, double b) { __asm__("mulsd %1, %0" : "+x"(a) : "x"(b)); return a; }
static inline double first_add(double a, double b) { __asm__("addsd %1, %0" : "+x"(a) : "x"(b)); return a; }
#else
static inline double first_mul(double a, double b) { return a * b; }
static inline double first_add(double a, double b) { return a + b; }
#endif
static PyObject *foot_hip(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError, "foot_hip(sites, sstride, nsite, feet, qpos, qstride, frames, fstride, hip, n, out)");
        return NULL;
    }
    const double *sites = PyLong_AsVoidPtr(args[0]);
    long sstride = PyLong_AsLong(args[1]), nsite = PyLong_AsLong(args[2]);
    const long long *feet = PyLong_AsVoidPtr(args[3]);
    const double *qpos = PyLong_AsVoidPtr(args[4]);
    long qstride = PyLong_AsLong(args[5]);
    const double *frames = PyLong_AsVoidPtr(args[6]);
    long fstride = PyLong_AsLong(args[7]);
    const double *hip = PyLong_AsVoidPtr(args[8]);
    long n = PyLong_AsLong(args[9]);
    double *out = PyLong_AsVoidPtr(args[10]);
    if (PyErr_Occurred()) return NULL;
    int ok = n >= 0 && nsite > 0 && sstride >= 3 * nsite && qstride >= 3 && fstride >= 9 && feet && hip
             && (!n || (sites && qpos && frames && out));
    for (int l = 0; ok && l < 4; l++) ok = feet[l] >= 0 && feet[l] < nsite;
    if (!ok) {
        PyErr_SetString(PyExc_ValueError, "foot_hip: non-null arrays, a trunk position in each row, feet among the sites");
        return NULL;
    }
    for (long k = 0; k < n; k++) {
        const double *t = qpos + k * qstride, *R = frames + k * fstride;
        for (int l = 0; l < 4; l++) {
            const double *s = sites + k * sstride + 3 * feet[l];
            double r0 = s[0] - t[0], r1 = s[1] - t[1], r2 = s[2] - t[2];
            for (int j = 0; j < 3; j++) {
                double o = first_mul(r0, R[j]);  /* rel * rot */
                o = first_add(o, 0.0);  /* in_trunk_axes' + 0 (a -0.0 product becomes +0.0) */
                o = first_add(first_mul(r1, R[3 + j]), o);  /* np.add(term, out): the product first */
                o = first_add(first_mul(r2, R[6 + j]), o);
                out[(k * 4 + l) * 3 + j] = o - hip[3 * l + j];
            }
        }
    }
    Py_RETURN_NONE;
}

/* rpy_rows(qpos, stride, offset, n, out): physics.quat_to_rpy_array, the timeseries' roll, pitch, yaw of n
 * quaternions (qpos + k * stride + offset, MuJoCo's wxyz) into out (n, 3) row-major: the C library's atan2
 * and asin, as physics.quat_to_rpy_array calls them (repro/model/libm.py), its asin argument clipped as
 * np.clip does (a NaN stays NaN, unlike quat_to_rpy's Python min/max). */
static PyObject *rpy_rows(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 5) { PyErr_SetString(PyExc_TypeError, "rpy_rows(qpos, stride, offset, n, out)"); return NULL; }
    const double *qpos = PyLong_AsVoidPtr(args[0]);
    long stride = PyLong_AsLong(args[1]), offset = PyLong_AsLong(args[2]), n = PyLong_AsLong(args[3]);
    double *out = PyLong_AsVoidPtr(args[4]);
    if (PyErr_Occurred()) return NULL;
    if (n < 0 || stride < 4 || offset < 0 || offset + 4 > stride || (n && (!qpos || !out))) {
        PyErr_SetString(PyExc_ValueError, "rpy_rows: non-null arrays and a quaternion inside each row");
        return NULL;
    }
    for (long k = 0; k < n; k++) {
        const double *q = qpos + k * stride + offset;
        double w = q[0], x = q[1], y = q[2], z = q[3];
        double s = 2 * (w * y - z * x);
        s = s < -1.0 ? -1.0 : (s > 1.0 ? 1.0 : s);
        out[3 * k] = atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
        out[3 * k + 1] = asin(s);
        out[3 * k + 2] = atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
    }
    Py_RETURN_NONE;
}

/* contacts.parquet's arithmetic, as contacts.contact_arrays computes it in numpy (its reference), in its
 * order of operations: the sums of three products as numpy's einsum and norm sum them (contacts._dot3,
 * _norm3: einsum's leading 0.0 + turns a -0.0 into +0.0, which the compiler keeps without
 * -fno-signed-zeros), np.cross written out, the normal by central differences of grid_height. */
static inline double dot3(const double a[3], const double b[3]) { return 0.0 + ((a[0] * b[0] + a[2] * b[2]) + a[1] * b[1]); }
static inline double norm3(const double a[3]) { return sqrt((a[0] * a[0] + a[1] * a[1]) + a[2] * a[2]); }

/* contact_table(ctl, ctl_stride, n_ctl, inner_rows, inner, tail, periods, nsensor, adr, heights, nrow, ncol,
 * size_x, size_y, plane_height, timestep, slope_step, out): the table's 21 columns (contacts.COLUMNS) into
 * out, (21, periods * (inner + 1)) row-major, straight from the episode's sensor buffers: physics step j of
 * period k is inner row (k, j) for j < inner, else control row k + 1 (row stride ctl_stride doubles) or,
 * after the last control row, `tail` (contacts.physics_rate_sensordata's order). adr: 16 sensordata
 * addresses, per leg the contact sensor (count, force xyz, point xyz), the foot site's position,
 * linear and angular velocity. */
static PyObject *contact_table(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 18) {
        PyErr_SetString(PyExc_TypeError, "contact_table(ctl, ctl_stride, n_ctl, inner_rows, inner, tail, periods, nsensor, adr, "
                                         "heights, nrow, ncol, size_x, size_y, plane_height, timestep, slope_step, out)");
        return NULL;
    }
    const double *ctl = PyLong_AsVoidPtr(args[0]), *inner_rows = PyLong_AsVoidPtr(args[3]), *tail = PyLong_AsVoidPtr(args[5]);
    const long long *adr = PyLong_AsVoidPtr(args[8]);
    const double *h = PyLong_AsVoidPtr(args[9]);
    double *out = PyLong_AsVoidPtr(args[17]);
    long stride = PyLong_AsLong(args[1]), n_ctl = PyLong_AsLong(args[2]), inner = PyLong_AsLong(args[4]);
    long periods = PyLong_AsLong(args[6]), nsensor = PyLong_AsLong(args[7]), nrow = PyLong_AsLong(args[10]);
    long ncol = PyLong_AsLong(args[11]);
    double size_x = PyFloat_AsDouble(args[12]), size_y = PyFloat_AsDouble(args[13]), plane = PyFloat_AsDouble(args[14]);
    double timestep = PyFloat_AsDouble(args[15]), e = PyFloat_AsDouble(args[16]);
    if (PyErr_Occurred()) return NULL;
    if (!ctl || !tail || !adr || !h || !out || (inner && !inner_rows) || nrow < 2 || ncol < 2 || inner < 0 ||
        periods < 0 || periods > n_ctl || stride < nsensor) {
        PyErr_SetString(PyExc_ValueError, "contact_table: non-null arrays, a grid of at least 2 x 2, periods <= control rows");
        return NULL;
    }
    for (int i = 0; i < 16; i++) {
        if (adr[i] < 0 || adr[i] + (i < 4 ? 7 : 3) > nsensor) {
            PyErr_Format(PyExc_IndexError, "contact_table: sensor address %lld outside sensordata (%ld)", adr[i], nsensor);
            return NULL;
        }
    }
    Grid g = grid_of(h, nrow, ncol, size_x, size_y, plane);
    long substeps = inner + 1, n = periods * substeps;
    double *t_s = out, *count = out + n, *fn = out + 5 * n, *ft = out + 9 * n, *vz = out + 13 * n, *slip = out + 17 * n;
    for (long j = 0; j < n; j++) {
        long k = j / substeps, s = j % substeps;
        const double *row = s < inner ? inner_rows + (k * inner + s) * nsensor : (k + 1 < n_ctl ? ctl + (k + 1) * stride : tail);
        t_s[j] = (double)j * timestep;
        for (int leg = 0; leg < 4; leg++) {
            const double *c = row + adr[leg], *pos = row + adr[4 + leg], *lin = row + adr[8 + leg], *ang = row + adr[12 + leg];
            long at = leg * n + j;
            count[at] = c[0];
            vz[at] = lin[2];
            if (!(c[0] > 0)) {
                fn[at] = 0.0, ft[at] = 0.0, slip[at] = NAN;
                continue;
            }
            double force[3] = {-c[1], -c[2], -c[3]}, px = c[4], py = c[5], pz = c[6];
            double gx = (grid_height(&g, px + e, py) - grid_height(&g, px - e, py)) / (2.0 * e);
            double gy = (grid_height(&g, px, py + e) - grid_height(&g, px, py - e)) / (2.0 * e);
            double raw[3] = {-gx, -gy, 1.0}, length = norm3(raw);
            double normal[3] = {raw[0] / length, raw[1] / length, raw[2] / length};
            double f_n = dot3(force, normal);
            double tangent[3] = {force[0] - f_n * normal[0], force[1] - f_n * normal[1], force[2] - f_n * normal[2]};
            fn[at] = f_n;
            ft[at] = norm3(tangent);
            /* the foot's material point at the contact point: v_site + omega x (p_c - p_site) */
            double r[3] = {px - pos[0], py - pos[1], pz - pos[2]};
            double v[3] = {lin[0] + (ang[1] * r[2] - ang[2] * r[1]), lin[1] + (ang[2] * r[0] - ang[0] * r[2]),
                           lin[2] + (ang[0] * r[1] - ang[1] * r[0])};
            double v_n = dot3(v, normal);
            double v_t[3] = {v[0] - v_n * normal[0], v[1] - v_n * normal[1], v[2] - v_n * normal[2]};
            slip[at] = norm3(v_t);
        }
    }
    Py_RETURN_NONE;
}

/* corner_sums(perm, dirs, xr, xp, xh, yr, yp, yh, n, m, out) -> bool: terrain._noise's corner sums on a grid
 * of n x values by m y values, from the axis terms terrain._axis_terms computed (each (2, n) or (2, m): per
 * corner offset 0 and 1, v - g, the falloff, the hash index; numpy computes the falloff's powers, so nothing
 * here depends on a pow): per point the corners (0,0), (1,0), (0,1), (1,1) summed onto 0 in the array
 * version's order. False, out unfinished, where an index leaves the 512-entry permutation (numpy's
 * IndexError: the caller then runs the array version, which raises it). */
static PyObject *corner_sums(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 11) { PyErr_SetString(PyExc_TypeError, "corner_sums(perm, dirs, xr, xp, xh, yr, yp, yh, n, m, out)"); return NULL; }
    const long long *perm = PyLong_AsVoidPtr(args[0]), *xh = PyLong_AsVoidPtr(args[4]), *yh = PyLong_AsVoidPtr(args[7]);
    const double *dirs = PyLong_AsVoidPtr(args[1]), *xr = PyLong_AsVoidPtr(args[2]), *xp = PyLong_AsVoidPtr(args[3]);
    const double *yr = PyLong_AsVoidPtr(args[5]), *yp = PyLong_AsVoidPtr(args[6]);
    long n = PyLong_AsLong(args[8]), m = PyLong_AsLong(args[9]);
    double *out = PyLong_AsVoidPtr(args[10]);
    if (PyErr_Occurred()) return NULL;
    if (!perm || !dirs || !xr || !xp || !xh || !yr || !yp || !yh || !out || n < 1 || m < 1) {
        PyErr_SetString(PyExc_ValueError, "corner_sums: non-null arrays and at least one value per axis");
        return NULL;
    }
    for (long i = 0; i < n; i++) {
        for (long j = 0; j < m; j++) {
            double total = 0.0;
            for (int c = 0; c < 4; c++) {
                int ox = c & 1, oy = c >> 1; /* (0,0), (1,0), (0,1), (1,1) */
                long long a = xh[ox * n + i];
                if (a < -512 || a >= 512) Py_RETURN_FALSE;
                long long b = perm[a < 0 ? a + 512 : a] + yh[oy * m + j];
                if (b < -512 || b >= 512) Py_RETURN_FALSE;
                long long d = perm[b < 0 ? b + 512 : b] - 1;
                if (d < -256 || d >= 256) Py_RETURN_FALSE;
                if (d < 0) d += 256;
                double grad = xr[ox * n + i] * dirs[2 * d] + yr[oy * m + j] * dirs[2 * d + 1];
                total = total + (xp[ox * n + i] * yp[oy * m + j]) * grad;
            }
            out[i * m + j] = total;
        }
    }
    Py_RETURN_TRUE;
}

/* ---- the kernels one by one, for the differential tests ------------------------------------ */

static int numbers(PyObject *const *args, Py_ssize_t nargs, Py_ssize_t n, const char *name, double *out) {
    if (nargs != n) { PyErr_Format(PyExc_TypeError, "%s takes %zd numbers", name, n); return -1; }
    for (Py_ssize_t i = 0; i < n; i++) out[i] = PyFloat_AsDouble(args[i]);
    return PyErr_Occurred() ? -1 : 0;
}

#define KERNEL(name) static PyObject *kernel_##name(PyObject *self, PyObject *const *args, Py_ssize_t nargs)

KERNEL(mod1) { /* (x) -> x % 1.0 */
    double a[1];
    if (numbers(args, nargs, 1, "mod1", a)) return NULL;
    return PyFloat_FromDouble(py_mod1(a[0]));
}
KERNEL(quat_to_rpy) { /* (w, x, y, z) -> (roll, pitch, yaw) */
    double a[4], r, p, y;
    if (numbers(args, nargs, 4, "quat_to_rpy", a)) return NULL;
    quat_to_rpy(a, &r, &p, &y);
    return Py_BuildValue("(ddd)", r, p, y);
}
KERNEL(forward) { /* (q1, q2, l1, l2) -> (x, z) */
    double a[4], x, z;
    if (numbers(args, nargs, 4, "forward", a)) return NULL;
    fk(a[2], a[3], a[0], a[1], &x, &z);
    return Py_BuildValue("(dd)", x, z);
}
KERNEL(jacobian) { /* (q1, q2, l1, l2) -> (dx/dq1, dx/dq2, dz/dq1, dz/dq2) */
    double a[4], j[4];
    if (numbers(args, nargs, 4, "jacobian", a)) return NULL;
    jacobian(a[2], a[3], a[0], a[1], j);
    return Py_BuildValue("(dddd)", j[0], j[1], j[2], j[3]);
}
KERNEL(inverse) { /* (x, z, l1, l2, eps, theta_h) -> (q1, q2) */
    double a[6], q1, q2;
    if (numbers(args, nargs, 6, "inverse", a)) return NULL;
    ik(a[2], a[3], a[4], a[5], a[0], a[1], &q1, &q2);
    return Py_BuildValue("(dd)", q1, q2);
}
KERNEL(damped_inverse_velocity) { /* (a, b, c, d, dx, dz) -> (dq1, dq2) */
    double a[6], u, v;
    if (numbers(args, nargs, 6, "damped_inverse_velocity", a)) return NULL;
    damped_inverse_velocity(a, a[4], a[5], &u, &v);
    return Py_BuildValue("(dd)", u, v);
}
KERNEL(body_from_foot_frame) { /* (x_f, z_f, pitch, h) -> (x, z) */
    double a[4], x, z;
    if (numbers(args, nargs, 4, "body_from_foot_frame", a)) return NULL;
    body_from_foot_frame(a[0], a[1], a[2], a[3], &x, &z);
    return Py_BuildValue("(dd)", x, z);
}
KERNEL(solve_pair) { /* (rhs 6, p_u 3, p_v 3) -> ((f_u), (f_v)) or None where Q is singular */
    double a[12], fu[3], fv[3];
    if (numbers(args, nargs, 12, "solve_pair", a)) return NULL;
    if (!solve_pair(a, a + 6, a + 9, fu, fv)) Py_RETURN_NONE;
    return Py_BuildValue("((ddd)(ddd))", fu[0], fu[1], fu[2], fv[0], fv[1], fv[2]);
}
KERNEL(swing_x) { /* (t, so, ty, mu) -> (x, dx) */
    double a[4], x, dx;
    if (numbers(args, nargs, 4, "swing_x", a)) return NULL;
    swing_x(a[1], a[2], a[3], a[0], &x, &dx);
    return Py_BuildValue("(dd)", x, dx);
}
KERNEL(swing_z) { /* (t, ho, ty) -> (z, dz) */
    double a[3], z, dz;
    if (numbers(args, nargs, 3, "swing_z", a)) return NULL;
    swing_z(a[1], a[2], a[0], &z, &dz);
    return Py_BuildValue("(dd)", z, dz);
}
KERNEL(height_at) { /* (heights pointer, nrow, ncol, size_x, size_y, plane_height, x, y) -> height */
    if (nargs != 8) { PyErr_SetString(PyExc_TypeError, "height_at takes a pointer and 7 numbers"); return NULL; }
    const double *h = PyLong_AsVoidPtr(args[0]);
    double a[7];
    if (PyErr_Occurred() || numbers(args + 1, 7, 7, "height_at", a)) return NULL;
    return PyFloat_FromDouble(height_at(h, (long)a[0], (long)a[1], a[2], a[3], a[4], a[5], a[6]));
}

KERNEL(gait_state) { /* (t, cycle, swing_fraction, offset x4) -> (phase 4, swing 4, swing_time 4, stance_time 4) */
    double a[7], ph[4], st[4], tt[4];
    int sw[4];
    if (numbers(args, nargs, 7, "gait_state", a)) return NULL;
    gait_state(a[1], a[2], a + 3, a[0], ph, sw, st, tt);
    return Py_BuildValue("((dddd)(OOOO)(dddd)(dddd))", ph[0], ph[1], ph[2], ph[3], sw[0] ? Py_True : Py_False,
                         sw[1] ? Py_True : Py_False, sw[2] ? Py_True : Py_False, sw[3] ? Py_True : Py_False, st[0],
                         st[1], st[2], st[3], tt[0], tt[1], tt[2], tt[3]);
}
KERNEL(virtual_wrench) { /* (gains 8, v_x, v_z, h, roll, pitch, omega 3, v_xd, h_d) -> wrench 5 */
    double a[18], w[5];
    if (numbers(args, nargs, 18, "virtual_wrench", a)) return NULL;
    virtual_wrench(a, a[8], a[9], a[10], a[11], a[12], a + 13, a[16], a[17], w);
    return Py_BuildValue("(ddddd)", w[0], w[1], w[2], w[3], w[4]);
}
KERNEL(wrench_rhs) { /* (wrench 5, mass, pitch) -> eq. 17's right-hand side 6 */
    double a[7], r[6];
    if (numbers(args, nargs, 7, "wrench_rhs", a)) return NULL;
    wrench_rhs(a, a[5], a[6], r);
    return Py_BuildValue("(dddddd)", r[0], r[1], r[2], r[3], r[4], r[5]);
}
KERNEL(stance_torques) { /* (a, b, c, d, f_x, f_z) -> (tau1, tau2) */
    double a[6], t1, t2;
    if (numbers(args, nargs, 6, "stance_torques", a)) return NULL;
    stance_torques(a, a[4], a[5], &t1, &t2);
    return Py_BuildValue("(dd)", t1, t2);
}

#define KERNEL_ENTRY(name, doc) {"kernel_" #name, (PyCFunction)(void (*)(void))kernel_##name, METH_FASTCALL, doc}

static PyMethodDef METHODS[] = {
    {"create", create, METH_O, "create(params: dict) -> context capsule"},
    {"step", (PyCFunction)(void (*)(void))step, METH_FASTCALL, "step(ctx, k) -> 0 ok, 1 fell, 2 needs the Python step"},
    {"diverged", diverged, METH_O, "diverged(ctx) -> bool"},
    {"heights", (PyCFunction)(void (*)(void))heights, METH_FASTCALL, "heights(heights, nrow, ncol, size_x, size_y, plane_height, x, y, out, n)"},
    {"contact_table", (PyCFunction)(void (*)(void))contact_table, METH_FASTCALL, "contact_table(ctl, ctl_stride, n_ctl, inner_rows, inner, tail, periods, nsensor, adr, heights, nrow, ncol, size_x, size_y, plane_height, timestep, slope_step, out)"},
    {"rpy_rows", (PyCFunction)(void (*)(void))rpy_rows, METH_FASTCALL, "rpy_rows(qpos, stride, offset, n, out)"},
    {"foot_hip", (PyCFunction)(void (*)(void))foot_hip, METH_FASTCALL, "foot_hip(sites, sstride, nsite, feet, qpos, qstride, frames, fstride, hip, n, out)"},
    {"falloff", (PyCFunction)(void (*)(void))falloff, METH_FASTCALL, "falloff(dist, n, e5, e4, e3, out)"},
    {"corner_sums", (PyCFunction)(void (*)(void))corner_sums, METH_FASTCALL, "corner_sums(perm, dirs, xr, xp, xh, yr, yp, yh, n, m, out) -> False where an index leaves the permutation"},
    {"loop_create", loop_create, METH_O, "loop_create(params: dict) -> loop capsule"},
    {"run", (PyCFunction)(void (*)(void))run, METH_FASTCALL, "run(ctx, loop, k0, k1) -> (k, code, physics_s, error)"},
    {"replay", (PyCFunction)(void (*)(void))replay, METH_FASTCALL, "replay(ctx, loop, n, data, qpos, site_xpos, nsite, xmat, out, captured) -> error"},
    KERNEL_ENTRY(mod1, "x % 1.0"),
    KERNEL_ENTRY(quat_to_rpy, "physics.quat_to_rpy"),
    KERNEL_ENTRY(forward, "kinematics.forward"),
    KERNEL_ENTRY(jacobian, "kinematics.jacobian"),
    KERNEL_ENTRY(inverse, "kinematics.inverse"),
    KERNEL_ENTRY(damped_inverse_velocity, "kinematics.damped_inverse_velocity"),
    KERNEL_ENTRY(body_from_foot_frame, "kinematics.body_from_foot_frame"),
    KERNEL_ENTRY(solve_pair, "vmc.solve_pair"),
    KERNEL_ENTRY(swing_x, "swing.swing_x (x, dx)"),
    KERNEL_ENTRY(swing_z, "swing.swing_z (z, dz)"),
    KERNEL_ENTRY(height_at, "TerrainSurface.height_at"),
    KERNEL_ENTRY(gait_state, "gait.GaitScheduler"),
    KERNEL_ENTRY(virtual_wrench, "vmc.virtual_wrench"),
    KERNEL_ENTRY(wrench_rhs, "vmc.wrench_vector(w, *vmc.gravity_term(mass, pitch))"),
    KERNEL_ENTRY(stance_torques, "vmc.stance_torques"),
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef MODULE = {PyModuleDef_HEAD_INIT, "_native", "The control step in C (see _native.c).", -1, METHODS};

/* SOURCE_HASH: native_table.source_hash() of what this was built from; Python refuses a stale build */
PyMODINIT_FUNC PyInit__native(void) {
    PyObject *m = PyModule_Create(&MODULE);
    if (m != NULL && PyModule_AddStringConstant(m, "SOURCE_HASH", NATIVE_SOURCE_HASH) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
