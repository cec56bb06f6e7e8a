/*
 * bogie_sim.world._raster: the height-field marches of the deferred renderer in C.
 *
 * Ports of the numba kernels of bogie_sim/world/occlusion.py (the sky view factor's horizon
 * search) and bogie_sim/world/shading.py (a lamp's disc over the height field), with the same
 * arithmetic: float32 heights, levels and distances promoted to float64 where numba promotes
 * them, np.floor -> floor, Python int() -> a C cast, the libm functions numba calls. Built with
 * -O3 -ffp-contract=off and no fast-math, so each result is the numba kernel's to the bit;
 * tests/test_raster_kernels.py checks both against the numba originals (tests/raster_reference.py).
 *
 * Each point is independent: a call handles the rows it is given, without the GIL, so that
 * bogie_sim.world.raster can split a frame across threads (or not, in a sweep's workers).
 * The simulator's own module: it does not use pipeline._native.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <math.h>

/* ``obj`` as a C-contiguous ``ndim``-D array of ``typenum`` with ``rows`` rows (-1: any) and, for
 * 2-D, ``cols`` columns (-1: any); writable when an output. Borrowed, or NULL with an error set. */
static PyArrayObject *
array_arg(const char *func, const char *name, PyObject *obj, int typenum, int ndim, npy_intp rows,
          npy_intp cols, int output)
{
    if (!PyArray_Check(obj)) {
        PyErr_Format(PyExc_TypeError, "%s: %s must be a numpy array, got %s", func, name, Py_TYPE(obj)->tp_name);
        return NULL;
    }
    PyArrayObject *a = (PyArrayObject *)obj;
    if (PyArray_TYPE(a) != typenum || !PyArray_ISNOTSWAPPED(a) || !PyArray_IS_C_CONTIGUOUS(a)) {
        PyArray_Descr *want = PyArray_DescrFromType(typenum);
        PyErr_Format(PyExc_TypeError, "%s: %s must be a C-contiguous %S array (np.ascontiguousarray(x, %S))",
                     func, name, (PyObject *)want, (PyObject *)want);
        Py_DECREF(want);
        return NULL;
    }
    if (output && !PyArray_ISWRITEABLE(a)) {
        PyErr_Format(PyExc_ValueError, "%s: %s must be writable (it is the output)", func, name);
        return NULL;
    }
    if (PyArray_NDIM(a) != ndim || (rows >= 0 && PyArray_DIM(a, 0) != rows) ||
        (ndim >= 2 && cols >= 0 && PyArray_DIM(a, 1) != cols)) {
        PyErr_Format(PyExc_ValueError, "%s: %s must be %d-D with %zd rows%s, got %d-D of %zd rows", func, name, ndim,
                     (Py_ssize_t)rows, ndim >= 2 && cols >= 0 ? " (and the expected columns)" : "",
                     PyArray_NDIM(a), PyArray_NDIM(a) ? (Py_ssize_t)PyArray_DIM(a, 0) : (Py_ssize_t)0);
        return NULL;
    }
    return a;
}

/* ``count`` 1-D arrays of ``n`` rows each, of ``typenums[k]``; the last is the output (writable). Their data in
 * ``data``; -1 with an error set on the first that is not as expected. */
static int
vector_args(const char *func, npy_intp n, int count, const char *const *names, PyObject *const *objs,
            const int *typenums, void **data)
{
    for (int k = 0; k < count; k++) {
        PyArrayObject *a = array_arg(func, names[k], objs[k], typenums[k], 1, n, -1, k == count - 1);
        if (!a) return -1;
        data[k] = PyArray_DATA(a);
    }
    return 0;
}

/* The height field as the kernels read it: heights (rows, cols), ascending levels (L,), and per
 * level the distance to the nearest cell that high (L, rows, cols); all float32. */
typedef struct {
    const float *heights, *levels, *distances;
    npy_intp rows, cols, nlevels;
    double origin_x, origin_y, cell;
} Field;

