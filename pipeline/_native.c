/*
 * pipeline._native: the robust detector's hand-written kernels in C.
 *
 * Ports of the numba kernels of pipeline/stages/{valley,gap_edges,lines,skeleton,grey}.py,
 * scikit-image's 2-D skeleton and three spline kernels, with the same arithmetic: the
 * same float32/float64 types at each step (numba promotes float32 with a float64 literal
 * to float64), np.rint -> rint (round half to even), np.floor -> floor, Python int() ->
 * a C cast (truncation toward zero). Built with -O3 -ffp-contract=off and no fast-math, so
 * each result is deterministic. tests/test_native_kernels.py checks every function against
 * the numba (or scikit-image, SciPy) original it replaces.
 *
 * Every function checks its arrays (dtype, C order, shape) and raises TypeError or
 * ValueError; the loops run without the GIL.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ argument checks */

/* ``obj`` as an array of ``typenum``, C-contiguous, ``ndim`` dimensions; shape[k] >= 0
 * must match, -1 is any. Borrowed reference, or NULL with TypeError/ValueError set. */
static PyArrayObject *
check_array(const char *func, const char *name, PyObject *obj, int typenum, int ndim, const npy_intp *shape,
            int writable)
{
    if (!PyArray_Check(obj)) {
        PyErr_Format(PyExc_TypeError, "%s: %s must be a numpy array, got %s", func, name, Py_TYPE(obj)->tp_name);
        return NULL;
    }
    PyArrayObject *a = (PyArrayObject *)obj;
    if (PyArray_TYPE(a) != typenum || !PyArray_ISNOTSWAPPED(a)) {
        PyArray_Descr *want = PyArray_DescrFromType(typenum);
        PyObject *want_s = PyObject_Str((PyObject *)want);
        PyObject *got_s = PyObject_Str((PyObject *)PyArray_DESCR(a));
        PyErr_Format(PyExc_TypeError, "%s: %s must have dtype %S (native byte order), got %S", func, name,
                     want_s ? want_s : Py_None, got_s ? got_s : Py_None);
        Py_XDECREF(want_s);
        Py_XDECREF(got_s);
        Py_DECREF(want);
        return NULL;
    }
    if (!PyArray_IS_C_CONTIGUOUS(a)) {
        PyErr_Format(PyExc_TypeError, "%s: %s must be C-contiguous (np.ascontiguousarray)", func, name);
        return NULL;
    }
    if (writable && !PyArray_ISWRITEABLE(a)) {
        PyErr_Format(PyExc_ValueError, "%s: %s must be writable (it is an output)", func, name);
        return NULL;
    }
    if (PyArray_NDIM(a) != ndim) {
        PyErr_Format(PyExc_ValueError, "%s: %s must be %d-D, got %d-D", func, name, ndim, PyArray_NDIM(a));
        return NULL;
    }
    for (int k = 0; k < ndim; k++) {
        if (shape[k] >= 0 && PyArray_DIM(a, k) != shape[k]) {
            PyErr_Format(PyExc_ValueError, "%s: %s has size %zd along axis %d, expected %zd", func, name,
                         (Py_ssize_t)PyArray_DIM(a, k), k, (Py_ssize_t)shape[k]);
            return NULL;
        }
    }
    return a;
}

#define DATA(a, type) ((type *)PyArray_DATA(a))

/* ``count`` float32 (H, W) maps, the first of any shape, the others of its shape; the maps whose bit
 * is set in ``outputs`` must be writable. Their data in ``data``, the shape in ``h``, ``w``. */
static int
float_maps(const char *func, int count, const char *const *names, PyObject *const *objs, unsigned outputs,
           float **data, npy_intp *h, npy_intp *w)
{
    npy_intp shape[2] = {-1, -1};
    for (int k = 0; k < count; k++) {
        PyArrayObject *a = check_array(func, names[k], objs[k], NPY_FLOAT32, 2, shape, (outputs >> k) & 1);
        if (!a) return -1;
        shape[0] = PyArray_DIM(a, 0);
        shape[1] = PyArray_DIM(a, 1);
        data[k] = DATA(a, float);
    }
    *h = shape[0];
    *w = shape[1];
    return 0;
}

/* ------------------------------------------------------------------ valley.py */

/* On x86-64 Linux the row loop is built three times, for AVX-512, AVX2 and the baseline (SSE2), and the
 * loader picks one: the same IEEE operations either way (no FMA: -ffp-contract=off; sqrt and division
 * correctly rounded in every width), eight lanes, four or two. */
#if defined(__GNUC__) && defined(__x86_64__) && defined(__linux__) && !defined(__clang__)
#define ROW_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define ROW_CLONES
#endif

/* The bar test's per-pixel arithmetic for ``n`` pixels of a row (``row``, the rows above and below):
 * unit normal ``(vx, vy)``, the side offsets ``rint(side * v)`` and whether the pixel is a valley's
 * (``l1 > 0``, ``mean > 0``, a non-degenerate eigenvector; 1.0 or 0.0 in ``ok``, the offsets 0 where
 * not). Branch-free and in one type per loop, so that both loops vectorise (``mixed``: n floats of
 * scratch). */
ROW_CLONES static void
valley_row(const float *restrict row, const float *restrict up, const float *restrict down, npy_intp n,
           double side, float *restrict mixed, float *restrict VX, float *restrict VY, int32_t *restrict OX,
           int32_t *restrict OY, int32_t *restrict ok)
{
    /* The mixed difference sums float32 samples in float32 (then scales in float64). */
    for (npy_intp q = 0; q < n; q++)
        mixed[q] = ((down[q + 1] - down[q - 1]) - up[q + 1]) + up[q - 1];
    for (npy_intp q = 0; q < n; q++) {
        float c = row[q];
        /* 2.0 is a float64 literal: the second differences are float64. */
        double dxx = ((double)row[q + 1] - 2.0 * (double)c) + (double)row[q - 1];
        double dyy = ((double)down[q] - 2.0 * (double)c) + (double)up[q];
        double dxy = 0.25 * (double)mixed[q];
        double half = 0.5 * (dxx - dyy);
        double root = sqrt(half * half + dxy * dxy);
        double mean = 0.5 * (dxx + dyy);
        double l1 = mean + root;
        double ax = l1 - dyy, ay = dxy, bx = dxy, by = l1 - dxx;
        int first = ax * ax + ay * ay >= bx * bx + by * by;
        double vx = first ? ax : bx;
        double vy = first ? ay : by;
        double norm = sqrt(vx * vx + vy * vy);
        /* l1 > |l2| is mean > 0 given l1 > 0: a valley, not a ridge or a saddle. */
        int good = (l1 > 0.0) & (mean > 0.0) & (norm > 1e-12);
        double safe = good ? norm : 1.0;
        vx /= safe;
        vy /= safe;
        /* rint (round half to even) for |x| < 2^51, without a call: adding 1.5 * 2^52 leaves no
         * fraction bits, rounding the sum to an integer as rint does in the default rounding mode,
         * and taking it off again is exact. |side| <= 1e6. */
        double ox = (side * vx + 6755399441055744.0) - 6755399441055744.0;
        double oy = (side * vy + 6755399441055744.0) - 6755399441055744.0;
        /* Stored as the gather loop uses them: the normal as float32 (the maps' type), the offsets as
         * integers (whole numbers of at most 1e6 px), the test as an int: a third of the row's
         * scratch memory traffic of float64 buffers, the same values. */
        VX[q] = (float)vx;
        VY[q] = (float)vy;
        OX[q] = good ? (int32_t)ox : 0;
        OY[q] = good ? (int32_t)oy : 0;
        ok[q] = good;
    }
}

/* The gather half of one row: each pixel's two sides read at its offsets (a pixel that is not a
 * valley's reads its own value twice), and the deeper bar kept. A row loop of its own, built for
 * AVX-512 and AVX2 too (ROW_CLONES): there the side reads are vector gathers. */
ROW_CLONES static void
valley_keep_row(const float *restrict row, npy_intp w, npy_intp n, const float *restrict VX,
                const float *restrict VY, const int32_t *restrict OX, const int32_t *restrict OY,
                const int32_t *restrict OK, float sigma, float *restrict r, float *restrict nx,
                float *restrict ny, float *restrict s)
{
    /* 32-bit indices (valley_scale refuses a side and a row length whose offsets would not fit):
     * then the side reads vectorise as gathers. */
    const int32_t W = (int32_t)w, N = (int32_t)n;
    for (int32_t q = 0; q < N; q++) {
        int32_t d = OY[q] * W + OX[q];
        float sa = row[q + d], sb = row[q - d];
        float bar = (sa < sb ? sa : sb) - row[q];
        int keep = OK[q] & (bar > r[q]);
        r[q] = keep ? bar : r[q];
        nx[q] = keep ? VX[q] : nx[q];
        ny[q] = keep ? VY[q] : ny[q];
        s[q] = keep ? sigma : s[q];
    }
}

static PyObject *
valley_scale(PyObject *self, PyObject *args)
{
    PyObject *og, *oresp, *onx, *ony, *oscale;
    float sigma, side;
    if (!PyArg_ParseTuple(args, "OffOOOO:valley_scale", &og, &sigma, &side, &oresp, &onx, &ony, &oscale))
        return NULL;
    static const char *const names[] = {"g", "response", "nx", "ny", "scale"};
    PyObject *const objs[] = {og, oresp, onx, ony, oscale};
    float *maps[5];
    npy_intp h, w;
    if (float_maps("valley_scale", 5, names, objs, 0x1e, maps, &h, &w) < 0)
        return NULL;
    if (!(side >= 0.0f) || side > 1e6f) {
        PyErr_Format(PyExc_ValueError, "valley_scale: side must be in [0, 1e6] px, got %g", (double)side);
        return NULL;
    }
    const float *G = maps[0];
    float *R = maps[1], *NX = maps[2], *NY = maps[3], *S = maps[4];
    npy_intp m = (npy_intp)side + 2;
    if (h - 2 * m <= 0 || w - 2 * m <= 0)
        Py_RETURN_NONE;
    if ((double)m * (double)(w + 1) >= 2147483647.0) {
        /* valley_keep_row reads the sides at 32-bit offsets from the pixel. */
        PyErr_Format(PyExc_ValueError, "valley_scale: side %g px on rows %zd px long: the offsets exceed 2^31",
                     (double)side, (Py_ssize_t)w);
        return NULL;
    }
    /* Per row, two passes: the Hessian, its eigenvector and the side offsets for every pixel with
     * no branch (so the compiler vectorises it), then the side reads and the maximum where the
     * Hessian is a valley's. Each pixel's arithmetic is the one-pixel-at-a-time loop's, operation
     * for operation, so the maps are the same bits (tests/test_native_kernels.py). */
    npy_intp n = w - 2 * m;
    float *fbuf = (float *)malloc((size_t)n * 3 * sizeof(float));
    int32_t *ibuf = (int32_t *)malloc((size_t)n * 3 * sizeof(int32_t));
    if (!fbuf || !ibuf) {
        free(fbuf);
        free(ibuf);
        return PyErr_NoMemory();
    }
    float *mixed = fbuf, *VX = fbuf + n, *VY = fbuf + 2 * n;
    int32_t *OX = ibuf, *OY = ibuf + n, *OK = ibuf + 2 * n;
    const double side_d = (double)side;
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = m; i < h - m; i++) {
        const float *row = G + i * w + m, *up = row - w, *down = row + w;
        valley_row(row, up, down, n, side_d, mixed, VX, VY, OX, OY, OK);
        /* Every pixel reads its sides (not a valley's: offsets 0, its own value twice), so that the
         * loop has no branch to mispredict; only a valley's deeper bar is kept. */
        valley_keep_row(row, w, n, VX, VY, OX, OY, OK, sigma, R + i * w + m, NX + i * w + m, NY + i * w + m,
                        S + i * w + m);
    }
    Py_END_ALLOW_THREADS
    free(fbuf);
    free(ibuf);
    Py_RETURN_NONE;
}


