/*
 * Compiled inner loops of the grid engine and the safe step (optional; buvc falls
 * back to numpy).
 *
 * Plain C functions, called from Python as _kernels.<name> (buvc.kernels chooses
 * them or numpy):
 *   buvc_clip_cells  - each robot's convex cell: its box clipped by one BUVC
 *                      half-plane per neighbour (Sutherland-Hodgman);
 *   buvc_row_sums    - each cell's (count, sum rho, sum x rho, sum y rho,
 *                      sum rho |q|^2) from the per-row prefix sums, less the
 *                      points its robot cannot see (visibility);
 *   buvc_cut_candidates - the cut certificate's search;
 *   buvc_prefix_rows - the grid engine's per-row prefix sums (its set-up);
 *   buvc_cast        - the safe step's ray casts of every robot's disc against the
 *                      boundary (motion.cast).
 * They follow the numpy code in cells.py, grid.py and shadows.py rule for rule
 * (the same half-plane offsets, the same half-open rows and columns; sums agree
 * to rounding: numpy adds pairwise, these in row order), and the tests compare
 * the two. buvc.kernels chooses which runs.
 *
 * The file is a Python extension module: its entry points take positional
 * arguments, arrays through the buffer protocol (no ctypes marshalling).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define BOX (-1)
#define ABI 5 /* kernels.ABI: the functions' signatures; a stale build is not used */

/* Clip polygon (vx, vy, vs)[0..cnt) by a.q <= b; result in (ox, oy, os). */
static int64_t clip_one(const double *vx, const double *vy, const int64_t *vs, int64_t cnt,
                        double ax, double ay, double b, int64_t src,
                        double *ox, double *oy, int64_t *os)
{
    int64_t out = 0;
    for (int64_t m = 0; m < cnt; m++) {
        int64_t nx = (m + 1 < cnt) ? m + 1 : 0;
        double s = ax * vx[m] + ay * vy[m] - b;
        double sn = ax * vx[nx] + ay * vy[nx] - b;
        int in = s <= 0.0, inn = sn <= 0.0;
        if (in) {
            ox[out] = vx[m]; oy[out] = vy[m]; os[out] = vs[m]; out++;
        }
        if (in != inn) {
            double t = s / (s - sn);
            ox[out] = vx[m] + t * (vx[nx] - vx[m]);
            oy[out] = vy[m] + t * (vy[nx] - vy[m]);
            os[out] = in ? src : vs[m];
            out++;
        }
    }
    return out >= 3 ? out : 0;
}

/*
 * For robot r (position index who[r]) start from the polygon in
 * (v, s, c)[r] (cap slots) and clip it by the half-plane of each neighbour
 * nb[r, 0..k) (-1 = none), in that order. Polygons are written back in place.
 * Half-plane of j for i: (q - p_i) . u <= t,  u = (p_j - p_i) / D,
 *   t = (1 + (l_i - l_j) / 2) (D - r_i - r_j) / 2.
 */
void buvc_clip_cells(int64_t m, int64_t k, int64_t cap, const double *pos, const double *rad,
                     const double *lam, const int64_t *who, const int64_t *nb, double *v,
                     int64_t *s, int64_t *c)
{
    double *tx = malloc(sizeof(double) * cap), *ty = malloc(sizeof(double) * cap);
    int64_t *ts = malloc(sizeof(int64_t) * cap);
    for (int64_t r = 0; r < m; r++) {
        int64_t i = who[r];
        double px = pos[2 * i], py = pos[2 * i + 1];
        double *vr = v + r * cap * 2;
        int64_t *sr = s + r * cap;
        int64_t cnt = c[r];
        double vx[cap], vy[cap];
        for (int64_t q = 0; q < cnt; q++) { vx[q] = vr[2 * q]; vy[q] = vr[2 * q + 1]; }
        for (int64_t col = 0; col < k && cnt > 0; col++) {
            int64_t j = nb[r * k + col];
            if (j < 0) continue;
            double dx = pos[2 * j] - px, dy = pos[2 * j + 1] - py;
            double d = hypot(dx, dy);
            if (!(d > 0.0)) continue;
            double ux = dx / d, uy = dy / d;
            double t = (1.0 + (lam[i] - lam[j]) / 2.0) * (d - rad[i] - rad[j]) / 2.0;
            double b = ux * px + uy * py + t;
            if (cnt + 1 > cap) break; /* cannot happen: the caller sizes cap */
            cnt = clip_one(vx, vy, sr, cnt, ux, uy, b, j, tx, ty, ts);
            for (int64_t q = 0; q < cnt; q++) { vx[q] = tx[q]; vy[q] = ty[q]; sr[q] = ts[q]; }
        }
        for (int64_t q = 0; q < cnt; q++) { vr[2 * q] = vx[q]; vr[2 * q + 1] = vy[q]; }
        c[r] = cnt;
    }
    free(tx); free(ty); free(ts);
}

