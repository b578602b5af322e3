/* Forward kinematics of many recorded states in the trunk frame, for the recording (replay.py).

The same computation as replay.body_poses(trunk_frame=True) followed by replay.frame_poses, row by
row instead of column by column: per body, the parent's frame times the body offset, then each
joint's rotation about its anchor (mj_kinematics for trees of free and hinge joints; the free
joint's body is the frame, so its qpos is ignored). Written for speed, not bit-identity: its float32
output matches the numpy reference to float32 rounding (tests/test_recording.py), and it releases the
GIL while it runs, so the run's parquet file is written meanwhile (store.runstore.write_run).

frame_poses(model arrays..., qpos, frame_body, frame_pos, frame_quat, out_pos, out_quat | None)
  model arrays: body_parentid, body_pos, body_quat, body_jntadr, body_jntnum, jnt_type, jnt_qposadr,
                jnt_pos, jnt_axis, qpos0 (MjModel fields, their own dtypes)
  qpos (n, nq) float64; frames: body (k,) int32, pos (k, 3), wxyz quat (k, 4) float64
  out_pos (n, k, 3) float32; out_quat (n, k, 4) float32, xyzw (Rerun's order), or None
*/
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

enum { JNT_FREE = 0, JNT_HINGE = 3 }; /* mjtJoint */
enum { N_ARGS = 16 };

typedef struct {
    Py_buffer view;
    int held;
} Buf;