/* _bilinear: x, y float64; the samples (float32) promoted to float64. Each clamp a select and the
 * indices 32-bit: one lane of thin_row's vectorised loop (the caller keeps the map under 2^31 pixels). */
static inline double
bilinear(const float *g, int32_t h, int32_t w, double x, double y)
{
    x = x < 0.0 ? 0.0 : x;
    y = y < 0.0 ? 0.0 : y;
    x = x > w - 1.0 ? w - 1.0 : x;
    y = y > h - 1.0 ? h - 1.0 : y;
    int32_t x0 = (int32_t)x, y0 = (int32_t)y;
    x0 = x0 > w - 2 ? w - 2 : x0;
    y0 = y0 > h - 2 ? h - 2 : y0;
    double fx = x - (double)x0;
    double fy = y - (double)y0;
    int32_t k = y0 * w + x0;
    double top = (double)g[k] * (1.0 - fx) + (double)g[k + 1] * fx;
    double bottom = (double)g[k + w] * (1.0 - fx) + (double)g[k + w + 1] * fx;
    return top * (1.0 - fy) + bottom * fy;
}

/* One row of thin: every pixel's two neighbours along its normal interpolated (a pixel with no
 * response too, its result not kept), so that the loop has no branch and vectorises (gathers);
 * one value per pixel as the one-pixel-at-a-time loop's. */
ROW_CLONES static void
thin_row(const float *restrict R, const float *restrict NX, const float *restrict NY, float *restrict O,
         int32_t h, int32_t w, int32_t i)
{
    const float *r_row = R + (npy_intp)i * w, *nx = NX + (npy_intp)i * w, *ny = NY + (npy_intp)i * w;
    float *o = O + (npy_intp)i * w;
    for (int32_t j = 1; j < w - 1; j++) {
        float r = r_row[j];
        /* A pixel with no response reads its own place (its normal may be anything: never an index
         * out of the map); int + float32 is float64 in numba. */
        double dx = r > 0.0f ? (double)nx[j] : 0.0, dy = r > 0.0f ? (double)ny[j] : 0.0;
        double a = bilinear(R, h, w, (double)j + dx, (double)i + dy);
        double b = bilinear(R, h, w, (double)j - dx, (double)i - dy);
        int keep = (r > 0.0f) & ((double)r >= a) & ((double)r >= b);
        o[j] = keep ? r : o[j];
    }
}

