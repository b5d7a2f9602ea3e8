/* The benchmark's compiled yardstick: the same cone loop as the engine, written the way one would
 * write it for one model in C, with support, encoding and fold fused into the cell loop.
 *
 * scripts/bench.py compiles this file with the system's C compiler and checks its maps equal the
 * engine's before it compares times. Models: 0 p1/bayes, 1 p2/bayes, 2 p2-literal/bayes,
 * 3 fuzzy/min (p2 shape), 4 fuzzy/product (p2 shape). Layers: acc0 = occ, acc1 = ept (fuzzy).
 */
#include <math.h>
#include <stdint.h>

static inline double wrap_abs(double a)
{
    double m = fmod(a + M_PI, 2.0 * M_PI);
    if (m < 0) m += 2.0 * M_PI;
    return fabs(m - M_PI);
}

void yard_cone(int model, int64_t n, const double *x, const double *y, const double *th, const double *half,
               const double *rr, const double *reach, const uint8_t *band_ok, double delta, double eps,
               double kx, double ky, double res, int64_t rows, int64_t cols, double *acc0, double *acc1)
{
    double lf = log(eps / (1 - eps)), lb = log((1 - eps) / eps);
    for (int64_t i = 0; i < n; i++) {
        double R = reach[i], h = half[i], sx = x[i], sy = y[i], r = rr[i];
        double ct = cos(th[i]), st = sin(th[i]), tan_h = tan(h);
        int64_t r0 = (int64_t)ceil((sy - R - ky * res) / res - 0.5), r1 = (int64_t)floor((sy + R - ky * res) / res - 0.5);
        if (r0 < 0) r0 = 0;
        if (r1 > rows - 1) r1 = rows - 1;
        double u1x = cos(th[i] - h), u1y = sin(th[i] - h), u2x = cos(th[i] + h), u2y = sin(th[i] + h);
        for (int64_t row = r0; row <= r1; row++) {
            double dy = (ky + row + 0.5) * res - sy;
            double d2 = R * R - dy * dy;
            if (d2 < 0) continue;
            double span = sqrt(d2), lo = -span, hi = span;
            if (u1y > 1e-12) { double b = u1x * dy / u1y; if (b < hi) hi = b; }
            else if (u1y < -1e-12) { double b = u1x * dy / u1y; if (b > lo) lo = b; }
            if (u2y > 1e-12) { double b = dy * u2x / u2y; if (b > lo) lo = b; }
            else if (u2y < -1e-12) { double b = dy * u2x / u2y; if (b < hi) hi = b; }
            int64_t c0 = (int64_t)ceil((sx + lo - 1e-7 - kx * res) / res - 0.5), c1 = (int64_t)floor((sx + hi + 1e-7 - kx * res) / res - 0.5);
            if (c0 < 0) c0 = 0;
            if (c1 > cols - 1) c1 = cols - 1;
            for (int64_t col = c0; col <= c1; col++) {
                double dx = (kx + col + 0.5) * res - sx;
                double along = dx * ct + dy * st, across = fabs(dy * ct - dx * st);
                double margin = across - along * tan_h, scale = 1e-9 * (fabs(along) + across + 1e-300);
                if (along <= 0 || margin >= -scale) { /* outside, or within rounding of the edge: exact test */
                    if (margin > scale && along > 0) continue;
                    if (along < -scale && !(dx == 0 && dy == 0)) continue;
                    if (wrap_abs(atan2(dy, dx) - th[i]) > h) continue;
                }
                double rho = sqrt(dx * dx + dy * dy);
                if (rho > R) continue;
                int fr = rho < r - delta;
                if (!fr && !(band_ok[i] && fabs(rho - r) <= delta)) continue;
                int64_t c = row * cols + col;
                if (model == 0) {
                    acc0[c] += fr ? lf : lb;
                    continue;
                }
                double phi = atan2(across, along);
                double f = (fabs(r - rho) / r + (h - phi) / h) / 2;
                f = f < 0 ? 0 : (f > 1 ? 1 : f);
                if (model == 1 || model == 2) {
                    double s = model == 1 ? (fr ? 0.5 - f * (0.5 - eps) : 0.5 + f * (0.5 - eps))
                                          : (fr ? f * eps : f * (1 - eps));
                    acc0[c] += log(s / (1 - s));
                } else {
                    double m = 1 - f * (1 - eps);
                    double *a = fr ? &acc1[c] : &acc0[c];
                    if (model == 3) {
                        if (m < *a) *a = m;
                    } else {
                        *a += log(m);
                    }
                }
            }
        }
    }
}
