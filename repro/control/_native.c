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
 * step(ctx, k) returns STEP_OK, STEP_FELL, or STEP_PYTHON (the stance solve needs the least-squares
 * fallback of vmc.foot_forces: not two stance feet, or a singular Q) *before* changing any state.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

enum { STEP_OK = 0, STEP_FELL = 1, STEP_PYTHON = 2 };
enum { SWING_CYCLOID = 0, SWING_FIXED = 1 };
enum { STANCE_VMC = 0, STANCE_PLANNED = 1 };
#define N_CONTROL 29 /* tau 8, planned foot 8, phase 4, swing 4, wrench 5 (RawLog.control) */
#define MAX_UNSTABLE 8

static const double PI = 3.141592653589793;
static const double EPS[4] = {1.0, 1.0, -1.0, -1.0};

typedef struct {
    /* MuJoCo arrays (owned by mjData, kept alive by the Python wrapper) and the log buffer */
    double *qpos, *qvel, *sensordata, *ctrl, *log, *state, *heights;
    int *warning_number; /* &d.warning[0].number */
    long warning_stride; /* in ints */
    int unstable[MAX_UNSTABLE], n_unstable;
    long nq, nv, nsensor, row, n_rows;
    long qpos_idx[8], dof_idx[8];
    /* timing and gait */
    double dt_ctrl, cycle, swing_fraction, offsets[4];
    /* leg */
    double l1, l2, hip_height, theta_h[4], hips[4][3];
    /* swing */
    int swing_kind, stance_kind, blend;
    double so, ho, ty, mu, swing_kp, swing_kd, fixed_foot[2], fixed_q[8];
    /* stance */
    double k_vx, k_h, k_vz, k_phi_x, k_omega_x, k_psi_y, k_omega_y, k_omega_z, mass, v_xd, h_d;
    double t_st, stance_kp, stance_kd;
    /* fall test and terrain */
    double max_roll, max_pitch, min_height, plane_height, size_x, size_y;
    long nrow, ncol; /* 0 rows: flat */
} Ctx;

/* ---- the Python reference's operations, one by one ---------------------------------------- */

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

static inline void fk(const Ctx *c, double q1, double q2, double *x, double *z) { /* kinematics.forward */
    double q12 = q1 + q2;
    *x = -c->l1 * sin(q1) - c->l2 * sin(q12);
    *z = -c->l1 * cos(q1) - c->l2 * cos(q12);
}

static inline void jacobian(const Ctx *c, double q1, double q2, double j[4]) { /* kinematics.jacobian */
    double q12 = q1 + q2;
    double c1 = cos(q1), s1 = sin(q1), c12 = cos(q12), s12 = sin(q12);
    j[0] = -c->l1 * c1 - c->l2 * c12;
    j[1] = -c->l2 * c12;
    j[2] = c->l1 * s1 + c->l2 * s12;
    j[3] = c->l2 * s12;
}

static void ik(const Ctx *c, int i, double x, double z, double *q1, double *q2) { /* kinematics.inverse */
    double l1 = c->l1, l2 = c->l2, eps = EPS[i], theta_h = c->theta_h[i];
    double r2 = x * x + z * z;
    double d = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    double phi = asin(py_min(1.0, py_max(-1.0, d)));
    double theta2 = eps * phi - theta_h;
    double c2 = cos(phi), s2 = sin(phi);
    double c1 = (eps * l2 * c2 * x - (l1 + l2 * s2) * z) / r2;
    double s1 = (-eps * (l1 + l2 * s2) * x - l2 * c2 * z) / r2;
    double theta1 = atan2(s1, c1);
    *q1 = eps * theta1;
    *q2 = theta2 + theta_h - eps * (0.5 * PI);
}