static PyObject *
thin(PyObject *self, PyObject *args)
{
    PyObject *oresp, *onx, *ony, *oout;
    if (!PyArg_ParseTuple(args, "OOOO:thin", &oresp, &onx, &ony, &oout))
        return NULL;
    static const char *const names[] = {"response", "nx", "ny", "out"};
    PyObject *const objs[] = {oresp, onx, ony, oout};
    float *maps[4];
    npy_intp h, w;
    if (float_maps("thin", 4, names, objs, 0x8, maps, &h, &w) < 0)
        return NULL;
    const float *R = maps[0], *NX = maps[1], *NY = maps[2];
    float *O = maps[3];
    if (h >= 0x7fffffff / (w > 0 ? w : 1)) {
        PyErr_SetString(PyExc_ValueError, "thin: maps of 2^31 pixels or more are not supported");
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 1; i < h - 1; i++)
        thin_row(R, NX, NY, O, (int32_t)h, (int32_t)w, (int32_t)i);
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ gap_edges.py */

/* _peak: the parabola's sub-sample shift at the middle of three values. */
static inline double
peak3(const double *v)
{
    double a = v[0], b = v[1], c = v[2];
    double den = (a - 2.0 * b) + c;
    if (den == 0.0)
        return 0.0;
    double shift = 0.5 * (a - c) / den;
    /* Python's max(shift, -0.5) / min(.., 0.5): the first argument unless the second is larger/smaller. */
    if (-0.5 > shift) shift = -0.5;
    if (0.5 < shift) shift = 0.5;
    return shift;
}

/* The k-th smallest of n values (k in 0..n-1), by quickselect in ``work`` (reordered); one function per
 * element type (select_kth: double, select_kth_f: float32). */
#define DEFINE_SELECT_KTH(NAME, T)                                                                        \
    static T NAME(T *work, npy_intp n, npy_intp k)                                                          \
    {                                                                                                       \
        npy_intp lo = 0, hi = n - 1;                                                                        \
        while (lo < hi) {                                                                                   \
            T pivot = work[lo + (hi - lo) / 2];                                                             \
            npy_intp i = lo, j = hi;                                                                        \
            while (i <= j) {                                                                                \
                while (work[i] < pivot) i++;                                                                \
                while (work[j] > pivot) j--;                                                                \
                if (i <= j) {                                                                               \
                    T t = work[i];                                                                          \
                    work[i] = work[j];                                                                      \
                    work[j] = t;                                                                            \
                    i++;                                                                                    \
                    j--;                                                                                    \
                }                                                                                           \
            }                                                                                               \
            if (k <= j)                                                                                     \
                hi = j;                                                                                     \
            else if (k >= i)                                                                                \
                lo = i;                                                                                     \
            else                                                                                            \
                return work[k];                                                                             \
        }                                                                                                   \
        return work[k];                                                                                     \
    }

DEFINE_SELECT_KTH(select_kth, double)
DEFINE_SELECT_KTH(select_kth_f, float)

/* np.median of n values (copied into ``work``): NaN when empty, the mean of the middle two for even n.
 * After the selection of rank n / 2 everything before it is no larger: the other middle value is their maximum. */
static double
median_of(const double *values, npy_intp n, double *work)
{
    if (n <= 0)
        return NAN;
    memcpy(work, values, (size_t)n * sizeof(double));
    double upper = select_kth(work, n, n / 2);
    if (n % 2)
        return upper;
    double lower = work[0];
    for (npy_intp k = 1; k < n / 2; k++)
        if (work[k] > lower) lower = work[k];
    return (lower + upper) / 2.0;
}

/* np.median of n float32 values without NaN, as NumPy computes it for float32: the middle value, or the
 * middle two summed in float32 and halved. */
static float
median_of_f(const float *values, npy_intp n, float *work)
{
    memcpy(work, values, (size_t)n * sizeof(float));
    float upper = select_kth_f(work, n, n / 2);
    if (n % 2)
        return upper;
    float lower = work[0];
    for (npy_intp k = 1; k < n / 2; k++)
        if (work[k] > lower) lower = work[k];
    float sum = lower + upper;
    return sum / 2.0f;
}

static PyObject *
median(PyObject *self, PyObject *args)
{
    PyObject *ov;
    if (!PyArg_ParseTuple(args, "O:median", &ov))
        return NULL;
    npy_intp any1[1] = {-1};
    if (PyArray_Check(ov) && PyArray_TYPE((PyArrayObject *)ov) == NPY_FLOAT32) {
        PyArrayObject *vf = check_array("median", "values", ov, NPY_FLOAT32, 1, any1, 0);
        if (!vf) return NULL;
        npy_intp nf = PyArray_DIM(vf, 0);
        if (nf == 0)
            return PyFloat_FromDouble(NAN);
        const float *F = DATA(vf, float);
        for (npy_intp k = 0; k < nf; k++)
            if (isnan(F[k])) return PyFloat_FromDouble(NAN);
        float *workf = (float *)malloc((size_t)nf * sizeof(float));
        if (!workf) return PyErr_NoMemory();
        float res;
        Py_BEGIN_ALLOW_THREADS
        res = median_of_f(F, nf, workf);
        Py_END_ALLOW_THREADS
        free(workf);
        return PyFloat_FromDouble((double)res);
    }
    PyArrayObject *v = check_array("median", "values", ov, NPY_FLOAT64, 1, any1, 0);
    if (!v) return NULL;
    npy_intp n = PyArray_DIM(v, 0);
    double *work = (double *)malloc((size_t)(n > 0 ? n : 1) * sizeof(double));
    if (!work) return PyErr_NoMemory();
    double result;
    Py_BEGIN_ALLOW_THREADS
    result = median_of(DATA(v, double), n, work);
    Py_END_ALLOW_THREADS
    free(work);
    return PyFloat_FromDouble(result);
}

/* ------------------------------------------------------------------ junction.py */

/* locate_steps' search along each profile (pipeline/stages/junction.py, _step_rows_numpy): the floor
 * (first minimum), the half-level crossings between neighbouring samples (offs[j] + (level - a) /
 * (b - a) * ds, where the samples fall on either side of it) of the notch's edges and of the step,
 * the steepest step crossing, whether the floor is reached in one descent, and the steepest slope:
 * the numpy expressions' values, operation for operation. out (N, 5): centre, step_centre, notch
 * (0/1), width, spread. No NaN in sub, near or far (the caller takes numpy's path then). */
static PyObject *
step_rows(PyObject *self, PyObject *args)
{
    PyObject *ooff, *osub, *onear, *ofar, *oout;
    double notch_depth;
    if (!PyArg_ParseTuple(args, "OOOOdO:step_rows", &ooff, &osub, &onear, &ofar, &notch_depth, &oout))
        return NULL;
    npy_intp any1[1] = {-1};
    PyArrayObject *off = check_array("step_rows", "offs", ooff, NPY_FLOAT64, 1, any1, 0);
    if (!off) return NULL;
    npy_intp K = PyArray_DIM(off, 0);
    if (K < 2) {
        PyErr_Format(PyExc_ValueError, "step_rows: needs at least 2 samples across, got %zd", (Py_ssize_t)K);
        return NULL;
    }
    npy_intp sshape[2] = {-1, K};
    PyArrayObject *sub = check_array("step_rows", "sub", osub, NPY_FLOAT64, 2, sshape, 0);
    if (!sub) return NULL;
    npy_intp n = PyArray_DIM(sub, 0);
    npy_intp nshape[1] = {n};
    PyArrayObject *near = check_array("step_rows", "near", onear, NPY_FLOAT64, 1, nshape, 0);
    if (!near) return NULL;
    PyArrayObject *far = check_array("step_rows", "far", ofar, NPY_FLOAT64, 1, nshape, 0);
    if (!far) return NULL;
    npy_intp oshape[2] = {n, 5};
    PyArrayObject *out = check_array("step_rows", "out", oout, NPY_FLOAT64, 2, oshape, 1);
    if (!out) return NULL;
    const double *offs = DATA(off, double), *S = DATA(sub, double);
    const double *NL = DATA(near, double), *FL = DATA(far, double);
    double *O = DATA(out, double);
    const double ds = offs[1] - offs[0];
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 0; i < n; i++) {
        const double *s = S + i * K;
        double nl = NL[i], fl = FL[i];
        npy_intp kmin = 0;
        for (npy_intp k = 1; k < K; k++)
            if (s[k] < s[kmin]) kmin = k;
        double floor_ = s[kmin], at_min = offs[kmin];
        double l_left = 0.5 * (nl + floor_), l_right = 0.5 * (fl + floor_), l_half = 0.5 * (nl + fl);
        double left = -INFINITY, right = INFINITY, step_at = NAN, best = -1.0, steepest = 0.0;
        for (npy_intp j = 0; j + 1 < K; j++) {
            double a = s[j], b = s[j + 1];
            double d = fabs(b - a);
            if (d > steepest) steepest = d;
            if ((a >= l_left) != (b >= l_left)) {
                double at = offs[j] + (l_left - a) / (b - a) * ds;
                if (offs[j] < at_min && isfinite(at) && at > left) left = at;
            }
            if ((a >= l_right) != (b >= l_right)) {
                double at = offs[j] + (l_right - a) / (b - a) * ds;
                if (offs[j] >= at_min && isfinite(at) && at < right) right = at;
            }
            if ((a >= l_half) != (b >= l_half)) {
                double at = offs[j] + (l_half - a) / (b - a) * ds;
                /* np.argmax over the steepness where the crossing is finite (-1 elsewhere): the first. */
                if (isfinite(at) && d > best) {
                    best = d;
                    step_at = at;
                }
            }
        }
        /* The floor reached in one descent from the notch's near edge: over the samples from the
         * first at or beyond it up to the floor, the most any rises above the lowest before it. */
        double rise_max = 0.0, lowest = INFINITY;
        for (npy_intp c = 0; c <= kmin; c++) {
            if (!(offs[c] >= left)) continue;
            if (s[c] < lowest) lowest = s[c];
            double rise = s[c] - lowest;
            if (rise > rise_max) rise_max = rise;
        }
        double lower = nl < fl ? nl : fl;
        int notch = (floor_ <= lower - notch_depth) && isfinite(left) && isfinite(right) && (rise_max < notch_depth);
        double *o = O + i * 5;
        o[0] = notch ? 0.5 * (left + right) : step_at;
        o[1] = step_at;
        o[2] = notch ? 1.0 : 0.0;
        o[3] = notch ? right - left : 0.0;
        o[4] = fabs(fl - nl) / (steepest / ds);
    }
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

static PyObject *
locate(PyObject *self, PyObject *args)
{
    PyObject *ooff, *oprof, *oout;
    double search_px, max_half_width_px, side_px, plateau_fraction = 0.1;
    if (!PyArg_ParseTuple(args, "OOdddO|d:locate", &ooff, &oprof, &search_px, &max_half_width_px, &side_px, &oout,
                          &plateau_fraction))
        return NULL;
    npy_intp any1[1] = {-1};
    PyArrayObject *off = check_array("locate", "offsets", ooff, NPY_FLOAT64, 1, any1, 0);
    if (!off) return NULL;
    npy_intp K = PyArray_DIM(off, 0);
    npy_intp pshape[2] = {-1, K};
    PyArrayObject *prof = check_array("locate", "profiles", oprof, NPY_FLOAT64, 2, pshape, 0);
    if (!prof) return NULL;
    npy_intp n = PyArray_DIM(prof, 0);
    npy_intp oshape[2] = {n, 7};
    PyArrayObject *out = check_array("locate", "out", oout, NPY_FLOAT64, 2, oshape, 1);
    if (!out) return NULL;
    if (K < 5) {
        PyErr_Format(PyExc_ValueError, "locate: needs at least 5 samples across, got %zd", (Py_ssize_t)K);
        return NULL;
    }
    const double *offsets = DATA(off, double);
    double o0 = offsets[0];
    double step = offsets[1] - offsets[0];
    if (!(step > 0.0)) {
        PyErr_SetString(PyExc_ValueError, "locate: offsets must be increasing");
        return NULL;
    }
    double fci = rint(-o0 / step), fsearch = search_px / step;
    double freach = ceil(max_half_width_px / step), fside = ceil(side_px / step), fclear = ceil(1.0 / step);
    if (!(fabs(fci) < 1e15 && fabs(fsearch) < 1e15 && fabs(freach) < 1e15 && fabs(fside) < 1e15 &&
          fabs(fclear) < 1e15)) {
        PyErr_SetString(PyExc_ValueError, "locate: the windows in samples must be finite");
        return NULL;
    }
    npy_intp centre_index = (npy_intp)fci;
    npy_intp search = (npy_intp)fsearch;
    npy_intp reach = (npy_intp)freach;
    if (reach < 2) reach = 2;
    npy_intp side = (npy_intp)fside;
    if (side < 2) side = 2;
    npy_intp clear = (npy_intp)fclear;
    if (clear < 1) clear = 1;
    double *work = (double *)malloc((size_t)K * sizeof(double));
    if (!work) return PyErr_NoMemory();
    const double *P = DATA(prof, double);
    double *O = DATA(out, double);
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 0; i < n; i++) {
        const double *p = P + i * K;
        npy_intp lo = centre_index - search;
        if (lo < 1) lo = 1;
        npy_intp hi = centre_index + search;
        if (hi > K - 2) hi = K - 2;
        if (lo > K - 1)
            continue; /* no sample in the search window (numba would read past the profile) */
        npy_intp k0 = lo;
        for (npy_intp k = lo; k <= hi; k++)
            if (p[k] < p[k0]) k0 = k;
        /* The plates' level: the brightest sample where an edge may lie (the search window and a
         * reach beyond it); a window inside a wide gap's floor sees only the floor's noise. */
        npy_intp tlo = lo - reach, thi = hi + reach;
        if (tlo < 1) tlo = 1;
        if (thi > K - 2) thi = K - 2;
        double top = p[tlo];
        for (npy_intp k = tlo; k <= thi; k++)
            if (p[k] > top) top = p[k]; /* max(top, p[k]) */
        /* The floor's plateau: the run about the darkest sample within plateau_fraction of the range
         * to the plates (a tenth by default: a wide gap's floor flat black; a quarter in a close-up's
         * second look, whose floor has a darker line along one wall). */
        double flat = p[k0] + plateau_fraction * (top - p[k0]);
        npy_intp ka0 = k0;
        while (ka0 > 1 && p[ka0 - 1] <= flat) ka0--;
        npy_intp kb0 = k0;
        while (kb0 < K - 2 && p[kb0 + 1] <= flat) kb0++;
        npy_intp kl0 = ka0 - reach;
        if (kl0 < 1) kl0 = 1;
        npy_intp kr1 = kb0 + reach;
        if (kr1 > K - 2) kr1 = K - 2;
        npy_intp kl = -1;
        double slope_l = 0.0;
        for (npy_intp k = kl0; k <= ka0; k++) {
            double d = p[k + 1] - p[k - 1];
            if (d < slope_l) {
                slope_l = d;
                kl = k;
            }
        }
        npy_intp kr = -1;
        double slope_r = 0.0;
        for (npy_intp k = kb0; k <= kr1; k++) {
            double d = p[k + 1] - p[k - 1];
            if (d > slope_r) {
                slope_r = d;
                kr = k;
            }
        }
        if (kl < 0 || kr < 0 || kr - kl < 1)
            continue;
        double deriv[3];
        for (int m = 0; m < 3; m++)
            deriv[m] = (kl + m - 2 >= 0 && kl + m < K) ? p[kl + m] - p[kl + m - 2] : 0.0;
        double left0 = (double)kl + peak3(deriv);
        for (int m = 0; m < 3; m++)
            deriv[m] = (kr + m - 2 >= 0 && kr + m < K) ? p[kr + m] - p[kr + m - 2] : 0.0;
        double right0 = (double)kr + peak3(deriv);
        npy_intp a1 = (npy_intp)floor(left0) - clear;
        npy_intp a0 = a1 - side;
        if (a0 < 0) a0 = 0;
        npy_intp b0 = (npy_intp)ceil(right0) + clear;
        npy_intp b1 = b0 + side;
        if (b1 > K - 1) b1 = K - 1;
        if (a1 - a0 < 2 || b1 - b0 < 2)
            continue;
        /* p[a0:a1 + 1] and p[b0:b1 + 1], clipped to the profile as numpy slices are. */
        npy_intp a_end = a1 + 1 < K ? a1 + 1 : K, b_end = b1 + 1 < K ? b1 + 1 : K;
        double left_level = median_of(p + a0, a_end - a0, work);
        double right_level = median_of(p + b0, b_end - b0, work);
        npy_intp ka = (npy_intp)floor(left0);
        npy_intp kb = (npy_intp)ceil(right0);
        npy_intp kf = k0;
        npy_intp f0 = ka > 0 ? ka : 0, f1 = kb < K - 1 ? kb : K - 1;
        for (npy_intp k = f0; k <= f1; k++)
            if (p[k] < p[kf]) kf = k;
        double floor_level = p[kf];
        double lower = right_level < left_level ? right_level : left_level; /* Python's min(left, right) */
        double depth = lower - floor_level;
        if (depth <= 0.0)
            continue;
        double half = 0.5 * (left_level + floor_level);
        double left = NAN;
        for (npy_intp k = kf; k > 0; k--) {
            if (p[k - 1] >= half) {
                left = (double)k - (half - p[k]) / (p[k - 1] - p[k]);
                break;
            }
        }
        half = 0.5 * (right_level + floor_level);
        double right = NAN;
        for (npy_intp k = kf; k < K - 1; k++) {
            if (p[k + 1] >= half) {
                right = (double)k + (half - p[k]) / (p[k + 1] - p[k]);
                break;
            }
        }
        if (isnan(left) || isnan(right))
            continue;
        if (fabs(left - left0) > 1.5 / step + 1 || fabs(right - right0) > 1.5 / step + 1)
            continue;
        double *o = O + i * 7;
        o[0] = o0 + left * step;
        o[1] = o0 + right * step;
        o[2] = floor_level;
        o[3] = left_level;
        o[4] = right_level;
        o[5] = (left_level - floor_level) / (-slope_l / (2.0 * step));
        o[6] = (right_level - floor_level) / (slope_r / (2.0 * step));
    }
    Py_END_ALLOW_THREADS
    free(work);
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ lines.py */

static PyObject *
vote(PyObject *self, PyObject *args)
{
    PyObject *ous, *ovs, *ow, *obins, *ocos, *osin, *oacc;
    Py_ssize_t spread, n_rho;
    double rho_min, rho_step;
    if (!PyArg_ParseTuple(args, "OOOOnOOddnO:vote", &ous, &ovs, &ow, &obins, &spread, &ocos, &osin, &rho_min,
                          &rho_step, &n_rho, &oacc))
        return NULL;
    npy_intp any1[1] = {-1};
    PyArrayObject *aus = check_array("vote", "us", ous, NPY_FLOAT64, 1, any1, 0);
    if (!aus) return NULL;
    npy_intp n = PyArray_DIM(aus, 0);
    npy_intp nshape[1] = {n};
    PyArrayObject *avs = check_array("vote", "vs", ovs, NPY_FLOAT64, 1, nshape, 0);
    if (!avs) return NULL;
    PyArrayObject *aw = check_array("vote", "weights", ow, NPY_FLOAT64, 1, nshape, 0);
    if (!aw) return NULL;
    PyArrayObject *abins = check_array("vote", "angle_bins", obins, NPY_INT64, 1, nshape, 0);
    if (!abins) return NULL;
    PyArrayObject *acos = check_array("vote", "cos_t", ocos, NPY_FLOAT64, 1, any1, 0);
    if (!acos) return NULL;
    npy_intp n_theta = PyArray_DIM(acos, 0);
    npy_intp tshape[1] = {n_theta};
    PyArrayObject *asin = check_array("vote", "sin_t", osin, NPY_FLOAT64, 1, tshape, 0);
    if (!asin) return NULL;
    npy_intp ashape[2] = {n_theta, n_rho};
    PyArrayObject *acc = check_array("vote", "acc", oacc, NPY_FLOAT64, 2, ashape, 1);
    if (!acc) return NULL;
    if (spread < 0 || spread > n_theta) {
        PyErr_Format(PyExc_ValueError, "vote: spread must be in [0, n_theta=%zd] bins, got %zd",
                     (Py_ssize_t)n_theta, spread);
        return NULL;
    }
    const int64_t *bins = DATA(abins, int64_t);
    for (npy_intp i = 0; i < n; i++) {
        if (bins[i] < 0 || bins[i] >= n_theta) {
            PyErr_Format(PyExc_ValueError, "vote: angle_bins[%zd] = %lld is outside [0, %zd)", (Py_ssize_t)i,
                         (long long)bins[i], (Py_ssize_t)n_theta);
            return NULL;
        }
    }
    const double *us = DATA(aus, double), *vs = DATA(avs, double), *weights = DATA(aw, double);
    const double *cos_t = DATA(acos, double), *sin_t = DATA(asin, double);
    double *A = DATA(acc, double);
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 0; i < n; i++) {
        for (npy_intp d = -spread; d <= spread; d++) {
            npy_intp k = bins[i] + d;
            double rho;
            if (k < 0) {
                k += n_theta;
                /* Past a half turn the normal flips, and so does rho. */
                rho = -(us[i] * cos_t[k] + vs[i] * sin_t[k]);
            } else if (k >= n_theta) {
                k -= n_theta;
                rho = -(us[i] * cos_t[k] + vs[i] * sin_t[k]);
            } else {
                rho = us[i] * cos_t[k] + vs[i] * sin_t[k];
            }
            double r = floor((rho - rho_min) / rho_step + 0.5);
            if (r >= 0.0 && r < (double)n_rho)
                A[k * n_rho + (npy_intp)r] += weights[i];
        }
    }
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ skeleton.py */

/* skeleton._diameter_path's breadth-first hops (8 neighbours) from (start_r, start_c) over ``skel``: dist and
 * pred of every pixel reached (dist < 0 marks the unvisited), the flat index of the last one reached.
 * ``queue`` holds h * w. */
static int64_t
bfs_into(const npy_bool *skel, npy_intp h, npy_intp w, npy_intp start_r, npy_intp start_c, int64_t *dist,
         int64_t *pred, int64_t *queue)
{
    int64_t last;
    npy_intp head = 0, tail = 0;
    dist[start_r * w + start_c] = 0;
    pred[start_r * w + start_c] = -1;
    queue[tail++] = start_r * w + start_c;
    last = queue[0];
    while (head < tail) {
        int64_t idx = queue[head++];
        last = idx;
        npy_intp r = idx / w, c = idx % w;
        for (int dr = -1; dr <= 1; dr++) {
            for (int dc = -1; dc <= 1; dc++) {
                npy_intp rr = r + dr, cc = c + dc;
                if ((dr != 0 || dc != 0) && rr >= 0 && rr < h && cc >= 0 && cc < w && skel[rr * w + cc] &&
                    dist[rr * w + cc] < 0) {
                    if (tail >= h * w) /* each pixel is queued once at most: never, kept as a guard */
                        continue;
                    dist[rr * w + cc] = dist[r * w + c] + 1;
                    pred[rr * w + cc] = idx;
                    queue[tail++] = rr * w + cc;
                }
            }
        }
    }
    return last;
}

static PyObject *
bfs(PyObject *self, PyObject *args)
{
    PyObject *oskel, *odist, *opred;
    Py_ssize_t start_r, start_c;
    if (!PyArg_ParseTuple(args, "OnnOO:bfs", &oskel, &start_r, &start_c, &odist, &opred))
        return NULL;
    npy_intp any2[2] = {-1, -1};
    PyArrayObject *askel = check_array("bfs", "skel", oskel, NPY_BOOL, 2, any2, 0);
    if (!askel) return NULL;
    npy_intp h = PyArray_DIM(askel, 0), w = PyArray_DIM(askel, 1);
    npy_intp shape[2] = {h, w};
    PyArrayObject *adist = check_array("bfs", "dist", odist, NPY_INT64, 2, shape, 1);
    if (!adist) return NULL;
    PyArrayObject *apred = check_array("bfs", "pred", opred, NPY_INT64, 2, shape, 1);
    if (!apred) return NULL;
    if (start_r < 0 || start_r >= h || start_c < 0 || start_c >= w) {
        PyErr_Format(PyExc_ValueError, "bfs: start (%zd, %zd) is outside the (%zd, %zd) image", start_r, start_c,
                     (Py_ssize_t)h, (Py_ssize_t)w);
        return NULL;
    }
    int64_t *queue = (int64_t *)malloc((size_t)(h * w) * sizeof(int64_t));
    if (!queue) return PyErr_NoMemory();
    const npy_bool *skel = DATA(askel, npy_bool);
    int64_t *dist = DATA(adist, int64_t), *pred = DATA(apred, int64_t);
    int64_t last;
    Py_BEGIN_ALLOW_THREADS
    last = bfs_into(skel, h, w, start_r, start_c, dist, pred, queue);
    Py_END_ALLOW_THREADS
    free(queue);
    return PyLong_FromLongLong((long long)last);
}


/* skeleton._diameter_path: the longest shortest path of a connected skeleton piece, (N, 2) int64 (row, col)
 * in order: hops from the piece's first pixel (raster order) to the last one reached, from there again,
 * and the predecessors walked back from the last one reached. */
static PyObject *
diameter_path(PyObject *self, PyObject *args)
{
    PyObject *oskel;
    if (!PyArg_ParseTuple(args, "O:diameter_path", &oskel))
        return NULL;
    npy_intp any2[2] = {-1, -1};
    PyArrayObject *askel = check_array("diameter_path", "piece", oskel, NPY_BOOL, 2, any2, 0);
    if (!askel) return NULL;
    npy_intp h = PyArray_DIM(askel, 0), w = PyArray_DIM(askel, 1), size = h * w;
    const npy_bool *skel = DATA(askel, npy_bool);
    npy_intp first = -1;
    for (npy_intp k = 0; k < size && first < 0; k++)
        if (skel[k]) first = k;
    if (first < 0) {
        PyErr_SetString(PyExc_ValueError, "diameter_path: the piece has no pixel");
        return NULL;
    }
    int64_t *mem = (int64_t *)malloc((size_t)(4 * size) * sizeof(int64_t));
    if (!mem) return PyErr_NoMemory();
    int64_t *dist = mem, *pred = mem + size, *queue = mem + 2 * size, *path = mem + 3 * size;
    npy_intp count = 0;
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp k = 0; k < size; k++) {
        dist[k] = -1;
        pred[k] = -1;
    }
    int64_t far = bfs_into(skel, h, w, first / w, first % w, dist, pred, queue);
    for (npy_intp k = 0; k < size; k++)
        dist[k] = -1;
    int64_t idx = bfs_into(skel, h, w, far / w, far % w, dist, pred, queue);
    while (idx >= 0 && count < size) {
        path[count++] = idx;
        idx = pred[idx];
    }
    Py_END_ALLOW_THREADS
    npy_intp dims[2] = {count, 2};
    PyArrayObject *out = (PyArrayObject *)PyArray_SimpleNew(2, dims, NPY_INT64);
    if (!out) {
        free(mem);
        return NULL;
    }
    int64_t *O = DATA(out, int64_t);
    for (npy_intp k = 0; k < count; k++) { /* walked back: reversed, from the first end */
        O[2 * k] = path[count - 1 - k] / w;
        O[2 * k + 1] = path[count - 1 - k] % w;
    }
    free(mem);
    return (PyObject *)out;
}

