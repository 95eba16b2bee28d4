// lib/mlp_eigen.cpp - the batched MLP forward and backward pass with Eigen.
//
// The only C++ of sslrl. Every matrix is an Eigen::Map over memory owned by
// the C handle (lib/mlp_internal.h); products are written with noalias()
// into those maps. Samples are columns. The forward pass never allocates,
// whatever the layer sizes (see add_product()); the backward pass is off
// the hot path, and Eigen may allocate packing space there for large
// batches (a failure comes back as SSLRL_ENOMEM, never as an exception).
//
// Each layer first writes its bias into the output, accumulates the product
// onto it, then applies the activation as a separate pass (fused into one
// expression with the bias add, Eigen falls back to scalar code).
//
// Activations. Eigen 3.4 has no vectorised tanh for double (it calls
// std::tanh per coefficient, ~10 ns each here), and its vectorised exp is
// too slow to build one on (~4 ns); the hidden-layer tanh is the largest
// cost after the products. So the activations use their own SIMD kernel:
//   e^w = 2^k * e^r,  k = round(w / ln 2),  |r| <= ln(2) / 2,
//   e^r = N(r) / N(-r), N the [5/5] Pade numerator of exp (relative error
//         < 1e-15 on that range),
//   tanh(x) = (e^2x - 1) / (e^2x + 1) = (2^k N - D) / (2^k N + D),
//   sigmoid(z) = 1 / (1 + e^-z) = D / (D + 2^k N),
// with D = N(-r): one division per value. The absolute error is below 1e-15
// (tests compare against the libm one-sample forward at 1e-12). No fused
// multiply-add (and the build has -ffp-contract=off), so SSE2 and AVX2
// builds give the same activations, and every value goes through the same
// vector code (a partial last vector is padded): an activation does not
// depend on its place in the batch. (The products may: Eigen uses another
// kernel for n = 1, which can change the last bit.) Other architectures
// use libm.

// Eigen 3.4's AVX / AVX-512 code trips -Wunused-variable and
// -Wmaybe-uninitialized with GCC 12 (builds with -march=native); those are
// Eigen's, not ours.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-variable"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <Eigen/Core>
#pragma GCC diagnostic pop

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#if defined(__AVX2__)
#include <immintrin.h>
#elif defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "mlp_internal.h"
#include "sslrl/error.h"

