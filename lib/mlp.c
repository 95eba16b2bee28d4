/* The MLP value function: creation, one-sample forward, training (Adam).
 * The batched forward is in mlp_simd.c (mlp_eigen.cpp for shapes it does
 * not take), the backward pass in mlp_eigen.cpp. */
#include "sslrl/mlp.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "mlp_internal.h"
#include "sslrl/error.h"
#include "sslrl/rng.h"

#define ADAM_EPS 1e-8

void sslrl_mlp_train_opts_default(sslrl_mlp_train_opts *o)
{
    if (!o)
        return;
    o->epochs = 200;
    o->lr = 1e-3;
    o->beta1 = 0.9;
    o->beta2 = 0.999;
    o->l2 = 0.0;
}

/* a * b zeroed doubles, 64-byte aligned; NULL on overflow or failure.
 * Every buffer Eigen reads or writes comes from here: with AVX, Eigen's
 * loops peel differently on 16- and 32-byte aligned data, which changes
 * the rounding of sums; one fixed alignment keeps the results bit-identical
 * from handle to handle and from run to run. */
#define BUF_ALIGN 64
static double *alloc_doubles(size_t a, size_t b)
{
    if (a == 0 || b == 0)
        a = b = 1;
    if (a > (SIZE_MAX - BUF_ALIGN) / sizeof(double) / b)
        return NULL;
    size_t bytes = (a * b * sizeof(double) + BUF_ALIGN - 1) / BUF_ALIGN * BUF_ALIGN;
    double *p = aligned_alloc(BUF_ALIGN, bytes);
    if (p)
        memset(p, 0, bytes);
    return p;
}

static int shape_ok(int n_sizes, const int *sizes)
{
    if (!sizes || n_sizes < 2 || n_sizes > SSLRL_MLP_MAX_LAYERS)
        return 0;
    for (int i = 0; i < n_sizes; i++)
        if (sizes[i] < 1 || sizes[i] > SSLRL_MLP_MAX_WIDTH)
            return 0;
    return sizes[n_sizes - 1] == 1;
}

void sslrl_mlp_destroy(sslrl_mlp *m)
{
    if (!m)
        return;
    free(m->params);
    free(m->offset);
    free(m->scale);
    free(m->one);
    free(m->xn);
    free(m->hb[0]);
    free(m->hb[1]);
    free(m->train_buf);
    free(m->adam_m);
    free(m->adam_v);
    free(m->grad);
    free(m);
}

/* A net of the given shape with zero parameters, offset 0, scale 1. */
static int mlp_alloc(int n_sizes, const int *sizes, int max_batch, sslrl_mlp **out)
{
    sslrl_mlp *m = calloc(1, sizeof *m);
    if (!m)
        return SSLRL_ENOMEM;
    m->n_layers = n_sizes;
    m->max_batch = max_batch;
    size_t np = 0;
    for (int l = 0; l < n_sizes; l++) {
        m->sizes[l] = sizes[l];
        if (sizes[l] > m->max_width)
            m->max_width = sizes[l];
        if (l > 0) {
            m->w_off[l] = np;
            np += (size_t)sizes[l] * (size_t)sizes[l - 1];
            m->b_off[l] = np;
            np += (size_t)sizes[l];
        }
    }
    m->n_params = np;
    m->params = alloc_doubles(np, 1);
    m->offset = alloc_doubles((size_t)sizes[0], 1);
    m->scale = alloc_doubles((size_t)sizes[0], 1);
    m->one = alloc_doubles(2, (size_t)m->max_width);
    m->xn = alloc_doubles((size_t)sizes[0], SSLRL__MLP_BATCH_PAD(max_batch));
    m->hb[0] = alloc_doubles((size_t)m->max_width, SSLRL__MLP_BATCH_PAD(max_batch));
    m->hb[1] = alloc_doubles((size_t)m->max_width, SSLRL__MLP_BATCH_PAD(max_batch));
    if (!m->params || !m->offset || !m->scale || !m->one || !m->xn || !m->hb[0] || !m->hb[1]) {
        sslrl_mlp_destroy(m);
        return SSLRL_ENOMEM;
    }
    for (int i = 0; i < sizes[0]; i++)
        m->scale[i] = 1.0;
    m->kernel = sslrl__mlp_simd_ok(m) ? sslrl__mlp_best_kernel() : SSLRL__MLP_KERNEL_EIGEN;
    *out = m;
    return SSLRL_OK;
}