static int
field_args(const char *func, PyObject *oheights, PyObject *olevels, PyObject *odistances, double origin_x,
           double origin_y, double cell, Field *f)
{
    PyArrayObject *heights = array_arg(func, "heights", oheights, NPY_FLOAT32, 2, -1, -1, 0);
    if (!heights) return -1;
    PyArrayObject *levels = array_arg(func, "levels", olevels, NPY_FLOAT32, 1, -1, -1, 0);
    if (!levels) return -1;
    PyArrayObject *distances = array_arg(func, "distances", odistances, NPY_FLOAT32, 3, PyArray_DIM(levels, 0),
                                         PyArray_DIM(heights, 0), 0);
    if (!distances) return -1;
    if (PyArray_DIM(distances, 2) != PyArray_DIM(heights, 1)) {
        PyErr_Format(PyExc_ValueError, "%s: distances must be (levels, rows, cols) of the heights' shape", func);
        return -1;
    }
    if (!(cell > 0.0)) {
        PyErr_Format(PyExc_ValueError, "%s: cell must be > 0 (metres), got %g", func, cell);
        return -1;
    }
    f->heights = (const float *)PyArray_DATA(heights);
    f->levels = (const float *)PyArray_DATA(levels);
    f->distances = (const float *)PyArray_DATA(distances);
    f->rows = PyArray_DIM(heights, 0);
    f->cols = PyArray_DIM(heights, 1);
    f->nlevels = PyArray_DIM(levels, 0);
    f->origin_x = origin_x;
    f->origin_y = origin_y;
    f->cell = cell;
    return 0;
}

/* occlusion.next_level: index of the lowest level above ``height``; -1 when none is. */
static inline npy_intp
next_level(const Field *f, double height)
{
    for (npy_intp k = 0; k < f->nlevels; k++)
        if ((double)f->levels[k] > height) return k;
    return -1;
}

/* The cell under world (x, y), as occlusion's int(np.floor((x - origin) / cell + 0.5)); 0 when outside. */
static inline int
cell_of(const Field *f, double x, double y, npy_intp *row, npy_intp *col)
{
    double c = floor((x - f->origin_x) / f->cell + 0.5);
    double r = floor((y - f->origin_y) / f->cell + 0.5);
    /* Far outside the grid: not representable as an index, and outside anyway. */
    if (!(c >= 0.0 && r >= 0.0 && c < (double)f->cols && r < (double)f->rows)) return 0;
    *col = (npy_intp)c;
    *row = (npy_intp)r;
    return 1;
}

/* occlusion._horizon: tangent of the horizon elevation from (px, py, pz) along (ux, uy).
 * Empty-space skipping: from a sample whose cell is at height h, no cell nearer than the distance
 * to the next level above max(h, pz) can raise the horizon, so the march jumps that far (at least
 * min_step_relative * r); once over the tallest level the horizon can only fall: it stops. */
static double
horizon(const Field *f, double px, double py, double pz, double ux, double uy, double r, double reach,
        double min_step_relative)
{
    double best = 0.0;
    const double tolerance = 1e-6;
    npy_intp row, col;
    while (r < reach) {
        if (!cell_of(f, px + r * ux, py + r * uy, &row, &col)) break;
        float height = f->heights[row * f->cols + col];
        double rise = ((double)height - pz) / r;
        if (rise > best) best = rise;
        double above = (double)height > pz ? (double)height : pz;
        npy_intp index = next_level(f, above + tolerance);
        if (index < 0) break;
        double skip = (double)f->distances[(index * f->rows + row) * f->cols + col] - 0.75 * f->cell;
        double step = skip;
        if (min_step_relative * r > step) step = min_step_relative * r;
        if (0.5 * f->cell > step) step = 0.5 * f->cell;
        r += step;
    }
    return best;
}