static int64_t clampi(double x, int64_t lo, int64_t hi)
{
    if (!(x > (double)lo)) return lo; /* also NaN */
    if (x > (double)hi) return hi;
    return (int64_t)x;
}

/* min / max that propagate NaN, as numpy's min / max reductions do */
static double nan_min(double a, double b) { return (isnan(a) || isnan(b)) ? NAN : (b < a ? b : a); }
static double nan_max(double a, double b) { return (isnan(a) || isnan(b)) ? NAN : (b > a ? b : a); }

/* A column bound from x (numpy: ceil((x - x0) / h - 0.5), nan_to_num, clip to [k0, k1]). */
static double column(double x, double x0, double h, double k0, double k1)
{
    double c = ceil((x - x0) / h - 0.5);
    if (isnan(c)) c = k0;
    else if (isinf(c)) c = c > 0 ? k1 : k0;
    return c < k0 ? k0 : (c > k1 ? k1 : c);
}

/*
 * The shadowed part of row interval [k0, k1) at ordinate y (shadows.shadow_pieces):
 * each blocker's three half-planes a.q <= b meet the row in one column range; the
 * ranges, sorted by start (stably), are made disjoint by a sweep. Adds the prefix
 * sums of the pieces, blocker by blocker, to hidden[5].
 */
