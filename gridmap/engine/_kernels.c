/* Compiled kernels of the mapping engine.
 *
 * The engine's Python side hands over plain arrays (through the buffer
 * protocol, so no numpy headers are needed to build this) and gets back cell
 * lists; the sensor models stay in Python, each in its own file.
 *
 *   cone_cells     cells of each reading's cone, split into free region and echo band
 *   ray_cells      cells each reading's axis passes through (Amanatides-Woo), and its end cell
 *   fold2          fold encoded supports into a layer in reading order: sum or minimum
 *   mark           set the observed flag of cells
 *   scan_winners   one update per cell per scan, echo band before free region
 *   edt            exact Euclidean distance transform of a mask (Felzenszwalb-Huttenlocher)
 *   label8         8-connected components of a mask
 *
 * Geometry is computed with the very expressions of the naive reference
 * (gridmap/reference.py), so both take the same cells and the same rho and
 * phi bit for bit. Build with -ffp-contract=off: a fused multiply-add would
 * change the last bit and move a cell across a region boundary.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* ---- buffers ------------------------------------------------------------------ */

typedef struct {
    Py_buffer view;
    int held;
} Buf;

static int get_buf(PyObject *obj, Buf *b, char kind, int writable, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    b->held = 0;
    if (PyObject_GetBuffer(obj, &b->view, flags) < 0) {
        PyErr_Format(PyExc_TypeError, "%s: expected a %scontiguous array", name, writable ? "writable " : "");
        return -1;
    }
    b->held = 1;
    const char *fmt = b->view.format ? b->view.format : "B";
    if (*fmt == '<' || *fmt == '=' || *fmt == '@') fmt++;
    Py_ssize_t size = b->view.itemsize;
    int ok = 0;
    switch (kind) {
    case 'd': ok = (*fmt == 'd' && size == 8); break;
    case 'i': ok = ((*fmt == 'i' || *fmt == 'l') && size == 4); break;
    case 'q': ok = ((*fmt == 'q' || *fmt == 'l') && size == 8); break;
    case 'B': ok = ((*fmt == 'B' || *fmt == '?' || *fmt == 'b') && size == 1); break;
    }
    if (!ok) {
        PyErr_Format(PyExc_TypeError, "%s: wrong element type '%s' (itemsize %zd), expected '%c'", name,
                     b->view.format ? b->view.format : "B", size, kind);
        PyBuffer_Release(&b->view);
        b->held = 0;
        return -1;
    }
    return 0;
}

static void release(Buf *bufs, int n)
{
    for (int i = 0; i < n; i++)
        if (bufs[i].held) PyBuffer_Release(&bufs[i].view);
}

#define LEN(b, T) ((int64_t)((b).view.len / (Py_ssize_t)sizeof(T)))
#define PTR(b, T) ((T *)(b).view.buf)

/* ---- grid ---------------------------------------------------------------------- */

typedef struct {
    double ox, oy, res, ax, ay;
    int aligned;
    int64_t rows, cols, row_lo, row_hi;
} Grid;

/* Cell centres as GridSpec computes them: on the resolution lattice when the
 * origin lies on it, so that two grids sharing the lattice agree to the bit. */
static inline double centre_x(const Grid *g, int64_t col)
{
    return g->aligned ? (g->ax + (double)col + 0.5) * g->res : g->ox + ((double)col + 0.5) * g->res;
}

static inline double centre_y(const Grid *g, int64_t row)
{
    return g->aligned ? (g->ay + (double)row + 0.5) * g->res : g->oy + ((double)row + 0.5) * g->res;
}

static int parse_grid(PyObject *t, Grid *g)
{
    if (!PyArg_ParseTuple(t, "dddpddLLLL", &g->ox, &g->oy, &g->res, &g->aligned, &g->ax, &g->ay, &g->rows, &g->cols,
                          &g->row_lo, &g->row_hi))
        return -1;
    if (!(g->res > 0) || g->rows <= 0 || g->cols <= 0 || g->row_lo < 0 || g->row_hi > g->rows) {
        PyErr_SetString(PyExc_ValueError, "bad grid");
        return -1;
    }
    return 0;
}

/* The grid column (axis 0) or row (axis 1) of the cell holding coordinate v. */
static inline int64_t cell_index(const Grid *g, double v, int axis)
{
    if (g->aligned) return (int64_t)floor(v / g->res) - (int64_t)(axis ? g->ay : g->ax);
    return (int64_t)floor((v - (axis ? g->oy : g->ox)) / g->res);
}

/* Python's float modulo (the sign follows the divisor), as the reference's wrap uses. */
static inline double py_mod(double vx, double wx)
{
    double mod = fmod(vx, wx);
    if (mod) {
        if ((wx < 0) != (mod < 0)) mod += wx;
    } else {
        mod = copysign(0.0, wx);
    }
    return mod;
}

static inline double abs_bearing(double dy, double dx, double theta)
{
    double a = (atan2(dy, dx) - theta) + M_PI;
    return fabs(py_mod(a, 2.0 * M_PI) - M_PI);
}

/* atan(y / x) for y >= 0, to a few ulps: a table of atan(k / 8) and a short series
 * around the nearest entry (|u| <= 1/16, so the series' 8th term is below 1e-17). */
static double atan_table[9];
static void init_atan(void)
{
    for (int k = 0; k <= 8; k++) atan_table[k] = atan(k / 8.0);
}

static inline double atan_series(double t) /* 0 <= t <= 1 */
{
    int k = (int)(t * 8.0 + 0.5);
    double c = k / 8.0;
    double u = (t - c) / (1.0 + t * c), u2 = u * u;
    double p = u * (1.0 + u2 * (-1.0 / 3 + u2 * (1.0 / 5 + u2 * (-1.0 / 7 + u2 * (1.0 / 9 + u2 * (-1.0 / 11 + u2 * (1.0 / 13)))))));
    return atan_table[k] + p;
}

static inline double fast_atan2_pos(double y, double x) /* y >= 0: the angle in [0, pi] */
{
    if (y == 0 && x >= 0) return 0.0;
    double ax = fabs(x);
    double a = y <= ax ? atan_series(y / ax) : M_PI_2 - atan_series(ax / y);
    return x < 0 ? M_PI - a : a;
}

/* ---- cone cells ---------------------------------------------------------------- */

/* A reading's cells: every cell of the grid (rows row_lo..row_hi-1) whose centre
 * is within `reach` of the sensor and within `half` of its axis; free when
 * rho < r - d, echo band when |rho - r| <= d and band_ok. Free cells fill the
 * output from the front, band cells from the back, both in reading order.
 * Stops when the output is full and says where to resume (reading, row, column). */