/* scikit-image's 2-D skeleton (skimage.morphology.skeletonize, Zhang and Suen 1984 as
 * scikit-image implements it, skimage/morphology/_skeletonize_various_cy.pyx, BSD-3-Clause):
 * its lookup table over the 8 neighbours (weights 1 NW, 2 N, 4 NE, 8 E, 16 SE, 32 S, 64 SW,
 * 128 W) gives 1 (removable in the first sub-iteration), 2 (in the second) or 3 (in both).
 * Each sub-iteration tests every pixel on the image as it was before it, then removes. */
static const unsigned char ZHANG_LUT[256] = {
    0, 0, 0, 1, 0, 0, 1, 3, 0, 0, 3, 1, 1, 0, 1, 3, 0, 0, 0, 0, 0, 0, 0, 0, 2, 0, 2, 0, 3, 0, 3, 3,
    0, 0, 0, 0, 0, 0, 0, 0, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0, 3, 0, 2, 2,
    0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    2, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0, 2, 0, 0, 0, 3, 0, 0, 0, 0, 0, 0, 0, 3, 0, 0, 0, 3, 0, 2, 0,
    0, 0, 3, 1, 0, 0, 1, 3, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1,
    3, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    2, 3, 1, 3, 0, 0, 1, 3, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
    2, 3, 0, 1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0, 3, 3, 0, 1, 0, 0, 0, 0, 2, 2, 0, 0, 2, 0, 0, 0,
};

static PyObject *
skeletonize(PyObject *self, PyObject *args)
{
    PyObject *oimage;
    if (!PyArg_ParseTuple(args, "O:skeletonize", &oimage))
        return NULL;
    npy_intp any2[2] = {-1, -1};
    PyArrayObject *image = check_array("skeletonize", "image", oimage, NPY_BOOL, 2, any2, 0);
    if (!image) return NULL;
    npy_intp h = PyArray_DIM(image, 0), w = PyArray_DIM(image, 1);
    npy_intp dims[2] = {h, w};
    PyArrayObject *result = (PyArrayObject *)PyArray_SimpleNew(2, dims, NPY_BOOL);
    if (!result) return NULL;
    npy_intp H = h + 2, W = w + 2;
    /* A one-pixel border of background, as scikit-image pads, and a list of the pixels a
     * sub-iteration removes (removing them after the sweep is its copy-back). */
    unsigned char *s = (unsigned char *)calloc((size_t)(H * W), 1);
    npy_intp *removed = (npy_intp *)malloc((size_t)(h * w > 0 ? h * w : 1) * sizeof(npy_intp));
    if (!s || !removed) {
        free(s);
        free(removed);
        Py_DECREF(result);
        return PyErr_NoMemory();
    }
    const npy_bool *in = DATA(image, npy_bool);
    npy_bool *out = DATA(result, npy_bool);
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 0; i < h; i++)
        for (npy_intp j = 0; j < w; j++)
            s[(i + 1) * W + j + 1] = in[i * w + j] != 0;
    int pixel_removed = 1;
    while (pixel_removed) {
        pixel_removed = 0;
        for (int pass = 0; pass < 2; pass++) {
            npy_intp count = 0;
            for (npy_intp row = 1; row < H - 1; row++) {
                const unsigned char *up = s + (row - 1) * W, *mid = s + row * W, *down = s + (row + 1) * W;
                for (npy_intp col = 1; col < W - 1; col++) {
                    if (!mid[col])
                        continue;
                    int code = up[col - 1] + 2 * up[col] + 4 * up[col + 1] + 8 * mid[col + 1] +
                               16 * down[col + 1] + 32 * down[col] + 64 * down[col - 1] + 128 * mid[col - 1];
                    int type = ZHANG_LUT[code];
                    if ((type == 1 && pass == 0) || (type == 2 && pass == 1) || type == 3)
                        removed[count++] = row * W + col;
                }
            }
            for (npy_intp k = 0; k < count; k++)
                s[removed[k]] = 0;
            if (count)
                pixel_removed = 1;
        }
    }
    for (npy_intp i = 0; i < h; i++)
        for (npy_intp j = 0; j < w; j++)
            out[i * w + j] = s[(i + 1) * W + j + 1];
    Py_END_ALLOW_THREADS
    free(s);
    free(removed);
    return (PyObject *)result;
}

/* ------------------------------------------------------------------ grey.py */

static PyObject *
grey_paper(PyObject *self, PyObject *args)
{
    PyObject *orgb;
    if (!PyArg_ParseTuple(args, "O:grey_paper", &orgb))
        return NULL;
    npy_intp shape[3] = {-1, -1, 3};
    PyArrayObject *rgb = check_array("grey_paper", "rgb", orgb, NPY_UINT8, 3, shape, 0);
    if (!rgb) return NULL;
    npy_intp h = PyArray_DIM(rgb, 0), w = PyArray_DIM(rgb, 1);
    npy_intp dims[2] = {h, w};
    PyArrayObject *result = (PyArrayObject *)PyArray_SimpleNew(2, dims, NPY_UINT8);
    if (!result) return NULL;
    const uint8_t *in = DATA(rgb, uint8_t);
    uint8_t *out = DATA(result, uint8_t);
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp k = 0; k < h * w; k++) {
        /* (3 R + 6 G + B) / 10 in integers: exact, rounded half up. */
        int32_t s = 3 * (int32_t)in[3 * k] + 6 * (int32_t)in[3 * k + 1] + (int32_t)in[3 * k + 2];
        out[k] = (uint8_t)((s + 5) / 10);
    }
    Py_END_ALLOW_THREADS
    return (PyObject *)result;
}

/* ------------------------------------------------------------------ spline kernels */

/* Checks of a B-spline design: first (N,) int64, values (N, width) float64, every row's
 * columns first[i] .. first[i] + width - 1 inside 0 .. n_coef - 1. */