/* A C-contiguous buffer of `count` items of format `fmt` ('d', 'i', 'f'); count < 0: any multiple of -count. */
static int get(PyObject *obj, Buf *b, char fmt, Py_ssize_t count, const char *name) {
    if (PyObject_GetBuffer(obj, &b->view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return -1;
    b->held = 1;
    const char *f = b->view.format;
    if (f[0] == '<' || f[0] == '=' || f[0] == '@') f++;
    int ok = f[0] == fmt && f[1] == '\0';
    if (fmt == 'i' && f[0] == 'l' && f[1] == '\0' && b->view.itemsize == 4) ok = 1;
    ok = ok && b->view.itemsize == (fmt == 'd' ? 8 : 4);
    Py_ssize_t n = b->view.len / (b->view.itemsize ? b->view.itemsize : 1);
    if (!ok || (count >= 0 ? n != count : n % (-count) != 0)) {
        PyErr_Format(PyExc_ValueError, "frame_poses: %s must be %zd contiguous '%c' items (got %zd '%s')", name,
                     count < 0 ? -count : count, fmt, n, b->view.format);
        return -1;
    }
    return 0;
}

static Py_ssize_t items(const Buf *b) { return b->view.len / b->view.itemsize; }

static inline void qmul(const double a[4], const double b[4], double out[4]) {
    double r[4] = {
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    };
    memcpy(out, r, sizeof r);
}

/* v' = v + w t + u x t, t = 2 u x v (u = the quaternion's vector part), as replay._rot_c. */
static inline void rot(const double q[4], const double v[3], double out[3]) {
    double tx = 2.0 * (q[2] * v[2] - q[3] * v[1]), ty = 2.0 * (q[3] * v[0] - q[1] * v[2]),
           tz = 2.0 * (q[1] * v[1] - q[2] * v[0]);
    out[0] = v[0] + q[0] * tx + q[2] * tz - q[3] * ty;
    out[1] = v[1] + q[0] * ty + q[3] * tx - q[1] * tz;
    out[2] = v[2] + q[0] * tz + q[1] * ty - q[2] * tx;
}

static PyObject *frame_poses(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != N_ARGS) {
        PyErr_Format(PyExc_TypeError, "frame_poses takes %d arguments (%zd given)", N_ARGS, nargs);
        return NULL;
    }
    Buf b[N_ARGS] = {0};
    PyObject *result = NULL;
    double *xpos = NULL, *xquat = NULL;
    char *moves = NULL; /* per body, joint and frame: which offsets are not zero or the identity */
    enum { PARENT, BPOS, BQUAT, JNTADR, JNTNUM, JTYPE, JQADR, JPOS, JAXIS, QPOS0, QPOS, FBODY, FPOS, FQUAT, OPOS, OQUAT };
    static const char *names[] = {"body_parentid", "body_pos", "body_quat", "body_jntadr", "body_jntnum", "jnt_type",
                                  "jnt_qposadr", "jnt_pos", "jnt_axis", "qpos0", "qpos", "frame_body", "frame_pos",
                                  "frame_quat", "out_pos", "out_quat"};
    if (get(args[PARENT], &b[PARENT], 'i', -1, names[PARENT]) < 0) goto done;
    Py_ssize_t nb = items(&b[PARENT]);
    if (get(args[BPOS], &b[BPOS], 'd', 3 * nb, names[BPOS]) < 0 || get(args[BQUAT], &b[BQUAT], 'd', 4 * nb, names[BQUAT]) < 0 ||
        get(args[JNTADR], &b[JNTADR], 'i', nb, names[JNTADR]) < 0 || get(args[JNTNUM], &b[JNTNUM], 'i', nb, names[JNTNUM]) < 0 ||
        get(args[JTYPE], &b[JTYPE], 'i', -1, names[JTYPE]) < 0)
        goto done;
    Py_ssize_t nj = items(&b[JTYPE]);
    if (get(args[JQADR], &b[JQADR], 'i', nj, names[JQADR]) < 0 || get(args[JPOS], &b[JPOS], 'd', 3 * nj, names[JPOS]) < 0 ||
        get(args[JAXIS], &b[JAXIS], 'd', 3 * nj, names[JAXIS]) < 0 || get(args[QPOS0], &b[QPOS0], 'd', -1, names[QPOS0]) < 0)
        goto done;
    Py_ssize_t nq = items(&b[QPOS0]);
    if (get(args[QPOS], &b[QPOS], 'd', -nq, names[QPOS]) < 0 || get(args[FBODY], &b[FBODY], 'i', -1, names[FBODY]) < 0)
        goto done;
    Py_ssize_t n = items(&b[QPOS]) / nq, k = items(&b[FBODY]);
    if (get(args[FPOS], &b[FPOS], 'd', 3 * k, names[FPOS]) < 0 || get(args[FQUAT], &b[FQUAT], 'd', 4 * k, names[FQUAT]) < 0 ||
        get(args[OPOS], &b[OPOS], 'f', 3 * n * k, names[OPOS]) < 0)
        goto done;
    int want_quat = args[OQUAT] != Py_None;
    if (want_quat && get(args[OQUAT], &b[OQUAT], 'f', 4 * n * k, names[OQUAT]) < 0) goto done;
    if (b[OPOS].view.readonly || (want_quat && b[OQUAT].view.readonly)) {
        PyErr_SetString(PyExc_ValueError, "frame_poses: the outputs must be writable");
        goto done;
    }

    const int *parent = b[PARENT].view.buf, *jntadr = b[JNTADR].view.buf, *jntnum = b[JNTNUM].view.buf,
              *jtype = b[JTYPE].view.buf, *jqadr = b[JQADR].view.buf, *fbody = b[FBODY].view.buf;
    const double *bpos = b[BPOS].view.buf, *bquat = b[BQUAT].view.buf, *jpos = b[JPOS].view.buf,
                 *jaxis = b[JAXIS].view.buf, *qpos0 = b[QPOS0].view.buf, *qpos = b[QPOS].view.buf,
                 *fpos = b[FPOS].view.buf, *fquat = b[FQUAT].view.buf;
    /* The model is checked once, before the rows: the tree order, the joints and the frames' bodies. */
    for (Py_ssize_t i = 1; i < nb; i++) {
        int bad = parent[i] < 0 || parent[i] >= i || jntadr[i] + jntnum[i] > nj || (jntnum[i] > 0 && jntadr[i] < 0);
        for (int j = jntnum[i] > 0 ? jntadr[i] : 0; !bad && j < jntadr[i] + jntnum[i]; j++) {
            bad = (jtype[j] != JNT_FREE && jtype[j] != JNT_HINGE) || jqadr[j] < 0 || jqadr[j] >= nq;
        }
        if (bad) {
            PyErr_Format(PyExc_ValueError, "frame_poses: body %zd is not a free or hinge joint body of a tree", i);
            goto done;
        }
    }
    for (Py_ssize_t f = 0; f < k; f++) {
        if (fbody[f] < 0 || fbody[f] >= nb) {
            PyErr_Format(PyExc_ValueError, "frame_poses: frame %zd on body %d, outside the model", f, fbody[f]);
            goto done;
        }
    }
    xpos = PyMem_Malloc(sizeof(double) * 3 * nb);
    xquat = PyMem_Malloc(sizeof(double) * 4 * nb);
    if (xpos == NULL || xquat == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    float *out_pos = b[OPOS].view.buf, *out_quat = want_quat ? b[OQUAT].view.buf : NULL;
    /* What is zero or the identity is skipped, as the numpy reference skips it (most offsets are). */
    moves = PyMem_Malloc(nb + nj + k);
    if (moves == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    char *body_moved = moves, *joint_off = moves + nb, *frame_off = moves + nb + nj;
    for (Py_ssize_t i = 0; i < nb; i++) {
        const double *v = bpos + 3 * i, *o = bquat + 4 * i;
        body_moved[i] = (v[0] != 0.0 || v[1] != 0.0 || v[2] != 0.0) | (o[0] != 1.0 || o[1] != 0.0 || o[2] != 0.0 || o[3] != 0.0) << 1;
    }
    for (Py_ssize_t j = 0; j < nj; j++) joint_off[j] = jpos[3 * j] != 0.0 || jpos[3 * j + 1] != 0.0 || jpos[3 * j + 2] != 0.0;
    for (Py_ssize_t f = 0; f < k; f++) frame_off[f] = fpos[3 * f] != 0.0 || fpos[3 * f + 1] != 0.0 || fpos[3 * f + 2] != 0.0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t r = 0; r < n; r++) {
        const double *q = qpos + r * nq;
        xpos[0] = xpos[1] = xpos[2] = 0.0;
        xquat[0] = 1.0, xquat[1] = xquat[2] = xquat[3] = 0.0;
        for (Py_ssize_t i = 1; i < nb; i++) {
            double *p = xpos + 3 * i, *o = xquat + 4 * i, v[3];
            const double *pp = xpos + 3 * parent[i], *po = xquat + 4 * parent[i];
            if (body_moved[i] & 1) {
                rot(po, bpos + 3 * i, v);
                for (int a = 0; a < 3; a++) p[a] = pp[a] + v[a];
            } else {
                memcpy(p, pp, sizeof(double) * 3);
            }
            if (body_moved[i] & 2) qmul(po, bquat + 4 * i, o);
            else memcpy(o, po, sizeof(double) * 4);
            for (int j = jntadr[i]; jntnum[i] > 0 && j < jntadr[i] + jntnum[i]; j++) {
                if (jtype[j] == JNT_FREE) { /* the trunk frame itself */
                    p[0] = p[1] = p[2] = 0.0;
                    o[0] = 1.0, o[1] = o[2] = o[3] = 0.0;
                    continue;
                }
                double anchor[3], half = 0.5 * (q[jqadr[j]] - qpos0[jqadr[j]]), s = sin(half);
                const double *ax = jaxis + 3 * j, hinge[4] = {cos(half), s * ax[0], s * ax[1], s * ax[2]};
                if (joint_off[j]) {
                    rot(o, jpos + 3 * j, v);
                    for (int a = 0; a < 3; a++) anchor[a] = p[a] + v[a];
                }
                qmul(o, hinge, o);
                if (joint_off[j]) {
                    rot(o, jpos + 3 * j, v);
                    for (int a = 0; a < 3; a++) p[a] = anchor[a] - v[a];
                }
            }
        }
        for (Py_ssize_t f = 0; f < k; f++) {
            const double *p = xpos + 3 * fbody[f], *o = xquat + 4 * fbody[f];
            double v[3] = {0.0, 0.0, 0.0}, w[4];
            if (frame_off[f]) rot(o, fpos + 3 * f, v);
            float *op = out_pos + 3 * (r * k + f);
            for (int a = 0; a < 3; a++) op[a] = (float)(p[a] + v[a]);
            if (out_quat != NULL) {
                qmul(o, fquat + 4 * f, w);
                float *oq = out_quat + 4 * (r * k + f);
                oq[0] = (float)w[1], oq[1] = (float)w[2], oq[2] = (float)w[3], oq[3] = (float)w[0];
            }
        }
    }
    Py_END_ALLOW_THREADS
    result = Py_NewRef(Py_None);
done:
    PyMem_Free(moves);
    PyMem_Free(xpos);
    PyMem_Free(xquat);
    for (int i = 0; i < N_ARGS; i++)
        if (b[i].held) PyBuffer_Release(&b[i].view);
    return result;
}

static PyMethodDef METHODS[] = {
    {"frame_poses", (PyCFunction)(void (*)(void))frame_poses, METH_FASTCALL,
     "frame_poses(body_parentid, body_pos, body_quat, body_jntadr, body_jntnum, jnt_type, jnt_qposadr, jnt_pos, "
     "jnt_axis, qpos0, qpos, frame_body, frame_pos, frame_quat, out_pos, out_quat|None): trunk-frame poses"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef MODULE = {PyModuleDef_HEAD_INIT, "_kinematics", "Trunk-frame kinematics for the recording.",
                                    -1, METHODS};

PyMODINIT_FUNC PyInit__kinematics(void) { return PyModule_Create(&MODULE); }
