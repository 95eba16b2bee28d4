/* Weights files: one MLP with its experiment, world and training record.
 * The byte layout is in docs/WEIGHTS.md; every number is written byte by
 * byte in little-endian order, never as a raw struct. */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE /* mkostemp, strndup, GNU strerror_r */
#endif
#include "sslrl/weights.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "sslrl/error.h"
#include "error_internal.h"
#include "sslrl/experiment.h"

#define MAGIC "SSLRLWTS"
#define MAGIC_LEN 8
#define MAX_FILE_BYTES (64u << 20) /* 64 MiB: larger files are refused unread */
#define MAX_NORM 1e6  /* |offset| and |scale|, 1 / |scale| of an input's normalisation */
#define MAX_PARAM 1e6 /* |weight| and |bias|: keeps every output of the net finite */

/* The serialised fields of sslrl_world_params, in file order. Save and load
 * both walk these tables, so the two can never disagree. */
typedef struct {
    size_t offset;
    const char *name;
} dfield;

#define FD(m) { offsetof(sslrl_field, m), "field." #m }
static const dfield field_before_shape[] = {
    FD(length), FD(width), FD(goal_width), FD(goal_depth), FD(goal_wall), FD(boundary),
};
static const dfield field_after_shape[] = {
    FD(defense_radius), FD(defense_stretch), FD(defense_width), FD(defense_depth),
};
#undef FD
#define WD(m) { offsetof(sslrl_world_params, m), #m }
static const dfield world_doubles[] = {
    WD(ball_radius), WD(ball_mass), WD(ball_decel), WD(ball_max_speed),
    WD(robot_radius), WD(robot_height), WD(kicker_half_width), WD(kick_reach),
    WD(kick_force), WD(kick_duration), WD(substep), WD(decision_step),
    WD(wall_restitution), WD(robot_restitution), WD(keeper_max_speed),
    WD(keeper_max_accel), WD(keeper_reaction), WD(episode_limit),
};
/* Version 2: the robot model (a u32) and the SSL model's parameters. */
static const dfield robot_doubles[] = {
    WD(robot_accel), WD(robot_alpha), WD(kicker_distance), WD(kick_zone), WD(kick_speed),
    WD(kick_damp), WD(ball_slide_decel), WD(ball_spin_gain), WD(ball_drag), WD(robot_friction),
    /* Version 3: the SSL body as the ball meets it. */
    WD(capture_distance), WD(wheel_front_angle), WD(wheel_back_angle), WD(wheel_half_chord),
    WD(wheel_thickness), WD(wheel_friction),
};
#undef WD
#define N_OF(a) (sizeof(a) / sizeof((a)[0]))

/* A new member in these structs must be added to the tables above (and
 * SSLRL_WEIGHTS_VERSION bumped); these catch the struct growing (LP64). */
_Static_assert(sizeof(sslrl_field) == 11 * sizeof(double),
               "sslrl_field changed: update lib/weights.c and docs/WEIGHTS.md");
_Static_assert(sizeof(sslrl_world_params) == sizeof(sslrl_field) + 18 * sizeof(double) + 8 +
                   16 * sizeof(double),
               "sslrl_world_params changed: update lib/weights.c and docs/WEIGHTS.md");
_Static_assert(sizeof(sslrl_train_meta) == 96,
               "sslrl_train_meta changed: update lib/weights.c and docs/WEIGHTS.md");

/* Byte sizes of the fixed header: magic, version, experiment, world params
 * (6 + 4 doubles and the u32 shape, then 18 doubles), train meta (u64, 2 x
 * i32, 4 doubles, i32), layer count. */
#define WORLD_BYTES                                                                              \
    ((N_OF(field_before_shape) + N_OF(field_after_shape) + N_OF(world_doubles) +                 \
      N_OF(robot_doubles)) * 8 + 4 + 4)
#define META_BYTES (8 + 4 + 4 + 4 * 8 + 4 + 4 * 4 + 3 * 8)
#define OFF_VERSION 8
#define OFF_EXPERIMENT 12
#define OFF_WORLD 16
#define OFF_META (OFF_WORLD + WORLD_BYTES)
#define OFF_LAYERS (OFF_META + META_BYTES)
#define FIXED_BYTES (OFF_LAYERS + 4)
_Static_assert(FIXED_BYTES == 472, "header layout changed: update docs/WEIGHTS.md");

/* ---- CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320) ---------------- */

static uint32_t crc32_ieee(const uint8_t *p, size_t n)
{
    /* four bits at a time: crc = (crc >> 4) ^ T[crc & 15] */
    static const uint32_t t[16] = {
        0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu,
        0x76DC4190u, 0x6B6B51F4u, 0x4DB26158u, 0x5005713Cu,
        0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
        0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu,
    };
    uint32_t c = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; i++) {
        c ^= p[i];
        c = (c >> 4) ^ t[c & 15];
        c = (c >> 4) ^ t[c & 15];
    }
    return c ^ 0xFFFFFFFFu;
}

