/* Calibration of predicted against realised cost-to-go (calib.h). */
#include "calib.h"
#include "tool_common.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

void calib_init(calib *c, double gamma)
{
    memset(c, 0, sizeof *c);
    c->gamma = gamma;
}

void calib_free(calib *c)
{
    free(c->pred);
    free(c->real);
    free(c->episode);
    free(c->step);
    free(c->left);
    free(c->goal);
    memset(c, 0, sizeof *c);
}

static int grow(calib *c, size_t need)
{
    if (need <= c->cap)
        return 0;
    size_t cap = c->cap ? c->cap : 4096;
    while (cap < need)
        cap *= 2;
    if (tool_resize(&c->pred, cap * sizeof *c->pred) || tool_resize(&c->real, cap * sizeof *c->real) ||
        tool_resize(&c->episode, cap * sizeof *c->episode) || tool_resize(&c->step, cap * sizeof *c->step) ||
        tool_resize(&c->left, cap * sizeof *c->left) || tool_resize(&c->goal, cap * sizeof *c->goal))
        return -1;
    c->cap = cap;
    return 0;
}

int calib_add_episode(calib *c, long episode, const double *values, int steps, sslrl_outcome o)
{
    if (steps <= 0)
        return 0;
    if (grow(c, c->n + (size_t)steps) != 0)
        return -1;
    /* backwards from the terminal cost: decisions 0 .. steps-2 lead to live
     * states (0.01 each, discounted), the last one to the terminal state */
    double real = sslrl_experiment_cost(o);
    for (int t = steps - 1; t >= 0; t--) {
        size_t i = c->n + (size_t)t;
        c->pred[i] = values[t];
        c->real[i] = real;
        c->episode[i] = episode;
        c->step[i] = t;
        c->left[i] = steps - t;
        c->goal[i] = o == SSLRL_OUTCOME_GOAL;
        real = sslrl_experiment_cost(SSLRL_OUTCOME_NONE) + c->gamma * real;
    }
    c->n += (size_t)steps;
    c->n_start++;
    return 0;
}

typedef struct keyed {
    double v;
    size_t i;
} keyed;

static int cmp_keyed(const void *a, const void *b)
{
    const keyed *x = a, *y = b;
    if (x->v != y->v)
        return x->v < y->v ? -1 : 1;
    return x->i < y->i ? -1 : x->i > y->i;
}

/* Ranks (1-based, ties averaged) of v[0..n-1] into rank. */
static int ranks(const double *v, size_t n, double *rank)
{
    keyed *k = malloc(n * sizeof *k);
    if (!k)
        return -1;
    for (size_t i = 0; i < n; i++)
        k[i] = (keyed){v[i], i};
    qsort(k, n, sizeof *k, cmp_keyed);
    for (size_t a = 0; a < n;) {
        size_t b = a;
        while (b + 1 < n && k[b + 1].v == k[a].v)
            b++;
        double r = 0.5 * (double)(a + b) + 1.0;
        for (size_t j = a; j <= b; j++)
            rank[k[j].i] = r;
        a = b + 1;
    }
    free(k);
    return 0;
}

static double pearson(const double *x, const double *y, size_t n)
{
    double mx = 0, my = 0;
    for (size_t i = 0; i < n; i++) {
        mx += x[i];
        my += y[i];
    }
    mx /= (double)n;
    my /= (double)n;
    double sxy = 0, sxx = 0, syy = 0;
    for (size_t i = 0; i < n; i++) {
        sxy += (x[i] - mx) * (y[i] - my);
        sxx += (x[i] - mx) * (x[i] - mx);
        syy += (y[i] - my) * (y[i] - my);
    }
    return sxx > 0 && syy > 0 ? sxy / sqrt(sxx * syy) : 0.0;
}

/* Spearman's rank correlation of x and y; NAN out of memory. */
static double spearman(const double *x, const double *y, size_t n)
{
    double *rx = malloc(n * sizeof *rx), *ry = malloc(n * sizeof *ry);
    double r = NAN;
    if (rx && ry && ranks(x, n, rx) == 0 && ranks(y, n, ry) == 0)
        r = pearson(rx, ry, n);
    free(rx);
    free(ry);
    return r;
}