static int
check_design(const char *func, PyObject *ofirst, PyObject *ovalues, Py_ssize_t n_coef, PyArrayObject **first,
             PyArrayObject **values)
{
    npy_intp any1[1] = {-1};
    *first = check_array(func, "first", ofirst, NPY_INT64, 1, any1, 0);
    if (!*first) return -1;
    npy_intp vshape[2] = {PyArray_DIM(*first, 0), -1};
    *values = check_array(func, "values", ovalues, NPY_FLOAT64, 2, vshape, 0);
    if (!*values) return -1;
    npy_intp n = PyArray_DIM(*first, 0), width = PyArray_DIM(*values, 1);
    const int64_t *f = DATA(*first, int64_t);
    for (npy_intp i = 0; i < n; i++) {
        if (f[i] < 0 || f[i] + width > n_coef) {
            PyErr_Format(PyExc_ValueError, "%s: first[%zd] = %lld puts columns outside 0..%zd", func, (Py_ssize_t)i,
                         (long long)f[i], n_coef - 1);
            return -1;
        }
    }
    return 0;
}

/* B^T W B (upper band storage, ``width`` rows of ``n_coef``) and B^T W P, added into ``B`` and ``Rh``
 * (zeroed by the caller). */
static void
assemble_into(const int64_t *f, const double *V, npy_intp n, npy_intp width, const double *weights, const double *P,
              npy_intp n_coef, double *B, double *Rh)
{
    for (npy_intp i = 0; i < n; i++) {
        double w = weights[i];
        if (w == 0.0)
            continue;
        npy_intp j0 = f[i];
        const double *v = V + i * width;
        for (npy_intp a = 0; a < width; a++) {
            double va = w * v[a];
            Rh[(j0 + a) * 2] += va * P[i * 2];
            Rh[(j0 + a) * 2 + 1] += va * P[i * 2 + 1];
            for (npy_intp c = a; c < width; c++)
                B[(width - 1 - (c - a)) * n_coef + j0 + c] += va * v[c];
        }
    }
}

/* sum_a V[i, a] * C[f[i] + a] into ``O`` (n, 2), zeroed by the caller. */
static void
evaluate_into(const int64_t *f, const double *V, npy_intp n, npy_intp width, const double *C, double *O)
{
    for (npy_intp i = 0; i < n; i++) {
        for (npy_intp a = 0; a < width; a++) {
            O[i * 2] += V[i * width + a] * C[(f[i] + a) * 2];
            O[i * 2 + 1] += V[i * width + a] * C[(f[i] + a) * 2 + 1];
        }
    }
}

static PyObject *
spline_assemble(PyObject *self, PyObject *args)
{
    PyObject *ofirst, *ovalues, *oweights, *opoints;
    Py_ssize_t n_coef;
    if (!PyArg_ParseTuple(args, "OOOOn:spline_assemble", &ofirst, &ovalues, &oweights, &opoints, &n_coef))
        return NULL;
    if (n_coef < 0) {
        PyErr_Format(PyExc_ValueError, "spline_assemble: n_coef must be >= 0, got %zd", n_coef);
        return NULL;
    }
    PyArrayObject *first, *values;
    if (check_design("spline_assemble", ofirst, ovalues, n_coef, &first, &values) < 0)
        return NULL;
    npy_intp n = PyArray_DIM(values, 0), width = PyArray_DIM(values, 1);
    npy_intp wshape[1] = {n}, pshape[2] = {n, 2};
    PyArrayObject *aw = check_array("spline_assemble", "weights", oweights, NPY_FLOAT64, 1, wshape, 0);
    if (!aw) return NULL;
    PyArrayObject *ap = check_array("spline_assemble", "points", opoints, NPY_FLOAT64, 2, pshape, 0);
    if (!ap) return NULL;
    npy_intp bdims[2] = {width, n_coef}, rdims[2] = {n_coef, 2};
    PyArrayObject *band = (PyArrayObject *)PyArray_ZEROS(2, bdims, NPY_FLOAT64, 0);
    if (!band) return NULL;
    PyArrayObject *rhs = (PyArrayObject *)PyArray_ZEROS(2, rdims, NPY_FLOAT64, 0);
    if (!rhs) {
        Py_DECREF(band);
        return NULL;
    }
    const int64_t *f = DATA(first, int64_t);
    const double *V = DATA(values, double), *weights = DATA(aw, double), *P = DATA(ap, double);
    double *B = DATA(band, double), *Rh = DATA(rhs, double);
    Py_BEGIN_ALLOW_THREADS
    assemble_into(f, V, n, width, weights, P, n_coef, B, Rh);
    Py_END_ALLOW_THREADS
    return Py_BuildValue("NN", band, rhs);
}

static PyObject *
spline_evaluate(PyObject *self, PyObject *args)
{
    PyObject *ofirst, *ovalues, *ocoef;
    if (!PyArg_ParseTuple(args, "OOO:spline_evaluate", &ofirst, &ovalues, &ocoef))
        return NULL;
    npy_intp cshape[2] = {-1, 2};
    PyArrayObject *coef = check_array("spline_evaluate", "coef", ocoef, NPY_FLOAT64, 2, cshape, 0);
    if (!coef) return NULL;
    PyArrayObject *first, *values;
    if (check_design("spline_evaluate", ofirst, ovalues, PyArray_DIM(coef, 0), &first, &values) < 0)
        return NULL;
    npy_intp n = PyArray_DIM(values, 0), width = PyArray_DIM(values, 1);
    npy_intp dims[2] = {n, 2};
    PyArrayObject *out = (PyArrayObject *)PyArray_ZEROS(2, dims, NPY_FLOAT64, 0);
    if (!out) return NULL;
    const int64_t *f = DATA(first, int64_t);
    const double *V = DATA(values, double), *C = DATA(coef, double);
    double *O = DATA(out, double);
    Py_BEGIN_ALLOW_THREADS
    evaluate_into(f, V, n, width, C, O);
    Py_END_ALLOW_THREADS
    return (PyObject *)out;
}

/* SplineCurve._at in one pass: the uniform cubic B-spline (or its derivative) with knot spacing ``spacing`` and
 * ``n_intervals`` intervals at parameters ``t``, its end intervals' cubics carried on beyond the knots (a NaN
 * parameter takes interval 0 and gives NaN). The basis as pipeline/stages/spline.py writes it, operation for
 * operation (NumPy's ``** 3`` is ``pow``, its ``** 2`` a product), then evaluate_into's sum. */
static PyObject *
spline_at(PyObject *self, PyObject *args)
{
    PyObject *ot, *ocoef;
    double spacing;
    Py_ssize_t n_intervals;
    int derivative;
    if (!PyArg_ParseTuple(args, "OdnOp:spline_at", &ot, &spacing, &n_intervals, &ocoef, &derivative))
        return NULL;
    npy_intp any1[1] = {-1}, cshape[2] = {-1, 2};
    PyArrayObject *t = check_array("spline_at", "t", ot, NPY_FLOAT64, 1, any1, 0);
    if (!t) return NULL;
    PyArrayObject *coef = check_array("spline_at", "coef", ocoef, NPY_FLOAT64, 2, cshape, 0);
    if (!coef) return NULL;
    if (n_intervals < 1 || PyArray_DIM(coef, 0) != n_intervals + 3 || !(spacing > 0.0)) {
        PyErr_Format(PyExc_ValueError, "spline_at: need n_intervals >= 1 with n_intervals + 3 coefficients and "
                     "spacing > 0, got %zd intervals, %zd coefficients, spacing %g", n_intervals,
                     (Py_ssize_t)PyArray_DIM(coef, 0), spacing);
        return NULL;
    }
    npy_intp n = PyArray_DIM(t, 0);
    npy_intp dims[2] = {n, 2};
    PyArrayObject *out = (PyArrayObject *)PyArray_ZEROS(2, dims, NPY_FLOAT64, 0);
    if (!out) return NULL;
    int64_t *first = (int64_t *)malloc((size_t)(n > 0 ? n : 1) * sizeof(int64_t));
    double *basis = (double *)malloc((size_t)(n > 0 ? n : 1) * 4 * sizeof(double));
    if (!first || !basis) {
        free(first);
        free(basis);
        Py_DECREF(out);
        return PyErr_NoMemory();
    }
    const double *T = DATA(t, double), *C = DATA(coef, double);
    double *O = DATA(out, double);
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 0; i < n; i++) {
        double u = T[i] / spacing;
        double j = floor(u);
        if (isnan(j)) j = 0.0;
        /* np.clip then astype(int64): infinities go to the end intervals. */
        if (j < 0.0) j = 0.0;
        if (j > (double)(n_intervals - 1)) j = (double)(n_intervals - 1);
        first[i] = (int64_t)j;
        double x = u - (double)first[i], x2 = x * x, *b = basis + 4 * i;
        if (derivative) {
            double w = 1 - x;
            b[0] = (-0.5 * (w * w)) / spacing;
            b[1] = (1.5 * x2 - 2 * x) / spacing;
            b[2] = (-1.5 * x2 + x + 0.5) / spacing;
            b[3] = (0.5 * x2) / spacing;
        } else {
            double x3 = x * x * x;
            b[0] = pow(1 - x, 3.0) / 6.0;
            b[1] = (3 * x3 - 6 * x2 + 4) / 6.0;
            b[2] = (-3 * x3 + 3 * x2 + 3 * x + 1) / 6.0;
            b[3] = x3 / 6.0;
        }
    }
    evaluate_into(first, basis, n, 4, C, O);
    Py_END_ALLOW_THREADS
    free(first);
    free(basis);
    return (PyObject *)out;
}

/* The banded Cholesky solve of :func:`solveh_banded_upper` (ab row-major, ``kd + 1`` rows of ``n``; b (n, nrhs)
 * row-major) into ``X``; ``u`` ((kd + 1) * n) and ``x`` (n) are scratch. Returns LAPACK's info (0: solved);
 * ``*nonfinite`` is set when ab or b holds a NaN or inf (nothing solved). */
static npy_intp
solve_banded_into(const double *AB, npy_intp kd, npy_intp n, const double *Bv, npy_intp nrhs, double *X, double *u,
                  double *x, int *nonfinite_out)
{
    npy_intp ld = kd + 1;
    npy_intp info = 0;
    int nonfinite = 0;
    for (npy_intp r = 0; r < ld; r++)
        for (npy_intp j = 0; j < n; j++) {
            u[r + j * ld] = AB[r * n + j];
            if (!isfinite(AB[r * n + j])) nonfinite = 1;
        }
    for (npy_intp k = 0; k < n * nrhs; k++)
        if (!isfinite(Bv[k])) nonfinite = 1;
#define U(r, j) u[(r) + (j) * ld]
    for (npy_intp j = 0; j < n && !nonfinite; j++) {
        double ajj = U(kd, j);
        if (!(ajj > 0.0)) {
            info = j + 1;
            break;
        }
        ajj = sqrt(ajj);
        U(kd, j) = ajj;
        npy_intp kn = kd < n - 1 - j ? kd : n - 1 - j;
        if (kn > 0) {
            /* dscal by 1 / ajj: row j of U right of the diagonal, U(kd - m, j + m), m = 1..kn. */
            double scale = 1.0 / ajj;
            for (npy_intp m = 1; m <= kn; m++)
                U(kd - m, j + m) *= scale;
            /* dsyr upper, alpha = -1, x[m] = U(kd - m, j + m): A[j + p, j + q] -= x[p] x[q], p <= q. */
            for (npy_intp q = 1; q <= kn; q++) {
                double xq = U(kd - q, j + q);
                if (xq != 0.0) {
                    double temp = -1.0 * xq;
                    for (npy_intp p = 1; p <= q; p++)
                        U(kd - (q - p), j + q) += U(kd - p, j + p) * temp;
                }
            }
        }
    }
    if (!info && !nonfinite) {
        for (npy_intp c = 0; c < nrhs; c++) {
            for (npy_intp i = 0; i < n; i++)
                x[i] = Bv[i * nrhs + c];
            /* U^T y = b (dtbsv upper, transposed), forward. */
            for (npy_intp j = 0; j < n; j++) {
                double temp = x[j];
                npy_intp i0 = j - kd > 0 ? j - kd : 0;
                for (npy_intp i = i0; i < j; i++)
                    temp -= U(kd + i - j, j) * x[i];
                x[j] = temp / U(kd, j);
            }
            /* U x = y (dtbsv upper, not transposed), backward. */
            for (npy_intp j = n - 1; j >= 0; j--) {
                if (x[j] != 0.0) {
                    x[j] = x[j] / U(kd, j);
                    double temp = x[j];
                    npy_intp i0 = j - kd > 0 ? j - kd : 0;
                    for (npy_intp i = j - 1; i >= i0; i--)
                        x[i] -= temp * U(kd + i - j, j);
                }
            }
            for (npy_intp i = 0; i < n; i++)
                X[i * nrhs + c] = x[i];
        }
    }
#undef U
    *nonfinite_out = nonfinite;
    return info;
}