/* ---- little-endian encoding ------------------------------------------------ */

static void put_u32(uint8_t **p, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        (*p)[i] = (uint8_t)(v >> (8 * i));
    *p += 4;
}

static void put_u64(uint8_t **p, uint64_t v)
{
    for (int i = 0; i < 8; i++)
        (*p)[i] = (uint8_t)(v >> (8 * i));
    *p += 8;
}

static void put_f64(uint8_t **p, double d)
{
    uint64_t v;
    memcpy(&v, &d, sizeof v);
    put_u64(p, v);
}

static uint32_t get_u32(const uint8_t **p)
{
    uint32_t v = 0;
    for (int i = 0; i < 4; i++)
        v |= (uint32_t)(*p)[i] << (8 * i);
    *p += 4;
    return v;
}

static uint64_t get_u64(const uint8_t **p)
{
    uint64_t v = 0;
    for (int i = 0; i < 8; i++)
        v |= (uint64_t)(*p)[i] << (8 * i);
    *p += 8;
    return v;
}

static double get_f64(const uint8_t **p)
{
    uint64_t v = get_u64(p);
    double d;
    memcpy(&d, &v, sizeof d);
    return d;
}

static uint32_t peek_u32(const uint8_t *buf, size_t off)
{
    const uint8_t *p = buf + off;
    return get_u32(&p);
}

/* ---- the parts of the header ------------------------------------------------ */

static double *dfield_ptr(void *base, const dfield *f)
{
    return (double *)((char *)base + f->offset);
}

static double dfield_get(const void *base, const dfield *f)
{
    double d;
    memcpy(&d, (const char *)base + f->offset, sizeof d);
    return d;
}

static void put_world(uint8_t **p, const sslrl_world_params *w)
{
    for (size_t i = 0; i < N_OF(field_before_shape); i++)
        put_f64(p, dfield_get(&w->field, &field_before_shape[i]));
    put_u32(p, (uint32_t)w->field.defense_shape);
    for (size_t i = 0; i < N_OF(field_after_shape); i++)
        put_f64(p, dfield_get(&w->field, &field_after_shape[i]));
    for (size_t i = 0; i < N_OF(world_doubles); i++)
        put_f64(p, dfield_get(w, &world_doubles[i]));
    put_u32(p, (uint32_t)w->robot_model);
    for (size_t i = 0; i < N_OF(robot_doubles); i++)
        put_f64(p, dfield_get(w, &robot_doubles[i]));
}

/* Decodes the world params; returns the name of the first impossible field
 * (non-finite, or an unknown defense shape), or NULL. */
static const char *get_world(const uint8_t **p, sslrl_world_params *w)
{
    const char *bad = NULL;
    memset(w, 0, sizeof *w);
    for (size_t i = 0; i < N_OF(field_before_shape); i++) {
        double *d = dfield_ptr(&w->field, &field_before_shape[i]);
        *d = get_f64(p);
        if (!bad && !isfinite(*d))
            bad = field_before_shape[i].name;
    }
    uint32_t shape = get_u32(p);
    if (!bad && shape != SSLRL_DEFENSE_ROUNDED && shape != SSLRL_DEFENSE_RECT)
        bad = "field.defense_shape";
    w->field.defense_shape = shape == SSLRL_DEFENSE_RECT ? SSLRL_DEFENSE_RECT : SSLRL_DEFENSE_ROUNDED;
    for (size_t i = 0; i < N_OF(field_after_shape); i++) {
        double *d = dfield_ptr(&w->field, &field_after_shape[i]);
        *d = get_f64(p);
        if (!bad && !isfinite(*d))
            bad = field_after_shape[i].name;
    }
    for (size_t i = 0; i < N_OF(world_doubles); i++) {
        double *d = dfield_ptr(w, &world_doubles[i]);
        *d = get_f64(p);
        if (!bad && !isfinite(*d))
            bad = world_doubles[i].name;
    }
    uint32_t model = get_u32(p);
    if (!bad && model != SSLRL_ROBOT_PAPER && model != SSLRL_ROBOT_SSL)
        bad = "robot_model";
    w->robot_model = model == SSLRL_ROBOT_SSL ? SSLRL_ROBOT_SSL : SSLRL_ROBOT_PAPER;
    for (size_t i = 0; i < N_OF(robot_doubles); i++) {
        double *d = dfield_ptr(w, &robot_doubles[i]);
        *d = get_f64(p);
        if (!bad && !isfinite(*d))
            bad = robot_doubles[i].name;
    }
    return bad;
}