int sslrl_mlp_create(int n_sizes, const int *sizes, int max_batch, uint64_t seed,
                     sslrl_mlp **out)
{
    if (!out || !shape_ok(n_sizes, sizes) || max_batch < 1)
        return SSLRL_EINVAL;
    sslrl_mlp *m;
    int rc = mlp_alloc(n_sizes, sizes, max_batch, &m);
    if (rc != SSLRL_OK)
        return rc;
    sslrl_rng rng;
    sslrl_rng_seed(&rng, seed);
    for (int l = 1; l < n_sizes; l++) {
        double r = 1.0 / sqrt((double)sizes[l - 1]);
        size_t nw = (size_t)sizes[l] * (size_t)sizes[l - 1];
        double *w = m->params + m->w_off[l];
        for (size_t i = 0; i < nw; i++)
            w[i] = sslrl_rng_range(&rng, -r, r);
        /* biases stay 0 */
    }
    *out = m;
    return SSLRL_OK;
}

static double *dup_doubles(const double *src, size_t n)
{
    double *d = alloc_doubles(n, 1);
    if (d)
        memcpy(d, src, n * sizeof *d);
    return d;
}

int sslrl_mlp_clone(const sslrl_mlp *m, sslrl_mlp **out)
{
    if (!m || !out)
        return SSLRL_EINVAL;
    sslrl_mlp *c;
    int rc = mlp_alloc(m->n_layers, m->sizes, m->max_batch, &c);
    if (rc != SSLRL_OK)
        return rc;
    memcpy(c->params, m->params, m->n_params * sizeof *m->params);
    memcpy(c->offset, m->offset, (size_t)m->sizes[0] * sizeof *m->offset);
    memcpy(c->scale, m->scale, (size_t)m->sizes[0] * sizeof *m->scale);
    if (m->adam_m) {
        c->adam_m = dup_doubles(m->adam_m, m->n_params);
        c->adam_v = dup_doubles(m->adam_v, m->n_params);
        if (!c->adam_m || !c->adam_v) {
            sslrl_mlp_destroy(c);
            return SSLRL_ENOMEM;
        }
    }
    c->adam_t = m->adam_t;
    *out = c;
    return SSLRL_OK;
}

int sslrl_mlp_copy_params(sslrl_mlp *dst, const sslrl_mlp *src)
{
    if (!dst || !src)
        return SSLRL_EINVAL;
    if (dst->n_layers != src->n_layers)
        return SSLRL_EMISMATCH;
    for (int l = 0; l < src->n_layers; l++)
        if (dst->sizes[l] != src->sizes[l])
            return SSLRL_EMISMATCH;
    if (dst == src)
        return SSLRL_OK;
    memcpy(dst->params, src->params, src->n_params * sizeof *src->params);
    memcpy(dst->offset, src->offset, (size_t)src->sizes[0] * sizeof *src->offset);
    memcpy(dst->scale, src->scale, (size_t)src->sizes[0] * sizeof *src->scale);
    return SSLRL_OK;
}

int sslrl__mlp_batch_exact(const sslrl_mlp *m)
{
    return m->kernel != SSLRL__MLP_KERNEL_EIGEN;
}

int sslrl__mlp_same(const sslrl_mlp *a, const sslrl_mlp *b)
{
    if (a == b)
        return 1;
    if (a->n_layers != b->n_layers || a->kernel != b->kernel || a->n_params != b->n_params ||
        memcmp(a->sizes, b->sizes, sizeof a->sizes) != 0)
        return 0;
    const size_t nin = (size_t)a->sizes[0];
    return memcmp(a->params, b->params, a->n_params * sizeof *a->params) == 0 &&
           memcmp(a->offset, b->offset, nin * sizeof *a->offset) == 0 &&
           memcmp(a->scale, b->scale, nin * sizeof *a->scale) == 0;
}

int sslrl_mlp_n_layers(const sslrl_mlp *m)
{
    return m ? m->n_layers : 0;
}

int sslrl_mlp_size(const sslrl_mlp *m, int layer)
{
    if (!m || layer < 0 || layer >= m->n_layers)
        return 0;
    return m->sizes[layer];
}