static void damped_inverse_velocity(const double j[4], double dx, double dz, double *u_out, double *v_out) {
    double a = j[0], b = j[1], cc = j[2], d = j[3];
    double damping = 1e-3, lam2 = damping * damping;
    double p = a * a + b * b + lam2, r = a * cc + b * d, s = cc * cc + d * d + lam2;
    double det = p * s - r * r;
    double u = (s * dx - r * dz) / det;
    double v = (-r * dx + p * dz) / det;
    *u_out = a * u + cc * v;
    *v_out = b * u + d * v;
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
    double zz = z_f - h, cp = cos(pitch), sp = sin(pitch);
    double px = cp * x_f - sp * zz, pz = sp * x_f + cp * zz; /* body_from_foot_frame */
    double cs = cos(pitch), sn = sin(pitch);
    double q1, q2, j[4], dq1, dq2;
    ik(c, i, px, pz, &q1, &q2);
    jacobian(c, q1, q2, j);
    damped_inverse_velocity(j, cs * dx_f - sn * dz_f, sn * dx_f + cs * dz_f, &dq1, &dq2);
    pd(tau, q, dq, i, q1, q2, dq1, dq2, kp, kd);
    plan[2 * i] = px;
    plan[2 * i + 1] = pz;
}

static void swing_x(const Ctx *c, double t, double *x, double *dx) { /* swing.swing_x */
    double so = c->so, ty = c->ty;
    double tp = c->mu * ty, span = ty - 2.0 * tp;
    if (t < tp) { *x = -0.5 * so; *dx = 0.0; return; }
    if (t >= ty - tp) { *x = 0.5 * so; *dx = 0.0; return; }
    double s = (t - tp) / span, w = 2.0 * PI;
    *x = so * (s - sin(w * s) / w) - 0.5 * so;
    *dx = so * (1.0 - cos(w * s)) / span;
}

static void swing_z(const Ctx *c, double t, double *z, double *dz) { /* swing.swing_z */
    double ho = c->ho, ty = c->ty;
    double s = t / ty, w = 4.0 * PI;
    if (t < 0.5 * ty) {
        *z = 2.0 * ho * (s - sin(w * s) / w);
        *dz = 2.0 * ho * (1.0 - cos(w * s)) / ty;
    } else {
        *z = 2.0 * ho * (1.0 - s + sin(w * s) / w);
        *dz = 2.0 * ho * (-1.0 + cos(w * s)) / ty;
    }
}

static double height_at(const Ctx *c, double x, double y) { /* terrain.TerrainSurface.height_at */
    if (c->nrow == 0 || fabs(x) > 0.5 * c->size_x || fabs(y) > 0.5 * c->size_y) return c->plane_height;
    long nrow = c->nrow, ncol = c->ncol;
    double fx = py_min(py_max((x + 0.5 * c->size_x) * (double)(ncol - 1) / c->size_x, 0.0), (double)ncol - 1.0);
    double fy = py_min(py_max((y + 0.5 * c->size_y) * (double)(nrow - 1) / c->size_y, 0.0), (double)nrow - 1.0);
    long cc = (long)fx, r = (long)fy;
    if (cc > ncol - 2) cc = ncol - 2;
    if (r > nrow - 2) r = nrow - 2;
    double u = fx - (double)cc, v = fy - (double)r;
    const double *h = c->heights;
    double h00 = h[r * ncol + cc], h10 = h[r * ncol + cc + 1], h01 = h[(r + 1) * ncol + cc], h11 = h[(r + 1) * ncol + cc + 1];
    if (u >= v) return h00 + u * (h10 - h00) + v * (h11 - h10);
    return h00 + v * (h01 - h00) + u * (h11 - h01);
}

/* ---- one control step ---------------------------------------------------------------------- */

