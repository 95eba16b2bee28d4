/* lib/mlp_internal.h - the MLP handle and the Eigen shim (private).
 *
 * Shared by lib/mlp.c (C11) and lib/mlp_eigen.cpp (C++14). The handle is a
 * plain C struct; the shim only reads its sizes and pointers.
 *
 * Batch memory layout: a batch of n activations of layer l is a column-major
 * sizes[l] x n matrix (one sample per column, each sample contiguous), so the
 * caller's row-major n x sizes[0] input is already in that layout.
 */
#ifndef SSLRL_MLP_INTERNAL_H
#define SSLRL_MLP_INTERNAL_H

#include <stddef.h>
#include <stdint.h>

#include "sslrl/mlp.h"

#ifdef __cplusplus
extern "C" {
#endif

struct sslrl_mlp {
    int n_layers;                       /* counting the input layer */
    int sizes[SSLRL_MLP_MAX_LAYERS];
    int max_width;                      /* largest of sizes[] */
    int max_batch;
    int kernel;                         /* SSLRL__MLP_KERNEL_*, of the batched forward */
    size_t n_params;
    size_t w_off[SSLRL_MLP_MAX_LAYERS]; /* W_l at params + w_off[l], l >= 1 */
    size_t b_off[SSLRL_MLP_MAX_LAYERS]; /* b_l at params + b_off[l], l >= 1 */
    double *params;                     /* n_params */
    double *offset;                     /* sizes[0] */
    double *scale;                      /* sizes[0] */

    /* forward scratch, allocated at create */
    double *one;   /* 2 * max_width: one-sample ping-pong; the pair a one-sample batch runs as */
    double *xn;    /* sizes[0] * batch_pad: normalised batch input */
    double *hb[2]; /* max_width * batch_pad each: batch ping-pong */

    /* training state, allocated by the first gradient / train call */
    double *train_buf;  /* activations of every layer + 2 delta buffers */
    size_t train_cap;   /* doubles in train_buf */
    double *grad;       /* n_params: the gradient is computed here */
    double *adam_m;     /* n_params, NULL before the first train call */
    double *adam_v;     /* n_params */
    uint64_t adam_t;    /* Adam steps taken */
};
/* Every double buffer above is 64-byte aligned (see alloc_doubles() in
 * mlp.c); the shim reads caller memory only element by element. */

/* max_batch rounded up to the SIMD forward's block of samples. */
#define SSLRL__MLP_BLOCK 8
#define SSLRL__MLP_BATCH_PAD(n) (((size_t)(n) + SSLRL__MLP_BLOCK - 1) / SSLRL__MLP_BLOCK * SSLRL__MLP_BLOCK)

/* Kernels of the batched forward. EIGEN: the shim below (any shape).
 * AVX2: lib/mlp_simd.c, samples across SIMD lanes, bit-identical to the
 * Eigen one on the shapes sslrl__mlp_simd_ok() accepts, for two samples or
 * more (sslrl_mlp_forward_batch() runs one sample as a pair). */
/* 1 when a and b compute the same function the same way: the same
 * shape, parameters, normalisation and batched kernel. */
int sslrl__mlp_same(const sslrl_mlp *a, const sslrl_mlp *b);
/* 1 when the batched forward gives each sample the same bits at any batch
 * size and place (the SIMD kernels; Eigen's cuts a batch into tiles whose
 * last one may take another product). */
int sslrl__mlp_batch_exact(const sslrl_mlp *m);

enum { SSLRL__MLP_KERNEL_EIGEN = 0, SSLRL__MLP_KERNEL_AVX2 = 1 };

/* Whether every layer of m has a shape on which the SIMD forward sums as
 * Eigen does (<= 64 wide, no tiny product). */
int sslrl__mlp_simd_ok(const sslrl_mlp *m);
/* The faster kernel on this CPU: AVX2 where it runs, else EIGEN. */
int sslrl__mlp_best_kernel(void);
/* The SIMD forward of n (2..max_batch) samples with the given kernel
 * (AVX2; the caller checks that the CPU has it). Returns SSLRL_OK, or
 * SSLRL_EINVAL for a kernel this build lacks. */
int sslrl__mlp_simd_forward(sslrl_mlp *m, const double *X, int n, double *y, int kernel);
/* tanh (sigmoid != 0: the logistic sigmoid) of n values in place. */
void sslrl__mlp_activate(double *a, size_t n, int sigmoid);

/* Doubles of train_buf that sslrl_mlp_eigen_gradient() needs for n samples:
 * sum(sizes) * n for the activations plus 2 * max_width * n for the deltas. */
size_t sslrl_mlp_train_doubles(const sslrl_mlp *m, int n);

/* Batched forward of n (1..max_batch) samples through the handle's scratch
 * memory. Returns SSLRL_OK, or SSLRL_ENOMEM if Eigen failed to allocate
 * (it should not: every product writes into a preallocated map). */
int sslrl_mlp_eigen_forward(sslrl_mlp *m, const double *X, int n, double *y);

/* Forward over n samples storing every layer in m->train_buf (which must
 * hold sslrl_mlp_train_doubles(m, n) doubles), the loss
 * 0.5/n * sum (y - t)^2 into *loss and, when grad is not NULL, its gradient
 * (parameter layout of mlp.h) into grad. Returns SSLRL_OK or SSLRL_ENOMEM. */
int sslrl_mlp_eigen_gradient(sslrl_mlp *m, const double *X, const double *t, int n,
                             double *grad, double *loss);

#ifdef __cplusplus
}
#endif
#endif