/* Solve A x = b for symmetric positive definite banded A in upper band storage
 * (ab[u + i - j, j] = A[i, j], i <= j), as LAPACK's dpbsv: the banded Cholesky A = U^T U
 * column by column (dpbtf2: scale the row right of the pivot, rank-1 update of the block
 * below it), then U^T y = b and U x = y (dpbtrs, two dtbsv). */
static PyObject *
solveh_banded_upper(PyObject *self, PyObject *args)
{
    PyObject *oab, *ob;
    if (!PyArg_ParseTuple(args, "OO:solveh_banded_upper", &oab, &ob))
        return NULL;
    npy_intp any2[2] = {-1, -1};
    PyArrayObject *aab = check_array("solveh_banded_upper", "ab", oab, NPY_FLOAT64, 2, any2, 0);
    if (!aab) return NULL;
    npy_intp kd = PyArray_DIM(aab, 0) - 1, n = PyArray_DIM(aab, 1);
    if (kd < 0) {
        PyErr_SetString(PyExc_ValueError, "solveh_banded_upper: ab needs at least one row (the diagonal)");
        return NULL;
    }
    npy_intp bshape[2] = {n, -1};
    PyArrayObject *ab_ = check_array("solveh_banded_upper", "b", ob, NPY_FLOAT64, 2, bshape, 0);
    if (!ab_) return NULL;
    npy_intp nrhs = PyArray_DIM(ab_, 1);
    npy_intp ld = kd + 1;
    /* U overwrites a column-major copy of ab (LAPACK's layout: u[r + j * ld] = ab[r, j]);
     * the right-hand sides are solved in place in a copy, column by column. */
    double *u = (double *)malloc((size_t)(ld * (n > 0 ? n : 1)) * sizeof(double));
    if (!u) return PyErr_NoMemory();
    npy_intp dims[2] = {n, nrhs};
    PyArrayObject *result = (PyArrayObject *)PyArray_SimpleNew(2, dims, NPY_FLOAT64);
    double *x = (double *)malloc((size_t)(n > 0 ? n : 1) * sizeof(double));
    if (!result || !x) {
        free(u);
        free(x);
        Py_XDECREF(result);
        return result ? PyErr_NoMemory() : NULL;
    }
    const double *AB = DATA(aab, double), *Bv = DATA(ab_, double);
    double *X = DATA(result, double);
    npy_intp info = 0;
    int nonfinite = 0;
    Py_BEGIN_ALLOW_THREADS
    info = solve_banded_into(AB, kd, n, Bv, nrhs, X, u, x, &nonfinite);
    Py_END_ALLOW_THREADS
    free(u);
    free(x);
    if (nonfinite) {
        Py_DECREF(result);
        PyErr_SetString(PyExc_ValueError, "solveh_banded_upper: ab and b must be finite (no NaN or inf)");
        return NULL;
    }
    if (info) {
        Py_DECREF(result);
        PyErr_Format(PyExc_ValueError,
                     "solveh_banded_upper: the matrix is not positive definite (leading minor %zd)",
                     (Py_ssize_t)info);
        return NULL;
    }
    return (PyObject *)result;
}


/* spline.fit_spline_curve's reweighting loop: ``iterations + 1`` weighted penalised fits, each followed
 * by the residuals across the fitted curve and (but the last) Tukey's biweight on them, the same
 * operations in the same order as the NumPy loop it replaces (tests/test_native_kernels.py):
 *   w = prior * robust (prior + 1e-12 if all zero); coef = solve(B^T W B + penalty, B^T W P);
 *   fitted = B coef; tangent = np.gradient(fitted, axis=0) / its norm (at least 1e-12);
 *   residual = (P - fitted) . (-t_v, t_u); scale = max(1.4826 median |residual| over prior > 0, min_scale);
 *   u = residual / (tukey_c scale); robust = (1 - u^2)^2 where |u| < 1, else 0.
 * Returns (coef (n_coef, 2), residuals (n,), robust (n,)). */
static PyObject *
spline_irls(PyObject *self, PyObject *args)
{
    PyObject *ofirst, *ovalues, *oprior, *opoints, *openalty;
    Py_ssize_t iterations;
    double tukey_c, min_scale;
    if (!PyArg_ParseTuple(args, "OOOOOndd:spline_irls", &ofirst, &ovalues, &oprior, &opoints, &openalty, &iterations,
                          &tukey_c, &min_scale))
        return NULL;
    npy_intp any2[2] = {-1, -1};
    PyArrayObject *apen = check_array("spline_irls", "penalty", openalty, NPY_FLOAT64, 2, any2, 0);
    if (!apen) return NULL;
    npy_intp width = PyArray_DIM(apen, 0), n_coef = PyArray_DIM(apen, 1);
    PyArrayObject *first, *values;
    if (check_design("spline_irls", ofirst, ovalues, n_coef, &first, &values) < 0)
        return NULL;
    npy_intp n = PyArray_DIM(values, 0);
    if (PyArray_DIM(values, 1) != width || width < 1) {
        PyErr_Format(PyExc_ValueError, "spline_irls: values have %zd columns, the penalty band %zd rows",
                     (Py_ssize_t)PyArray_DIM(values, 1), (Py_ssize_t)width);
        return NULL;
    }
    if (n < 2 || iterations < 0) {
        PyErr_Format(PyExc_ValueError, "spline_irls: needs at least 2 points and iterations >= 0, got %zd and %zd",
                     (Py_ssize_t)n, iterations);
        return NULL;
    }
    npy_intp wshape[1] = {n}, pshape[2] = {n, 2};
    PyArrayObject *aprior = check_array("spline_irls", "prior", oprior, NPY_FLOAT64, 1, wshape, 0);
    if (!aprior) return NULL;
    PyArrayObject *ap = check_array("spline_irls", "points", opoints, NPY_FLOAT64, 2, pshape, 0);
    if (!ap) return NULL;
    npy_intp cdims[2] = {n_coef, 2};
    PyArrayObject *coef = (PyArrayObject *)PyArray_ZEROS(2, cdims, NPY_FLOAT64, 0);
    PyArrayObject *ares = (PyArrayObject *)PyArray_ZEROS(1, wshape, NPY_FLOAT64, 0);
    PyArrayObject *arob = (PyArrayObject *)PyArray_ZEROS(1, wshape, NPY_FLOAT64, 0);
    size_t scratch = (size_t)(2 * width * n_coef + 2 * n_coef + n_coef + 5 * n) * sizeof(double);
    double *mem = (double *)malloc(scratch > 0 ? scratch : 1);
    if (!coef || !ares || !arob || !mem) {
        Py_XDECREF(coef);
        Py_XDECREF(ares);
        Py_XDECREF(arob);
        free(mem);
        return (coef && ares && arob) ? PyErr_NoMemory() : NULL;
    }
    double *band = mem, *u = band + width * n_coef, *rhs = u + width * n_coef, *x = rhs + 2 * n_coef;
    double *w = x + n_coef, *fitted = w + n, *work = fitted + 2 * n;
    const int64_t *f = DATA(first, int64_t);
    const double *V = DATA(values, double), *prior = DATA(aprior, double), *P = DATA(ap, double);
    const double *pen = DATA(apen, double);
    double *C = DATA(coef, double), *res = DATA(ares, double), *rob = DATA(arob, double);
    npy_intp info = 0;
    int nonfinite = 0;
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 0; i < n; i++)
        rob[i] = 1.0;
    for (npy_intp it = 0; it <= iterations; it++) {
        int all_zero = 1;
        for (npy_intp i = 0; i < n; i++) {
            w[i] = prior[i] * rob[i];
            /* w >= 0: its sum is <= 0 only when every term is 0 (a NaN sum is not). */
            if (!(w[i] == 0.0)) all_zero = 0;
        }
        if (all_zero)
            for (npy_intp i = 0; i < n; i++)
                w[i] = prior[i] + 1e-12;
        memset(band, 0, (size_t)(width * n_coef) * sizeof(double));
        memset(rhs, 0, (size_t)(2 * n_coef) * sizeof(double));
        assemble_into(f, V, n, width, w, P, n_coef, band, rhs);
        for (npy_intp k = 0; k < width * n_coef; k++)
            band[k] = band[k] + pen[k];
        info = solve_banded_into(band, width - 1, n_coef, rhs, 2, C, u, x, &nonfinite);
        if (info || nonfinite)
            break;
        memset(fitted, 0, (size_t)(2 * n) * sizeof(double));
        evaluate_into(f, V, n, width, C, fitted);
        for (npy_intp i = 0; i < n; i++) {
            /* np.gradient, edge_order 1: one-sided at the ends, central (over 2.0) inside. */
            double tu, tv;
            if (i == 0) {
                tu = fitted[2] - fitted[0];
                tv = fitted[3] - fitted[1];
            } else if (i == n - 1) {
                tu = fitted[2 * i] - fitted[2 * i - 2];
                tv = fitted[2 * i + 1] - fitted[2 * i - 1];
            } else {
                tu = (fitted[2 * i + 2] - fitted[2 * i - 2]) / 2.0;
                tv = (fitted[2 * i + 3] - fitted[2 * i - 1]) / 2.0;
            }
            double norm = sqrt(tu * tu + tv * tv);
            if (!isnan(norm) && !(norm >= 1e-12)) norm = 1e-12; /* np.maximum: NaN stays */
            tu = tu / norm;
            tv = tv / norm;
            res[i] = (P[2 * i] - fitted[2 * i]) * (-tv) + (P[2 * i + 1] - fitted[2 * i + 1]) * tu;
        }
        if (it == iterations)
            break;
        npy_intp m = 0;
        int nan = 0;
        for (npy_intp i = 0; i < n; i++)
            if (prior[i] > 0.0) {
                work[m] = fabs(res[i]);
                nan |= isnan(work[m]);
                m++;
            }
        double scale = 0.0;
        if (m > 0) {
            double med = nan ? NAN : median_of(work, m, work + n);
            scale = 1.4826 * med;
        }
        if (min_scale > scale) scale = min_scale; /* Python's max(scale, min_scale) */
        double denom = tukey_c * scale;
        for (npy_intp i = 0; i < n; i++) {
            double uu = res[i] / denom;
            double v = 1.0 - uu * uu;
            rob[i] = fabs(uu) < 1.0 ? v * v : 0.0;
        }
    }
    Py_END_ALLOW_THREADS
    free(mem);
    if (info || nonfinite) {
        Py_DECREF(coef);
        Py_DECREF(ares);
        Py_DECREF(arob);
        if (nonfinite)
            PyErr_SetString(PyExc_ValueError, "solveh_banded_upper: ab and b must be finite (no NaN or inf)");
        else
            PyErr_Format(PyExc_ValueError,
                         "solveh_banded_upper: the matrix is not positive definite (leading minor %zd)",
                         (Py_ssize_t)info);
        return NULL;
    }
    return Py_BuildValue("NNN", coef, ares, arob);
}


/* ------------------------------------------------------------------ profile.py, gap_edges.py */

/* profile.normal_profiles' sampling maps: map_u[i, k] = float32(u_i + offsets[k] * nu_i), map_v likewise
 * (float64 arithmetic, then the cast, as the NumPy expression). Returns (map_u, map_v) float32 (N, K). */
