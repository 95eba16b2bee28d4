/* lib/mlp_simd.c - the batched forward across samples, and the activations.
 *
 * The batched forward of the lookahead (1953 next states through a
 * 10-32-32-1 net) vectorised across samples rather than along a dot
 * product: a SIMD lane holds one sample, so every lane performs the very
 * operations a scalar loop would, in the same order. It is compiled for
 * AVX2 (GCC vector extensions in a target("avx2") function, without FMA:
 * the build has -ffp-contract=off) and chosen per handle when the CPU has
 * AVX2 (sslrl__mlp_best_kernel); without AVX2 the Eigen forward of the
 * SSE2 build is the faster one and stays. Both give the same bits.
 *
 * The order of the sums is Eigen 3.4's (lib/mlp_eigen.cpp, the training
 * passes) at the default x86-64 build, which tests/test_mlp.c checks bit
 * for bit over many shapes and batch sizes:
 *   - a layer of >= 2 units (Eigen's gebp kernel):
 *     z = b + (((0 + w0 x0) + w1 x1) + ...);
 *   - a layer of one unit, the output (Eigen's gemv, a dot product of
 *     two-double packets): z = b + ((even + odd) + tail), even and odd the
 *     sequential sums over the even and odd inputs of the first
 *     2*floor(d/2), the last input of an odd d added last.
 * That holds for n >= 2 samples (sslrl_mlp_forward_batch() runs one as a
 * pair). For one sample Eigen takes its matrix-vector and inner products, for tiny products (rows + depth +
 * samples < 20) a coefficient-wise one, for the last two or three units
 * of a layer whose width is 2 or 3 modulo 4 (depth >= 8) two partial sums,
 * and it splits layers wider than 64: those stay with the Eigen forward
 * (mlp.c, sslrl__mlp_simd_ok), as does any build whose Eigen has other
 * kernels (-mavx, non-x86). These rules were read off Eigen 3.4.0 by
 * comparing the two over all widths up to 64.
 *
 * Activations (also used by the Eigen passes):
 *   e^w = 2^k * e^r,  k = round(w / ln 2),  |r| <= ln(2) / 2,
 *   e^r = N(r) / N(-r), N the [5/5] Pade numerator of exp (relative error
 *         < 1e-15 on that range),
 *   tanh(x) = (e^2x - 1) / (e^2x + 1) = (2^k N - D) / (2^k N + D),
 *   sigmoid(z) = 1 / (1 + e^-z) = D / (D + 2^k N),
 * with D = N(-r): one division per value, absolute error below 1e-15
 * (tests compare against the libm one-sample forward at 1e-12). Every
 * value goes through the same vector code (a partial last vector is
 * padded), so an activation does not depend on its place in the batch.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "mlp_internal.h"
#include "sslrl/error.h"

/* Vectors are passed only between always-inline functions: no ABI. */
#pragma GCC diagnostic ignored "-Wpsabi"

typedef double v4d __attribute__((vector_size(32)));
typedef int64_t v4i __attribute__((vector_size(32)));
#define LANES 4
#define INLINE static inline __attribute__((always_inline))

/* ---- activations ---------------------------------------------------------- */

static const double kLog2e = 1.4426950408889634074;
static const double kLn2Hi = 6.93147180369123816490e-01; /* ln 2 in two parts */
static const double kLn2Lo = 1.90821492927058770002e-10;
static const double kMagic = 6755399441055744.0; /* 1.5 * 2^52: round to integer */
/* [5/5] Pade numerator of exp: 1 + r/2 + r^2/9 + r^3/72 + r^4/1008 + r^5/30240,
 * its even part E(r^2) and odd part r * O(r^2). */
static const double kE1 = 1.0 / 9.0, kE2 = 1.0 / 1008.0;
static const double kO0 = 0.5, kO1 = 1.0 / 72.0, kO2 = 1.0 / 30240.0;

INLINE v4d vset(double a) { return (v4d){ a, a, a, a }; }
INLINE v4d vbcast(const double *p) { const double a = *p; return (v4d){ a, a, a, a }; }
INLINE v4d vload(const double *p) { v4d v; memcpy(&v, p, sizeof v); return v; }
INLINE void vstore(double *p, v4d v) { memcpy(p, &v, sizeof v); }
/* where mask, a, else b */
INLINE v4d vpick(v4i mask, v4d a, v4d b) { return (v4d)(((v4i)a & mask) | ((v4i)b & ~mask)); }
/* min / max as SSE's minpd / maxpd: the second operand when one is NaN */
INLINE v4d vmin(v4d a, v4d b) { return vpick(a < b, a, b); }
INLINE v4d vmax(v4d a, v4d b) { return vpick(a > b, a, b); }