static PyObject *
view_factors(PyObject *self, PyObject *args)
{
    PyObject *opoints, *owall, *onormal, *obase, *ostart, *oheights, *olevels, *odistances, *oout;
    double origin_x, origin_y, cell, reach, min_step_relative;
    Py_ssize_t azimuths;
    if (!PyArg_ParseTuple(args, "OOOOOOOOdddnddO:view_factors", &opoints, &owall, &onormal, &obase, &ostart,
                          &oheights, &olevels, &odistances, &origin_x, &origin_y, &cell, &azimuths, &reach,
                          &min_step_relative, &oout))
        return NULL;
    const char *func = "view_factors";
    PyArrayObject *points = array_arg(func, "points", opoints, NPY_FLOAT64, 2, -1, 3, 0);
    if (!points) return NULL;
    npy_intp n = PyArray_DIM(points, 0);
    const char *names[] = {"wall", "normal_azimuth", "base_azimuth", "start", "out"};
    PyObject *objs[] = {owall, onormal, obase, ostart, oout};
    const int types[] = {NPY_BOOL, NPY_FLOAT64, NPY_FLOAT64, NPY_FLOAT64, NPY_FLOAT32};
    void *data[5];
    if (vector_args(func, n, 5, names, objs, types, data) < 0) return NULL;
    Field f;
    if (field_args(func, oheights, olevels, odistances, origin_x, origin_y, cell, &f) < 0) return NULL;
    if (azimuths < 1) {
        PyErr_Format(PyExc_ValueError, "%s: azimuths must be >= 1, got %zd", func, azimuths);
        return NULL;
    }
    double *tangents = PyMem_RawMalloc((size_t)azimuths * sizeof(double));
    if (!tangents) return PyErr_NoMemory();
    const double *p = (const double *)PyArray_DATA(points);
    const npy_bool *is_wall = data[0];
    const double *normal_azimuth = data[1], *base_azimuth = data[2], *start_r = data[3];
    float *o = data[4];
    const double k_to_angle = 2.0 * M_PI; /* numba folds 2.0 * np.pi first, then * k / azimuths */
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 0; i < n; i++) {
        double px = p[3 * i], py = p[3 * i + 1], pz = p[3 * i + 2];
        double r0 = !is_wall[i] ? 0.75 * cell : 1.5 * cell;
        if (start_r[i] > r0) r0 = start_r[i];
        for (Py_ssize_t k = 0; k < azimuths; k++) {
            double phi = base_azimuth[i] + k_to_angle * (double)k / (double)azimuths;
            if (is_wall[i] && cos(phi - normal_azimuth[i]) <= 0.0) {
                tangents[k] = 0.0;
                continue;
            }
            tangents[k] = horizon(&f, px, py, pz, cos(phi), sin(phi), r0, reach, min_step_relative);
        }
        double total = 0.0;
        if (is_wall[i]) {
            for (Py_ssize_t k = 0; k < azimuths; k++) {
                double facing = cos(base_azimuth[i] + k_to_angle * (double)k / (double)azimuths - normal_azimuth[i]);
                if (facing > 0.0) {
                    double e = atan(tangents[k]);
                    total += facing * (0.25 * M_PI - 0.5 * e - 0.25 * sin(2.0 * e));
                }
            }
            o[i] = (float)(2.0 * total / (double)azimuths);
        }
        else {
            /* cos^2 e over each sector, the horizon's tangent linear in azimuth (occlusion.py). */
            for (Py_ssize_t k = 0; k < azimuths; k++) {
                double t0 = tangents[k], t1 = tangents[(k + 1) % azimuths];
                if (fabs(t1 - t0) > 1e-9)
                    total += (atan(t1) - atan(t0)) / (t1 - t0);
                else
                    total += 1.0 / (1.0 + t0 * t0);
            }
            o[i] = (float)(total / (double)azimuths);
        }
    }
    Py_END_ALLOW_THREADS
    PyMem_RawFree(tangents);
    Py_RETURN_NONE;
}

/* shading._disc_above: the fraction of a lamp's disc above a straight horizon. */
static inline double
disc_above(double elevation, double horizon_angle, double radius)
{
    if (radius <= 0.0) return horizon_angle < elevation ? 1.0 : 0.0;
    double u = (elevation - horizon_angle) / radius;
    if (u >= 1.0) return 1.0;
    if (u <= -1.0) return 0.0;
    return 0.5 + (u * sqrt(1.0 - u * u) + asin(u)) / M_PI;
}