namespace {

// ---- activations -----------------------------------------------------------

const double kLog2e = 1.4426950408889634074;
const double kLn2Hi = 6.93147180369123816490e-01; // ln 2 split in two parts
const double kLn2Lo = 1.90821492927058770002e-10;
const double kMagic = 6755399441055744.0;         // 1.5 * 2^52: round to integer
// [5/5] Pade numerator of exp: 1 + r/2 + r^2/9 + r^3/72 + r^4/1008 + r^5/30240,
// split into its even part E(r^2) and odd part r * O(r^2).
const double kE1 = 1.0 / 9.0, kE2 = 1.0 / 1008.0;
const double kO0 = 0.5, kO1 = 1.0 / 72.0, kO2 = 1.0 / 30240.0;

#if defined(__AVX2__) || defined(__SSE2__)
#if defined(__AVX2__)
typedef __m256d V;
const int kW = 4;
inline V vset(double a) { return _mm256_set1_pd(a); }
inline V vload(const double *p) { return _mm256_loadu_pd(p); }
inline void vstore(double *p, V a) { _mm256_storeu_pd(p, a); }
inline V vadd(V a, V b) { return _mm256_add_pd(a, b); }
inline V vsub(V a, V b) { return _mm256_sub_pd(a, b); }
inline V vmul(V a, V b) { return _mm256_mul_pd(a, b); }
inline V vdiv(V a, V b) { return _mm256_div_pd(a, b); }
inline V vmin(V a, V b) { return _mm256_min_pd(a, b); }
inline V vmax(V a, V b) { return _mm256_max_pd(a, b); }
// 2^k for y = k + kMagic (k a small integer stored in y's low mantissa bits).
inline V vpow2(V y)
{
    __m256i k = _mm256_sub_epi64(_mm256_castpd_si256(y), _mm256_castpd_si256(vset(kMagic)));
    return _mm256_castsi256_pd(_mm256_slli_epi64(_mm256_add_epi64(k, _mm256_set1_epi64x(1023)), 52));
}
#else
typedef __m128d V;
const int kW = 2;
inline V vset(double a) { return _mm_set1_pd(a); }
inline V vload(const double *p) { return _mm_loadu_pd(p); }
inline void vstore(double *p, V a) { _mm_storeu_pd(p, a); }
inline V vadd(V a, V b) { return _mm_add_pd(a, b); }
inline V vsub(V a, V b) { return _mm_sub_pd(a, b); }
inline V vmul(V a, V b) { return _mm_mul_pd(a, b); }
inline V vdiv(V a, V b) { return _mm_div_pd(a, b); }
inline V vmin(V a, V b) { return _mm_min_pd(a, b); }
inline V vmax(V a, V b) { return _mm_max_pd(a, b); }
inline V vpow2(V y)
{
    __m128i k = _mm_sub_epi64(_mm_castpd_si128(y), _mm_castpd_si128(vset(kMagic)));
    return _mm_castsi128_pd(_mm_slli_epi64(_mm_add_epi64(k, _mm_set1_epi64x(1023)), 52));
}
#endif

// e^w = sn / d for w clamped to [-lim, lim]; NaN stays NaN (min / max
// return their second operand when one is NaN).
inline void vexp_parts(V w, double lim, V *sn, V *d)
{
    w = vmax(vset(-lim), vmin(vset(lim), w));
    const V y = vadd(vmul(w, vset(kLog2e)), vset(kMagic));
    const V kd = vsub(y, vset(kMagic));
    V r = vsub(w, vmul(kd, vset(kLn2Hi)));
    r = vsub(r, vmul(kd, vset(kLn2Lo)));
    const V r2 = vmul(r, r);
    const V e = vadd(vmul(vadd(vmul(r2, vset(kE2)), vset(kE1)), r2), vset(1.0));
    const V o = vmul(r, vadd(vmul(vadd(vmul(r2, vset(kO2)), vset(kO1)), r2), vset(kO0)));
    *sn = vmul(vpow2(y), vadd(e, o));
    *d = vsub(e, o);
}

// tanh(x): e^2x with 2x in [-40, 40] (tanh is +-1 to double precision
// beyond |x| = 19.1).
inline V vtanh(V x)
{
    V sn, d;
    vexp_parts(vadd(x, x), 40.0, &sn, &d);
    return vdiv(vsub(sn, d), vadd(sn, d));
}

// sigmoid(z) = 1 / (1 + e^-z), -z in [-708, 708] (2^k stays a normal number).
inline V vsigmoid(V z)
{
    V sn, d;
    vexp_parts(vsub(vset(0.0), z), 708.0, &sn, &d);
    return vdiv(d, vadd(d, sn));
}

template <V (*F)(V)>
void apply(double *a, size_t n)
{
    size_t i = 0;
    for (; i + kW <= n; i += kW)
        vstore(a + i, F(vload(a + i)));
    if (i < n) {
        double tail[kW] = { 0.0 };
        std::memcpy(tail, a + i, (n - i) * sizeof *a);
        vstore(tail, F(vload(tail)));
        std::memcpy(a + i, tail, (n - i) * sizeof *a);
    }
}

void tanh_inplace(double *a, size_t n) { apply<vtanh>(a, n); }
void sigmoid_inplace(double *a, size_t n) { apply<vsigmoid>(a, n); }

#else // no SIMD kernel for this architecture: libm

void tanh_inplace(double *a, size_t n)
{
    for (size_t i = 0; i < n; i++)
        a[i] = std::tanh(a[i]);
}

void sigmoid_inplace(double *a, size_t n)
{
    for (size_t i = 0; i < n; i++)
        a[i] = 1.0 / (1.0 + std::exp(-a[i]));
}
#endif

// ---- layers ------------------------------------------------------------------

typedef Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> RowMat;
typedef Eigen::Map<const RowMat> ConstW;
typedef Eigen::Map<RowMat> MutW;
typedef Eigen::Map<const Eigen::VectorXd> ConstVec;
typedef Eigen::Map<Eigen::VectorXd> MutVec;
typedef Eigen::Map<const Eigen::MatrixXd> ConstMat;
typedef Eigen::Map<Eigen::MatrixXd> MutMat;

ConstW weights(const sslrl_mlp *m, int l)
{
    return ConstW(m->params + m->w_off[l], m->sizes[l], m->sizes[l - 1]);
}

ConstVec bias(const sslrl_mlp *m, int l)
{
    return ConstVec(m->params + m->b_off[l], m->sizes[l]);
}

// A0 = (X - offset) .* scale, per input row.
void normalise(const sslrl_mlp *m, const double *X, int n, MutMat A0)
{
    ConstMat Xm(X, m->sizes[0], n);
    ConstVec off(m->offset, m->sizes[0]);
    ConstVec sc(m->scale, m->sizes[0]);
    A0.noalias() = Xm;
    A0.colwise() -= off;
    A0.array().colwise() *= sc.array();
}

// A += W * P in tiles, so that Eigen's packing buffers stay on the stack:
// Eigen takes them from the stack up to EIGEN_STACK_ALLOCATION_LIMIT
// (128 KiB) and from the heap beyond. A tile is at most kTileRows x
// kTileDepth of W (32 KiB packed) times depth x cols of P with
// depth * cols <= kTileElems (128 KiB packed). The layers of a value net
// are a single tile along rows and depth.
const int kTileRows = 64, kTileDepth = 64, kTileElems = 16384;

void add_product(const ConstW &W, const ConstMat &P, MutMat &A)
{
    const int rows = (int)W.rows(), depth = (int)W.cols(), cols = (int)P.cols();
    const int tile_cols = kTileElems / std::min(depth, kTileDepth);
    for (int c0 = 0; c0 < cols; c0 += tile_cols) {
        const int nc = std::min(tile_cols, cols - c0);
        for (int r0 = 0; r0 < rows; r0 += kTileRows) {
            const int nr = std::min(kTileRows, rows - r0);
            for (int k0 = 0; k0 < depth; k0 += kTileDepth) {
                const int nk = std::min(kTileDepth, depth - k0);
                A.block(r0, c0, nr, nc).noalias() +=
                    W.block(r0, k0, nr, nk) * P.block(k0, c0, nk, nc);
            }
        }
    }
}

// out = act(W_l * prev + b_l): tanh for hidden layers, sigmoid for the last.
void layer(const sslrl_mlp *m, int l, const double *prev, int n, double *out)
{
    ConstMat P(prev, m->sizes[l - 1], n);
    MutMat A(out, m->sizes[l], n);
    A.colwise() = bias(m, l);
    add_product(weights(m, l), P, A);
    const size_t count = (size_t)m->sizes[l] * (size_t)n;
    if (l < m->n_layers - 1)
        tanh_inplace(out, count);
    else
        sigmoid_inplace(out, count);
}

} // namespace