static PyObject *
profile_maps(PyObject *self, PyObject *args)
{
    PyObject *opoints, *onormals, *ooffsets;
    if (!PyArg_ParseTuple(args, "OOO:profile_maps", &opoints, &onormals, &ooffsets))
        return NULL;
    npy_intp pshape[2] = {-1, 2}, any1[1] = {-1};
    PyArrayObject *ap = check_array("profile_maps", "points", opoints, NPY_FLOAT64, 2, pshape, 0);
    if (!ap) return NULL;
    pshape[0] = PyArray_DIM(ap, 0);
    PyArrayObject *an = check_array("profile_maps", "normals", onormals, NPY_FLOAT64, 2, pshape, 0);
    if (!an) return NULL;
    PyArrayObject *ao = check_array("profile_maps", "offsets", ooffsets, NPY_FLOAT64, 1, any1, 0);
    if (!ao) return NULL;
    npy_intp n = PyArray_DIM(ap, 0), k = PyArray_DIM(ao, 0);
    npy_intp dims[2] = {n, k};
    PyArrayObject *mu = (PyArrayObject *)PyArray_SimpleNew(2, dims, NPY_FLOAT32);
    PyArrayObject *mv = (PyArrayObject *)PyArray_SimpleNew(2, dims, NPY_FLOAT32);
    if (!mu || !mv) {
        Py_XDECREF(mu);
        Py_XDECREF(mv);
        return NULL;
    }
    const double *P = DATA(ap, double), *N = DATA(an, double), *O = DATA(ao, double);
    float *U = DATA(mu, float), *V = DATA(mv, float);
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 0; i < n; i++) {
        double pu = P[2 * i], pv = P[2 * i + 1], nu = N[2 * i], nv = N[2 * i + 1];
        for (npy_intp q = 0; q < k; q++) {
            U[i * k + q] = (float)(pu + O[q] * nu);
            V[i * k + q] = (float)(pv + O[q] * nv);
        }
    }
    Py_END_ALLOW_THREADS
    return Py_BuildValue("NN", mu, mv);
}

/* gap_edges.smooth_along for window > 1: the running mean of ``window`` (odd) consecutive rows, the end
 * rows repeated, as NumPy computes it: the column sums accumulated row by row from 0 over the padded
 * rows, out[i] = (csum[i + window] - csum[i]) / window. float32 or float64 (N, K) in, float64 out. */
static PyObject *
smooth_rows(PyObject *self, PyObject *args)
{
    PyObject *oprof;
    Py_ssize_t window;
    if (!PyArg_ParseTuple(args, "On:smooth_rows", &oprof, &window))
        return NULL;
    if (window < 1 || window % 2 == 0) {
        PyErr_Format(PyExc_ValueError, "smooth_rows: window must be odd and >= 1, got %zd", window);
        return NULL;
    }
    npy_intp any2[2] = {-1, -1};
    int is32 = PyArray_Check(oprof) && PyArray_TYPE((PyArrayObject *)oprof) == NPY_FLOAT32;
    PyArrayObject *ap = check_array("smooth_rows", "profiles", oprof, is32 ? NPY_FLOAT32 : NPY_FLOAT64, 2, any2, 0);
    if (!ap) return NULL;
    npy_intp n = PyArray_DIM(ap, 0), k = PyArray_DIM(ap, 1), half = window / 2;
    npy_intp dims[2] = {n, k};
    PyArrayObject *out = (PyArrayObject *)PyArray_SimpleNew(2, dims, NPY_FLOAT64);
    if (!out) return NULL;
    npy_intp rows = n + 2 * half + 1;
    double *csum = (double *)malloc((size_t)(rows * k > 0 ? rows * k : 1) * sizeof(double));
    if (!csum) {
        Py_DECREF(out);
        return PyErr_NoMemory();
    }
    const float *F = is32 ? DATA(ap, float) : NULL;
    const double *D = is32 ? NULL : DATA(ap, double);
    double *O = DATA(out, double);
    const double divisor = (double)window;
    Py_BEGIN_ALLOW_THREADS
    if (n > 0) {
        for (npy_intp q = 0; q < k; q++)
            csum[q] = 0.0;
        for (npy_intp r = 0; r < n + 2 * half; r++) {
            npy_intp src = r - half < 0 ? 0 : (r - half > n - 1 ? n - 1 : r - half);
            double *c = csum + (r + 1) * k, *prev = csum + r * k;
            if (is32)
                for (npy_intp q = 0; q < k; q++) c[q] = prev[q] + (double)F[src * k + q];
            else
                for (npy_intp q = 0; q < k; q++) c[q] = prev[q] + D[src * k + q];
        }
        for (npy_intp i = 0; i < n; i++)
            for (npy_intp q = 0; q < k; q++)
                O[i * k + q] = (csum[(i + window) * k + q] - csum[i * k + q]) / divisor;
    }
    Py_END_ALLOW_THREADS
    free(csum);
    return (PyObject *)out;
}


/* ------------------------------------------------------------------ impulse.py */

/* Columns 1 .. w - 2 of one row of isolated_extremes (the neighbours' rows given, reflected at the image's
 * top and bottom): 1 where the pixel is more than s above the brightest or below the darkest of its eight
 * neighbours. In uint8 and int16, so that the loop vectorises; |s| <= 1000. */
static inline unsigned char
max_u8(unsigned char a, unsigned char b)
{
    return a > b ? a : b;
}

static inline unsigned char
min_u8(unsigned char a, unsigned char b)
{
    return a < b ? a : b;
}

static void
extremes_row(const unsigned char *restrict up, const unsigned char *restrict row, const unsigned char *restrict down,
             npy_intp w, int s, unsigned char *restrict out)
{
    for (npy_intp j = 1; j < w - 1; j++) {
        unsigned char hi = max_u8(max_u8(max_u8(up[j - 1], up[j]), max_u8(up[j + 1], row[j - 1])),
                                  max_u8(max_u8(row[j + 1], down[j - 1]), max_u8(down[j], down[j + 1])));
        unsigned char lo = min_u8(min_u8(min_u8(up[j - 1], up[j]), min_u8(up[j + 1], row[j - 1])),
                                  min_u8(min_u8(row[j + 1], down[j - 1]), min_u8(down[j], down[j + 1])));
        short g = row[j];
        out[j] = (unsigned char)((g > (short)(hi + s)) | (g < (short)(lo - s)));
    }
}

/* impulse.isolated_extremes: pixels more than ``step`` above the brightest or below the darkest of their
 * eight neighbours, the borders reflected as np.pad(mode="reflect") (index -1 is 1, index h is h - 2).
 * uint8 (H, W) with H, W >= 2 in, bool (H, W) out. */
static PyObject *
isolated_extremes(PyObject *self, PyObject *args)
{
    PyObject *og;
    long step;
    if (!PyArg_ParseTuple(args, "Ol:isolated_extremes", &og, &step))
        return NULL;
    npy_intp any2[2] = {-1, -1};
    PyArrayObject *ag = check_array("isolated_extremes", "grey", og, NPY_UINT8, 2, any2, 0);
    if (!ag) return NULL;
    npy_intp h = PyArray_DIM(ag, 0), w = PyArray_DIM(ag, 1);
    if (h < 2 || w < 2) {
        PyErr_Format(PyExc_ValueError, "isolated_extremes: the image must be at least 2 x 2, got %zd x %zd",
                     (Py_ssize_t)h, (Py_ssize_t)w);
        return NULL;
    }
    if (step < -1000 || step > 1000) step = step < 0 ? -1000 : 1000; /* beyond any uint8 difference */
    npy_intp dims[2] = {h, w};
    PyArrayObject *out = (PyArrayObject *)PyArray_SimpleNew(2, dims, NPY_BOOL);
    if (!out) return NULL;
    const unsigned char *G = DATA(ag, unsigned char);
    npy_bool *O = DATA(out, npy_bool);
    const int s = (int)step;
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 0; i < h; i++) {
        const unsigned char *up = G + (i == 0 ? 1 : i - 1) * w, *row = G + i * w,
                            *down = G + (i == h - 1 ? h - 2 : i + 1) * w;
        extremes_row(up, row, down, w, s, (unsigned char *)(O + i * w));
        /* The first and last columns, their left or right neighbours reflected. */
        for (int e = 0; e < 2; e++) {
            npy_intp j = e == 0 ? 0 : w - 1;
            npy_intp l = j == 0 ? 1 : j - 1, r = j == w - 1 ? w - 2 : j + 1;
            int v[8] = {up[l], up[j], up[r], row[l], row[r], down[l], down[j], down[r]};
            int hi = v[0], lo = v[0];
            for (int k = 1; k < 8; k++) {
                hi = v[k] > hi ? v[k] : hi;
                lo = v[k] < lo ? v[k] : lo;
            }
            int g = row[j];
            O[i * w + j] = (npy_bool)((g > hi + s) | (g < lo - s));
        }
    }
    Py_END_ALLOW_THREADS
    return (PyObject *)out;
}

/* ------------------------------------------------------------------ robust.py */

/* robust._close_runs: ``mask`` with its False runs up to ``gap`` long between True runs set, then, for grow > 0
 * (and any True), every element within ``grow`` of a True one set (np.convolve(out, ones(2 grow + 1), "same") > 0,
 * for masks at least 2 grow + 1 long). bool (N,) in and out. */
static PyObject *
close_runs(PyObject *self, PyObject *args)
{
    PyObject *om;
    Py_ssize_t gap, grow;
    if (!PyArg_ParseTuple(args, "Onn:close_runs", &om, &gap, &grow))
        return NULL;
    npy_intp any1[1] = {-1};
    PyArrayObject *am = check_array("close_runs", "mask", om, NPY_BOOL, 1, any1, 0);
    if (!am) return NULL;
    npy_intp n = PyArray_DIM(am, 0);
    if (grow < 0 || (grow > 0 && n < 2 * grow + 1)) {
        PyErr_Format(PyExc_ValueError, "close_runs: grow must be >= 0 and the mask at least 2 grow + 1 long, got "
                     "grow %zd for %zd", grow, (Py_ssize_t)n);
        return NULL;
    }
    PyArrayObject *out = (PyArrayObject *)PyArray_SimpleNew(1, &n, NPY_BOOL);
    if (!out) return NULL;
    npy_bool *tmp = (npy_bool *)malloc((size_t)(n > 0 ? n : 1));
    if (!tmp) {
        Py_DECREF(out);
        return PyErr_NoMemory();
    }
    const npy_bool *M = DATA(am, npy_bool);
    npy_bool *O = DATA(out, npy_bool);
    Py_BEGIN_ALLOW_THREADS
    int any = 0;
    for (npy_intp i = 0; i < n; i++) {
        tmp[i] = M[i] != 0;
        any |= tmp[i];
    }
    for (npy_intp a = 0; a < n;) {
        if (M[a]) {
            a++;
            continue;
        }
        npy_intp b = a;
        while (b < n && !M[b]) b++;
        if (a > 0 && b < n && b - a <= gap)
            for (npy_intp k = a; k < b; k++) tmp[k] = 1;
        a = b;
    }
    if (grow > 0 && any) {
        npy_intp last = -1 - grow; /* the latest True at or before i + grow */
        for (npy_intp i = 0; i < n + grow; i++) {
            if (i < n && tmp[i]) last = i;
            npy_intp j = i - grow;
            if (j >= 0) O[j] = (npy_bool)(last >= j - grow);
        }
    } else {
        for (npy_intp i = 0; i < n; i++) O[i] = tmp[i];
    }
    Py_END_ALLOW_THREADS
    free(tmp);
    return (PyObject *)out;
}


/* robust._running_median: the median of ``window`` (odd) neighbours, the ends repeated
 * (scipy.ndimage.median_filter with mode "nearest"); NaN where the window holds one (np.median). */