/* shading.shadow_visibility for one point ``p``: the fraction of the lamp's disc (unit direction ``l`` from the
 * point, ``lamp_distance`` metres away, ``radius`` its angular radius) that the height field leaves in view. */
static float
disc_visibility(const Field *f, const double *p, const double *l, double lamp_distance, double radius)
{
    double lx = l[0], ly = l[1], lz = l[2];
    double horizontal = sqrt(lx * lx + ly * ly);
    if (horizontal < 1e-9) return 1.0f; /* the lamp straight above: nothing overhangs */
    double ux = lx / horizontal, uy = ly / horizontal;
    double elevation = atan2(lz, horizontal);
    double low = elevation - radius;
    double lowest = tan(low > -1.5 ? low : -1.5);
    double highest = elevation + radius >= 0.5 * M_PI - 1e-9 ? INFINITY : tan(elevation + radius);
    double reach = lamp_distance * horizontal; /* no occluder beyond the lamp */
    /* Start one cell out, a little above the surface (no self-shadowing). */
    double cell = f->cell;
    double s = 1.0 * cell;
    double z0 = p[2] + 0.5 * cell;
    double best = -INFINITY;
    npy_intp row, col;
    while (s < reach) {
        if (!cell_of(f, p[0] + s * ux, p[1] + s * uy, &row, &col)) break;
        double rise = ((double)f->heights[row * f->cols + col] - z0) / s;
        if (rise > best) {
            best = rise;
            if (best >= highest) break; /* the whole disc is hidden */
        }
        npy_intp index = next_level(f, z0 + s * lowest);
        if (index < 0) break; /* above everything: nothing can rise into the disc any more */
        double skip = (double)f->distances[(index * f->rows + row) * f->cols + col] - 0.75 * cell;
        s += skip > 0.5 * cell ? skip : 0.5 * cell;
    }
    return best > lowest ? (float)disc_above(elevation, atan(best), radius) : 1.0f;
}

static PyObject *
visibility(PyObject *self, PyObject *args)
{
    PyObject *opoints, *oto_lamp, *odistance, *oangular, *oheights, *olevels, *odistances, *oout;
    double origin_x, origin_y, cell;
    if (!PyArg_ParseTuple(args, "OOOOOOOdddO:visibility", &opoints, &oto_lamp, &odistance, &oangular, &oheights,
                          &olevels, &odistances, &origin_x, &origin_y, &cell, &oout))
        return NULL;
    const char *func = "visibility";
    PyArrayObject *points = array_arg(func, "points", opoints, NPY_FLOAT64, 2, -1, 3, 0);
    if (!points) return NULL;
    npy_intp n = PyArray_DIM(points, 0);
    PyArrayObject *to_lamp = array_arg(func, "to_lamp", oto_lamp, NPY_FLOAT64, 2, n, 3, 0);
    if (!to_lamp) return NULL;
    const char *names[] = {"lamp_distance", "angular_radius", "out"};
    PyObject *objs[] = {odistance, oangular, oout};
    const int types[] = {NPY_FLOAT64, NPY_FLOAT64, NPY_FLOAT32};
    void *data[3];
    if (vector_args(func, n, 3, names, objs, types, data) < 0) return NULL;
    Field f;
    if (field_args(func, oheights, olevels, odistances, origin_x, origin_y, cell, &f) < 0) return NULL;
    const double *p = (const double *)PyArray_DATA(points);
    const double *l = (const double *)PyArray_DATA(to_lamp);
    const double *lamp_distance = data[0], *angular_radius = data[1];
    float *o = data[2];
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 0; i < n; i++)
        o[i] = disc_visibility(&f, p + 3 * i, l + 3 * i, lamp_distance[i], angular_radius[i]);
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

/* The columns of shade()'s lamp table (shading.lamp_table), one row per lamp. */
enum { L_POS = 0, L_DIR = 3, L_DIRECTIONAL = 6, L_DIFFUSE = 7, L_SPECULAR = 10, L_ATTENUATION = 13, L_COS_CUTOFF = 16,
       L_EXPONENT = 17, L_CASTSHADOW = 18, L_RADIUS = 19, L_ANY_SPECULAR = 20, L_COLUMNS = 21 };