extern "C" int sslrl_mlp_eigen_forward(sslrl_mlp *m, const double *X, int n, double *y)
{
    try {
        normalise(m, X, n, MutMat(m->xn, m->sizes[0], n));
        const int L = m->n_layers;
        const double *prev = m->xn;
        for (int l = 1; l < L; l++) {
            double *dst = m->hb[l & 1];
            layer(m, l, prev, n, dst);
            prev = dst;
        }
        // the output goes through our own (aligned) buffer too, see mlp.c
        std::memcpy(y, prev, (size_t)n * sizeof *y);
        return SSLRL_OK;
    } catch (...) {
        return SSLRL_ENOMEM;
    }
}

extern "C" int sslrl_mlp_eigen_gradient(sslrl_mlp *m, const double *X, const double *t,
                                        int n, double *grad, double *loss)
{
    try {
        const int L = m->n_layers;
        double *act[SSLRL_MLP_MAX_LAYERS];
        double *p = m->train_buf;
        for (int l = 0; l < L; l++) {
            act[l] = p;
            p += (size_t)m->sizes[l] * (size_t)n;
        }
        double *dbuf[2] = { p, p + (size_t)m->max_width * (size_t)n };

        MutMat A0(act[0], m->sizes[0], n);
        normalise(m, X, n, A0);
        for (int l = 1; l < L; l++)
            layer(m, l, act[l - 1], n, act[l]);

        Eigen::Map<const Eigen::RowVectorXd> y(act[L - 1], n);
        Eigen::Map<const Eigen::RowVectorXd> tv(t, n);
        Eigen::Map<Eigen::RowVectorXd> delta(dbuf[0], n);
        delta = y - tv;
        *loss = 0.5 * delta.squaredNorm() / n;
        if (!grad)
            return SSLRL_OK;

        // dL/dz of the output: (y - t) / n * y * (1 - y).
        delta.array() *= y.array() * (1.0 - y.array()) / (double)n;
        int cur = 0;
        for (int l = L - 1; l >= 1; l--) {
            MutMat D(dbuf[cur], m->sizes[l], n);
            ConstMat Aprev(act[l - 1], m->sizes[l - 1], n);
            MutW gW(grad + m->w_off[l], m->sizes[l], m->sizes[l - 1]);
            MutVec gb(grad + m->b_off[l], m->sizes[l]);
            gW.noalias() = D * Aprev.transpose();
            gb.noalias() = D.rowwise().sum();
            if (l > 1) {
                MutMat Dprev(dbuf[cur ^ 1], m->sizes[l - 1], n);
                Dprev.noalias() = weights(m, l).transpose() * D;
                Dprev.array() *= 1.0 - Aprev.array().square();
                cur ^= 1;
            }
        }
        return SSLRL_OK;
    } catch (...) {
        return SSLRL_ENOMEM;
    }
}