static void put_meta(uint8_t **p, const sslrl_train_meta *t)
{
    put_u64(p, t->seed);
    put_u32(p, (uint32_t)t->episodes);
    put_u32(p, (uint32_t)t->epochs);
    put_f64(p, t->gamma);
    put_f64(p, t->epsilon);
    put_f64(p, t->epsilon_min);
    put_f64(p, t->lr);
    put_u32(p, (uint32_t)t->replay);
    put_u32(p, (uint32_t)t->sample);
    put_u32(p, (uint32_t)t->sweeps);
    put_u32(p, (uint32_t)t->guide_episodes);
    put_u32(p, (uint32_t)t->tests);
    put_f64(p, t->l2);
    put_f64(p, t->init_value);
    put_f64(p, t->guide);
}

/* A u32 read back as the int it was written from. */
static int as_int(uint32_t v)
{
    return v <= 0x7FFFFFFFu ? (int)v : -(int)(0xFFFFFFFFu - v) - 1;
}

/* The bounds of the training record's numbers (recorded, and gamma is
 * used at run time): one row each, inclusive unless lo_open. */
typedef struct {
    size_t offset;
    const char *name;
    double lo, hi;
    int lo_open;
} tbound;
#define TB(m, lo, hi, open) {offsetof(sslrl_train_meta, m), "train." #m, lo, hi, open}
static const tbound train_bounds[] = {
    TB(gamma, 0.0, 1.0, 1),     TB(epsilon, 0.0, 1.0, 0), TB(epsilon_min, 0.0, 1.0, 0),
    TB(lr, 0.0, 10.0, 0),       TB(l2, 0.0, 10.0, 0),     TB(init_value, 0.0, 1.0, 0),
    TB(guide, 0.0, 1.0, 0),
};
#undef TB

/* Writes the reason the training record is impossible (a number out of
 * its bounds, a negative count) into why and returns 1, or returns 0. */
static int meta_problem(const sslrl_train_meta *t, char *why, size_t n)
{
    const struct { const char *name; int v; } counts[] = {
        {"train.episodes", t->episodes}, {"train.epochs", t->epochs},
        {"train.replay", t->replay},     {"train.sample", t->sample},
        {"train.sweeps", t->sweeps},     {"train.guide_episodes", t->guide_episodes},
        {"train.tests", t->tests},
    };
    for (size_t i = 0; i < N_OF(counts); i++) {
        if (counts[i].v < 0) {
            snprintf(why, n, "%s = %d is negative", counts[i].name, counts[i].v);
            return 1;
        }
    }
    for (size_t i = 0; i < N_OF(train_bounds); i++) {
        const tbound *b = &train_bounds[i];
        double v;
        memcpy(&v, (const char *)t + b->offset, sizeof v);
        if (!isfinite(v) || v > b->hi || v < b->lo || (b->lo_open && v == b->lo)) {
            snprintf(why, n, "%s = %g is outside %c%g, %g]", b->name, v, b->lo_open ? '(' : '[',
                     b->lo, b->hi);
            return 1;
        }
    }
    return 0;
}

static void get_meta(const uint8_t **p, sslrl_train_meta *t)
{
    memset(t, 0, sizeof *t);
    t->seed = get_u64(p);
    t->episodes = as_int(get_u32(p));
    t->epochs = as_int(get_u32(p));
    t->gamma = get_f64(p);
    t->epsilon = get_f64(p);
    t->epsilon_min = get_f64(p);
    t->lr = get_f64(p);
    t->replay = as_int(get_u32(p));
    t->sample = as_int(get_u32(p));
    t->sweeps = as_int(get_u32(p));
    t->guide_episodes = as_int(get_u32(p));
    t->tests = as_int(get_u32(p));
    t->l2 = get_f64(p);
    t->init_value = get_f64(p);
    t->guide = get_f64(p);
}

static int feature_count(int experiment, const sslrl_world_params *w)
{
    sslrl_experiment e;
    return sslrl_experiment_for_world(experiment, w, &e) == SSLRL_OK ? e.n_features : -1;
}

/* ---- the value calibration (version 4) ------------------------------------- */

#define CALIB_HEAD_BYTES 16 /* u32 knots, i32 episodes, u64 first seed */
#define CALIB_KNOT_BYTES 40 /* time, value, cost, goal, steps */
#define FIRST_CALIB_VERSION 4
#define FIRST_LEAD_VERSION 5
#define LEAD_BYTES 8 /* f64 lead speed */