static inline double
clip01(double x)
{
    return x < 0.0 ? 0.0 : x > 1.0 ? 1.0 : x;
}

/* One point of shading.shade: the ambient sky and every lamp (its fall-off, cone, facing, shadow over the
 * height field and Phong highlight) in float64, the colours in float32, in the NumPy version's order of
 * operations (tests/shading_reference.py). ``ai`` is its albedo; its lit colour goes to ``colour``. */
static inline void
shade_point(const float *ai, const double *pi, const double *ni, float sky, float specular, float shininess,
            const float *amb, const double *cam, const double *table, npy_intp nlamps, const Field *f, float *colour)
{
    float diffuse[3], highlight[3] = {0.0f, 0.0f, 0.0f};
    for (int c = 0; c < 3; c++) diffuse[c] = amb[c] * sky;
    double view[3] = {cam[0] - pi[0], cam[1] - pi[1], cam[2] - pi[2]};
    double length = sqrt((view[0] * view[0] + view[1] * view[1]) + view[2] * view[2]);
    if (!(length >= 1e-12)) length = 1e-12;
    for (int c = 0; c < 3; c++) view[c] /= length;
    double exponent = 128.0 * (double)shininess;
    for (npy_intp k = 0; k < nlamps; k++) {
        const double *lamp = table + k * L_COLUMNS;
        double to_lamp[3], strength, distance = INFINITY, reach;
        if (lamp[L_DIRECTIONAL] != 0.0) {
            for (int c = 0; c < 3; c++) to_lamp[c] = -lamp[L_DIR + c];
            strength = 1.0;
            double d[3] = {lamp[L_POS] - pi[0], lamp[L_POS + 1] - pi[1], lamp[L_POS + 2] - pi[2]};
            reach = sqrt((d[0] * d[0] + d[1] * d[1]) + d[2] * d[2]);
        }
        else {
            double d[3] = {lamp[L_POS] - pi[0], lamp[L_POS + 1] - pi[1], lamp[L_POS + 2] - pi[2]};
            distance = sqrt((d[0] * d[0] + d[1] * d[1]) + d[2] * d[2]);
            reach = distance;
            double safe = distance >= 1e-12 ? distance : 1e-12;
            for (int c = 0; c < 3; c++) to_lamp[c] = d[c] / safe;
            double fall = (lamp[L_ATTENUATION] + lamp[L_ATTENUATION + 1] * distance)
                          + lamp[L_ATTENUATION + 2] * (distance * distance);
            strength = 1.0 / (fall >= 1e-12 ? fall : 1e-12);
            double cos_cone = -((to_lamp[0] * lamp[L_DIR] + to_lamp[1] * lamp[L_DIR + 1])
                                + to_lamp[2] * lamp[L_DIR + 2]);
            strength *= cos_cone >= lamp[L_COS_CUTOFF] ? pow(clip01(cos_cone), lamp[L_EXPONENT]) : 0.0;
        }
        double facing = (ni[0] * to_lamp[0] + ni[2] * to_lamp[2]) + ni[1] * to_lamp[1];
        int lit = facing > 0.0 && strength > 0.0;
        if (!lit) continue; /* no light, no highlight */
        if (lamp[L_CASTSHADOW] != 0.0) {
            double radius = lamp[L_RADIUS] > 0.0 ? atan2(lamp[L_RADIUS], reach >= 1e-9 ? reach : 1e-9) : 0.0;
            strength = strength * (double)disc_visibility(f, pi, to_lamp, distance, radius);
        }
        float weight = (float)(facing * strength);
        for (int c = 0; c < 3; c++) diffuse[c] += weight * (float)lamp[L_DIFFUSE + c];
        if (lamp[L_ANY_SPECULAR] != 0.0) {
            double reflected[3];
            for (int c = 0; c < 3; c++) reflected[c] = 2.0 * facing * ni[c] - to_lamp[c];
            double cosine = clip01((reflected[0] * view[0] + reflected[2] * view[2]) + reflected[1] * view[1]);
            double spot = strength * (double)specular * pow(cosine, exponent >= 1.0 ? exponent : 1.0);
            for (int c = 0; c < 3; c++) highlight[c] += (float)spot * (float)lamp[L_SPECULAR + c];
        }
    }
    for (int c = 0; c < 3; c++) colour[c] = ai[c] * diffuse[c] + highlight[c];
}