static int control_step(Ctx *c, long k) {
    const double *qp = c->qpos, *qv = c->qvel;
    double t = (double)k * c->dt_ctrl;

    /* observe() with quat_to_rpy */
    double w = qp[3], x = qp[4], y = qp[5], z = qp[6];
    double roll = atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y));
    double pitch = asin(py_min(1.0, py_max(-1.0, 2.0 * (w * y - z * x))));
    double yaw = atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
    double cy = cos(yaw), sy = sin(yaw);
    double v_x = cy * qv[0] + sy * qv[1], v_z = qv[2];
    double omega[3] = {qv[3], qv[4], qv[5]};
    double q[8], dq[8];
    for (int i = 0; i < 8; i++) { q[i] = qp[c->qpos_idx[i]]; dq[i] = qv[c->dof_idx[i]]; }

    /* GaitScheduler */
    double cyc = c->cycle, frac = c->swing_fraction, cc = t / cyc;
    double phase[4], swing_time[4], stance_time[4];
    int swing[4], n_stance = 0, stance_legs[4];
    for (int i = 0; i < 4; i++) {
        phase[i] = py_mod1(cc - c->offsets[i]);
        swing[i] = phase[i] < frac;
        swing_time[i] = phase[i] * cyc;
        stance_time[i] = (phase[i] - frac) * cyc;
        if (!swing[i]) stance_legs[n_stance++] = i;
    }

    /* Leg.stance_height: h_b, also eq. 1's h */
    double depth = 0.0, fx[4], fz[4];
    int n = 0;
    for (int i = 0; i < 4; i++) {
        fk(c, q[2 * i], q[2 * i + 1], &fx[i], &fz[i]);
        if (!swing[i]) { depth -= fz[i]; n++; }
    }
    double h = n ? depth / (double)n : c->hip_height;

    double tau[8] = {0, 0, 0, 0, 0, 0, 0, 0}, plan[8], wrench[5];
    for (int i = 0; i < 8; i++) plan[i] = NAN;
    for (int i = 0; i < 5; i++) wrench[i] = NAN;

    /* Stance first (it has no state), so a step that needs Python leaves the state untouched. */
    if (c->stance_kind == STANCE_VMC && n_stance > 0) {
        if (n_stance != 2) return STEP_PYTHON;
        wrench[0] = c->k_vx * (c->v_xd - v_x); /* eq. 23 */
        wrench[1] = c->k_h * (c->h_d - h) - c->k_vz * v_z;
        wrench[2] = -c->k_phi_x * roll - c->k_omega_x * omega[0];
        wrench[3] = -c->k_psi_y * pitch - c->k_omega_y * omega[1];
        wrench[4] = -c->k_omega_z * omega[2];
        double g_x = c->mass * 9.81 * sin(pitch), g_z = -c->mass * 9.81 * cos(pitch); /* eq. 21 */
        double f1 = wrench[0] - g_x, f2 = 0.0, f3 = wrench[1] - g_z; /* eq. 17 */
        double tx = wrench[2], ty = wrench[3], tz = wrench[4];
        int iu = stance_legs[0], iv = stance_legs[1];
        double xu = c->hips[iu][0] + fx[iu], yu = c->hips[iu][1], zu = c->hips[iu][2] + fz[iu];
        double xv = c->hips[iv][0] + fx[iv], yv = c->hips[iv][1], zv = c->hips[iv][2] + fz[iv];
        /* vmc.solve_pair */
        double dx = xu - xv, dy = yu - yv, dz = zu - zv, sx = xu + xv, sz = zu + zv;
        double det = dy * (dz * sx - sz * dx);
        if (fabs(det) <= 1e-6) return STEP_PYTHON;
        double r1 = tx - yv * f3 - zv * f2;
        double r2 = ty - zv * f1 + xv * f3;
        double r3 = tz + yv * f1 + xv * f2;
        double a = (dx * sx * r1 + dy * sx * r2 + sz * dx * r3) / det;
        double b = (dx * dy * r1 + dy * dy * r2 + dy * dz * r3) / det;
        double cz = (dz * sx * r1 + sz * dy * r2 + sz * dz * r3) / det;
        double force_x[2] = {a, f1 - a}, force_z[2] = {cz, f3 - cz};
        (void)b;
        for (int s = 0; s < 2; s++) { /* vmc.stance_torques */
            int i = stance_legs[s], j = 2 * i;
            double jac[4];
            jacobian(c, q[j], q[j + 1], jac);
            tau[j] = -(jac[0] * force_x[s] + jac[2] * force_z[s]);
            tau[j + 1] = -(jac[1] * force_x[s] + jac[3] * force_z[s]);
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
        swing_x(c, ts, &x_f, &dx_f);
        swing_z(c, ts, &z_f, &dz_f);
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

    /* d.ctrl[:] = cmd.tau; log.record(...) */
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
    double ground = height_at(c, qp[0], qp[1]);
    if (fabs(roll) > c->max_roll || fabs(pitch) > c->max_pitch || qp[2] - ground < c->min_height) return STEP_FELL;
    return STEP_OK;
}

/* ---- Python glue --------------------------------------------------------------------------- */

static const char *CAPSULE = "repro.control._native.Ctx";

static void ctx_free(PyObject *capsule) { PyMem_Free(PyCapsule_GetPointer(capsule, CAPSULE)); }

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

static int get_long(PyObject *d, const char *key, long *out) {
    double v;
    if (get_doubles(d, key, &v, 1)) return -1;
    *out = (long)v;
    return 0;
}

static int get_ptr(PyObject *d, const char *key, void **out) {
    PyObject *v = PyDict_GetItemString(d, key);
    if (v == NULL) { PyErr_Format(PyExc_KeyError, "native controller: missing pointer %s", key); return -1; }
    *out = PyLong_AsVoidPtr(v);
    return PyErr_Occurred() ? -1 : 0;
}

/* create(params: dict) -> capsule. Pointers are ints (ndarray.ctypes.data) the caller keeps alive. */
static PyObject *create(PyObject *self, PyObject *params) {
    if (!PyDict_Check(params)) { PyErr_SetString(PyExc_TypeError, "create() takes a dict"); return NULL; }
    Ctx *c = PyMem_Calloc(1, sizeof(Ctx));
    if (c == NULL) return PyErr_NoMemory();
    double tmp[12], qidx[8], didx[8], unstable[MAX_UNSTABLE + 1];
    long kinds[3], n_unstable = 0;
    int bad = get_ptr(params, "qpos", (void **)&c->qpos) || get_ptr(params, "qvel", (void **)&c->qvel) ||
              get_ptr(params, "sensordata", (void **)&c->sensordata) || get_ptr(params, "ctrl", (void **)&c->ctrl) ||
              get_ptr(params, "log", (void **)&c->log) || get_ptr(params, "state", (void **)&c->state) ||
              get_ptr(params, "heights", (void **)&c->heights) ||
              get_ptr(params, "warning_number", (void **)&c->warning_number) ||
              get_long(params, "warning_stride", &c->warning_stride) || get_long(params, "nq", &c->nq) ||
              get_long(params, "nv", &c->nv) || get_long(params, "nsensor", &c->nsensor) ||
              get_long(params, "n_rows", &c->n_rows) || get_doubles(params, "qpos_idx", qidx, 8) ||
              get_doubles(params, "dof_idx", didx, 8) || get_doubles(params, "dt_ctrl", &c->dt_ctrl, 1) ||
              get_doubles(params, "cycle", &c->cycle, 1) ||
              get_doubles(params, "swing_fraction", &c->swing_fraction, 1) ||
              get_doubles(params, "offsets", c->offsets, 4) || get_doubles(params, "l1", &c->l1, 1) ||
              get_doubles(params, "l2", &c->l2, 1) || get_doubles(params, "hip_height", &c->hip_height, 1) ||
              get_doubles(params, "theta_h", c->theta_h, 4) || get_doubles(params, "hips", tmp, 12) ||
              get_long(params, "swing_kind", &kinds[0]) || get_long(params, "stance_kind", &kinds[1]) ||
              get_long(params, "blend", &kinds[2]) || get_doubles(params, "so", &c->so, 1) ||
              get_doubles(params, "ho", &c->ho, 1) || get_doubles(params, "ty", &c->ty, 1) ||
              get_doubles(params, "mu", &c->mu, 1) || get_doubles(params, "swing_kp", &c->swing_kp, 1) ||
              get_doubles(params, "swing_kd", &c->swing_kd, 1) ||
              get_doubles(params, "fixed_foot", c->fixed_foot, 2) || get_doubles(params, "fixed_q", c->fixed_q, 8) ||
              get_doubles(params, "k_vx", &c->k_vx, 1) || get_doubles(params, "k_h", &c->k_h, 1) ||
              get_doubles(params, "k_vz", &c->k_vz, 1) || get_doubles(params, "k_phi_x", &c->k_phi_x, 1) ||
              get_doubles(params, "k_omega_x", &c->k_omega_x, 1) || get_doubles(params, "k_psi_y", &c->k_psi_y, 1) ||
              get_doubles(params, "k_omega_y", &c->k_omega_y, 1) || get_doubles(params, "k_omega_z", &c->k_omega_z, 1) ||
              get_doubles(params, "mass", &c->mass, 1) || get_doubles(params, "v_xd", &c->v_xd, 1) ||
              get_doubles(params, "h_d", &c->h_d, 1) || get_doubles(params, "t_st", &c->t_st, 1) ||
              get_doubles(params, "stance_kp", &c->stance_kp, 1) || get_doubles(params, "stance_kd", &c->stance_kd, 1) ||
              get_doubles(params, "max_roll", &c->max_roll, 1) || get_doubles(params, "max_pitch", &c->max_pitch, 1) ||
              get_doubles(params, "min_height", &c->min_height, 1) ||
              get_doubles(params, "plane_height", &c->plane_height, 1) || get_doubles(params, "size_x", &c->size_x, 1) ||
              get_doubles(params, "size_y", &c->size_y, 1) || get_long(params, "nrow", &c->nrow) ||
              get_long(params, "ncol", &c->ncol) || get_long(params, "n_unstable", &n_unstable);
    if (!bad && (n_unstable < 0 || n_unstable > MAX_UNSTABLE)) {
        PyErr_SetString(PyExc_ValueError, "native controller: too many unstable-warning codes");
        bad = 1;
    }
    if (!bad) bad = get_doubles(params, "unstable", unstable, n_unstable);
    if (bad) { PyMem_Free(c); return NULL; }
    for (int i = 0; i < 8; i++) { c->qpos_idx[i] = (long)qidx[i]; c->dof_idx[i] = (long)didx[i]; }
    c->n_unstable = (int)n_unstable;
    for (int i = 0; i < c->n_unstable; i++) c->unstable[i] = (int)unstable[i];
    for (int i = 0; i < 4; i++) for (int a = 0; a < 3; a++) c->hips[i][a] = tmp[3 * i + a];
    c->swing_kind = (int)kinds[0];
    c->stance_kind = (int)kinds[1];
    c->blend = (int)kinds[2];
    c->row = c->nq + c->nv + c->nsensor + N_CONTROL;
    PyObject *capsule = PyCapsule_New(c, CAPSULE, ctx_free);
    if (capsule == NULL) PyMem_Free(c);
    return capsule;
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

/* diverged(ctx): an unstable-simulation warning has been raised, or the trunk height is not finite. */
static PyObject *diverged(PyObject *self, PyObject *capsule) {
    Ctx *c = PyCapsule_GetPointer(capsule, CAPSULE);
    if (c == NULL) return NULL;
    int bad = !isfinite(c->qpos[2]);
    for (int i = 0; i < c->n_unstable; i++) bad |= c->warning_number[c->unstable[i] * c->warning_stride] > 0;
    return PyBool_FromLong(bad);
}

static PyMethodDef METHODS[] = {
    {"create", create, METH_O, "create(params: dict) -> context capsule"},
    {"step", (PyCFunction)(void (*)(void))step, METH_FASTCALL, "step(ctx, k) -> 0 ok, 1 fell, 2 needs the Python step"},
    {"diverged", diverged, METH_O, "diverged(ctx) -> bool"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef MODULE = {PyModuleDef_HEAD_INIT, "_native", "The control step in C (see _native.c).", -1, METHODS};

PyMODINIT_FUNC PyInit__native(void) { return PyModule_Create(&MODULE); }