int sslrl_value_calibration_check(const sslrl_value_calibration *c, char *why, size_t n)
{
    char none[1];
    if (!why || n == 0) {
        why = none;
        n = sizeof none;
    }
    if (!c) {
        snprintf(why, n, "no calibration");
        return SSLRL_EINVAL;
    }
    if (c->n < 0 || c->n > SSLRL_CALIBRATION_MAX_KNOTS) {
        snprintf(why, n, "%d knots, not in 0..%d", c->n, SSLRL_CALIBRATION_MAX_KNOTS);
        return SSLRL_EINVAL;
    }
    if (c->episodes < 0 || (c->n > 0 && c->episodes == 0)) {
        snprintf(why, n, "fitted on %d episodes", c->episodes);
        return SSLRL_EINVAL;
    }
    const struct { const char *name; const double *v; double lo, hi; } col[] = {
        {"time", c->time, 0, 1000}, {"value", c->value, 0, 1}, {"cost", c->cost, 0, 100},
        {"goal", c->goal, 0, 1},    {"steps", c->steps, 0, 1e6},
    };
    for (int k = 0; k < c->n; k++) {
        for (size_t j = 0; j < N_OF(col); j++) {
            double v = col[j].v[k];
            if (!(v >= col[j].lo && v <= col[j].hi)) {
                snprintf(why, n, "knot %d: %s = %g is outside [%g, %g]", k, col[j].name, v,
                         col[j].lo, col[j].hi);
                return SSLRL_EINVAL;
            }
        }
        if (k == 0 && c->time[0] != 0) {
            snprintf(why, n, "knot 0: time %g, the first group must start at 0", c->time[0]);
            return SSLRL_EINVAL;
        }
        if (k == 0 || c->time[k] != c->time[k - 1]) {
            if (k > 0 && c->time[k] < c->time[k - 1]) {
                snprintf(why, n, "knot %d: time %g decreases (knot %d: %g)", k, c->time[k], k - 1,
                         c->time[k - 1]);
                return SSLRL_EINVAL;
            }
            continue; /* a new group */
        }
        if (!(c->value[k] > c->value[k - 1])) {
            snprintf(why, n, "knot %d: value %g does not increase (knot %d: %g)", k, c->value[k],
                     k - 1, c->value[k - 1]);
            return SSLRL_EINVAL;
        }
        if (c->cost[k] < c->cost[k - 1]) {
            snprintf(why, n, "knot %d: cost %g decreases (knot %d: %g)", k, c->cost[k], k - 1,
                     c->cost[k - 1]);
            return SSLRL_EINVAL;
        }
    }
    return SSLRL_OK;
}

sslrl_value_estimate sslrl_value_calibration_apply(const sslrl_value_calibration *c, double v,
                                                   double t)
{
    /* the group: the last time at or before t (the first if none) */
    int from = 0;
    for (int k = 1; k < c->n; k++)
        if (c->time[k] != c->time[k - 1] && c->time[k] <= t)
            from = k;
    int to = from + 1;
    while (to < c->n && c->time[to] == c->time[from])
        to++;
    /* the first knot whose value is v or more (the last if none; a NaN
     * falls through to it too) */
    int k = from;
    while (k < to - 1 && !(v <= c->value[k]))
        k++;
    sslrl_value_estimate e = {c->cost[k], c->goal[k], c->steps[k]};
    return e;
}

static void put_calib(uint8_t **p, const sslrl_value_calibration *c)
{
    put_u32(p, (uint32_t)c->n);
    put_u32(p, (uint32_t)c->episodes);
    put_u64(p, c->first_seed);
    for (int k = 0; k < c->n; k++) {
        put_f64(p, c->time[k]);
        put_f64(p, c->value[k]);
        put_f64(p, c->cost[k]);
        put_f64(p, c->goal[k]);
        put_f64(p, c->steps[k]);
    }
}

/* The knot count is checked by check_layout(). */
static void get_calib(const uint8_t **p, sslrl_value_calibration *c)
{
    memset(c, 0, sizeof *c);
    c->n = (int)get_u32(p);
    c->episodes = as_int(get_u32(p));
    c->first_seed = get_u64(p);
    for (int k = 0; k < c->n; k++) {
        c->time[k] = get_f64(p);
        c->value[k] = get_f64(p);
        c->cost[k] = get_f64(p);
        c->goal[k] = get_f64(p);
        c->steps[k] = get_f64(p);
    }
}

/* ---- save ------------------------------------------------------------------ */

static int write_all(int fd, const uint8_t *p, size_t n)
{
    while (n > 0) {
        ssize_t w = write(fd, p, n);
        if (w < 0) {
            if (errno == EINTR)
                continue;
            return -1;
        }
        p += w;
        n -= (size_t)w;
    }
    return 0;
}