static PyObject *cone_cells(PyObject *self, PyObject *args)
{
    PyObject *o[13], *gridt;
    long long start, start_row, start_col;
    int want_geom;
    if (!PyArg_ParseTuple(args, "OOOOOOOOLLLOpOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6], &o[7], &start,
                          &start_row, &start_col, &gridt, &want_geom, &o[8], &o[9], &o[10], &o[11]))
        return NULL;
    Grid g;
    if (parse_grid(gridt, &g) < 0) return NULL;
    Buf b[12];
    memset(b, 0, sizeof b);
    const char kinds[12] = {'d', 'd', 'd', 'd', 'd', 'd', 'd', 'B', 'i', 'i', 'd', 'd'};
    const char *names[12] = {"x", "y", "theta", "half", "r", "d", "reach", "band_ok", "cell", "reading", "rho", "phi"};
    for (int i = 0; i < 12; i++) {
        if (get_buf(o[i], &b[i], kinds[i], i >= 8, names[i]) < 0) {
            release(b, 12);
            return NULL;
        }
    }
    int64_t n = LEN(b[0], double);
    int64_t cap = LEN(b[8], int32_t);
    for (int i = 1; i < 8; i++) {
        if (b[i].view.len / b[i].view.itemsize != n) {
            release(b, 12);
            PyErr_SetString(PyExc_ValueError, "reading columns differ in length");
            return NULL;
        }
    }
    if (LEN(b[9], int32_t) < cap || (want_geom && (LEN(b[10], double) < cap || LEN(b[11], double) < cap))) {
        release(b, 12);
        PyErr_SetString(PyExc_ValueError, "output arrays too short");
        return NULL;
    }
    const double *x = PTR(b[0], double), *y = PTR(b[1], double), *th = PTR(b[2], double);
    const double *half = PTR(b[3], double), *rr = PTR(b[4], double), *dd = PTR(b[5], double);
    const double *reach = PTR(b[6], double);
    const uint8_t *band_ok = PTR(b[7], uint8_t);
    int32_t *cell = PTR(b[8], int32_t), *which = PTR(b[9], int32_t);
    double *rho_out = PTR(b[10], double), *phi_out = PTR(b[11], double);
    int64_t nf = 0, nb = 0, i = start, resume_row = -1, resume_col = -1;
    int64_t first_row = start_row, first_col = start_col;

    Py_BEGIN_ALLOW_THREADS
    for (; i < n; i++) {
        double R = reach[i], h = half[i], sx = x[i], sy = y[i], theta = th[i], r = rr[i], d = dd[i];
        if (!(R > 0) || !(h > 0)) continue;
        double slack = 1e-7 * (1.0 + R + fabs(sx) + fabs(sy));
        int64_t r0 = (int64_t)ceil((sy - R - slack - (g.aligned ? g.ay * g.res : g.oy)) / g.res - 0.5);
        int64_t r1 = (int64_t)floor((sy + R + slack - (g.aligned ? g.ay * g.res : g.oy)) / g.res - 0.5);
        if (r0 < g.row_lo) r0 = g.row_lo;
        if (r1 > g.row_hi - 1) r1 = g.row_hi - 1;
        int64_t skip_row = -1, skip_col = -1; /* resuming inside this reading */
        if (first_row >= 0) {
            if (first_row > r0) r0 = first_row;
            skip_row = first_row;
            skip_col = first_col;
            first_row = -1;
        }
        int wedge = h < 1.5697963267948966; /* below pi/2 - 1e-3 the cone is a convex wedge */
        double u1x = cos(theta - h), u1y = sin(theta - h), u2x = cos(theta + h), u2y = sin(theta + h);
        double ct = cos(theta), st = sin(theta), tan_h = tan(h);
        double xbase = g.aligned ? g.ax * g.res : g.ox;
        for (int64_t row = r0; row <= r1; row++) {
            double cy = centre_y(&g, row);
            double dy = cy - sy;
            double d2 = R * R - dy * dy;
            if (d2 < -slack * (R + 1.0)) continue;
            double span = sqrt(d2 > 0 ? d2 : 0.0);
            double lo = -span, hi = span;
            if (wedge) {
                /* left of the right edge (u1) and right of the left edge (u2) */
                if (u1y > 1e-12) {
                    double bnd = u1x * dy / u1y;
                    if (bnd < hi) hi = bnd;
                } else if (u1y < -1e-12) {
                    double bnd = u1x * dy / u1y;
                    if (bnd > lo) lo = bnd;
                } else if (u1x * dy < -slack) {
                    continue;
                }
                if (u2y > 1e-12) {
                    double bnd = dy * u2x / u2y;
                    if (bnd > lo) lo = bnd;
                } else if (u2y < -1e-12) {
                    double bnd = dy * u2x / u2y;
                    if (bnd < hi) hi = bnd;
                } else if (dy * u2x > slack) {
                    continue;
                }
                if (lo > hi + 2 * slack) continue;
            }
            double c0f = ceil((sx + lo - slack - xbase) / g.res - 0.5);
            double c1f = floor((sx + hi + slack - xbase) / g.res - 0.5);
            if (c0f < 0) c0f = 0;
            if (c1f > (double)(g.cols - 1)) c1f = (double)(g.cols - 1);
            if (c1f < c0f) continue;
            int64_t c0 = (int64_t)c0f, c1 = (int64_t)c1f;
            if (row == skip_row && skip_col > c0) c0 = skip_col;
            for (int64_t col = c0; col <= c1; col++) {
                double cx = centre_x(&g, col);
                double dx = cx - sx;
                double phi = -1.0;
                if (wedge) {
                    /* The cone test without trigonometry, unless the cell lies within rounding of the
                     * cone's edge (or on the sensor): there the reference's own formula decides. */
                    double along = dx * ct + dy * st, across = fabs(dy * ct - dx * st);
                    double margin = across - along * tan_h, scale = 1e-9 * (fabs(along) + across + 1e-300);
                    if (along <= 0 && !(dx == 0 && dy == 0)) {
                        if (along < -scale) continue;
                        phi = abs_bearing(dy, dx, theta);
                    } else if (margin > scale) {
                        continue;
                    } else if (margin >= -scale || (dx == 0 && dy == 0)) {
                        phi = abs_bearing(dy, dx, theta);
                    }
                    if (phi > h) continue;
                } else {
                    phi = abs_bearing(dy, dx, theta);
                    if (phi > h) continue;
                }
                double rho = sqrt(dx * dx + dy * dy);
                if (rho > R) continue;
                int64_t k;
                if (nf + nb >= cap) {
                    resume_row = row;
                    resume_col = col;
                    goto done;
                }
                if (rho < r - d) {
                    k = nf++;
                } else if (band_ok[i] && fabs(rho - r) <= d) {
                    k = cap - 1 - nb++;
                } else {
                    continue;
                }
                cell[k] = (int32_t)(row * g.cols + col);
                which[k] = (int32_t)i;
                if (want_geom) {
                    rho_out[k] = rho;
                    /* Off the edge the angle itself is only needed for the supports: one atan2 of
                     * the cell's offsets along and across the axis gives it to the last bits. */
                    phi_out[k] = phi >= 0 ? phi : fast_atan2_pos(fabs(dy * ct - dx * st), dx * ct + dy * st);
                }
            }
        }
    }
done:
    Py_END_ALLOW_THREADS
    release(b, 12);
    return Py_BuildValue("LLLLL", (long long)nf, (long long)nb, (long long)i, (long long)resume_row,
                         (long long)resume_col);
}

/* ---- ray cells ----------------------------------------------------------------- */

