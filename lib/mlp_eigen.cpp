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
// Activations: sslrl__mlp_activate() (lib/mlp_simd.c), the one vectorised
// tanh / sigmoid of every pass (Eigen 3.4 has no vectorised tanh for
// double). The batched forward of the lookahead is lib/mlp_simd.c too; the
// one here serves nets whose shapes that one does not take, and the tests,
// which check that the two agree bit for bit.

// Eigen 3.4's AVX / AVX-512 code trips -Wunused-variable and
// -Wmaybe-uninitialized with GCC 12 (builds with -march=native); those are
// Eigen's, not ours.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-variable"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <Eigen/Core>
#pragma GCC diagnostic pop

#include <algorithm>
#include <cstring>

#include "mlp_internal.h"
#include "sslrl/error.h"

namespace {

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
    sslrl__mlp_activate(out, count, l == m->n_layers - 1);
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