static void row_shadows(int64_t nb, const double *planes, const int64_t *valid, double y,
                        int64_t k0, int64_t k1, double x0, double h, const double *prow,
                        double *c0, double *c1, int64_t *order, double *hidden)
{
    double kk0 = (double)k0, kk1 = (double)k1;
    for (int64_t b = 0; b < nb; b++) {
        const double *pl = planes + 9 * b;
        double lo = -INFINITY, hi = INFINITY;
        int none = !valid[b];
        for (int q = 0; q < 3; q++) {
            double ax = pl[3 * q], ay = pl[3 * q + 1], rhs = pl[3 * q + 2] - ay * y;
            if (ax > 0) hi = nan_min(hi, rhs / ax);
            else if (ax < 0) lo = nan_max(lo, rhs / ax);
            else if (ax == 0 && rhs < 0) none = 1; /* horizontal: holds for no point */
        }
        double a = column(lo, x0, h, kk0, kk1), e = column(hi, x0, h, kk0, kk1);
        if (none || e <= a) a = e = kk0;
        c0[b] = a; c1[b] = e;
        int64_t at = b; /* stable insertion by start */
        while (at > 0 && (int64_t)c0[order[at - 1]] > (int64_t)a) { order[at] = order[at - 1]; at--; }
        order[at] = b;
    }
    int64_t covered = k0;
    double row[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
    for (int64_t t = 0; t < nb; t++) {
        int64_t b = order[t], s0 = (int64_t)c0[b], s1 = (int64_t)c1[b];
        int64_t start = s0 > covered ? s0 : covered, end = s1 > covered ? s1 : covered;
        const double *p0 = prow + start * 5, *p1 = prow + end * 5;
        for (int q = 0; q < 5; q++) row[q] += p1[q] - p0[q];
        if (s1 > covered) covered = s1;
    }
    for (int q = 0; q < 5; q++) hidden[q] += row[q];
}

/*
 * Sums over each cell's grid points: rows [j0, j1) from the polygon's (and the
 * range disc's) y-extent, each row's [k0, k1) from the polygon's rising
 * (right) and falling (left) edges and the disc. prefix is (ny, nx + 1, 5).
 * With nb > 0 blockers per robot (planes (m, nb, 3, 3), valid (m, nb)), the
 * points a robot cannot see are left out (grid.row_sums_numpy's order of sums).
 */
void buvc_row_sums(int64_t m, int64_t cap, const double *v, const int64_t *c,
                   const double *centre, const double *range, double x0, double y0, double h,
                   int64_t nx, int64_t ny, const double *prefix, int64_t nb,
                   const double *planes, const int64_t *valid, double *sums)
{
    double *xl = malloc(sizeof(double) * (ny + 1)), *xr = malloc(sizeof(double) * (ny + 1));
    double *c0 = malloc(sizeof(double) * (nb + 1)), *c1 = malloc(sizeof(double) * (nb + 1));
    int64_t *order = malloc(sizeof(int64_t) * (nb + 1));
    for (int64_t r = 0; r < m; r++) {
        double *out = sums + 5 * r;
        for (int q = 0; q < 5; q++) out[q] = 0.0;
        int64_t cnt = c[r];
        if (cnt == 0) continue;
        int shade = 0;
        for (int64_t b = 0; b < nb; b++) shade |= valid[r * nb + b] != 0;
        double hidden[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
        const double *vr = v + r * cap * 2;
        double lo = INFINITY, hi = -INFINITY;
        for (int64_t q = 0; q < cnt; q++) {
            if (vr[2 * q + 1] < lo) lo = vr[2 * q + 1];
            if (vr[2 * q + 1] > hi) hi = vr[2 * q + 1];
        }
        double px = centre[2 * r], py = centre[2 * r + 1], rg = range[r];
        if (isfinite(rg)) {
            if (py - rg > lo) lo = py - rg;
            if (py + rg < hi) hi = py + rg;
        }
        int64_t j0 = clampi(ceil((lo - y0) / h - 0.5), 0, ny);
        int64_t j1 = clampi(ceil((hi - y0) / h - 0.5), 0, ny);
        if (j1 <= j0) continue;
        for (int64_t j = j0; j < j1; j++) { xl[j - j0] = INFINITY; xr[j - j0] = -INFINITY; }
        for (int64_t q = 0; q < cnt; q++) {
            int64_t nq = (q + 1 < cnt) ? q + 1 : 0;
            double ax = vr[2 * q], ay = vr[2 * q + 1], bx = vr[2 * nq], by = vr[2 * nq + 1];
            if (by == ay) continue;
            int up = by > ay;
            double lx = up ? ax : bx, ly = up ? ay : by, hx = up ? bx : ax, hy = up ? by : ay;
            double r0d = ceil((ly - y0) / h - 0.5), r1d = ceil((hy - y0) / h - 0.5);
            int64_t r0 = (int64_t)r0d, r1 = (int64_t)r1d;
            if (r0 < j0) r0 = j0;
            if (r1 > j1) r1 = j1;
            double slope = (hx - lx) / (hy - ly);
            for (int64_t j = r0; j < r1; j++) {
                double x = lx + (y0 + (j + 0.5) * h - ly) * slope;
                if (up) xr[j - j0] = x; else xl[j - j0] = x;
            }
        }
        for (int64_t j = j0; j < j1; j++) {
            double a = xl[j - j0], b = xr[j - j0];
            if (isfinite(rg)) {
                double dy = y0 + (j + 0.5) * h - py;
                double half = rg * rg - dy * dy;
                half = half > 0.0 ? sqrt(half) : 0.0;
                if (px - half > a) a = px - half;
                if (px + half < b) b = px + half;
            }
            int64_t k0 = clampi(ceil((a - x0) / h - 0.5), 0, nx);
            int64_t k1 = clampi(ceil((b - x0) / h - 0.5), 0, nx);
            if (k1 <= k0) continue;
            const double *prow = prefix + j * (nx + 1) * 5;
            const double *p0 = prow + k0 * 5, *p1 = prow + k1 * 5;
            for (int q = 0; q < 5; q++) out[q] += p1[q] - p0[q];
            if (shade)
                row_shadows(nb, planes + r * nb * 9, valid + r * nb, y0 + (j + 0.5) * h, k0, k1,
                            x0, h, prow, c0, c1, order, hidden);
        }
        if (shade)
            for (int q = 0; q < 5; q++) out[q] -= hidden[q];
    }
    free(xl); free(xr); free(c0); free(c1); free(order);
}

/*
 * The cut certificate (see cells._intruders): for each cell r in rows, the up
 * to `batch` robots nearest to p_i, not in used[r], within rc, whose BUVC
 * half-plane cuts off a live vertex of the cell. Candidates come from the
 * bucket grid (bucket_start: (gx * gy + 1) offsets into bucket_items, robots
 * sorted by bucket; origin bx0, by0; bucket side bs), scanned over each
 * vertex's ball of centre p_i + v'/sigma and radius |v'|/sigma + r_i + r_max.
 * table is (nrows, batch), -1 padded.
 */
void buvc_cut_candidates(int64_t nrows, const int64_t *rows, int64_t cap, const double *v,
                         const int64_t *c, const double *pos, const double *rad,
                         const double *lam, const int64_t *who, int64_t ucols,
                         const int64_t *used, const double *sigma, double r_max, double rc,
                         int64_t gx, int64_t gy, double bx0, double by0, double bs,
                         const int64_t *bucket_start, const int64_t *bucket_items,
                         int64_t batch, int64_t *table)
{
    int64_t *best_j = malloc(sizeof(int64_t) * (batch + 1));
    double *best_d = malloc(sizeof(double) * (batch + 1));
    for (int64_t q = 0; q < nrows; q++) {
        int64_t r = rows[q], i = who[r], cnt = c[r], nb = 0;
        const double *vr = v + r * cap * 2;
        const int64_t *ur = used + q * ucols;
        double px = pos[2 * i], py = pos[2 * i + 1], sg = sigma[r];
        for (int64_t t = 0; t < batch; t++) table[q * batch + t] = -1;
        for (int64_t a = 0; a < cnt; a++) {
            double rx = vr[2 * a] - px, ry = vr[2 * a + 1] - py;
            double cx = px + rx / sg, cy = py + ry / sg;
            double rr = hypot(rx, ry) / sg + rad[i] + r_max;
            rr = rr * (1 + 1e-9) + 1e-12;
            int64_t i0 = (int64_t)floor((cx - rr - bx0) / bs), i1 = (int64_t)floor((cx + rr - bx0) / bs);
            int64_t j0 = (int64_t)floor((cy - rr - by0) / bs), j1 = (int64_t)floor((cy + rr - by0) / bs);
            if (i0 < 0) i0 = 0;
            if (j0 < 0) j0 = 0;
            if (i1 >= gx) i1 = gx - 1;
            if (j1 >= gy) j1 = gy - 1;
            for (int64_t bj = j0; bj <= j1; bj++) {
                for (int64_t bi = i0; bi <= i1; bi++) {
                    int64_t b = bj * gx + bi;
                    for (int64_t e = bucket_start[b]; e < bucket_start[b + 1]; e++) {
                        int64_t j = bucket_items[e];
                        if (j == i) continue;
                        double dx = pos[2 * j] - cx, dy = pos[2 * j + 1] - cy;
                        if (dx * dx + dy * dy > rr * rr) continue;
                        int seen = 0;
                        for (int64_t u = 0; u < ucols && !seen; u++) seen = ur[u] == j;
                        for (int64_t u = 0; u < nb && !seen; u++) seen = best_j[u] == j;
                        if (seen) continue;
                        double xx = pos[2 * j] - px, xy = pos[2 * j + 1] - py;
                        double d = hypot(xx, xy);
                        if (!(d > 0.0) || d > rc) continue;
                        double tt = (1.0 + (lam[i] - lam[j]) / 2.0) * (d - rad[i] - rad[j]) / 2.0;
                        int cuts = 0;
                        for (int64_t w = 0; w < cnt && !cuts; w++) {
                            double dot = (vr[2 * w] - px) * xx + (vr[2 * w + 1] - py) * xy;
                            cuts = dot > d * tt + 1e-12;
                        }
                        if (!cuts) continue;
                        /* keep the `batch` nearest, sorted by distance */
                        int64_t at = nb < batch ? nb : batch;
                        while (at > 0 && best_d[at - 1] > d) {
                            if (at < batch) { best_d[at] = best_d[at - 1]; best_j[at] = best_j[at - 1]; }
                            at--;
                        }
                        if (at < batch) {
                            best_d[at] = d; best_j[at] = j;
                            if (nb < batch) nb++;
                        }
                    }
                }
            }
        }
        for (int64_t t = 0; t < nb; t++) table[q * batch + t] = best_j[t];
    }
    free(best_j); free(best_d);
}

/*
 * The grid engine's prefix sums of one block of rows: out is (rows, nx + 1, 5), column
 * 0 left as is (zero); f, w are (rows, nx) free flags (0 / 1) and densities, dx (nx)
 * and dy (rows) the pixel centres' offsets from the grid's centre. Running sums of
 * f, w, w dx, w dy, w (dx^2 + dy^2) along each row, from its first value on, as
 * np.cumsum adds them.
 */
void buvc_prefix_rows(int64_t rows, int64_t nx, const double *f, const double *w,
                      const double *dx, const double *dy, double *out)
{
    for (int64_t j = 0; j < rows; j++) {
        const double *fr = f + j * nx, *wr = w + j * nx;
        double *o = out + j * (nx + 1) * 5 + 5;
        double y = dy[j], acc[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
        for (int64_t k = 0; k < nx; k++) {
            double x = dx[k], v = wr[k];
            double val[5] = {fr[k], v, v * x, v * y, v * (x * x + y * y)};
            for (int q = 0; q < 5; q++) {
                acc[q] = k == 0 ? val[q] : acc[q] + val[q];
                o[5 * k + q] = acc[q];
            }
        }
    }
}

/* numpy's maximum / minimum (the first argument when equal; NaN propagates). */
static double np_max(double a, double b) { return (a >= b || isnan(a)) ? a : b; }
static double np_min(double a, double b) { return (a <= b || isnan(a)) ? a : b; }

/* First t >= 0 at which p + t u enters the disc (c, rad): motion._hit_discs, one disc. */
static double hit_disc(double px, double py, double ux, double uy, double cx, double cy,
                       double rad)
{
    double wx = px - cx, wy = py - cy;
    double bq = ux * wx + uy * wy;
    double cq = wx * wx + wy * wy - rad * rad;
    double disc = bq * bq - cq;
    double root = -bq - sqrt(np_max(disc, 0.0));
    double t = (disc > 0 && bq < 0 && root >= -1e-12) ? np_max(root, 0.0) : INFINITY;
    return (cq < 0 && bq < 0) ? 0.0 : t;
}

/*
 * motion.cast: the distance each robot's disc (radius[i]) travels along each of its
 * k unit directions u[i, d] before it touches a segment's capsule (flat sides, then
 * the end discs at the segments' starts) or a circle grown by its radius. The same
 * operations as the numpy code, element by element, so the results are equal.
 */
void buvc_cast(int64_t m, int64_t k, int64_t ns, int64_t nc, const double *p, const double *u,
               const double *radius, const double *a, const double *normal,
               const double *tangent, const double *length, const int64_t *ok,
               const double *centres, const double *cradii, double *out)
{
    for (int64_t i = 0; i < m; i++) {
        double px = p[2 * i], py = p[2 * i + 1], r = radius[i];
        for (int64_t d = 0; d < k; d++) {
            double ux = u[2 * (i * k + d)], uy = u[2 * (i * k + d) + 1];
            double best = INFINITY;
            if (ns > 0) {
                double caps = INFINITY, ends = INFINITY;
                for (int64_t e = 0; e < ns; e++) {
                    double nx = normal[2 * e], ny = normal[2 * e + 1];
                    double dx = px - a[2 * e], dy = py - a[2 * e + 1];
                    double dist0 = dx * nx + dy * ny;
                    double speed = ux * nx + uy * ny;
                    double sgn = dist0 > 0 ? 1.0 : (dist0 < 0 ? -1.0 : (dist0 == 0 ? 0.0 : dist0));
                    int approaching = speed * sgn < 0;
                    double t = (fabs(dist0) - r) / (approaching ? fabs(speed) : 1.0);
                    t = np_max(t, 0.0);
                    double qx = dx + t * ux, qy = dy + t * uy;
                    double along = (qx * tangent[2 * e] + qy * tangent[2 * e + 1])
                                   / (ok[e] ? length[e] : 1.0);
                    int valid = approaching && ok[e] && along >= 0 && along <= 1;
                    caps = np_min(caps, valid ? t : INFINITY);
                    ends = np_min(ends, hit_disc(px, py, ux, uy, a[2 * e], a[2 * e + 1], r));
                }
                best = np_min(best, caps);
                best = np_min(best, ends);
            }
            if (nc > 0) {
                double circ = INFINITY;
                for (int64_t e = 0; e < nc; e++)
                    circ = np_min(circ, hit_disc(px, py, ux, uy, centres[2 * e],
                                                 centres[2 * e + 1], cradii[e] + r));
                best = np_min(best, circ);
            }
            out[i * k + d] = best;
        }
    }
}

/* ---- the Python entry points: positional arguments, arrays by the buffer protocol ---- */

typedef struct { Py_buffer b[24]; int n; } Views;

/* The C-contiguous 8-byte buffer of array o (buvc.kernels passes float64 / int64 only). */
static void *view(PyObject *o, Views *v, int writable)
{
    if (v->n >= 24) { PyErr_SetString(PyExc_RuntimeError, "_kernels: too many arrays"); return NULL; }
    Py_buffer *b = &v->b[v->n];
    if (PyObject_GetBuffer(o, b, PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0)) < 0)
        return NULL;
    v->n++;
    if (b->itemsize != 8) {
        PyErr_SetString(PyExc_TypeError, "_kernels: arrays must be float64 or int64");
        return NULL;
    }
    return b->buf;
}

static void release(Views *v) { for (int i = 0; i < v->n; i++) PyBuffer_Release(&v->b[i]); }

/* Arguments by kind: 'i' int64, 'd' double, 'D' / 'I' float64 / int64 array read,
 * 'W' an array written. */
typedef union { int64_t i; double d; void *p; } Arg;

static int parse(PyObject *const *args, Py_ssize_t nargs, const char *kinds, Arg *out, Views *v)
{
    Py_ssize_t want = (Py_ssize_t)strlen(kinds);
    if (nargs != want) {
        PyErr_Format(PyExc_TypeError, "_kernels: %zd arguments, expected %zd", nargs, want);
        return -1;
    }
    for (Py_ssize_t k = 0; k < nargs; k++) {
        switch (kinds[k]) {
        case 'i': out[k].i = PyLong_AsLongLong(args[k]); break;
        case 'd': out[k].d = PyFloat_AsDouble(args[k]); break;
        default: out[k].p = view(args[k], v, kinds[k] == 'W'); break;
        }
        if (PyErr_Occurred()) return -1;
    }
    return 0;
}

static PyObject *py_clip_cells(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Arg a[11]; Views v = {.n = 0};
    if (parse(args, nargs, "iiiDDDIIWWW", a, &v) < 0) { release(&v); return NULL; }
    buvc_clip_cells(a[0].i, a[1].i, a[2].i, a[3].p, a[4].p, a[5].p, a[6].p, a[7].p, a[8].p,
                    a[9].p, a[10].p);
    release(&v);
    Py_RETURN_NONE;
}

static PyObject *py_row_sums(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Arg a[16]; Views v = {.n = 0};
    if (parse(args, nargs, "iiDIDDdddiiDiDIW", a, &v) < 0) { release(&v); return NULL; }
    buvc_row_sums(a[0].i, a[1].i, a[2].p, a[3].p, a[4].p, a[5].p, a[6].d, a[7].d, a[8].d,
                  a[9].i, a[10].i, a[11].p, a[12].i, a[13].p, a[14].p, a[15].p);
    release(&v);
    Py_RETURN_NONE;
}

static PyObject *py_cut_candidates(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Arg a[23]; Views v = {.n = 0};
    if (parse(args, nargs, "iIiDIDDDIiIDddiidddIIiW", a, &v) < 0) { release(&v); return NULL; }
    buvc_cut_candidates(a[0].i, a[1].p, a[2].i, a[3].p, a[4].p, a[5].p, a[6].p, a[7].p,
                        a[8].p, a[9].i, a[10].p, a[11].p, a[12].d, a[13].d, a[14].i, a[15].i,
                        a[16].d, a[17].d, a[18].d, a[19].p, a[20].p, a[21].i, a[22].p);
    release(&v);
    Py_RETURN_NONE;
}

static PyObject *py_cast(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Arg a[15]; Views v = {.n = 0};
    if (parse(args, nargs, "iiiiDDDDDDDIDDW", a, &v) < 0) { release(&v); return NULL; }
    buvc_cast(a[0].i, a[1].i, a[2].i, a[3].i, a[4].p, a[5].p, a[6].p, a[7].p, a[8].p, a[9].p,
              a[10].p, a[11].p, a[12].p, a[13].p, a[14].p);
    release(&v);
    Py_RETURN_NONE;
}

static PyObject *py_prefix_rows(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Arg a[7]; Views v = {.n = 0};
    if (parse(args, nargs, "iiDDDDW", a, &v) < 0) { release(&v); return NULL; }
    buvc_prefix_rows(a[0].i, a[1].i, a[2].p, a[3].p, a[4].p, a[5].p, a[6].p);
    release(&v);
    Py_RETURN_NONE;
}

static PyMethodDef kernels_methods[] = {
    {"prefix_rows", (PyCFunction)(void (*)(void))py_prefix_rows, METH_FASTCALL,
     "buvc_prefix_rows(rows, nx, f, w, dx, dy, out)"},
    {"cast", (PyCFunction)(void (*)(void))py_cast, METH_FASTCALL,
     "buvc_cast(m, k, ns, nc, p, u, radius, a, normal, tangent, length, ok, centres, "
     "radii, out)"},
    {"clip_cells", (PyCFunction)(void (*)(void))py_clip_cells, METH_FASTCALL,
     "buvc_clip_cells(m, k, cap, pos, rad, lam, who, nb, v, s, c)"},
    {"row_sums", (PyCFunction)(void (*)(void))py_row_sums, METH_FASTCALL,
     "buvc_row_sums(m, cap, v, c, centre, range, x0, y0, h, nx, ny, prefix, nb, planes, "
     "valid, sums)"},
    {"cut_candidates", (PyCFunction)(void (*)(void))py_cut_candidates, METH_FASTCALL,
     "buvc_cut_candidates(...), see the C function"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef kernels_module = {
    PyModuleDef_HEAD_INIT, "_kernels",
    "Compiled inner loops of the grid engine (see buvc.kernels, which chooses them or numpy).",
    -1, kernels_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__kernels(void)
{
    PyObject *m = PyModule_Create(&kernels_module);
    if (m != NULL && PyModule_AddIntConstant(m, "ABI", ABI) < 0) { Py_DECREF(m); return NULL; }
    return m;
}