/* Cells each reading's axis passes through from the sensor to its range, as
 * OctoMap's computeRayKeys walks them (Amanatides-Woo): the sensor's cell and
 * every cell up to, not including, the end cell are misses; the end cell is
 * the hit unless the reading is a miss (`hit` 0). Misses fill the output from
 * the front, hits from the back. */
static PyObject *ray_cells(PyObject *self, PyObject *args)
{
    PyObject *o[7], *gridt;
    long long start;
    if (!PyArg_ParseTuple(args, "OOOOOLOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &start, &gridt, &o[5], &o[6]))
        return NULL;
    Grid g;
    if (parse_grid(gridt, &g) < 0) return NULL;
    Buf b[7];
    memset(b, 0, sizeof b);
    const char kinds[7] = {'d', 'd', 'd', 'd', 'B', 'i', 'i'};
    const char *names[7] = {"x", "y", "theta", "r", "hit", "cell", "reading"};
    for (int i = 0; i < 7; i++) {
        if (get_buf(o[i], &b[i], kinds[i], i >= 5, names[i]) < 0) {
            release(b, 7);
            return NULL;
        }
    }
    int64_t n = LEN(b[0], double), cap = LEN(b[5], int32_t);
    for (int i = 1; i < 5; i++) {
        if (b[i].view.len / b[i].view.itemsize != n) {
            release(b, 7);
            PyErr_SetString(PyExc_ValueError, "reading columns differ in length");
            return NULL;
        }
    }
    if (LEN(b[6], int32_t) < cap) {
        release(b, 7);
        PyErr_SetString(PyExc_ValueError, "output arrays too short");
        return NULL;
    }
    const double *x = PTR(b[0], double), *y = PTR(b[1], double), *th = PTR(b[2], double), *rr = PTR(b[3], double);
    const uint8_t *hit = PTR(b[4], uint8_t);
    int32_t *cell = PTR(b[5], int32_t), *which = PTR(b[6], int32_t);
    int64_t nm = 0, nh = 0, i = start;

    Py_BEGIN_ALLOW_THREADS
    for (; i < n; i++) {
        double sx = x[i], sy = y[i], r = rr[i];
        double ex = sx + r * cos(th[i]), ey = sy + r * sin(th[i]);
        double bound = fabs(ex - sx) / g.res + fabs(ey - sy) / g.res + 4;
        if ((double)(nm + nh) + bound > (double)cap) break; /* the caller sizes cap for the longest ray */
        /* Cells by their index on the resolution lattice, so that grids sharing it agree to the bit. */
        int64_t kx = cell_index(&g, sx, 0), ky = cell_index(&g, sy, 1);
        int64_t ekx = cell_index(&g, ex, 0), eky = cell_index(&g, ey, 1);
        if (hit[i] && ekx >= 0 && ekx < g.cols && eky >= g.row_lo && eky < g.row_hi) {
            int64_t k = cap - 1 - nh++;
            cell[k] = (int32_t)(eky * g.cols + ekx);
            which[k] = (int32_t)i;
        }
        if (kx == ekx && ky == eky) continue;
        double dx = ex - sx, dy = ey - sy, length = sqrt(dx * dx + dy * dy);
        double ux = dx / length, uy = dy / length;
        int sxs = ux > 0 ? 1 : (ux < 0 ? -1 : 0), sys = uy > 0 ? 1 : (uy < 0 ? -1 : 0);
        double tmx = INFINITY, tmy = INFINITY, tdx = INFINITY, tdy = INFINITY;
        if (sxs) {
            double border = centre_x(&g, kx) + sxs * g.res * 0.5;
            tmx = (border - sx) / ux;
            tdx = g.res / fabs(ux);
        }
        if (sys) {
            double border = centre_y(&g, ky) + sys * g.res * 0.5;
            tmy = (border - sy) / uy;
            tdy = g.res / fabs(uy);
        }
        for (;;) {
            if (kx >= 0 && kx < g.cols && ky >= g.row_lo && ky < g.row_hi) {
                cell[nm] = (int32_t)(ky * g.cols + kx);
                which[nm] = (int32_t)i;
                nm++;
            }
            if (tmx < tmy) {
                kx += sxs;
                tmx += tdx;
            } else {
                ky += sys;
                tmy += tdy;
            }
            if (kx == ekx && ky == eky) break;
            double travelled = tmx < tmy ? tmx : tmy;
            if (travelled > length) break; /* rounding at the end cell, as OctoMap checks */
        }
    }
    Py_END_ALLOW_THREADS
    release(b, 7);
    if (i == start && start < n) { /* not even one ray fits: the caller would ask again forever */
        PyErr_SetString(PyExc_ValueError, "ray_cells: the buffer cannot hold one reading's cells");
        return NULL;
    }
    return Py_BuildValue("LLL", (long long)nm, (long long)nh, (long long)i);
}

/* ---- folds --------------------------------------------------------------------- */

/* Fold a chunk's free and band updates into one layer in reading order, so
 * that every cell sees its updates in the same order however the readings
 * were cut into chunks or the rows shared between threads (sums then round
 * the same way). The band list comes as the kernels write it, last reading
 * first. A term array of length 0 means the constant given beside it. */
static PyObject *fold2(PyObject *self, PyObject *args)
{
    PyObject *o[8];
    double fconst, bconst;
    int use_min;
    if (!PyArg_ParseTuple(args, "OOOOdOOOdpO", &o[0], &o[1], &o[2], &o[3], &fconst, &o[4], &o[5], &o[6], &bconst,
                          &use_min, &o[7]))
        return NULL;
    Buf b[8];
    memset(b, 0, sizeof b);
    const char kinds[8] = {'d', 'i', 'i', 'd', 'i', 'i', 'd', 'B'};
    const char *names[8] = {"acc", "free_cells", "free_reading", "free_terms", "band_cells", "band_reading",
                            "band_terms", "observed"};
    for (int i = 0; i < 8; i++) {
        if (get_buf(o[i], &b[i], kinds[i], i == 0 || i == 7, names[i]) < 0) {
            release(b, 8);
            return NULL;
        }
    }
    uint8_t *observed = PTR(b[7], uint8_t);
    if (b[7].view.len != LEN(b[0], double)) {
        release(b, 8);
        PyErr_SetString(PyExc_ValueError, "fold2: observed flags and layer differ in size");
        return NULL;
    }
    double *acc = PTR(b[0], double);
    int64_t size = LEN(b[0], double), nf = LEN(b[1], int32_t), nb = LEN(b[4], int32_t);
    const int32_t *fc = PTR(b[1], int32_t), *fr = PTR(b[2], int32_t), *bc = PTR(b[4], int32_t),
                  *br = PTR(b[5], int32_t);
    const double *ft = LEN(b[3], double) ? PTR(b[3], double) : NULL, *bt = LEN(b[6], double) ? PTR(b[6], double) : NULL;
    if (LEN(b[2], int32_t) != nf || LEN(b[5], int32_t) != nb || (ft && LEN(b[3], double) != nf) ||
        (bt && LEN(b[6], double) != nb)) {
        release(b, 8);
        PyErr_SetString(PyExc_ValueError, "fold2: inconsistent lengths");
        return NULL;
    }
    for (int64_t k = 0; k < nf; k++)
        if (fc[k] < 0 || fc[k] >= size) goto bad;
    for (int64_t k = 0; k < nb; k++)
        if (bc[k] < 0 || bc[k] >= size) goto bad;
    Py_BEGIN_ALLOW_THREADS
    int64_t kf = 0, kb = nb - 1;
    while (kf < nf || kb >= 0) {
        int take_free = kb < 0 || (kf < nf && fr[kf] <= br[kb]);
        int64_t c;
        double t;
        if (take_free) {
            c = fc[kf];
            t = ft ? ft[kf] : fconst;
            kf++;
        } else {
            c = bc[kb];
            t = bt ? bt[kb] : bconst;
            kb--;
        }
        if (use_min) {
            if (t < acc[c]) acc[c] = t;
        } else {
            acc[c] += t;
        }
        observed[c] = 1;
    }
    Py_END_ALLOW_THREADS
    release(b, 8);
    Py_RETURN_NONE;
bad:
    release(b, 8);
    PyErr_SetString(PyExc_IndexError, "cell index outside the layer");
    return NULL;
}

static PyObject *mark(PyObject *self, PyObject *args)
{
    PyObject *flags_o, *cells_o;
    if (!PyArg_ParseTuple(args, "OO", &flags_o, &cells_o)) return NULL;
    Buf b[2];
    memset(b, 0, sizeof b);
    if (get_buf(flags_o, &b[0], 'B', 1, "flags") < 0 || get_buf(cells_o, &b[1], 'i', 0, "cells") < 0) {
        release(b, 2);
        return NULL;
    }
    uint8_t *flags = PTR(b[0], uint8_t);
    const int32_t *cells = PTR(b[1], int32_t);
    int64_t size = b[0].view.len, n = LEN(b[1], int32_t);
    for (int64_t k = 0; k < n; k++) {
        if (cells[k] < 0 || cells[k] >= size) {
            release(b, 2);
            PyErr_SetString(PyExc_IndexError, "cell index outside the layer");
            return NULL;
        }
        flags[cells[k]] = 1;
    }
    release(b, 2);
    Py_RETURN_NONE;
}

/* ---- one update per cell per scan ------------------------------------------------ */

/* Free updates (in reading order) and band updates (last reading first, as
 * the kernels write them); readings in scan order:
 * keep, for every scan and cell, the first band update, else the first free
 * one, as Cartographer's update marker and OctoMap's occupied-over-free rule
 * do. `stamp` (one per cell, -1 at first) remembers the last scan that
 * updated each cell, across calls. */
static PyObject *scan_winners(PyObject *self, PyObject *args)
{
    PyObject *o[7];
    if (!PyArg_ParseTuple(args, "OOOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6])) return NULL;
    Buf b[9];
    memset(b, 0, sizeof b);
    const char kinds[7] = {'i', 'i', 'i', 'i', 'q', 'q', 'B'};
    const char *names[7] = {"free_cells", "free_reading", "band_cells", "band_reading", "scan", "stamp", "keep"};
    for (int i = 0; i < 7; i++) {
        if (get_buf(o[i], &b[i], kinds[i], i >= 5, names[i]) < 0) {
            release(b, 9);
            return NULL;
        }
    }
    int64_t nf = LEN(b[0], int32_t), nb = LEN(b[2], int32_t), nread = LEN(b[4], int64_t);
    int64_t size = LEN(b[5], int64_t);
    if (LEN(b[1], int32_t) != nf || LEN(b[3], int32_t) != nb || b[6].view.len < nf + nb) {
        release(b, 9);
        PyErr_SetString(PyExc_ValueError, "scan_winners: inconsistent lengths");
        return NULL;
    }
    const int32_t *fc = PTR(b[0], int32_t), *fr = PTR(b[1], int32_t), *bc = PTR(b[2], int32_t),
                  *br = PTR(b[3], int32_t);
    const int64_t *scan = PTR(b[4], int64_t);
    int64_t *stamp = PTR(b[5], int64_t);
    uint8_t *keep = PTR(b[6], uint8_t); /* band flags first, then free flags */
    for (int64_t k = 0; k < nf; k++)
        if (fr[k] < 0 || fr[k] >= nread || fc[k] < 0 || fc[k] >= size) goto bad;
    for (int64_t k = 0; k < nb; k++)
        if (br[k] < 0 || br[k] >= nread || bc[k] < 0 || bc[k] >= size) goto bad;
    int64_t kf = 0, kb = nb - 1, kept = 0;
    while (kf < nf || kb >= 0) {
        int64_t s = kb >= 0 ? scan[br[kb]] : INT64_MAX;
        int64_t sf = kf < nf ? scan[fr[kf]] : INT64_MAX;
        if (sf < s) s = sf;
        for (; kb >= 0 && scan[br[kb]] == s; kb--) {
            int64_t c = bc[kb];
            keep[kb] = stamp[c] != s;
            if (keep[kb]) {
                stamp[c] = s;
                kept++;
            }
        }
        for (; kf < nf && scan[fr[kf]] == s; kf++) {
            int64_t c = fc[kf];
            keep[nb + kf] = stamp[c] != s;
            if (keep[nb + kf]) {
                stamp[c] = s;
                kept++;
            }
        }
    }
    release(b, 9);
    return PyLong_FromLongLong((long long)kept);
bad:
    release(b, 9);
    PyErr_SetString(PyExc_IndexError, "scan_winners: index out of range");
    return NULL;
}

/* ---- distance transform and labels ------------------------------------------------ */

/* 1-D squared distance transform of f (n values) into d: the lower envelope of
 * parabolas (Felzenszwalb and Huttenlocher, "Distance transforms of sampled
 * functions", 2012). Cells far from any set cell carry FAR instead of infinity. */
#define FAR 1e18
static void dt1(const double *f, double *d, int64_t n, int64_t *v, double *z)
{
    int64_t k = 0;
    v[0] = 0;
    z[0] = -INFINITY;
    z[1] = INFINITY;
    for (int64_t q = 1; q < n; q++) {
        double s = ((f[q] + (double)q * q) - (f[v[k]] + (double)v[k] * v[k])) / (2.0 * q - 2.0 * v[k]);
        while (s <= z[k]) {
            k--;
            s = ((f[q] + (double)q * q) - (f[v[k]] + (double)v[k] * v[k])) / (2.0 * q - 2.0 * v[k]);
        }
        k++;
        v[k] = q;
        z[k] = s;
        z[k + 1] = INFINITY;
    }
    k = 0;
    for (int64_t q = 0; q < n; q++) {
        while (z[k + 1] < (double)q) k++;
        double dq = (double)q - (double)v[k];
        d[q] = dq * dq + f[v[k]];
    }
}

static PyObject *edt(PyObject *self, PyObject *args)
{
    PyObject *mask_o, *out_o;
    long long rows, cols;
    if (!PyArg_ParseTuple(args, "OLLO", &mask_o, &rows, &cols, &out_o)) return NULL;
    Buf b[2];
    memset(b, 0, sizeof b);
    if (get_buf(mask_o, &b[0], 'B', 0, "mask") < 0 || get_buf(out_o, &b[1], 'd', 1, "out") < 0) {
        release(b, 2);
        return NULL;
    }
    if (rows <= 0 || cols <= 0 || b[0].view.len != rows * cols || LEN(b[1], double) != rows * cols) {
        release(b, 2);
        PyErr_SetString(PyExc_ValueError, "edt: shape mismatch");
        return NULL;
    }
    const uint8_t *mask = PTR(b[0], uint8_t);
    double *out = PTR(b[1], double);
    int64_t n = rows > cols ? rows : cols;
    double *f = malloc(sizeof(double) * n), *d = malloc(sizeof(double) * n), *z = malloc(sizeof(double) * (n + 1));
    int64_t *v = malloc(sizeof(int64_t) * n);
    if (!f || !d || !z || !v) {
        free(f), free(d), free(z), free(v);
        release(b, 2);
        return PyErr_NoMemory();
    }
    Py_BEGIN_ALLOW_THREADS
    for (int64_t c = 0; c < cols; c++) {
        for (int64_t r = 0; r < rows; r++) f[r] = mask[r * cols + c] ? 0.0 : FAR;
        dt1(f, d, rows, v, z);
        for (int64_t r = 0; r < rows; r++) out[r * cols + c] = d[r];
    }
    for (int64_t r = 0; r < rows; r++) {
        memcpy(f, out + r * cols, sizeof(double) * cols);
        dt1(f, d, cols, v, z);
        for (int64_t c = 0; c < cols; c++) out[r * cols + c] = d[c] >= FAR / 2 ? INFINITY : sqrt(d[c]);
    }
    Py_END_ALLOW_THREADS
    free(f), free(d), free(z), free(v);
    release(b, 2);
    Py_RETURN_NONE;
}

static int64_t find_root(int64_t *parent, int64_t a)
{
    while (parent[a] != a) {
        parent[a] = parent[parent[a]];
        a = parent[a];
    }
    return a;
}

static PyObject *label8(PyObject *self, PyObject *args)
{
    PyObject *mask_o, *out_o;
    long long rows, cols;
    if (!PyArg_ParseTuple(args, "OLLO", &mask_o, &rows, &cols, &out_o)) return NULL;
    Buf b[2];
    memset(b, 0, sizeof b);
    if (get_buf(mask_o, &b[0], 'B', 0, "mask") < 0 || get_buf(out_o, &b[1], 'q', 1, "out") < 0) {
        release(b, 2);
        return NULL;
    }
    if (rows <= 0 || cols <= 0 || b[0].view.len != rows * cols || LEN(b[1], int64_t) != rows * cols) {
        release(b, 2);
        PyErr_SetString(PyExc_ValueError, "label8: shape mismatch");
        return NULL;
    }
    const uint8_t *mask = PTR(b[0], uint8_t);
    int64_t *lab = PTR(b[1], int64_t), total = rows * cols;
    int64_t *parent = malloc(sizeof(int64_t) * total);
    if (!parent) {
        release(b, 2);
        return PyErr_NoMemory();
    }
    for (int64_t k = 0; k < total; k++) {
        parent[k] = k;
        lab[k] = -1;
    }
    for (int64_t r = 0; r < rows; r++) {
        for (int64_t c = 0; c < cols; c++) {
            int64_t k = r * cols + c;
            if (!mask[k]) continue;
            const int64_t dr[4] = {0, -1, -1, -1}, dc[4] = {-1, -1, 0, 1};
            for (int j = 0; j < 4; j++) {
                int64_t rr = r + dr[j], cc = c + dc[j];
                if (rr < 0 || cc < 0 || cc >= cols) continue;
                int64_t m = rr * cols + cc;
                if (!mask[m]) continue;
                int64_t a = find_root(parent, k), bb = find_root(parent, m);
                if (a != bb) parent[a > bb ? a : bb] = a < bb ? a : bb;
            }
        }
    }
    int64_t count = 0;
    for (int64_t k = 0; k < total; k++) {
        if (!mask[k]) continue;
        int64_t root = find_root(parent, k);
        if (lab[root] < 0) lab[root] = count++;
        lab[k] = lab[root];
    }
    free(parent);
    release(b, 2);
    return PyLong_FromLongLong((long long)count);
}

/* ---- MCAP records ---------------------------------------------------------------- */

static inline uint64_t u64_le(const uint8_t *p)
{
    uint64_t v = 0;
    for (int k = 7; k >= 0; k--) v = (v << 8) | p[k];
    return v;
}

/* One record's entry in the index: opcode, body start and length; for a message, also its
 * channel id and log time. */
static inline void index_record(const uint8_t *data, int64_t pos, uint64_t len, int64_t at, uint8_t *ops,
                                int64_t *body, int64_t *length, int64_t *channel, int64_t *log_time)
{
    uint8_t op = data[pos];
    ops[at] = op;
    body[at] = pos + 9;
    length[at] = (int64_t)len;
    channel[at] = -1;
    log_time[at] = 0;
    if (op == 5 && len >= 22) {
        const uint8_t *m = data + pos + 9;
        channel[at] = (int64_t)m[0] | ((int64_t)m[1] << 8);
        log_time[at] = (int64_t)u64_le(m + 6);
    }
}

/* The records of an MCAP byte range, one after another: opcode, start of the
 * body, body length. Stops at the end of the range, at a record that would
 * run past it (status 1: cut or damaged) or at opcode 0, which no writer
 * emits (status 2: zeros or damage). Returns (count, stop position, status). */
static PyObject *record_index(PyObject *self, PyObject *args)
{
    PyObject *o[6];
    long long start, end;
    if (!PyArg_ParseTuple(args, "OLLOOOOO", &o[0], &start, &end, &o[1], &o[2], &o[3], &o[4], &o[5])) return NULL;
    Buf b[6];
    memset(b, 0, sizeof b);
    if (get_buf(o[0], &b[0], 'B', 0, "data") < 0 || get_buf(o[1], &b[1], 'B', 1, "ops") < 0 ||
        get_buf(o[2], &b[2], 'q', 1, "body") < 0 || get_buf(o[3], &b[3], 'q', 1, "length") < 0 ||
        get_buf(o[4], &b[4], 'q', 1, "channel") < 0 || get_buf(o[5], &b[5], 'q', 1, "log_time") < 0) {
        release(b, 6);
        return NULL;
    }
    const uint8_t *data = PTR(b[0], uint8_t);
    int64_t size = b[0].view.len, cap = b[1].view.len;
    if (LEN(b[2], int64_t) < cap || LEN(b[3], int64_t) < cap || LEN(b[4], int64_t) < cap ||
        LEN(b[5], int64_t) < cap || start < 0 || end > size || start > end) {
        release(b, 6);
        PyErr_SetString(PyExc_ValueError, "record_index: bad range or outputs");
        return NULL;
    }
    uint8_t *ops = PTR(b[1], uint8_t);
    int64_t *body = PTR(b[2], int64_t), *length = PTR(b[3], int64_t);
    int64_t *channel = PTR(b[4], int64_t), *log_time = PTR(b[5], int64_t);
    int64_t pos = start, count = 0;
    int status = 0;
    Py_BEGIN_ALLOW_THREADS
    while (pos < end && count < cap) {
        if (end - pos < 9) {
            status = 1;
            break;
        }
        uint64_t len = u64_le(data + pos + 1);
        if (data[pos] == 0) {
            status = 2;
            break;
        }
        if (len > (uint64_t)(end - pos - 9)) {
            status = 1;
            break;
        }
        index_record(data, pos, len, count, ops, body, length, channel, log_time);
        count++;
        pos += 9 + (int64_t)len;
    }
    Py_END_ALLOW_THREADS
    release(b, 6);
    return Py_BuildValue("LLi", (long long)count, (long long)pos, status);
}

/* The records of many decompressed chunks laid end to end (chunk k ends at ends[k]): a chunk
 * whose records do not add up to its length gets status 1 and contributes none of them.
 * Returns the number of records, or -1 when the outputs cannot hold them all. */
static PyObject *segment_index(PyObject *self, PyObject *args)
{
    PyObject *o[8];
    if (!PyArg_ParseTuple(args, "OOOOOOOO", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5], &o[6], &o[7])) return NULL;
    Buf b[8];
    memset(b, 0, sizeof b);
    if (get_buf(o[0], &b[0], 'B', 0, "data") < 0 || get_buf(o[1], &b[1], 'q', 0, "ends") < 0 ||
        get_buf(o[2], &b[2], 'B', 1, "ops") < 0 || get_buf(o[3], &b[3], 'q', 1, "body") < 0 ||
        get_buf(o[4], &b[4], 'q', 1, "length") < 0 || get_buf(o[5], &b[5], 'q', 1, "channel") < 0 ||
        get_buf(o[6], &b[6], 'q', 1, "log_time") < 0 || get_buf(o[7], &b[7], 'B', 1, "status") < 0) {
        release(b, 8);
        return NULL;
    }
    const uint8_t *data = PTR(b[0], uint8_t);
    const int64_t *ends = PTR(b[1], int64_t);
    int64_t size = b[0].view.len, segments = LEN(b[1], int64_t), cap = b[2].view.len;
    int bad = LEN(b[3], int64_t) < cap || LEN(b[4], int64_t) < cap || LEN(b[5], int64_t) < cap ||
              LEN(b[6], int64_t) < cap || b[7].view.len < segments;
    for (int64_t s = 0, prev = 0; s < segments && !bad; prev = ends[s], s++)
        bad = ends[s] < prev || ends[s] > size;
    if (bad) {
        release(b, 8);
        PyErr_SetString(PyExc_ValueError, "segment_index: bad segments or outputs");
        return NULL;
    }
    uint8_t *ops = PTR(b[2], uint8_t);
    int64_t *body = PTR(b[3], int64_t), *length = PTR(b[4], int64_t);
    int64_t *channel = PTR(b[5], int64_t), *log_time = PTR(b[6], int64_t);
    uint8_t *status = PTR(b[7], uint8_t);
    int64_t count = 0, full = 0;
    Py_BEGIN_ALLOW_THREADS
    for (int64_t s = 0, pos = 0; s < segments; s++) {
        int64_t end = ends[s], first = count;
        status[s] = 0;
        while (pos < end) {
            if (end - pos < 9 || data[pos] == 0) break;
            uint64_t len = u64_le(data + pos + 1);
            if (len > (uint64_t)(end - pos - 9)) break;
            if (count == cap) {
                full = 1;
                break;
            }
            index_record(data, pos, len, count, ops, body, length, channel, log_time);
            count++;
            pos += 9 + (int64_t)len;
        }
        if (full) break;
        if (pos != end) {
            status[s] = 1;
            count = first;
            pos = end;
        }
    }
    Py_END_ALLOW_THREADS
    release(b, 8);
    return PyLong_FromLongLong(full ? -1LL : (long long)count); /* -1: give more room */
}

/* Copies data[pos[i] : pos[i] + lengths[i]] for every i: into rows of `width` bytes, zero-padded
 * (width > 0), or packed one after another (width 0). Bytes past the end of data read as zero. */
static PyObject *gather_bytes(PyObject *self, PyObject *args)
{
    PyObject *o[4];
    long long width;
    if (!PyArg_ParseTuple(args, "OOOLO", &o[0], &o[1], &o[2], &width, &o[3])) return NULL;
    Buf b[4];
    memset(b, 0, sizeof b);
    if (get_buf(o[0], &b[0], 'B', 0, "data") < 0 || get_buf(o[1], &b[1], 'q', 0, "pos") < 0 ||
        get_buf(o[2], &b[2], 'q', 0, "lengths") < 0 || get_buf(o[3], &b[3], 'B', 1, "out") < 0) {
        release(b, 4);
        return NULL;
    }
    const uint8_t *data = PTR(b[0], uint8_t);
    const int64_t *pos = PTR(b[1], int64_t), *lengths = PTR(b[2], int64_t);
    uint8_t *out = PTR(b[3], uint8_t);
    int64_t size = b[0].view.len, n = LEN(b[1], int64_t), room = b[3].view.len, need = 0;
    int bad = LEN(b[2], int64_t) < n || width < 0;
    for (int64_t i = 0; i < n && !bad; i++) {
        bad = lengths[i] < 0 || (width > 0 && lengths[i] > width);
        need += width > 0 ? width : lengths[i];
    }
    if (bad || need > room) {
        release(b, 4);
        PyErr_SetString(PyExc_ValueError, "gather_bytes: bad lengths or output too small");
        return NULL;
    }
    Py_BEGIN_ALLOW_THREADS
    int64_t at = 0;
    for (int64_t i = 0; i < n; i++) {
        int64_t p = pos[i], len = lengths[i], have = 0;
        if (p >= 0 && p < size) have = len < size - p ? len : size - p;
        if (have > 0) memcpy(out + at, data + p, (size_t)have);
        int64_t span = width > 0 ? width : len;
        if (span > have) memset(out + at + (have > 0 ? have : 0), 0, (size_t)(span - (have > 0 ? have : 0)));
        at += span;
    }
    Py_END_ALLOW_THREADS
    release(b, 4);
    Py_RETURN_NONE;
}

/* Scan number of each echo in time order: a scan ends when one of its sensors fires again.
 * frames[i] indexes seen[], which starts at -1. */
static PyObject *scan_numbers(PyObject *self, PyObject *args)
{
    PyObject *o[3];
    if (!PyArg_ParseTuple(args, "OOO", &o[0], &o[1], &o[2])) return NULL;
    Buf b[3];
    memset(b, 0, sizeof b);
    if (get_buf(o[0], &b[0], 'q', 0, "frames") < 0 || get_buf(o[1], &b[1], 'q', 1, "seen") < 0 ||
        get_buf(o[2], &b[2], 'q', 1, "out") < 0) {
        release(b, 3);
        return NULL;
    }
    const int64_t *frames = PTR(b[0], int64_t);
    int64_t *seen = PTR(b[1], int64_t), *out = PTR(b[2], int64_t);
    int64_t n = LEN(b[0], int64_t), kinds = LEN(b[1], int64_t);
    int bad = LEN(b[2], int64_t) < n;
    for (int64_t i = 0; i < n && !bad; i++) bad = frames[i] < 0 || frames[i] >= kinds;
    if (bad) {
        release(b, 3);
        PyErr_SetString(PyExc_ValueError, "scan_numbers: frame codes out of range");
        return NULL;
    }
    int64_t scan = 0;
    for (int64_t i = 0; i < n; i++) {
        if (seen[frames[i]] == scan) scan++;
        seen[frames[i]] = scan;
        out[i] = scan;
    }
    release(b, 3);
    Py_RETURN_NONE;
}

/* ---- forward-model MAP search ----------------------------------------------------
 * Each reading i lists the cells of its cone sorted by distance (r_cell, r_rho, and r_bin: the
 * incidence bin of the cell, from its bearing off the axis) in r_ptr[i]..r_ptr[i+1]; each
 * cell c lists where it sits in those lists (c_pos) in c_ptr[c]..c_ptr[c+1], with the reading
 * (c_read). f1[i] is the position of reading i's first occupied cell (r_ptr[i+1]: none), k1[i]
 * how many occupied cells lie within `band` behind it (itself included: the surface that can
 * return the echo), and cur[i] the log-likelihood of the reading's measurement. */

#define FORWARD_BINS 3

typedef struct {
    double log_miss[FORWARD_BINS]; /* log(1 - q): a reflecting cell returns no echo */
    double w_short, norm, sigma, band;
    const double *prior; /* each cell's prior log-odds of being occupied */
    double line;         /* log-prior gain of each three occupied cells in a row (walls are lines) */
    int64_t rows, cols;
} Forward;

typedef struct {
    const int64_t *r_ptr, *c_ptr, *c_pos;
    const int32_t *r_cell, *c_read;
    const double *r_rho, *z, *inv_m;
    const uint8_t *r_bin, *is_max;
    uint8_t *occ;
    int64_t *f1, *k1;
    double *cur;
} ForwardState;

/* The log-likelihood of reading i when its first occupied cell is at position f with k
 * occupied cells in its band: the echo comes back with probability 1 - (1 - q)^k. */
static inline double forward_ll(const Forward *p, const ForwardState *s, int64_t i, int64_t f, int64_t k)
{
    double silent = k > 0 ? exp((double)k * p->log_miss[s->r_bin[f]]) : 1.0;
    if (s->is_max[i]) return log(1.0 - p->w_short) + (k > 0 ? (double)k * p->log_miss[s->r_bin[f]] : 0.0);
    double density = p->w_short * s->inv_m[i];
    if (k > 0) {
        double e = (s->z[i] - s->r_rho[f]) / p->sigma;
        density += (1.0 - p->w_short) * (1.0 - silent) * p->norm * exp(-0.5 * e * e);
    }
    return log(density);
}

/* Occupied cells of reading i from position f to `band` behind it, not counting cell `skip`. */
static inline int64_t band_count(const Forward *p, const ForwardState *s, int64_t i, int64_t f, int32_t skip)
{
    int64_t count = 0, end = s->r_ptr[i + 1];
    double limit = s->r_rho[f] + p->band;
    for (int64_t k = f; k < end && s->r_rho[k] <= limit; k++) count += s->occ[s->r_cell[k]] && s->r_cell[k] != skip;
    return count;
}

/* The first occupied position of reading i after position pos. */
static inline int64_t next_hit(const ForwardState *s, int64_t i, int64_t pos)
{
    int64_t k = pos + 1;
    while (k < s->r_ptr[i + 1] && !s->occ[s->r_cell[k]]) k++;
    return k;
}

/* Reading i's first hit and band count after cell c, at position pos, flips to `now`. */
static inline void after_flip(const Forward *p, const ForwardState *s, int64_t i, int64_t pos, int32_t c,
                              uint8_t now, int64_t *f, int64_t *k)
{
    int64_t first = s->f1[i], end = s->r_ptr[i + 1];
    *f = first;
    *k = s->k1[i];
    if (now) {
        if (pos < first) {
            *f = pos;
            *k = band_count(p, s, i, pos, c) + 1;
        } else if (first < end && s->r_rho[pos] <= s->r_rho[first] + p->band) {
            *k += 1;
        }
    } else if (pos == first) {
        int64_t next = next_hit(s, i, pos);
        *f = next;
        *k = next < end ? band_count(p, s, i, next, c) : 0;
    } else if (first < end && pos > first && s->r_rho[pos] <= s->r_rho[first] + p->band) {
        *k -= 1;
    }
}

static inline int occupied_at(const Forward *p, const uint8_t *occ, int64_t row, int64_t col)
{
    return row >= 0 && row < p->rows && col >= 0 && col < p->cols && occ[row * p->cols + col];
}

/* How many rows of three occupied cells (along a row, a column or a diagonal) cell c would
 * complete: as their middle, or as one of their ends. */
static inline int lines_through(const Forward *p, const uint8_t *occ, int32_t c)
{
    static const int dr[8] = {0, 1, 1, 1, 0, -1, -1, -1}, dc[8] = {1, 1, 0, -1, -1, -1, 0, 1};
    int64_t row = c / p->cols, col = c % p->cols;
    int count = 0;
    for (int k = 0; k < 8; k++) {
        if (!occupied_at(p, occ, row + dr[k], col + dc[k])) continue;
        count += occupied_at(p, occ, row + 2 * dr[k], col + 2 * dc[k]);
        if (k < 4) count += occupied_at(p, occ, row - dr[k], col - dc[k]);
    }
    return count;
}

/* The change of the log-posterior if cell c flips; with apply, flip it when that is a gain. */
static double forward_flip(const Forward *p, const ForwardState *s, int32_t c, int apply)
{
    double own = p->prior[c] + (p->line != 0 ? p->line * lines_through(p, s->occ, c) : 0.0);
    uint8_t now = !s->occ[c];
    double gain = now ? own : -own;
    for (int64_t j = s->c_ptr[c]; j < s->c_ptr[c + 1]; j++) {
        int32_t i = s->c_read[j];
        int64_t f, k;
        after_flip(p, s, i, s->c_pos[j], c, now, &f, &k);
        if (f != s->f1[i] || k != s->k1[i]) gain += forward_ll(p, s, i, f, k) - s->cur[i];
    }
    if (!apply || !(gain > 0)) return gain;
    for (int64_t j = s->c_ptr[c]; j < s->c_ptr[c + 1]; j++) {
        int32_t i = s->c_read[j];
        int64_t f, k;
        after_flip(p, s, i, s->c_pos[j], c, now, &f, &k);
        if (f != s->f1[i] || k != s->k1[i]) {
            s->f1[i] = f;
            s->k1[i] = k;
            s->cur[i] = forward_ll(p, s, i, f, k);
        }
    }
    s->occ[c] = now;
    return gain;
}

/* mode 0: one sweep of coordinate ascent over the cells in order (each flip that raises the
 * log-posterior is made at once); returns the flips. mode 1: gains[c] = the change of flipping
 * c alone, nothing flipped. mode 2: f1, k1 and cur recomputed from the map. */
static PyObject *forward_sweep(PyObject *self, PyObject *args)
{
    PyObject *o[16], *miss_o;
    Forward p;
    int mode;
    if (!PyArg_ParseTuple(args, "OOOOOOOOOOOOOOOO(Odddd)(dLL)i", &o[0], &o[1], &o[2], &o[3], &o[4], &o[5],
                          &o[6], &o[7], &o[8], &o[9], &o[10], &o[11], &o[12], &o[13], &o[14], &o[15], &miss_o,
                          &p.w_short, &p.norm, &p.sigma, &p.band, &p.line, &p.rows, &p.cols, &mode))
        return NULL;
    for (int k = 0; k < FORWARD_BINS; k++) {
        PyObject *m = PySequence_GetItem(miss_o, k);
        p.log_miss[k] = m ? PyFloat_AsDouble(m) : 0.0;
        Py_XDECREF(m);
        if (PyErr_Occurred()) return NULL;
    }
    static const char kinds[] = "qidBqiqdBdBqqddd";
    static const char *names[] = {"r_ptr", "r_cell", "r_rho", "r_bin", "c_ptr", "c_read", "c_pos", "z",
                                  "is_max", "inv_m", "occ", "f1", "k1", "cur", "gains", "prior"};
    Buf b[16];
    memset(b, 0, sizeof b);
    for (int k = 0; k < 16; k++) {
        if (get_buf(o[k], &b[k], kinds[k], k >= 10 && k < 15, names[k]) < 0) {
            release(b, 16);
            return NULL;
        }
    }
    ForwardState s;
    int64_t readings = LEN(b[0], int64_t) - 1, cells = LEN(b[4], int64_t) - 1, pairs = LEN(b[1], int32_t);
    s.r_ptr = PTR(b[0], int64_t);
    s.r_cell = PTR(b[1], int32_t);
    s.r_rho = PTR(b[2], double);
    s.r_bin = PTR(b[3], uint8_t);
    s.c_ptr = PTR(b[4], int64_t);
    s.c_read = PTR(b[5], int32_t);
    s.c_pos = PTR(b[6], int64_t);
    s.z = PTR(b[7], double);
    s.is_max = PTR(b[8], uint8_t);
    s.inv_m = PTR(b[9], double);
    s.occ = PTR(b[10], uint8_t);
    s.f1 = PTR(b[11], int64_t);
    s.k1 = PTR(b[12], int64_t);
    s.cur = PTR(b[13], double);
    double *gains = PTR(b[14], double);
    p.prior = PTR(b[15], double);
    int bad = readings < 0 || cells < 0 || LEN(b[2], double) != pairs || b[3].view.len != pairs ||
              LEN(b[5], int32_t) != pairs || LEN(b[6], int64_t) != pairs || LEN(b[7], double) != readings ||
              b[8].view.len != readings || LEN(b[9], double) != readings || b[10].view.len != cells ||
              LEN(b[11], int64_t) != readings || LEN(b[12], int64_t) != readings || LEN(b[13], double) != readings ||
              (mode == 1 && LEN(b[14], double) != cells) || LEN(b[15], double) != cells || !(p.sigma > 0) ||
              !(p.band >= 0) || p.rows < 1 || p.cols < 1 || p.rows * p.cols != cells;
    for (int k = 0; k < FORWARD_BINS && !bad; k++) bad = !(p.log_miss[k] <= 0);
    if (!bad) bad = s.r_ptr[0] != 0 || s.r_ptr[readings] != pairs || s.c_ptr[0] != 0 || s.c_ptr[cells] != pairs;
    for (int64_t i = 0; i < readings && !bad; i++) bad = s.r_ptr[i + 1] < s.r_ptr[i];
    for (int64_t c = 0; c < cells && !bad; c++) bad = s.c_ptr[c + 1] < s.c_ptr[c];
    for (int64_t k = 0; k < pairs && !bad; k++)
        bad = s.r_cell[k] < 0 || s.r_cell[k] >= cells || s.r_bin[k] >= FORWARD_BINS || s.c_read[k] < 0 ||
              s.c_read[k] >= readings || s.c_pos[k] < s.r_ptr[s.c_read[k]] || s.c_pos[k] >= s.r_ptr[s.c_read[k] + 1];
    for (int64_t c = 0; c < cells && !bad; c++) /* each pair points back at its own cell */
        for (int64_t k = s.c_ptr[c]; k < s.c_ptr[c + 1] && !bad; k++) bad = s.r_cell[s.c_pos[k]] != c;
    if (bad) {
        release(b, 16);
        PyErr_SetString(PyExc_ValueError, "forward_sweep: inconsistent lists, state or parameters");
        return NULL;
    }
    int64_t flips = 0;
    Py_BEGIN_ALLOW_THREADS
    if (mode == 2) {
        for (int64_t i = 0; i < readings; i++) {
            int64_t f = s.r_ptr[i];
            while (f < s.r_ptr[i + 1] && !s.occ[s.r_cell[f]]) f++;
            s.f1[i] = f;
            s.k1[i] = f < s.r_ptr[i + 1] ? band_count(&p, &s, i, f, -1) : 0;
            s.cur[i] = forward_ll(&p, &s, i, f, s.k1[i]);
        }
    } else {
        for (int32_t c = 0; c < (int32_t)cells; c++) {
            if (s.c_ptr[c + 1] == s.c_ptr[c]) {
                if (mode == 1) gains[c] = 0.0;
                continue;
            }
            uint8_t before = s.occ[c];
            double gain = forward_flip(&p, &s, c, mode == 0);
            if (mode == 1) gains[c] = gain;
            flips += s.occ[c] != before;
        }
    }
    Py_END_ALLOW_THREADS
    release(b, 16);
    return PyLong_FromLongLong((long long)flips);
}

static PyMethodDef methods[] = {
    {"cone_cells", cone_cells, METH_VARARGS, "Cells of each reading's cone: free region and echo band."},
    {"ray_cells", ray_cells, METH_VARARGS, "Cells along each reading's axis, and its end cell."},
    {"fold2", fold2, METH_VARARGS, "Fold free and band updates into a layer in reading order."},
    {"mark", mark, METH_VARARGS, "flags[cells] = 1."},
    {"scan_winners", scan_winners, METH_VARARGS, "One update per cell per scan, echo band first."},
    {"record_index", record_index, METH_VARARGS, "Opcodes, body offsets and lengths of MCAP records."},
    {"segment_index", segment_index, METH_VARARGS, "The records of decompressed chunks laid end to end."},
    {"gather_bytes", gather_bytes, METH_VARARGS, "Byte runs at many offsets, as rows or packed."},
    {"scan_numbers", scan_numbers, METH_VARARGS, "Scan number of each echo: a scan ends when a sensor fires again."},
    {"forward_sweep", forward_sweep, METH_VARARGS, "Coordinate ascent of the forward-model MAP map."},
    {"edt", edt, METH_VARARGS, "Euclidean distance (cells) of every cell to the nearest set cell."},
    {"label8", label8, METH_VARARGS, "8-connected components of a mask; returns their number."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels", "Compiled kernels of the gridmap engine.",
                                    -1, methods};

PyMODINIT_FUNC PyInit__kernels(void)
{
    init_atan();
    return PyModule_Create(&module);
}