/* shading.shade, point by point (shade_point). */
static PyObject *
shade(PyObject *self, PyObject *args)
{
    PyObject *oalbedo, *opoints, *onormals, *osky, *ospecular, *oshininess, *oambient, *ocamera, *olamps;
    PyObject *oheights, *olevels, *odistances, *oout;
    double origin_x, origin_y, cell;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOOOdddO:shade", &oalbedo, &opoints, &onormals, &osky, &ospecular,
                          &oshininess, &oambient, &ocamera, &olamps, &oheights, &olevels, &odistances, &origin_x,
                          &origin_y, &cell, &oout))
        return NULL;
    const char *func = "shade";
    PyArrayObject *albedo = array_arg(func, "albedo", oalbedo, NPY_FLOAT32, 2, -1, 3, 0);
    if (!albedo) return NULL;
    npy_intp n = PyArray_DIM(albedo, 0);
    PyArrayObject *points = array_arg(func, "points", opoints, NPY_FLOAT64, 2, n, 3, 0);
    PyArrayObject *normals = points ? array_arg(func, "normals", onormals, NPY_FLOAT64, 2, n, 3, 0) : NULL;
    PyArrayObject *ambient = normals ? array_arg(func, "ambient", oambient, NPY_FLOAT32, 1, 3, -1, 0) : NULL;
    PyArrayObject *camera = ambient ? array_arg(func, "camera_pos", ocamera, NPY_FLOAT64, 1, 3, -1, 0) : NULL;
    PyArrayObject *lamps = camera ? array_arg(func, "lamps", olamps, NPY_FLOAT64, 2, -1, L_COLUMNS, 0) : NULL;
    PyArrayObject *out = lamps ? array_arg(func, "out", oout, NPY_FLOAT32, 2, n, 3, 1) : NULL;
    if (!out) return NULL;
    const char *names[] = {"sky", "specular", "shininess"};
    PyObject *objs[] = {osky, ospecular, oshininess};
    const int types[] = {NPY_FLOAT32, NPY_FLOAT32, NPY_FLOAT32};
    void *data[3];
    for (int k = 0; k < 3; k++) {
        PyArrayObject *a = array_arg(func, names[k], objs[k], types[k], 1, n, -1, 0);
        if (!a) return NULL;
        data[k] = PyArray_DATA(a);
    }
    Field f;
    if (field_args(func, oheights, olevels, odistances, origin_x, origin_y, cell, &f) < 0) return NULL;
    const float *a = PyArray_DATA(albedo), *sky = data[0], *specular = data[1], *shininess = data[2];
    const float *amb = PyArray_DATA(ambient);
    const double *p = PyArray_DATA(points), *nrm = PyArray_DATA(normals), *cam = PyArray_DATA(camera);
    const double *table = PyArray_DATA(lamps);
    npy_intp nlamps = PyArray_DIM(lamps, 0);
    float *o = PyArray_DATA(out);
    Py_BEGIN_ALLOW_THREADS
    for (npy_intp i = 0; i < n; i++) {
        float lit[3];
        shade_point(a + 3 * i, p + 3 * i, nrm + 3 * i, sky[i], specular[i], shininess[i], amb, cam, table, nlamps,
                    &f, lit);
        for (int c = 0; c < 3; c++) o[3 * i + c] = lit[c]; /* out may be albedo: written last */
    }
    Py_END_ALLOW_THREADS
    Py_RETURN_NONE;
}