/* e^w = *sn / *d for w clamped to [-lim, lim]; NaN stays NaN. */
INLINE void vexp_parts(v4d w, double lim, v4d *sn, v4d *d)
{
    w = vmax(vset(-lim), vmin(vset(lim), w));
    const v4d y = w * kLog2e + kMagic;
    const v4d kd = y - kMagic;
    v4d r = w - kd * kLn2Hi;
    r = r - kd * kLn2Lo;
    const v4d r2 = r * r;
    const v4d e = (r2 * kE2 + kE1) * r2 + 1.0;
    const v4d o = r * ((r2 * kO2 + kO1) * r2 + kO0);
    /* 2^k from k + kMagic, k a small integer in y's low mantissa bits */
    const v4i k = (v4i)y - (v4i)vset(kMagic);
    const v4d p2 = (v4d)((k + 1023) << 52);
    *sn = p2 * (e + o);
    *d = e - o;
}

/* tanh(x): e^2x with 2x in [-40, 40] (tanh is +-1 to double precision
 * beyond |x| = 19.1). */
INLINE v4d vtanh(v4d x)
{
    v4d sn, d;
    vexp_parts(x + x, 40.0, &sn, &d);
    return (sn - d) / (sn + d);
}

/* sigmoid(z) = 1 / (1 + e^-z), -z in [-708, 708] (2^k stays normal). */
INLINE v4d vsigmoid(v4d z)
{
    v4d sn, d;
    vexp_parts(-z, 708.0, &sn, &d);
    return d / (d + sn);
}

INLINE void act_impl(double *a, size_t n, int sigmoid)
{
    size_t i = 0;
    for (; i + LANES <= n; i += LANES)
        vstore(a + i, sigmoid ? vsigmoid(vload(a + i)) : vtanh(vload(a + i)));
    if (i < n) {
        double tail[LANES] = { 0.0 };
        memcpy(tail, a + i, (n - i) * sizeof *a);
        vstore(tail, sigmoid ? vsigmoid(vload(tail)) : vtanh(vload(tail)));
        memcpy(a + i, tail, (n - i) * sizeof *a);
    }
}

/* ---- layers, samples across lanes ------------------------------------------
 * Activations are feature-major here: value f of sample j at a[f * S + j],
 * S the batch rounded up to a multiple of BLOCK (padding lanes hold
 * whatever; nothing reads them back). */

#define BLOCK SSLRL__MLP_BLOCK /* samples per register block: two vectors */
_Static_assert(SSLRL__MLP_BLOCK == 2 * LANES, "a register block is two vectors of samples");

/* Rows r..r+1 (TWO) or r alone of z = b + W a, the sequential sum, for all S
 * samples; the accumulators are named so that they stay in registers. */
INLINE void rows_seq(const double *W, const double *b, int depth, const double *a, int S, int r,
                     int two, double *z)
{
    const double *w0 = W + (size_t)r * depth, *w1 = two ? w0 + depth : w0;
    for (int j = 0; j < S; j += BLOCK) {
        v4d p0 = vset(0.0), p1 = vset(0.0), q0 = vset(0.0), q1 = vset(0.0);
        const double *ac = a + j;
        for (int c = 0; c < depth; c++, ac += S) {
            const v4d x0 = vload(ac), x1 = vload(ac + LANES);
            const v4d u = vbcast(w0 + c);
            p0 = p0 + u * x0;
            p1 = p1 + u * x1;
            if (two) {
                const v4d v = vbcast(w1 + c);
                q0 = q0 + v * x0;
                q1 = q1 + v * x1;
            }
        }
        double *zr = z + (size_t)r * S + j;
        vstore(zr, b[r] + p0);
        vstore(zr + LANES, b[r] + p1);
        if (two) {
            vstore(zr + S, b[r + 1] + q0);
            vstore(zr + S + LANES, b[r + 1] + q1);
        }
    }
}