static PyObject *
running_median(PyObject *self, PyObject *args)
{
    PyObject *ov;
    Py_ssize_t window;
    if (!PyArg_ParseTuple(args, "On:running_median", &ov, &window))
        return NULL;
    if (window < 1 || window % 2 == 0) {
        PyErr_Format(PyExc_ValueError, "running_median: window must be odd and >= 1, got %zd", window);
        return NULL;
    }
    npy_intp any1[1] = {-1};
    PyArrayObject *v = check_array("running_median", "values", ov, NPY_FLOAT64, 1, any1, 0);
    if (!v) return NULL;
    npy_intp n = PyArray_DIM(v, 0), half = window / 2;
    PyArrayObject *out = (PyArrayObject *)PyArray_ZEROS(1, &n, NPY_FLOAT64, 0);
    if (!out) return NULL;
    double *work = (double *)malloc((size_t)window * sizeof(double));
    if (!work) {
        Py_DECREF(out);
        return PyErr_NoMemory();
    }
    const double *V = DATA(v, double);
    double *O = DATA(out, double);
    Py_BEGIN_ALLOW_THREADS
    /* NaN, or zeros of either sign (equal, but not the same bits): the selection, window by window. */
    int select = 0;
    for (npy_intp i = 0; i < n; i++)
        select |= isnan(V[i]) | (V[i] == 0.0);
    if (!select && n > 0) {
        /* The window kept sorted as it slides: the value leaving is found by binary search and the
         * one entering put in its place, so each step moves at most a window of doubles; the median
         * is the middle of the sorted window, the same value the selection below picks. */
        for (npy_intp k = -half; k <= half; k++)
            work[k + half] = V[k < 0 ? 0 : (k > n - 1 ? n - 1 : k)];
        for (npy_intp a = 1; a < window; a++) { /* insertion sort of the first window */
            double x = work[a];
            npy_intp b = a - 1;
            while (b >= 0 && work[b] > x) {
                work[b + 1] = work[b];
                b--;
            }
            work[b + 1] = x;
        }
        O[0] = work[half];
        for (npy_intp i = 1; i < n; i++) {
            npy_intp jo = i - 1 - half, ji = i + half;
            double gone = V[jo < 0 ? 0 : (jo > n - 1 ? n - 1 : jo)];
            double come = V[ji < 0 ? 0 : (ji > n - 1 ? n - 1 : ji)];
            if (gone != come) {
                npy_intp lo = 0, hi = window - 1; /* an index holding ``gone`` */
                while (lo < hi) {
                    npy_intp mid = lo + (hi - lo) / 2;
                    if (work[mid] < gone) lo = mid + 1;
                    else hi = mid;
                }
                npy_intp p = lo;
                if (come > gone) {
                    while (p + 1 < window && work[p + 1] < come) {
                        work[p] = work[p + 1];
                        p++;
                    }
                } else {
                    while (p > 0 && work[p - 1] > come) {
                        work[p] = work[p - 1];
                        p--;
                    }
                }
                work[p] = come;
            }
            O[i] = work[half];
        }
    } else {
        for (npy_intp i = 0; i < n; i++) {
            int nan = 0;
            for (npy_intp k = -half; k <= half; k++) {
                npy_intp j = i + k < 0 ? 0 : (i + k > n - 1 ? n - 1 : i + k);
                work[k + half] = V[j];
                nan |= isnan(V[j]);
            }
            O[i] = nan ? NAN : select_kth(work, window, half);
        }
    }
    Py_END_ALLOW_THREADS
    free(work);
    return (PyObject *)out;
}

/* robust._overlap's count: how many points of ``a`` (N, 2) lie within ``tol`` of a point of ``b``
 * (M, 2): dx * dx + dy * dy <= tol * tol, brute force (a few hundred points each). */
static PyObject *
count_within(PyObject *self, PyObject *args)
{
    PyObject *oa, *ob;
    double tol;
    if (!PyArg_ParseTuple(args, "OOd:count_within", &oa, &ob, &tol))
        return NULL;
    npy_intp shape[2] = {-1, 2};
    PyArrayObject *a = check_array("count_within", "a", oa, NPY_FLOAT64, 2, shape, 0);
    if (!a) return NULL;
    PyArrayObject *b = check_array("count_within", "b", ob, NPY_FLOAT64, 2, shape, 0);
    if (!b) return NULL;
    npy_intp n = PyArray_DIM(a, 0), m = PyArray_DIM(b, 0), count = 0;
    const double *A = DATA(a, double), *B = DATA(b, double);
    double tol2 = tol * tol;
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 0; i < n; i++) {
        double x = A[2 * i], y = A[2 * i + 1];
        for (npy_intp j = 0; j < m; j++) {
            double dx = x - B[2 * j], dy = y - B[2 * j + 1];
            if (dx * dx + dy * dy <= tol2) {
                count++;
                break;
            }
        }
    }
    Py_END_ALLOW_THREADS
    return PyLong_FromSsize_t((Py_ssize_t)count);
}

/* nearest(points, queries) -> (dist, index): each query's nearest point, brute force. The bands
 * joined hold a few hundred points: faster than building a k-d tree, and no SciPy on the default
 * path. The squared distance is dx*dx + dy*dy as cKDTree sums it; ties go to the lowest index. */
static PyObject *
nearest(PyObject *self, PyObject *args)
{
    PyObject *op, *oq;
    if (!PyArg_ParseTuple(args, "OO:nearest", &op, &oq))
        return NULL;
    npy_intp shape[2] = {-1, 2};
    PyArrayObject *p = check_array("nearest", "points", op, NPY_FLOAT64, 2, shape, 0);
    if (!p) return NULL;
    PyArrayObject *q = check_array("nearest", "queries", oq, NPY_FLOAT64, 2, shape, 0);
    if (!q) return NULL;
    npy_intp n = PyArray_DIM(p, 0), m = PyArray_DIM(q, 0);
    if (n == 0) {
        PyErr_SetString(PyExc_ValueError, "nearest: no points to be near");
        return NULL;
    }
    npy_intp dims[1] = {m};
    PyArrayObject *dist = (PyArrayObject *)PyArray_SimpleNew(1, dims, NPY_FLOAT64);
    PyArrayObject *which = (PyArrayObject *)PyArray_SimpleNew(1, dims, NPY_INTP);
    if (!dist || !which) {
        Py_XDECREF(dist);
        Py_XDECREF(which);
        return NULL;
    }
    const double *P = DATA(p, double), *Q = DATA(q, double);
    double *D = DATA(dist, double);
    npy_intp *found = DATA(which, npy_intp);
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp j = 0; j < m; j++) {
        double x = Q[2 * j], y = Q[2 * j + 1], best = INFINITY;
        npy_intp at = 0;
        for (npy_intp i = 0; i < n; i++) {
            double dx = x - P[2 * i], dy = y - P[2 * i + 1];
            double d2 = dx * dx + dy * dy;
            if (d2 < best) {
                best = d2;
                at = i;
            }
        }
        D[j] = sqrt(best);
        found[j] = at;
    }
    Py_END_ALLOW_THREADS
    return Py_BuildValue("NN", dist, which);
}

/* ------------------------------------------------------------------ module */

static PyMethodDef methods[] = {
    {"valley_scale", valley_scale, METH_VARARGS,
     "valley_scale(g, sigma, side, response, nx, ny, scale): one scale of the bar test, kept in place "
     "(pipeline.stages.valley; all float32 (H, W))."},
    {"thin", thin, METH_VARARGS,
     "thin(response, nx, ny, out): the response where it is a maximum along its normal (float32 (H, W))."},
    {"median", median, METH_VARARGS,
     "median(values): np.median of a float64 (or, without NaN, float32) 1-D array, NaN when empty."},
    {"running_median", running_median, METH_VARARGS,
     "running_median(values, window) -> (N,): median of window (odd) neighbours, ends repeated."},
    {"count_within", count_within, METH_VARARGS,
     "count_within(a, b, tol) -> int: points of a (N, 2) within tol of a point of b (M, 2)."},
    {"nearest", nearest, METH_VARARGS,
     "nearest(points, queries) -> (dist, index): each query's (M, 2) nearest of points (N, 2), ties to the lowest index."},
    {"step_rows", step_rows, METH_VARARGS,
     "step_rows(offs, sub, near, far, notch_depth, out): a step's centre, step centre, notch, width and spread "
     "per profile (pipeline.stages.junction.locate_steps; out float64 (N, 5))."},
    {"locate", locate, METH_VARARGS,
     "locate(offsets, profiles, search_px, max_half_width_px, side_px, out): gap edges per profile "
     "(pipeline.stages.gap_edges; out float64 (N, 7), rows left as they are where not found)."},
    {"vote", vote, METH_VARARGS,
     "vote(us, vs, weights, angle_bins, spread, cos_t, sin_t, rho_min, rho_step, n_rho, acc): the oriented "
     "Hough votes (pipeline.stages.lines), added into acc float64 (n_theta, n_rho)."},
    {"bfs", bfs, METH_VARARGS,
     "bfs(skel, start_r, start_c, dist, pred) -> last: 8-neighbour breadth-first hops over a bool skeleton; "
     "dist, pred int64 (H, W), unvisited dist < 0; returns the flat index of the last pixel reached."},
    {"diameter_path", diameter_path, METH_VARARGS,
     "diameter_path(piece) -> int64 (N, 2): the longest shortest path (row, col) of a connected bool skeleton "
     "piece (pipeline.stages.skeleton)."},
    {"skeletonize", skeletonize, METH_VARARGS,
     "skeletonize(image) -> bool (H, W): skimage.morphology.skeletonize of a 2-D bool image, bit for bit."},
    {"grey_paper", grey_paper, METH_VARARGS, "grey_paper(rgb) -> uint8 (H, W): (3 R + 6 G + B + 5) // 10."},
    {"spline_assemble", spline_assemble, METH_VARARGS,
     "spline_assemble(first, values, weights, points, n_coef) -> (band, rhs): upper band storage "
     "(width, n_coef) of B^T W B and B^T W P for a B-spline design."},
    {"spline_at", spline_at, METH_VARARGS,
     "spline_at(t, spacing, n_intervals, coef, derivative) -> (N, 2): the uniform cubic spline (or its "
     "derivative) at t."},
    {"spline_evaluate", spline_evaluate, METH_VARARGS,
     "spline_evaluate(first, values, coef) -> (N, 2): the design times the coefficients."},
    {"spline_irls", spline_irls, METH_VARARGS,
     "spline_irls(first, values, prior, points, penalty, iterations, tukey_c, min_scale) -> (coef, residuals, "
     "robust): pipeline.stages.spline.fit_spline_curve's reweighted penalised fits (penalty: upper band storage)."},
    {"profile_maps", profile_maps, METH_VARARGS,
     "profile_maps(points, normals, offsets) -> (map_u, map_v): float32 (N, K) sampling maps along the normals "
     "(pipeline.stages.profile.normal_profiles)."},
    {"smooth_rows", smooth_rows, METH_VARARGS,
     "smooth_rows(profiles, window) -> float64 (N, K): running mean of window (odd) rows, ends repeated "
     "(pipeline.stages.gap_edges.smooth_along)."},
    {"isolated_extremes", isolated_extremes, METH_VARARGS,
     "isolated_extremes(grey, step) -> bool (H, W): pixels more than step beyond all eight neighbours, borders "
     "reflected (pipeline.stages.impulse)."},
    {"close_runs", close_runs, METH_VARARGS,
     "close_runs(mask, gap, grow) -> bool (N,): short False runs between True runs set, then grown by grow "
     "(pipeline.methods.robust._close_runs)."},
    {"solveh_banded_upper", solveh_banded_upper, METH_VARARGS,
     "solveh_banded_upper(ab, b) -> x: solve a symmetric positive definite banded system in upper band "
     "storage (scipy.linalg.solveh_banded's default) by banded Cholesky; ValueError when not positive definite."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "pipeline._native",
    "The robust detector's kernels in C (pipeline/_native.c), each tested against the original it ports.", -1,
    methods,
};

PyMODINIT_FUNC
PyInit__native(void)
{
    import_array();
    return PyModule_Create(&module);
}