/* render._deferred's per-pixel work for the points lo..hi-1 of a frame, in one pass: each lit pixel's albedo
 * from MuJoCo's 8-bit pass as NumPy's astype(float32) / 255, its material's specular and shininess from its
 * geom, its normal (up, or its wall's), shade_point, and rint(x * 255) clipped to 8 bits into the frame. */
static PyObject *
shade_frame(PyObject *self, PyObject *args)
{
    PyObject *oalbedo, *opixels, *opoints, *owalls, *owall_normals, *osky, *ogeoms, *ogspecular, *ogshininess;
    PyObject *oambient, *ocamera, *olamps, *oheights, *olevels, *odistances, *oout;
    double origin_x, origin_y, cell;
    Py_ssize_t lo, hi;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOOOOOOdddOnn:shade_frame", &oalbedo, &opixels, &opoints, &owalls,
                          &owall_normals, &osky, &ogeoms, &ogspecular, &ogshininess, &oambient, &ocamera, &olamps,
                          &oheights, &olevels, &odistances, &origin_x, &origin_y, &cell, &oout, &lo, &hi))
        return NULL;
    const char *func = "shade_frame";
    PyArrayObject *albedo = array_arg(func, "albedo", oalbedo, NPY_UINT8, 2, -1, 3, 0);
    PyArrayObject *out = albedo ? array_arg(func, "out", oout, NPY_UINT8, 2, PyArray_DIM(albedo, 0), 3, 1) : NULL;
    PyArrayObject *pixels = out ? array_arg(func, "pixels", opixels, NPY_INT64, 1, -1, -1, 0) : NULL;
    if (!pixels) return NULL;
    npy_intp n = PyArray_DIM(pixels, 0), frame = PyArray_DIM(albedo, 0);
    PyArrayObject *points = array_arg(func, "points", opoints, NPY_FLOAT64, 2, n, 3, 0);
    PyArrayObject *walls = points ? array_arg(func, "walls", owalls, NPY_INT64, 1, -1, -1, 0) : NULL;
    PyArrayObject *wall_normals = walls ? array_arg(func, "wall_normals", owall_normals, NPY_FLOAT64, 2,
                                                    PyArray_DIM(walls, 0), 3, 0) : NULL;
    PyArrayObject *gspecular = wall_normals ? array_arg(func, "geom_specular", ogspecular, NPY_FLOAT32, 1, -1, -1, 0)
                                            : NULL;
    PyArrayObject *gshininess = gspecular ? array_arg(func, "geom_shininess", ogshininess, NPY_FLOAT32, 1,
                                                      PyArray_DIM(gspecular, 0), -1, 0) : NULL;
    PyArrayObject *ambient = gshininess ? array_arg(func, "ambient", oambient, NPY_FLOAT32, 1, 3, -1, 0) : NULL;
    PyArrayObject *camera = ambient ? array_arg(func, "camera_pos", ocamera, NPY_FLOAT64, 1, 3, -1, 0) : NULL;
    PyArrayObject *lamps = camera ? array_arg(func, "lamps", olamps, NPY_FLOAT64, 2, -1, L_COLUMNS, 0) : NULL;
    if (!lamps) return NULL;
    const char *names[] = {"sky", "geoms"};
    PyObject *objs[] = {osky, ogeoms};
    const int types[] = {NPY_FLOAT32, NPY_INT64};
    void *data[2];
    for (int k = 0; k < 2; k++) {
        PyArrayObject *v = array_arg(func, names[k], objs[k], types[k], 1, n, -1, 0);
        if (!v) return NULL;
        data[k] = PyArray_DATA(v);
    }
    if (lo < 0 || hi > n || lo > hi) {
        PyErr_Format(PyExc_ValueError, "%s: points %zd..%zd outside 0..%zd", func, lo, hi, (Py_ssize_t)n);
        return NULL;
    }
    Field f;
    if (field_args(func, oheights, olevels, odistances, origin_x, origin_y, cell, &f) < 0) return NULL;
    const npy_uint8 *a = PyArray_DATA(albedo);
    npy_uint8 *o = PyArray_DATA(out);
    const npy_int64 *pix = PyArray_DATA(pixels), *wall = PyArray_DATA(walls), *geom = data[1];
    const float *sky = data[0], *gspec = PyArray_DATA(gspecular), *gshine = PyArray_DATA(gshininess);
    const float *amb = PyArray_DATA(ambient);
    const double *p = PyArray_DATA(points), *wn = PyArray_DATA(wall_normals), *cam = PyArray_DATA(camera);
    const double *table = PyArray_DATA(lamps);
    npy_intp nlamps = PyArray_DIM(lamps, 0), nwalls = PyArray_DIM(walls, 0), ngeoms = PyArray_DIM(gspecular, 0);
    static const double up[3] = {0.0, 0.0, 1.0};
    int bad = 0;
    Py_BEGIN_ALLOW_THREADS
    /* The walls are ascending: the first at or after lo, then one step per wall met. */
    npy_intp w0 = 0, w1 = nwalls;
    while (w0 < w1) {
        npy_intp mid = w0 + (w1 - w0) / 2;
        if (wall[mid] < lo) w0 = mid + 1; else w1 = mid;
    }
    for (npy_intp i = lo; i < hi; i++) {
        npy_int64 px = pix[i], g = geom[i];
        if (px < 0 || px >= frame || g < 0 || g >= ngeoms) { bad = 1; break; }
        const double *ni = up;
        if (w0 < nwalls && wall[w0] == i) ni = wn + 3 * w0++;
        float ai[3], lit[3];
        for (int c = 0; c < 3; c++) ai[c] = (float)a[3 * px + c] / 255.0f;
        shade_point(ai, p + 3 * i, ni, sky[i], gspec[g], gshine[g], amb, cam, table, nlamps, &f, lit);
        for (int c = 0; c < 3; c++) {
            float v = rintf(lit[c] * 255.0f);
            /* np.clip(0, 255) then astype(uint8); NaN as 0, as NumPy's cast leaves it on x86. */
            o[3 * px + c] = v >= 255.0f ? 255 : v > 0.0f ? (npy_uint8)v : 0;
        }
    }
    Py_END_ALLOW_THREADS
    if (bad) {
        PyErr_Format(PyExc_ValueError, "%s: a pixel index outside the frame or a geom id outside the tables", func);
        return NULL;
    }
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"view_factors", view_factors, METH_VARARGS,
     "view_factors(points, wall, normal_azimuth, base_azimuth, start, heights, levels, distances, origin_x, "
     "origin_y, cell, azimuths, reach, min_step_relative, out): the sky view factor of each point (occlusion.sky_view_factor) "
     "into out float32 (N,)."},
    {"visibility", visibility, METH_VARARGS,
     "visibility(points, to_lamp, lamp_distance, angular_radius, heights, levels, distances, origin_x, origin_y, "
     "cell, out): the fraction of each point's lamp disc over the height field (shading.shadow_visibility) "
     "into out float32 (N,)."},
    {"shade", shade, METH_VARARGS,
     "shade(albedo, points, normals, sky, specular, shininess, ambient, camera_pos, lamps, heights, levels, "
     "distances, origin_x, origin_y, cell, out): shading.shade (the ambient sky and every lamp of the lamp table, "
     "shadows over the height field) into out float32 (N, 3), which may be albedo."},
    {"shade_frame", shade_frame, METH_VARARGS,
     "shade_frame(albedo, pixels, points, walls, wall_normals, sky, geoms, geom_specular, geom_shininess, ambient, "
     "camera_pos, lamps, heights, levels, distances, origin_x, origin_y, cell, out, lo, hi): render._deferred's "
     "lighting of the frame's points lo..hi-1: albedo (H*W, 3) uint8 in, shade, rint(x * 255) clipped into out "
     "(H*W, 3) uint8 at each point's pixel."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "bogie_sim.world._raster",
    "The deferred renderer's height-field marches in C (bogie_sim/world/_raster.c), each tested against the "
    "numba original it ports.", -1, methods,
};

PyMODINIT_FUNC
PyInit__raster(void)
{
    import_array();
    return PyModule_Create(&module);
}