static double sd(const double *x, size_t n)
{
    double m = 0, s = 0;
    for (size_t i = 0; i < n; i++)
        m += x[i];
    m /= (double)n;
    for (size_t i = 0; i < n; i++)
        s += (x[i] - m) * (x[i] - m);
    return n > 1 ? sqrt(s / (double)(n - 1)) : 0.0;
}

/* The whole-set figures: means, bias, equal-count bins and ECE, Spearman. */
static int summarise_all(const calib *c, calib_summary *s)
{
    size_t n = c->n;
    keyed *k = malloc(n * sizeof *k);
    if (!k)
        return -1;
    for (size_t i = 0; i < n; i++) {
        s->mean_pred += c->pred[i];
        s->mean_real += c->real[i];
        k[i] = (keyed){c->pred[i], i};
    }
    s->mean_pred /= (double)n;
    s->mean_real /= (double)n;
    s->bias = s->mean_pred - s->mean_real;
    /* cluster-robust standard error of the bias: one cluster an episode
     * (its decisions were added together) */
    double ss = 0, run = 0;
    size_t runs = 0, len = 0;
    for (size_t i = 0; i <= n; i++) {
        if (i == n || (i > 0 && c->episode[i] != c->episode[i - 1])) {
            ss += (run - s->bias * (double)len) * (run - s->bias * (double)len);
            runs++;
            run = 0;
            len = 0;
            if (i == n)
                break;
        }
        run += c->pred[i] - c->real[i];
        len++;
    }
    s->bias_se = runs > 1 ? sqrt(ss * (double)runs / (double)(runs - 1)) / (double)n : 0.0;
    qsort(k, n, sizeof *k, cmp_keyed);
    for (int b = 0; b < CALIB_BINS; b++) {
        size_t from = n * (size_t)b / CALIB_BINS, to = n * (size_t)(b + 1) / CALIB_BINS;
        double sp = 0, sr = 0;
        for (size_t j = from; j < to; j++) {
            sp += c->pred[k[j].i];
            sr += c->real[k[j].i];
        }
        s->bin_n[b] = (long)(to - from);
        if (to > from) {
            s->bin_pred[b] = sp / (double)(to - from);
            s->bin_real[b] = sr / (double)(to - from);
            s->ece += (double)(to - from) / (double)n * fabs(s->bin_pred[b] - s->bin_real[b]);
        }
    }
    free(k);
    s->spearman = spearman(c->pred, c->real, n);
    return isnan(s->spearman) ? -1 : 0;
}

/* The figures over the episodes' first decisions. */
static int summarise_starts(const calib *c, calib_summary *s)
{
    size_t m = 0;
    double *p = malloc(c->n_start * sizeof *p), *r = malloc(c->n_start * sizeof *r);
    if (!p || !r) {
        free(p);
        free(r);
        return -1;
    }
    for (size_t i = 0; i < c->n; i++)
        if (c->step[i] == 0 && m < c->n_start) {
            p[m] = c->pred[i];
            r[m++] = c->real[i];
        }
    double mp = 0, mr = 0;
    for (size_t i = 0; i < m; i++) {
        mp += p[i];
        mr += r[i];
    }
    s->n_start = (long)m;
    s->start_bias = m ? (mp - mr) / (double)m : 0.0;
    s->start_sd_pred = sd(p, m);
    s->start_sd_real = sd(r, m);
    s->start_spearman = m ? spearman(p, r, m) : 0.0;
    free(p);
    free(r);
    return isnan(s->start_spearman) ? -1 : 0;
}

int calib_summarise(const calib *c, calib_summary *s)
{
    memset(s, 0, sizeof *s);
    if (c->n == 0)
        return -1;
    s->n = (long)c->n;
    if (summarise_all(c, s) != 0)
        return -1;
    return summarise_starts(c, s);
}

/* A run of decisions with its sums, for calib_fit(). */
typedef struct bin {
    double n, cost, goal, left;
    double hi; /* its largest value */
} bin;