int sslrl_mlp_max_batch(const sslrl_mlp *m)
{
    return m ? m->max_batch : 0;
}

int sslrl_mlp_set_normalisation(sslrl_mlp *m, const double *offset, const double *scale)
{
    if (!m || !offset || !scale)
        return SSLRL_EINVAL;
    for (int i = 0; i < m->sizes[0]; i++)
        if (!isfinite(offset[i]) || !isfinite(scale[i]) || scale[i] == 0.0)
            return SSLRL_EINVAL;
    memcpy(m->offset, offset, (size_t)m->sizes[0] * sizeof *offset);
    memcpy(m->scale, scale, (size_t)m->sizes[0] * sizeof *scale);
    return SSLRL_OK;
}

void sslrl_mlp_get_normalisation(const sslrl_mlp *m, double *offset, double *scale)
{
    if (!m)
        return;
    if (offset)
        memcpy(offset, m->offset, (size_t)m->sizes[0] * sizeof *offset);
    if (scale)
        memcpy(scale, m->scale, (size_t)m->sizes[0] * sizeof *scale);
}

size_t sslrl_mlp_n_params(const sslrl_mlp *m)
{
    return m ? m->n_params : 0;
}

double *sslrl_mlp_params(sslrl_mlp *m)
{
    return m ? m->params : NULL;
}

const double *sslrl_mlp_params_const(const sslrl_mlp *m)
{
    return m ? m->params : NULL;
}

int sslrl_mlp_forward(sslrl_mlp *m, const double *x, double *y)
{
    if (!m || !x || !y)
        return SSLRL_EINVAL;
    double *a = m->one, *z = m->one + m->max_width;
    for (int i = 0; i < m->sizes[0]; i++)
        a[i] = (x[i] - m->offset[i]) * m->scale[i];
    const int L = m->n_layers;
    for (int l = 1; l < L; l++) {
        const int in = m->sizes[l - 1], out = m->sizes[l];
        const double *w = m->params + m->w_off[l];
        const double *b = m->params + m->b_off[l];
        for (int r = 0; r < out; r++) {
            const double *wr = w + (size_t)r * (size_t)in;
            double s = 0.0;
            for (int c = 0; c < in; c++)
                s += wr[c] * a[c];
            s += b[r];
            z[r] = l < L - 1 ? tanh(s) : 1.0 / (1.0 + exp(-s));
        }
        double *t = a;
        a = z;
        z = t;
    }
    *y = a[0];
    return SSLRL_OK;
}

int sslrl_mlp_forward_batch(sslrl_mlp *m, const double *X, int n, double *y)
{
    if (!m || !X || !y || n < 1 || n > m->max_batch)
        return SSLRL_EINVAL;
    if (n == 1) {
        /* As a pair of the same sample: the product kernels of a batch,
         * not Eigen's matrix-vector ones, so the bits a batch gives it
         * (any batch with the SIMD kernels; with Eigen's, a batch whose
         * last tile of columns is one or two wide sums those in another
         * order: sslrl__mlp_batch_exact). */
        const int nin = m->sizes[0];
        double y2[2];
        memcpy(m->one, X, (size_t)nin * sizeof *X);
        memcpy(m->one + nin, X, (size_t)nin * sizeof *X);
        int rc = m->kernel == SSLRL__MLP_KERNEL_EIGEN ? sslrl_mlp_eigen_forward(m, m->one, 2, y2)
                                                      : sslrl__mlp_simd_forward(m, m->one, 2, y2, m->kernel);
        y[0] = y2[0];
        return rc;
    }
    if (m->kernel == SSLRL__MLP_KERNEL_EIGEN)
        return sslrl_mlp_eigen_forward(m, X, n, y);
    return sslrl__mlp_simd_forward(m, X, n, y, m->kernel);
}

size_t sslrl_mlp_train_doubles(const sslrl_mlp *m, int n)
{
    size_t per = 2 * (size_t)m->max_width;
    for (int l = 0; l < m->n_layers; l++)
        per += (size_t)m->sizes[l];
    return per * (size_t)n;
}