/* Row r of z = b + W a, the paired sum of Eigen's dot product. */
INLINE void row_pair(const double *W, const double *b, int depth, const double *a, int S, int r,
                     double *z)
{
    const double *wr = W + (size_t)r * depth;
    const int d2 = depth & ~1;
    for (int j = 0; j < S; j += LANES) {
        v4d ev = vset(0.0), od = vset(0.0);
        for (int c = 0; c < d2; c += 2) {
            ev = ev + vset(wr[c]) * vload(a + (size_t)c * S + j);
            od = od + vset(wr[c + 1]) * vload(a + (size_t)(c + 1) * S + j);
        }
        v4d t = ev + od;
        for (int c = d2; c < depth; c++)
            t = t + vset(wr[c]) * vload(a + (size_t)c * S + j);
        vstore(z + (size_t)r * S + j, b[r] + t);
    }
}

/* The whole forward (n >= 2): X row-major n x sizes[0] in, n outputs to y. */
INLINE void forward_impl(sslrl_mlp *m, const double *X, int n, double *y)
{
    const int S = (n + BLOCK - 1) / BLOCK * BLOCK, nin = m->sizes[0];
    double *a = m->xn;
    for (int f = 0; f < nin; f++) {
        double *af = a + (size_t)f * S;
        for (int j = 0; j < n; j++)
            af[j] = (X[(size_t)j * nin + f] - m->offset[f]) * m->scale[f];
        for (int j = n; j < S; j++)
            af[j] = 0.0;
    }
    const int L = m->n_layers;
    for (int l = 1; l < L; l++) {
        const int rows = m->sizes[l], depth = m->sizes[l - 1];
        const double *W = m->params + m->w_off[l], *b = m->params + m->b_off[l];
        double *z = m->hb[l & 1];
        if (rows == 1) {
            for (int r = 0; r < rows; r++)
                row_pair(W, b, depth, a, S, r, z);
        } else {
            int r = 0;
            for (; r + 2 <= rows; r += 2)
                rows_seq(W, b, depth, a, S, r, 1, z);
            if (r < rows)
                rows_seq(W, b, depth, a, S, r, 0, z);
        }
        act_impl(z, (size_t)rows * S, l == L - 1);
        a = z;
    }
    memcpy(y, a, (size_t)n * sizeof *y);
}

#if defined(__x86_64__) || defined(__i386__)
__attribute__((target("avx2"))) static void forward_avx2(sslrl_mlp *m, const double *X, int n,
                                                         double *y)
{
    forward_impl(m, X, n, y);
}
#endif

/* ---- entry points --------------------------------------------------------- */

void sslrl__mlp_activate(double *a, size_t n, int sigmoid)
{
    act_impl(a, n, sigmoid);
}

int sslrl__mlp_simd_ok(const sslrl_mlp *m)
{
#if defined(__AVX__) || defined(__FMA__) || !(defined(__x86_64__) || defined(__i386__))
    /* Eigen then sums in other orders (its AVX or other kernels) */
    (void)m;
    return 0;
#else
    for (int l = 1; l < m->n_layers; l++) {
        const int rows = m->sizes[l], depth = m->sizes[l - 1];
        if (rows > 64 || depth > 64 || rows + depth + 1 < 20)
            return 0;
        /* Eigen's kernel for the last 2 or 3 rows of a layer splits a
         * depth of 8 or more into two partial sums */
        if (rows > 1 && rows % 4 >= 2 && depth >= 8)
            return 0;
    }
    return 1;
#endif
}

int sslrl__mlp_best_kernel(void)
{
#if defined(__x86_64__) || defined(__i386__)
    /* libgcc's constructor has read the CPU; no __builtin_cpu_init() here,
     * which would write that shared record again from any thread */
    if (__builtin_cpu_supports("avx2"))
        return SSLRL__MLP_KERNEL_AVX2;
#endif
    return SSLRL__MLP_KERNEL_EIGEN; /* the SSE2 build's Eigen is faster than this one there */
}

int sslrl__mlp_simd_forward(sslrl_mlp *m, const double *X, int n, double *y, int kernel)
{
#if defined(__x86_64__) || defined(__i386__)
    if (kernel == SSLRL__MLP_KERNEL_AVX2) {
        forward_avx2(m, X, n, y);
        return SSLRL_OK;
    }
#endif
    (void)m, (void)X, (void)n, (void)y;
    return SSLRL_EINVAL;
}