/* The knots of one time group: decisions idx[0..m-1], sorted here by
 * value, into equal-count bins (never splitting equal values), merged
 * where the cost would fall (pool adjacent violators); appended to out. */
static void fit_group(const calib *c, keyed *k, size_t m, int knots, double time,
                      sslrl_value_calibration *out)
{
    for (size_t j = 0; j < m; j++)
        k[j].v = c->pred[k[j].i];
    qsort(k, m, sizeof *k, cmp_keyed);
    bin b[SSLRL_CALIBRATION_MAX_KNOTS];
    int nb = 0;
    const double per_bin = (double)m / knots;
    for (size_t j = 0; j < m; j++) {
        if (nb == 0 || (b[nb - 1].n >= per_bin && k[j].v != k[j - 1].v && nb < knots))
            b[nb++] = (bin){0, 0, 0, 0, k[j].v};
        size_t i = k[j].i;
        bin *t = &b[nb - 1];
        t->hi = k[j].v;
        t->n += 1;
        t->cost += c->real[i];
        t->goal += c->goal[i];
        t->left += c->left[i];
    }
    int n = 0;
    for (int j = 0; j < nb; j++) {
        b[n++] = b[j];
        while (n > 1 && b[n - 1].cost / b[n - 1].n < b[n - 2].cost / b[n - 2].n) {
            bin *lo = &b[n - 2], *hi = &b[n - 1];
            lo->n += hi->n;
            lo->cost += hi->cost;
            lo->goal += hi->goal;
            lo->left += hi->left;
            lo->hi = hi->hi;
            n--;
        }
    }
    for (int j = 0; j < n; j++) {
        int q = out->n++;
        out->time[q] = time;
        /* the bin's largest value: the map's step up to it (bins never
         * overlap, so the knots' values strictly increase) */
        out->value[q] = b[j].hi;
        out->cost[q] = b[j].cost / b[j].n;
        out->goal[q] = b[j].goal / b[j].n;
        out->steps[q] = b[j].left / b[j].n;
    }
}

int calib_fit(const calib *c, int groups, int knots, double decision_step, int episodes,
              uint64_t first_seed, sslrl_value_calibration *out)
{
    const size_t n = c->n;
    if (n == 0 || groups < 1 || knots < 1 || groups * knots > SSLRL_CALIBRATION_MAX_KNOTS)
        return -1;
    keyed *k = malloc(n * sizeof *k);
    if (!k)
        return -1;
    /* by step: the starts first, then the rest in groups - 1 equal-count
     * runs that never split one step */
    for (size_t i = 0; i < n; i++)
        k[i] = (keyed){(double)c->step[i], i};
    qsort(k, n, sizeof *k, cmp_keyed);
    memset(out, 0, sizeof *out);
    out->episodes = episodes;
    out->first_seed = first_seed;
    size_t from = 0;
    for (int g = 0; g < groups && from < n; g++) {
        size_t to = from + 1;
        const size_t rest = n - from, want = g == 0 ? 1 : rest / (size_t)(groups - g);
        while (to < n && (to - from < want || k[to].v == k[to - 1].v) && (g > 0 || k[to].v == 0))
            to++;
        if (g == groups - 1)
            to = n;
        /* half a step before its first step: a state's time, a sum of
         * substeps, may fall just short of step x decision_step */
        const double time = g == 0 ? 0.0 : (k[from].v - 0.5) * decision_step;
        fit_group(c, k + from, to - from, knots, time, out);
        from = to;
    }
    free(k);
    return 0;
}

int calib_write_csv(const calib *c, const calib *calibrated, FILE *f)
{
    const int cal = calibrated && calibrated->n > 0;
    if (cal && calibrated->n != c->n)
        return -1;
    fprintf(f, "episode,step,predicted,realised%s\n", cal ? ",calibrated" : "");
    for (size_t i = 0; i < c->n; i++) {
        fprintf(f, "%ld,%d,%.6f,%.6f", c->episode[i], c->step[i], c->pred[i], c->real[i]);
        if (cal)
            fprintf(f, ",%.6f", calibrated->pred[i]);
        fputc('\n', f);
    }
    return ferror(f) ? -1 : 0;
}