/* Makes train_buf hold n samples; checks the data. */
static int prepare_batch(sslrl_mlp *m, const double *X, const double *t, int n)
{
    size_t nx = (size_t)n * (size_t)m->sizes[0];
    for (size_t i = 0; i < nx; i++)
        if (!isfinite(X[i]))
            return SSLRL_EINVAL;
    for (int i = 0; i < n; i++)
        if (!isfinite(t[i]))
            return SSLRL_EINVAL;
    size_t per = sslrl_mlp_train_doubles(m, 1);
    if ((size_t)n > SIZE_MAX / sizeof(double) / per)
        return SSLRL_ENOMEM;
    size_t need = per * (size_t)n;
    if (need > m->train_cap) {
        double *b = alloc_doubles(need, 1);
        if (!b)
            return SSLRL_ENOMEM;
        free(m->train_buf);
        m->train_buf = b;
        m->train_cap = need;
    }
    if (!m->grad && !(m->grad = alloc_doubles(m->n_params, 1)))
        return SSLRL_ENOMEM;
    return SSLRL_OK;
}

int sslrl_mlp_gradient(sslrl_mlp *m, const double *X, const double *t, int n,
                       double *grad, double *loss)
{
    if (!m || !X || !t || !grad || n < 1)
        return SSLRL_EINVAL;
    int rc = prepare_batch(m, X, t, n);
    if (rc != SSLRL_OK)
        return rc;
    double l;
    rc = sslrl_mlp_eigen_gradient(m, X, t, n, m->grad, &l);
    if (rc != SSLRL_OK)
        return rc;
    memcpy(grad, m->grad, m->n_params * sizeof *grad);
    if (loss)
        *loss = l;
    return SSLRL_OK;
}

static int opts_ok(const sslrl_mlp_train_opts *o)
{
    return o->epochs >= 0 && isfinite(o->lr) && o->lr > 0.0 &&
           isfinite(o->beta1) && o->beta1 >= 0.0 && o->beta1 < 1.0 &&
           isfinite(o->beta2) && o->beta2 >= 0.0 && o->beta2 < 1.0 &&
           isfinite(o->l2) && o->l2 >= 0.0;
}

int sslrl_mlp_train(sslrl_mlp *m, const double *X, const double *t, int n,
                    const sslrl_mlp_train_opts *opts, double *loss)
{
    if (!m || !X || !t || !opts || n < 1 || !opts_ok(opts))
        return SSLRL_EINVAL;
    int rc = prepare_batch(m, X, t, n);
    if (rc != SSLRL_OK)
        return rc;
    if (!m->adam_m) {
        m->adam_m = alloc_doubles(m->n_params, 1);
        m->adam_v = alloc_doubles(m->n_params, 1);
        if (!m->adam_m || !m->adam_v) {
            free(m->adam_m);
            free(m->adam_v);
            m->adam_m = m->adam_v = NULL;
            return SSLRL_ENOMEM;
        }
    }
    const double b1 = opts->beta1, b2 = opts->beta2;
    double *p = m->params, *g = m->grad, *mm = m->adam_m, *vv = m->adam_v;
    double l;
    for (int e = 0; e < opts->epochs; e++) {
        rc = sslrl_mlp_eigen_gradient(m, X, t, n, g, &l);
        if (rc != SSLRL_OK)
            return rc;
        if (opts->l2 > 0.0) {
            for (int k = 1; k < m->n_layers; k++) {
                size_t nw = (size_t)m->sizes[k] * (size_t)m->sizes[k - 1];
                const double *w = p + m->w_off[k];
                double *gw = g + m->w_off[k];
                for (size_t i = 0; i < nw; i++)
                    gw[i] += opts->l2 * w[i];
            }
        }
        m->adam_t++;
        const double c1 = 1.0 - pow(b1, (double)m->adam_t);
        const double c2 = 1.0 - pow(b2, (double)m->adam_t);
        for (size_t i = 0; i < m->n_params; i++) {
            mm[i] = b1 * mm[i] + (1.0 - b1) * g[i];
            vv[i] = b2 * vv[i] + (1.0 - b2) * g[i] * g[i];
            const double mh = mm[i] / c1, vh = vv[i] / c2;
            p[i] -= opts->lr * mh / (sqrt(vh) + ADAM_EPS);
        }
    }
    rc = sslrl_mlp_eigen_gradient(m, X, t, n, NULL, &l);
    if (rc == SSLRL_OK && loss)
        *loss = l;
    return rc;
}
