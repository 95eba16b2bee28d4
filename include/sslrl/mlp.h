/* sslrl/mlp.h - the multi-layer perceptron value function.
 *
 * A fully connected net: sizes[0] inputs, tanh hidden layers, one sigmoid
 * output in (0, 1) read as the expected cost-to-go. Inputs are normalised
 * inside the net: x_n = (x - offset) * scale, per input.
 *
 * Parameter layout (sslrl_mlp_params): for each layer l = 1..L-1 in turn,
 * the weight matrix W_l (sizes[l] rows x sizes[l-1] columns, row-major),
 * then the bias b_l (sizes[l]).
 *
 * A handle holds scratch memory for up to max_batch samples, so a forward
 * pass never allocates; the same handle must not be used from two threads
 * at once (give each thread its own, see sslrl_mlp_clone()). Nothing is
 * shared between handles.
 *
 * The one-sample forward uses libm's tanh and exp; the batched forward and
 * the training passes use a vectorised tanh / sigmoid (lib/mlp_simd.c)
 * accurate to ~1e-15 absolute, so the two agree to 1e-12 (in practice to a
 * few 1e-16). The batched forward runs samples across AVX2 lanes when the
 * CPU has AVX2 (chosen per handle at creation), summing in the order of
 * the Eigen kernels of the default build, so its results are the same
 * bits with or without AVX2. Training is deterministic: the same net, data
 * and options give bit-identical parameters (on one build; a build with
 * -mavx2 / -mfma rounds differently from the default SSE2 one).
 */
#ifndef SSLRL_MLP_H
#define SSLRL_MLP_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SSLRL_MLP_MAX_LAYERS 8   /* counting the input layer */
#define SSLRL_MLP_MAX_WIDTH 1024

typedef struct sslrl_mlp sslrl_mlp;

/* Options of sslrl_mlp_train(): full-batch Adam. */
typedef struct sslrl_mlp_train_opts {
    int epochs;         /* full-batch updates per call */
    double lr;          /* Adam step size */
    double beta1;       /* 0.9 */
    double beta2;       /* 0.999 */
    double l2;          /* weight decay on W (not b), 0 for none */
} sslrl_mlp_train_opts;

/* Default options: 200 epochs, lr 1e-3, Adam betas 0.9 / 0.999, no decay. */
void sslrl_mlp_train_opts_default(sslrl_mlp_train_opts *o);

/* Creates a net. n_sizes in [2, SSLRL_MLP_MAX_LAYERS], each size in
 * [1, SSLRL_MLP_MAX_WIDTH], sizes[n_sizes-1] == 1, max_batch >= 1. Weights
 * are drawn uniform in +-1/sqrt(fan_in) from an sslrl_rng seeded with seed
 * (in parameter order), biases 0, normalisation offset 0 and scale 1: the
 * same seed gives bit-identical parameters. Returns SSLRL_OK and *out,
 * SSLRL_EINVAL or SSLRL_ENOMEM. */
int sslrl_mlp_create(int n_sizes, const int *sizes, int max_batch, uint64_t seed,
                     sslrl_mlp **out);
/* Frees a net; NULL is ignored. */
void sslrl_mlp_destroy(sslrl_mlp *m);
/* A deep copy (parameters, normalisation, optimiser state) with its own
 * scratch memory. Returns SSLRL_OK, SSLRL_EINVAL or SSLRL_ENOMEM. */
int sslrl_mlp_clone(const sslrl_mlp *m, sslrl_mlp **out);
/* Copies parameters and normalisation of src into dst of the same layer
 * sizes (max_batch may differ); dst keeps its own optimiser state. Returns
 * SSLRL_OK, SSLRL_EINVAL (a NULL net) or SSLRL_EMISMATCH (other sizes). */
int sslrl_mlp_copy_params(sslrl_mlp *dst, const sslrl_mlp *src);

/* Number of layers counting the input (n_sizes), and the sizes; 0 for a
 * NULL net or a layer out of range. */