/* Makes the rename durable; best effort (not every file system allows it). */
static void sync_parent_dir(const char *path)
{
    const char *slash = strrchr(path, '/');
    char *dir = slash ? strndup(path, slash == path ? 1 : (size_t)(slash - path)) : strdup(".");
    if (!dir)
        return;
    int fd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd >= 0) {
        (void)fsync(fd);
        close(fd);
    }
    free(dir);
}

int sslrl_weights_save(const char *path, const sslrl_mlp *m, const sslrl_weights_meta *meta)
{
    if (!path || !path[0] || !m || !meta)
        return SSLRL_EINVAL;
    const int n_layers = sslrl_mlp_n_layers(m);
    const int n_in = sslrl_mlp_size(m, 0);
    if (n_layers < 2 || n_in != feature_count(meta->experiment, &meta->world))
        return SSLRL_EINVAL;
    /* never write what load would refuse */
    uint8_t probe[WORLD_BYTES], *pp = probe;
    const uint8_t *cp = probe;
    sslrl_world_params w;
    put_world(&pp, &meta->world);
    char why[192];
    if (get_world(&cp, &w) != NULL || sslrl_world_params_validate(&w, NULL, 0) != SSLRL_OK ||
        meta_problem(&meta->train, why, sizeof why) ||
        sslrl_value_calibration_check(&meta->calib, NULL, 0) != SSLRL_OK)
        return SSLRL_EINVAL;
    sslrl_experiment e;
    if (sslrl_weights_experiment(meta, &e) != SSLRL_OK)
        return SSLRL_EINVAL;

    const size_t np = sslrl_mlp_n_params(m);
    const size_t total = FIXED_BYTES + 4 * (size_t)n_layers + 16 * (size_t)n_in + 8 * np +
                         CALIB_HEAD_BYTES + CALIB_KNOT_BYTES * (size_t)meta->calib.n + LEAD_BYTES + 4;
    double *off = malloc((size_t)n_in * sizeof *off), *sc = malloc((size_t)n_in * sizeof *sc);
    uint8_t *buf = malloc(total);
    char *tmp = malloc(strlen(path) + sizeof ".tmpXXXXXX");
    int rc = SSLRL_ENOMEM;
    if (!off || !sc || !buf || !tmp)
        goto out;

    uint8_t *p = buf;
    memcpy(p, MAGIC, MAGIC_LEN);
    p += MAGIC_LEN;
    put_u32(&p, SSLRL_WEIGHTS_VERSION);
    put_u32(&p, (uint32_t)meta->experiment);
    put_world(&p, &meta->world);
    put_meta(&p, &meta->train);
    put_u32(&p, (uint32_t)n_layers);
    for (int l = 0; l < n_layers; l++)
        put_u32(&p, (uint32_t)sslrl_mlp_size(m, l));
    sslrl_mlp_get_normalisation(m, off, sc);
    for (int i = 0; i < n_in; i++)
        put_f64(&p, off[i]);
    for (int i = 0; i < n_in; i++)
        put_f64(&p, sc[i]);
    const double *prm = sslrl_mlp_params_const(m);
    for (size_t i = 0; i < np; i++)
        put_f64(&p, prm[i]);
    put_calib(&p, &meta->calib);
    put_f64(&p, meta->lead_speed);
    put_u32(&p, crc32_ieee(buf, (size_t)(p - buf)));

    strcpy(tmp, path);
    strcat(tmp, ".tmpXXXXXX");
    int fd = mkostemp(tmp, O_CLOEXEC);
    rc = SSLRL_EIO;
    if (fd < 0)
        goto out;
    int ok = fchmod(fd, 0644) == 0 && write_all(fd, buf, total) == 0 && fsync(fd) == 0;
    if (close(fd) != 0)
        ok = 0;
    if (ok && rename(tmp, path) == 0) {
        sync_parent_dir(path);
        rc = SSLRL_OK;
    } else {
        unlink(tmp);
    }
out:
    free(off);
    free(sc);
    free(buf);
    free(tmp);
    return rc;
}

/* ---- load ------------------------------------------------------------------ */


/* Reads the whole file into *buf (malloc'd) and its length into *len. */
static int read_file(const char *path, uint8_t **buf, size_t *len, char *err, size_t errlen)
{
    char why[128];
    /* O_NONBLOCK: opening a FIFO or a device must not wait for a writer;
     * anything but a regular file is refused below, before any read. */
    int fd = open(path, O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
    if (fd < 0) {
        sslrl__say(err, errlen, "%s: cannot open: %s", path, strerror_r(errno, why, sizeof why));
        return SSLRL_EIO;
    }
    struct stat st;
    if (fstat(fd, &st) != 0) {
        sslrl__say(err, errlen, "%s: cannot stat: %s", path, strerror_r(errno, why, sizeof why));
        close(fd);
        return SSLRL_EIO;
    }
    if (!S_ISREG(st.st_mode)) {
        sslrl__say(err, errlen, "%s: not a regular file", path);
        close(fd);
        return SSLRL_EIO;
    }
    if (st.st_size > (off_t)MAX_FILE_BYTES) {
        sslrl__say(err, errlen, "%s: %lld bytes, larger than any weights file (limit %u MiB)", path,
                (long long)st.st_size, MAX_FILE_BYTES >> 20);
        close(fd);
        return SSLRL_EFORMAT;
    }
    size_t cap = (size_t)st.st_size, n = 0;
    uint8_t *b = malloc(cap ? cap : 1);
    if (!b) {
        sslrl__say(err, errlen, "%s: out of memory reading %zu bytes", path, cap);
        close(fd);
        return SSLRL_ENOMEM;
    }
    while (n < cap) {
        ssize_t r = read(fd, b + n, cap - n);
        if (r < 0 && errno == EINTR)
            continue;
        if (r < 0) {
            sslrl__say(err, errlen, "%s: read error: %s", path, strerror_r(errno, why, sizeof why));
            free(b);
            close(fd);
            return SSLRL_EIO;
        }
        if (r == 0)
            break; /* shrank while we read: parsed as it is */
        n += (size_t)r;
    }
    close(fd);
    *buf = b;
    *len = n;
    return SSLRL_OK;
}

/* Checks the structure and the checksum of a whole file; fills the shape. */
static int check_layout(const char *path, const uint8_t *buf, size_t len, int *n_layers,
                        int *sizes, size_t *n_params, uint32_t *version_out, char *err, size_t errlen)
{
    if (len < MAGIC_LEN) {
        if (len == 0) {
            sslrl__say(err, errlen, "%s: truncated: the file is empty", path);
            return SSLRL_ETRUNCATED;
        }
        if (memcmp(buf, MAGIC, len) == 0) {
            sslrl__say(err, errlen, "%s: truncated: %zu bytes, ends inside the magic", path, len);
            return SSLRL_ETRUNCATED;
        }
        sslrl__say(err, errlen, "%s: not an sslrl weights file (bad magic)", path);
        return SSLRL_EFORMAT;
    }
    if (memcmp(buf, MAGIC, MAGIC_LEN) != 0) {
        sslrl__say(err, errlen, "%s: not an sslrl weights file (bad magic)", path);
        return SSLRL_EFORMAT;
    }
    if (len < OFF_VERSION + 4) {
        sslrl__say(err, errlen, "%s: truncated: %zu bytes, ends inside the format version", path, len);
        return SSLRL_ETRUNCATED;
    }
    uint32_t version = peek_u32(buf, OFF_VERSION);
    if (version < FIRST_CALIB_VERSION - 1 || version > SSLRL_WEIGHTS_VERSION) {
        sslrl__say(err, errlen, "%s: format version %u, this build reads versions %d to %d%s", path,
                version, FIRST_CALIB_VERSION - 1, SSLRL_WEIGHTS_VERSION,
                version == 2 ? " (tools/weights-upgrade rewrites version 2)" : "");
        return SSLRL_EVERSION;
    }
    if (len < FIXED_BYTES) {
        sslrl__say(err, errlen, "%s: truncated: %zu bytes, ends inside the %zu-byte header", path, len,
                (size_t)FIXED_BYTES);
        return SSLRL_ETRUNCATED;
    }
    uint32_t nl = peek_u32(buf, OFF_LAYERS);
    if (nl < 2 || nl > SSLRL_MLP_MAX_LAYERS) {
        sslrl__say(err, errlen, "%s: %u layers, not in 2..%d", path, nl, SSLRL_MLP_MAX_LAYERS);
        return SSLRL_EFORMAT;
    }
    if (len < FIXED_BYTES + 4 * (size_t)nl) {
        sslrl__say(err, errlen, "%s: truncated: %zu bytes, ends inside the layer sizes", path, len);
        return SSLRL_ETRUNCATED;
    }
    size_t np = 0;
    for (uint32_t l = 0; l < nl; l++) {
        uint32_t s = peek_u32(buf, FIXED_BYTES + 4 * (size_t)l);
        if (s < 1 || s > SSLRL_MLP_MAX_WIDTH || (l == nl - 1 && s != 1)) {
            sslrl__say(err, errlen, "%s: layer %u has %u units (want 1..%d, and 1 for the output)",
                    path, l, s, SSLRL_MLP_MAX_WIDTH);
            return SSLRL_EFORMAT;
        }
        sizes[l] = (int)s;
        if (l > 0)
            np += (size_t)sizes[l] * ((size_t)sizes[l - 1] + 1);
    }
    size_t want = FIXED_BYTES + 4 * (size_t)nl + 16 * (size_t)sizes[0] + 8 * np + 4;
    if (version >= FIRST_CALIB_VERSION) {
        if (len < want) { /* the knot count lies where a version 3 file has its checksum */
            sslrl__say(err, errlen, "%s: truncated: %zu bytes, ends before the calibration", path,
                       len);
            return SSLRL_ETRUNCATED;
        }
        uint32_t knots = peek_u32(buf, want - 4);
        if (knots > SSLRL_CALIBRATION_MAX_KNOTS) {
            sslrl__say(err, errlen, "%s: calibration of %u knots, not in 0..%d", path, knots,
                       SSLRL_CALIBRATION_MAX_KNOTS);
            return SSLRL_EFORMAT;
        }
        want += CALIB_HEAD_BYTES + CALIB_KNOT_BYTES * (size_t)knots;
    }
    if (version >= FIRST_LEAD_VERSION)
        want += LEAD_BYTES;
    if (len < want) {
        sslrl__say(err, errlen, "%s: truncated: %zu bytes, the header implies %zu", path, len, want);
        return SSLRL_ETRUNCATED;
    }
    if (len > want) {
        sslrl__say(err, errlen, "%s: %zu bytes of unexpected data after the checksum", path,
                len - want);
        return SSLRL_EFORMAT;
    }
    uint32_t stored = peek_u32(buf, len - 4), computed = crc32_ieee(buf, len - 4);
    if (stored != computed) {
        sslrl__say(err, errlen, "%s: checksum mismatch (stored %08x, computed %08x): file corrupt",
                path, stored, computed);
        return SSLRL_ECHECKSUM;
    }
    *n_layers = (int)nl;
    *n_params = np;
    *version_out = version;
    return SSLRL_OK;
}

static int parse(const char *path, const uint8_t *buf, size_t len, int expect, int max_batch,
                 sslrl_mlp **out, sslrl_weights_meta *meta, char *err, size_t errlen)
{
    int n_layers, sizes[SSLRL_MLP_MAX_LAYERS];
    size_t np;
    uint32_t version;
    int rc = check_layout(path, buf, len, &n_layers, sizes, &np, &version, err, errlen);
    if (rc != SSLRL_OK)
        return rc;

    sslrl_weights_meta mt;
    memset(&mt, 0, sizeof mt);
    uint32_t exp = peek_u32(buf, OFF_EXPERIMENT);
    if (exp < SSLRL_EXPERIMENT_MIN || exp > SSLRL_EXPERIMENT_MAX) {
        sslrl__say(err, errlen, "%s: experiment %u, not in %d..%d", path, exp, SSLRL_EXPERIMENT_MIN,
                SSLRL_EXPERIMENT_MAX);
        return SSLRL_EFORMAT;
    }
    mt.experiment = (int)exp;
    const uint8_t *p = buf + OFF_WORLD;
    const char *bad = get_world(&p, &mt.world);
    if (bad) {
        sslrl__say(err, errlen, "%s: world parameter %s is impossible (not finite or unknown)",
                path, bad);
        return SSLRL_EFORMAT;
    }
    char why[192];
    if (sslrl_world_params_validate(&mt.world, why, sizeof why) != SSLRL_OK) {
        sslrl__say(err, errlen, "%s: world parameter %s", path, why);
        return SSLRL_EFORMAT;
    }
    get_meta(&p, &mt.train);
    if (meta_problem(&mt.train, why, sizeof why)) {
        sslrl__say(err, errlen, "%s: training record: %s", path, why);
        return SSLRL_EFORMAT;
    }
    if (expect != 0 && mt.experiment != expect) {
        sslrl__say(err, errlen, "%s: written for experiment %d, expected %d", path, mt.experiment,
                expect);
        return SSLRL_EMISMATCH;
    }
    const int nf = feature_count(mt.experiment, &mt.world);
    if (sizes[0] != nf) {
        sslrl__say(err, errlen, "%s: the net has %d inputs, experiment %d needs %d", path, sizes[0],
                mt.experiment, nf);
        return SSLRL_EMISMATCH;
    }

    p = buf + FIXED_BYTES + 4 * (size_t)n_layers;
    double off[SSLRL_MLP_MAX_WIDTH], sc[SSLRL_MLP_MAX_WIDTH];
    for (int i = 0; i < sizes[0]; i++)
        off[i] = get_f64(&p);
    for (int i = 0; i < sizes[0]; i++)
        sc[i] = get_f64(&p);
    for (int i = 0; i < sizes[0]; i++) {
        if (!(fabs(off[i]) <= MAX_NORM) || !(fabs(sc[i]) >= 1 / MAX_NORM) ||
            !(fabs(sc[i]) <= MAX_NORM)) {
            sslrl__say(err, errlen,
                    "%s: normalisation of input %d is impossible (offset %g, scale %g; want "
                    "|offset| <= %g, %g <= |scale| <= %g)",
                    path, i, off[i], sc[i], MAX_NORM, 1 / MAX_NORM, MAX_NORM);
            return SSLRL_EFORMAT;
        }
    }
    sslrl_mlp *m;
    rc = sslrl_mlp_create(n_layers, sizes, max_batch, 0, &m);
    if (rc != SSLRL_OK) {
        sslrl__say(err, errlen, "%s: cannot create the net: %s", path, sslrl_strerror(rc));
        return rc;
    }
    double *prm = sslrl_mlp_params(m);
    for (size_t i = 0; i < np; i++) {
        prm[i] = get_f64(&p);
        if (!(fabs(prm[i]) <= MAX_PARAM)) {
            sslrl__say(err, errlen, "%s: parameter %zu = %g is not finite or beyond +-%g", path, i,
                    prm[i], MAX_PARAM);
            sslrl_mlp_destroy(m);
            return SSLRL_EFORMAT;
        }
    }
    if (version >= FIRST_CALIB_VERSION) {
        get_calib(&p, &mt.calib);
        if (sslrl_value_calibration_check(&mt.calib, why, sizeof why) != SSLRL_OK) {
            sslrl__say(err, errlen, "%s: calibration: %s", path, why);
            sslrl_mlp_destroy(m);
            return SSLRL_EFORMAT;
        }
    }
    if (version >= FIRST_LEAD_VERSION) {
        mt.lead_speed = get_f64(&p);
        sslrl_experiment e;
        if (sslrl_weights_experiment(&mt, &e) != SSLRL_OK) {
            sslrl__say(err, errlen, "%s: lead speed %g m/s: want 0, or %g-%g m/s for a moving ball", path,
                       mt.lead_speed, SSLRL_LEAD_SPEED_MIN, SSLRL_LEAD_SPEED_MAX);
            sslrl_mlp_destroy(m);
            return SSLRL_EFORMAT;
        }
    }
    (void)sslrl_mlp_set_normalisation(m, off, sc); /* checked above: cannot fail */
    *out = m;
    if (meta)
        *meta = mt;
    return SSLRL_OK;
}

int sslrl_weights_experiment(const sslrl_weights_meta *meta, sslrl_experiment *out)
{
    if (!meta || !out || sslrl_experiment_for_world(meta->experiment, &meta->world, out) != SSLRL_OK)
        return SSLRL_EINVAL;
    return sslrl_experiment_set_lead(out, meta->lead_speed);
}

int sslrl_weights_parse(const void *buf, size_t len, const char *name, int expect_experiment,
                        int max_batch, sslrl_mlp **out, sslrl_weights_meta *meta, char *err,
                        size_t errlen)
{
    sslrl__say(err, errlen, "%s", "");
    if (!name)
        name = "(buffer)";
    if ((!buf && len) || !out || max_batch < 1 || expect_experiment < 0 ||
        expect_experiment > SSLRL_EXPERIMENT_MAX) {
        sslrl__say(err, errlen, "%s: invalid argument to sslrl_weights_parse", name);
        return SSLRL_EINVAL;
    }
    if (len > MAX_FILE_BYTES) {
        sslrl__say(err, errlen, "%s: %zu bytes, larger than any weights file (limit %u MiB)", name,
                len, MAX_FILE_BYTES >> 20);
        return SSLRL_EFORMAT;
    }
    static const uint8_t empty[1] = {0};
    return parse(name, buf ? buf : empty, len, expect_experiment, max_batch, out, meta, err,
                 errlen);
}

int sslrl_weights_load(const char *path, int expect_experiment, int max_batch,
                       sslrl_mlp **out, sslrl_weights_meta *meta,
                       char *err, size_t errlen)
{
    sslrl__say(err, errlen, "%s", "");
    if (!path || !out || max_batch < 1 || expect_experiment < 0 ||
        expect_experiment > SSLRL_EXPERIMENT_MAX) {
        sslrl__say(err, errlen, "%s: invalid argument to sslrl_weights_load", path ? path : "(null)");
        return SSLRL_EINVAL;
    }
    uint8_t *buf;
    size_t len;
    int rc = read_file(path, &buf, &len, err, errlen);
    if (rc != SSLRL_OK)
        return rc;
    rc = parse(path, buf, len, expect_experiment, max_batch, out, meta, err, errlen);
    free(buf);
    return rc;
}