int sslrl_mlp_n_layers(const sslrl_mlp *m);
int sslrl_mlp_size(const sslrl_mlp *m, int layer);
int sslrl_mlp_max_batch(const sslrl_mlp *m);

/* Sets / reads the input normalisation (sizes[0] values each); offset must
 * be finite, scale finite and non-zero. Returns SSLRL_OK or SSLRL_EINVAL
 * (nothing changed). get ignores a NULL net and skips a NULL array. */
int sslrl_mlp_set_normalisation(sslrl_mlp *m, const double *offset, const double *scale);
void sslrl_mlp_get_normalisation(const sslrl_mlp *m, double *offset, double *scale);

/* The flat parameter vector (layout above), owned by the net; 0 / NULL for
 * a NULL net. Writing through sslrl_mlp_params() is allowed. */
size_t sslrl_mlp_n_params(const sslrl_mlp *m);
double *sslrl_mlp_params(sslrl_mlp *m);
const double *sslrl_mlp_params_const(const sslrl_mlp *m);

/* One sample: x has sizes[0] values; writes the output to *y. Plain C,
 * no allocation. Inputs are not checked for finiteness: a NaN input gives
 * a NaN output. Returns SSLRL_OK or SSLRL_EINVAL (a NULL pointer). */
int sslrl_mlp_forward(sslrl_mlp *m, const double *x, double *y);
/* n samples, X row-major n x sizes[0]; writes n outputs to y. Runs the
 * AVX2 forward where it can (above; two samples or more, layers of up to
 * 64), else the Eigen shim; 1 <= n <= max_batch; no allocation (for any
 * layer size).
 * One sample is evaluated as a pair of itself (the products of a batch).
 * Deterministic for a given n, but a sample's output may differ in the last
 * bit (~1e-16) between batch sizes on shapes the AVX2 forward does not take
 * (Eigen picks other product kernels) and from sslrl_mlp_forward(): compare
 * values across the two with a tolerance, not bit for bit. As above, non-finite inputs give
 * non-finite outputs. Returns SSLRL_OK or SSLRL_EINVAL. */
int sslrl_mlp_forward_batch(sslrl_mlp *m, const double *X, int n, double *y);

/* Batch backpropagation: the gradient of loss = 0.5/n * sum_i (y_i - t_i)^2
 * with respect to every parameter (layout above) into grad (n_params
 * values), and the loss into *loss (may be NULL). Any n >= 1; X and t must
 * be finite. Training memory (all activations of n samples) is a buffer
 * kept in the handle that grows to the largest n seen, so the first call
 * and calls with a larger n allocate; the net itself is not changed.
 * Returns SSLRL_OK, SSLRL_EINVAL or SSLRL_ENOMEM. */
int sslrl_mlp_gradient(sslrl_mlp *m, const double *X, const double *t, int n,
                       double *grad, double *loss);

/* Full-batch training on (X, t): opts->epochs Adam steps on the loss above
 * (epsilon 1e-8, bias-corrected moments). With l2 > 0 each step's gradient
 * gets l2 * W added for the weights (not the biases), i.e. the loss
 * + l2/2 * sum W^2. The Adam moments and step count persist in the handle
 * across calls (allocated by the first call; 2 x 50 epochs == 100 epochs).
 * Writes the data loss (without the l2 term) at the parameters after the
 * last step to *loss (may be NULL); epochs == 0 only computes it. Options
 * must satisfy epochs >= 0, lr > 0, beta1 and beta2 in [0, 1), l2 >= 0, all
 * finite; X and t finite. Returns SSLRL_OK, SSLRL_EINVAL (nothing changed)
 * or SSLRL_ENOMEM. */
int sslrl_mlp_train(sslrl_mlp *m, const double *X, const double *t, int n,
                    const sslrl_mlp_train_opts *opts, double *loss);

#ifdef __cplusplus
}
#endif
#endif
