/* Tests of the weights files: round trips and every way a file can be
 * wrong (truncated, corrupt, foreign, from another version or experiment).
 * Files live in a mkdtemp directory under /tmp, removed at the end. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <sys/wait.h>

#include <dirent.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "sslrl/error.h"
#include "sslrl/experiment.h"
#include "sslrl/mlp.h"
#include "sslrl/rng.h"
#include "sslrl/skill.h"
#include "sslrl/weights.h"
#include "support_weights.h" /* CRC-32 bit by bit, independent of the library's table */

/* Byte offsets of the format (docs/WEIGHTS.md). */
enum {
    OFF_VERSION = 8,
    OFF_EXPERIMENT = 12,
    OFF_WORLD = 16,
    OFF_SHAPE = 16 + 6 * 8,
    OFF_ROBOT = 244, /* version 2: the robot model, then its 10 doubles; version 3: 6 more */
    OFF_BODY = OFF_ROBOT + 4 + 10 * 8, /* version 3's six doubles of the SSL body */
    BODY_LEN = 6 * 8,
    OFF_META = OFF_BODY + BODY_LEN,
    OFF_LAYERS = 468,
    OFF_SIZES = 472
};

typedef struct {
    char dir[64];
    char path[128];
} fixture;

static int setup(void **state)
{
    fixture *f = calloc(1, sizeof *f);
    if (!f)
        return -1;
    strcpy(f->dir, "/tmp/sslrl-test-weights-XXXXXX");
    if (!mkdtemp(f->dir)) {
        free(f);
        return -1;
    }
    snprintf(f->path, sizeof f->path, "%s/exp.sslrlw", f->dir);
    *state = f;
    return 0;
}

static int teardown(void **state)
{
    fixture *f = *state;
    DIR *d = opendir(f->dir);
    if (d) {
        struct dirent *e;
        char p[512];
        while ((e = readdir(d)) != NULL) {
            if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0)
                continue;
            snprintf(p, sizeof p, "%s/%s", f->dir, e->d_name);
            if (rmdir(p) != 0)
                unlink(p);
        }
        closedir(d);
    }
    rmdir(f->dir);
    free(f);
    return 0;
}

/* ---- helpers ------------------------------------------------------------------ */

/* Every field a distinct value, so a swapped or dropped field shows. */
static void fill_meta(sslrl_weights_meta *m, int experiment)
{
    memset(m, 0, sizeof *m);
    m->experiment = experiment;
    /* A physically valid world (the loader checks the bounds) whose every
     * value differs from the others and from the defaults, most of them not
     * exactly representable in decimal. */
    sslrl_field *f = &m->world.field;
    f->length = 6.125;
    f->width = 4.25;
    f->goal_width = 2.2 / 3.0;
    f->goal_depth = 0.55 / 3.0;
    f->goal_wall = 0.07 / 3.0;
    f->boundary = 0.8 / 3.0;
    f->defense_shape = SSLRL_DEFENSE_RECT;
    f->defense_radius = 2.5 / 3.0; /* unused by a rectangle, but carried */
    f->defense_stretch = 1.1 / 3.0;
    f->defense_width = 3.5 / 3.0;
    f->defense_depth = 1.9 / 3.0;
    sslrl_world_params *w = &m->world;
    double *d[] = {&w->ball_radius, &w->ball_mass, &w->ball_decel, &w->ball_max_speed,
                   &w->robot_radius, &w->robot_height, &w->kicker_half_width, &w->kick_reach,
                   &w->kick_force, &w->kick_duration, &w->substep, &w->decision_step,
                   &w->wall_restitution, &w->robot_restitution, &w->keeper_max_speed,
                   &w->keeper_max_accel, &w->keeper_reaction, &w->episode_limit};
    const double thirds[] = {0.065, 0.14, 1.6, 20.0, 0.28, 0.46, 0.13, 0.032, 151.0,
                             0.016, 0.01, 0.1, 1.6, 0.8, 6.1, 12.1, 0.16, 30.1};
    for (size_t i = 0; i < sizeof d / sizeof d[0]; i++)
        *d[i] = thirds[i] / 3.0;
    /* the ssl model's parameters, carried by a paper-model world too */
    double *r[] = {&w->robot_accel, &w->robot_alpha, &w->kicker_distance, &w->kick_zone,
                   &w->kick_speed, &w->kick_damp, &w->ball_slide_decel, &w->ball_spin_gain,
                   &w->ball_drag, &w->robot_friction, &w->capture_distance,
                   &w->wheel_front_angle, &w->wheel_back_angle, &w->wheel_half_chord,
                   &w->wheel_thickness, &w->wheel_friction};
    const double sevenths[] = {16.1, 231.0, 0.52, 0.22, 39.0, 1.4, 60.0, 17.5, 5.7, 5.6,
                               0.21, 7.7, 16.1, 0.14, 0.028, 2.8};
    for (size_t i = 0; i < sizeof r / sizeof r[0]; i++)
        *r[i] = sevenths[i] / 7.0;
    w->robot_model = SSLRL_ROBOT_PAPER;
    m->train.seed = 0xFEDCBA9876543210ull;
    m->train.episodes = 65;
    m->train.epochs = 300;
    m->train.gamma = 0.97;
    m->train.epsilon = 0.3;
    m->train.epsilon_min = 0.01;
    m->train.lr = 1e-3 / 3.0;
    m->train.replay = 4000;
    m->train.sample = 3000;
    m->train.sweeps = 2;
    m->train.guide_episodes = 17;
    m->train.tests = 5;
    m->train.l2 = 1e-4 / 3.0;
    m->train.init_value = 0.3;
    m->train.guide = 0.25;
}

/* The net's input count an experiment needs. */
static int nf(int experiment)
{
    sslrl_experiment e;
    assert_int_equal(sslrl_experiment_get(experiment, &e), SSLRL_OK);
    assert_true(e.n_features >= 3 && e.n_features <= 16);
    return e.n_features;
}

static int same_bits(double a, double b) { return memcmp(&a, &b, sizeof a) == 0; }

static void assert_meta_equal(const sslrl_weights_meta *a, const sslrl_weights_meta *b)
{
    assert_int_equal(a->experiment, b->experiment);
    const sslrl_field *fa = &a->world.field, *fb = &b->world.field;
    assert_true(same_bits(fa->length, fb->length));
    assert_true(same_bits(fa->width, fb->width));
    assert_true(same_bits(fa->goal_width, fb->goal_width));
    assert_true(same_bits(fa->goal_depth, fb->goal_depth));
    assert_true(same_bits(fa->goal_wall, fb->goal_wall));
    assert_true(same_bits(fa->boundary, fb->boundary));
    assert_int_equal(fa->defense_shape, fb->defense_shape);
    assert_true(same_bits(fa->defense_radius, fb->defense_radius));
    assert_true(same_bits(fa->defense_stretch, fb->defense_stretch));
    assert_true(same_bits(fa->defense_width, fb->defense_width));
    assert_true(same_bits(fa->defense_depth, fb->defense_depth));
    const sslrl_world_params *wa = &a->world, *wb = &b->world;
    assert_true(same_bits(wa->ball_radius, wb->ball_radius));
    assert_true(same_bits(wa->ball_mass, wb->ball_mass));
    assert_true(same_bits(wa->ball_decel, wb->ball_decel));
    assert_true(same_bits(wa->ball_max_speed, wb->ball_max_speed));
    assert_true(same_bits(wa->robot_radius, wb->robot_radius));
    assert_true(same_bits(wa->robot_height, wb->robot_height));
    assert_true(same_bits(wa->kicker_half_width, wb->kicker_half_width));
    assert_true(same_bits(wa->kick_reach, wb->kick_reach));
    assert_true(same_bits(wa->kick_force, wb->kick_force));
    assert_true(same_bits(wa->kick_duration, wb->kick_duration));
    assert_true(same_bits(wa->substep, wb->substep));
    assert_true(same_bits(wa->decision_step, wb->decision_step));
    assert_true(same_bits(wa->wall_restitution, wb->wall_restitution));
    assert_true(same_bits(wa->robot_restitution, wb->robot_restitution));
    assert_true(same_bits(wa->keeper_max_speed, wb->keeper_max_speed));
    assert_true(same_bits(wa->keeper_max_accel, wb->keeper_max_accel));
    assert_true(same_bits(wa->keeper_reaction, wb->keeper_reaction));
    assert_true(same_bits(wa->episode_limit, wb->episode_limit));
    assert_int_equal(wa->robot_model, wb->robot_model);
    assert_true(same_bits(wa->robot_accel, wb->robot_accel));
    assert_true(same_bits(wa->robot_alpha, wb->robot_alpha));
    assert_true(same_bits(wa->kicker_distance, wb->kicker_distance));
    assert_true(same_bits(wa->kick_zone, wb->kick_zone));
    assert_true(same_bits(wa->kick_speed, wb->kick_speed));
    assert_true(same_bits(wa->kick_damp, wb->kick_damp));
    assert_true(same_bits(wa->ball_slide_decel, wb->ball_slide_decel));
    assert_true(same_bits(wa->ball_spin_gain, wb->ball_spin_gain));
    assert_true(same_bits(wa->ball_drag, wb->ball_drag));
    assert_true(same_bits(wa->robot_friction, wb->robot_friction));
    assert_true(same_bits(wa->capture_distance, wb->capture_distance));
    assert_true(same_bits(wa->wheel_front_angle, wb->wheel_front_angle));
    assert_true(same_bits(wa->wheel_back_angle, wb->wheel_back_angle));
    assert_true(same_bits(wa->wheel_half_chord, wb->wheel_half_chord));
    assert_true(same_bits(wa->wheel_thickness, wb->wheel_thickness));
    assert_true(same_bits(wa->wheel_friction, wb->wheel_friction));
    assert_true(same_bits(a->lead_speed, b->lead_speed));
    const sslrl_train_meta *ta = &a->train, *tb = &b->train;
    assert_true(ta->seed == tb->seed);
    assert_int_equal(ta->episodes, tb->episodes);
    assert_int_equal(ta->epochs, tb->epochs);
    assert_true(same_bits(ta->gamma, tb->gamma));
    assert_true(same_bits(ta->epsilon, tb->epsilon));
    assert_true(same_bits(ta->epsilon_min, tb->epsilon_min));
    assert_true(same_bits(ta->lr, tb->lr));
    assert_int_equal(ta->replay, tb->replay);
    assert_int_equal(ta->sample, tb->sample);
    assert_int_equal(ta->sweeps, tb->sweeps);
    assert_int_equal(ta->guide_episodes, tb->guide_episodes);
    assert_int_equal(ta->tests, tb->tests);
    assert_true(same_bits(ta->l2, tb->l2));
    assert_true(same_bits(ta->init_value, tb->init_value));
    assert_true(same_bits(ta->guide, tb->guide));
    const sslrl_value_calibration *ca = &a->calib, *cb = &b->calib;
    assert_int_equal(ca->n, cb->n);
    assert_int_equal(ca->episodes, cb->episodes);
    assert_true(ca->first_seed == cb->first_seed);
    for (int k = 0; k < ca->n; k++) {
        assert_true(same_bits(ca->time[k], cb->time[k]));
        assert_true(same_bits(ca->value[k], cb->value[k]));
        assert_true(same_bits(ca->cost[k], cb->cost[k]));
        assert_true(same_bits(ca->goal[k], cb->goal[k]));
        assert_true(same_bits(ca->steps[k], cb->steps[k]));
    }
}

/* A net with random biases and a non-trivial normalisation. */
static sslrl_mlp *make_net(int n_sizes, const int *sizes, uint64_t seed)
{
    sslrl_mlp *m = NULL;
    assert_int_equal(sslrl_mlp_create(n_sizes, sizes, 4, seed, &m), SSLRL_OK);
    sslrl_rng r;
    sslrl_rng_seed(&r, seed ^ 0x55);
    double *p = sslrl_mlp_params(m);
    for (size_t i = 0; i < sslrl_mlp_n_params(m); i++)
        p[i] += sslrl_rng_range(&r, -0.1, 0.1);
    double off[16], sc[16];
    for (int i = 0; i < sizes[0]; i++) {
        off[i] = sslrl_rng_range(&r, -2, 2);
        sc[i] = sslrl_rng_range(&r, 0.1, 3);
    }
    assert_int_equal(sslrl_mlp_set_normalisation(m, off, sc), SSLRL_OK);
    return m;
}

static uint8_t *read_all(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    assert_int_equal(fseek(f, 0, SEEK_END), 0);
    long n = ftell(f);
    assert_true(n >= 0);
    rewind(f);
    uint8_t *b = malloc((size_t)n + 1);
    assert_non_null(b);
    assert_int_equal(fread(b, 1, (size_t)n, f), (size_t)n);
    fclose(f);
    *len = (size_t)n;
    return b;
}

/* The file at path holds exactly the len bytes of b. */
static void assert_file_holds(const char *path, const uint8_t *b, size_t len)
{
    size_t n;
    uint8_t *got = read_all(path, &n);
    assert_int_equal(n, len);
    assert_memory_equal(got, b, len);
    free(got);
}

static void write_all(const char *path, const uint8_t *b, size_t len)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    if (len)
        assert_int_equal(fwrite(b, 1, len, f), len);
    assert_int_equal(fclose(f), 0);
}

static void put_u32_at(uint8_t *b, size_t off, uint32_t v)
{
    for (int i = 0; i < 4; i++)
        b[off + (size_t)i] = (uint8_t)(v >> (8 * i));
}

/* Writes the first n bytes of b to path as a file of format version
 * `version`: its version field set and its checksum over n - 4 bytes
 * (an older version is a newer file cut short before its checksum). */
static void write_as_version(const char *path, uint8_t *b, size_t n, uint32_t version)
{
    put_u32_at(b, OFF_VERSION, version);
    sslrl_test_fix_crc(b, n);
    write_all(path, b, n);
}

static void put_f64_at(uint8_t *b, size_t off, double d)
{
    uint64_t v;
    memcpy(&v, &d, sizeof v);
    for (int i = 0; i < 8; i++)
        b[off + (size_t)i] = (uint8_t)(v >> (8 * i));
}

static uint32_t get_u32_at(const uint8_t *b, size_t off)
{
    uint32_t v = 0;
    for (int i = 0; i < 4; i++)
        v |= (uint32_t)b[off + (size_t)i] << (8 * i);
    return v;
}

static double get_f64_at(const uint8_t *b, size_t off)
{
    uint64_t v = 0;
    for (int i = 0; i < 8; i++)
        v |= (uint64_t)b[off + (size_t)i] << (8 * i);
    double d;
    memcpy(&d, &v, sizeof d);
    return d;
}


/* Loads and checks the code, that the message names the file, and that the
 * outputs were left alone. */
static void expect_load(const char *path, int expect, int want_rc, const char *want_text)
{
    sslrl_mlp *sentinel = (sslrl_mlp *)&want_rc, *m = sentinel;
    sslrl_weights_meta meta, before;
    memset(&meta, 0xA5, sizeof meta);
    before = meta;
    char err[256];
    memset(err, 'x', sizeof err);
    int rc = sslrl_weights_load(path, expect, 8, &m, &meta, err, sizeof err);
    if (rc != want_rc)
        fail_msg("load of %s: got %d (%s), want %d (%s); message \"%s\"", path, rc,
                 sslrl_strerror(rc), want_rc, sslrl_strerror(want_rc), err);
    assert_non_null(memchr(err, '\0', sizeof err));
    assert_true(strlen(err) > strlen(path));
    assert_non_null(strstr(err, path));
    assert_null(strchr(err, '\n'));
    if (want_text && !strstr(err, want_text))
        fail_msg("message \"%s\" does not say \"%s\"", err, want_text);
    assert_ptr_equal(m, sentinel);
    assert_memory_equal(&meta, &before, sizeof meta);
}

/* The net of saved_file(): NIN-8-6-1, NIN = the inputs of experiment 3. */
static sslrl_mlp *saved_net(void)
{
    const int sizes[] = {nf(3), 8, 6, 1};
    return make_net(4, sizes, 7);
}

/* Offsets of the normalisation and the parameters in saved_file(). */
static size_t off_norm(void) { return OFF_SIZES + 16; }
static size_t off_params(void) { return off_norm() + 16 * (size_t)nf(3); }

/* Saves saved_net() for experiment 3 and returns the file's bytes. */
static uint8_t *saved_file(const char *path, size_t *len)
{
    sslrl_mlp *m = saved_net();
    sslrl_weights_meta meta;
    fill_meta(&meta, 3);
    assert_int_equal(sslrl_weights_save(path, m, &meta), SSLRL_OK);
    size_t np = sslrl_mlp_n_params(m);
    assert_int_equal(np, 8 * ((size_t)nf(3) + 1) + 6 * 9 + 7);
    sslrl_mlp_destroy(m);
    uint8_t *b = read_all(path, len);
    /* 472 header + 4 sizes + offsets + scales + params + empty calibration + lead + CRC */
    assert_int_equal(*len, off_params() + 8 * np + 16 + 8 + 4);
    return b;
}

/* ---- round trips ------------------------------------------------------------------ */

static void check_round_trip(const char *path, int n_sizes, const int *sizes, int experiment)
{
    sslrl_mlp *m = make_net(n_sizes, sizes, 1234), *back = NULL;
    sslrl_weights_meta meta, got;
    fill_meta(&meta, experiment);
    assert_int_equal(sslrl_weights_save(path, m, &meta), SSLRL_OK);
    char err[256] = "untouched";
    assert_int_equal(sslrl_weights_load(path, experiment, 33, &back, &got, err, sizeof err),
                     SSLRL_OK);
    assert_string_equal(err, "");
    assert_meta_equal(&meta, &got);
    assert_int_equal(sslrl_mlp_n_layers(back), n_sizes);
    for (int l = 0; l < n_sizes; l++)
        assert_int_equal(sslrl_mlp_size(back, l), sizes[l]);
    assert_int_equal(sslrl_mlp_max_batch(back), 33);
    size_t np = sslrl_mlp_n_params(m);
    assert_int_equal(sslrl_mlp_n_params(back), np);
    assert_memory_equal(sslrl_mlp_params(m), sslrl_mlp_params(back), np * sizeof(double));
    double o1[16], s1[16], o2[16], s2[16];
    sslrl_mlp_get_normalisation(m, o1, s1);
    sslrl_mlp_get_normalisation(back, o2, s2);
    assert_memory_equal(o1, o2, (size_t)sizes[0] * sizeof(double));
    assert_memory_equal(s1, s2, (size_t)sizes[0] * sizeof(double));
    sslrl_rng r;
    sslrl_rng_seed(&r, 5);
    for (int k = 0; k < 20; k++) {
        double x[16], ya, yb;
        for (int i = 0; i < sizes[0]; i++)
            x[i] = sslrl_rng_range(&r, -3, 3);
        assert_int_equal(sslrl_mlp_forward(m, x, &ya), SSLRL_OK);
        assert_int_equal(sslrl_mlp_forward(back, x, &yb), SSLRL_OK);
        assert_true(same_bits(ya, yb));
    }
    sslrl_mlp_destroy(back);
    /* any experiment accepted with 0; meta may be NULL, err may be NULL */
    assert_int_equal(sslrl_weights_load(path, 0, 1, &back, NULL, NULL, 0), SSLRL_OK);
    sslrl_mlp_destroy(back);
    sslrl_mlp_destroy(m);
}

static void test_round_trip(void **state)
{
    fixture *f = *state;
    const int a1[] = {nf(1), 8, 6, 1}, a4[] = {nf(4), 8, 6, 1}, b[] = {nf(2), 16, 1};
    const int c[] = {nf(6), 32, 32, 1}, d[] = {nf(3), 5, 4, 3, 2, 2, 2, 1};
    check_round_trip(f->path, 4, a1, 1);
    check_round_trip(f->path, 4, a4, 4); /* overwrites the file */
    check_round_trip(f->path, 3, b, 2);
    check_round_trip(f->path, 4, c, 6);
    check_round_trip(f->path, 8, d, 3);
    /* the default world of the library round-trips too */
    sslrl_weights_meta meta, got;
    fill_meta(&meta, 5);
    sslrl_world_params_default(&meta.world, SSLRL_FIELD_PAPER);
    const int b5[] = {nf(5), 16, 1};
    sslrl_mlp *m = make_net(3, b5, 3), *back;
    assert_int_equal(sslrl_weights_save(f->path, m, &meta), SSLRL_OK);
    assert_int_equal(sslrl_weights_load(f->path, 5, 1, &back, &got, NULL, 0), SSLRL_OK);
    assert_meta_equal(&meta, &got);
    sslrl_mlp_destroy(m);
    sslrl_mlp_destroy(back);
}

/* A net of the SSL robot model: the file records the model, and the
 * net's inputs are the model's (8 for experiment 1, not the paper's 5). */
static void test_ssl_round_trip(void **state)
{
    fixture *f = *state;
    sslrl_weights_meta meta, got;
    fill_meta(&meta, 1);
    sslrl_world_params_init(&meta.world, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    sslrl_experiment e;
    assert_int_equal(sslrl_experiment_for_world(1, &meta.world, &e), SSLRL_OK);
    assert_int_equal(e.n_features, 8);
    const int sizes[] = {8, 6, 1}, paper[] = {nf(1), 6, 1};
    sslrl_mlp *m = make_net(3, sizes, 5), *back = NULL;
    assert_int_equal(sslrl_weights_save(f->path, m, &meta), SSLRL_OK);
    assert_int_equal(sslrl_weights_load(f->path, 1, 1, &back, &got, NULL, 0), SSLRL_OK);
    assert_meta_equal(&meta, &got);
    assert_int_equal(got.world.robot_model, SSLRL_ROBOT_SSL);
    sslrl_mlp_destroy(back);
    sslrl_mlp *p5 = make_net(3, paper, 5);
    assert_int_equal(sslrl_weights_save(f->path, p5, &meta), SSLRL_EINVAL);
    /* an unknown robot model in the file is refused by name */
    size_t len;
    uint8_t *b = read_all(f->path, &len);
    b[OFF_ROBOT] = 7;
    sslrl_test_fix_crc(b, len);
    write_all(f->path, b, len);
    expect_load(f->path, 1, SSLRL_EFORMAT, "robot_model");
    free(b);
    sslrl_mlp_destroy(p5);
    sslrl_mlp_destroy(m);
}

/* The layout of docs/WEIGHTS.md, checked on the bytes. */
static void test_layout(void **state)
{
    fixture *f = *state;
    size_t len;
    uint8_t *b = saved_file(f->path, &len);
    assert_memory_equal(b, "SSLRLWTS", 8);
    const uint8_t v5[4] = {5, 0, 0, 0}, e3[4] = {3, 0, 0, 0}, l4[4] = {4, 0, 0, 0};
    assert_memory_equal(b + OFF_VERSION, v5, 4);
    assert_memory_equal(b + OFF_EXPERIMENT, e3, 4);
    assert_memory_equal(b + OFF_LAYERS, l4, 4);
    const uint8_t rect[4] = {1, 0, 0, 0}, s8[4] = {8, 0, 0, 0};
    assert_memory_equal(b + OFF_SHAPE, rect, 4);
    assert_memory_equal(b + OFF_SIZES + 4, s8, 4);
    /* field.length = 6.125 = 0x4018800000000000, little-endian */
    const uint8_t len_bytes[8] = {0, 0, 0, 0, 0, 0x80, 0x18, 0x40};
    assert_memory_equal(b + OFF_WORLD, len_bytes, 8);
    /* seed, little-endian */
    const uint8_t seed[8] = {0x10, 0x32, 0x54, 0x76, 0x98, 0xBA, 0xDC, 0xFE};
    assert_memory_equal(b + OFF_META, seed, 8);
    /* every world and training field at its documented place */
    sslrl_weights_meta m;
    fill_meta(&m, 3);
    const sslrl_field *fl = &m.world.field;
    const sslrl_world_params *w = &m.world;
    const double field_a[6] = {fl->length, fl->width, fl->goal_width, fl->goal_depth,
                               fl->goal_wall, fl->boundary};
    const double field_b[4] = {fl->defense_radius, fl->defense_stretch, fl->defense_width,
                               fl->defense_depth};
    const double world[18] = {w->ball_radius, w->ball_mass, w->ball_decel, w->ball_max_speed,
                              w->robot_radius, w->robot_height, w->kicker_half_width,
                              w->kick_reach, w->kick_force, w->kick_duration, w->substep,
                              w->decision_step, w->wall_restitution, w->robot_restitution,
                              w->keeper_max_speed, w->keeper_max_accel, w->keeper_reaction,
                              w->episode_limit};
    for (int i = 0; i < 6; i++)
        assert_true(same_bits(get_f64_at(b, OFF_WORLD + 8 * (size_t)i), field_a[i]));
    for (int i = 0; i < 4; i++)
        assert_true(same_bits(get_f64_at(b, OFF_SHAPE + 4 + 8 * (size_t)i), field_b[i]));
    for (int i = 0; i < 18; i++)
        assert_true(same_bits(get_f64_at(b, OFF_WORLD + 84 + 8 * (size_t)i), world[i]));
    const double robot[16] = {w->robot_accel, w->robot_alpha, w->kicker_distance, w->kick_zone,
                              w->kick_speed, w->kick_damp, w->ball_slide_decel,
                              w->ball_spin_gain, w->ball_drag, w->robot_friction,
                              w->capture_distance, w->wheel_front_angle, w->wheel_back_angle,
                              w->wheel_half_chord, w->wheel_thickness, w->wheel_friction};
    assert_int_equal(get_u32_at(b, OFF_ROBOT), SSLRL_ROBOT_PAPER);
    for (int i = 0; i < 16; i++)
        assert_true(same_bits(get_f64_at(b, OFF_ROBOT + 4 + 8 * (size_t)i), robot[i]));
    assert_int_equal(get_u32_at(b, OFF_META + 8), 65);
    assert_int_equal(get_u32_at(b, OFF_META + 12), 300);
    assert_true(same_bits(get_f64_at(b, OFF_META + 16), m.train.gamma));
    assert_true(same_bits(get_f64_at(b, OFF_META + 24), m.train.epsilon));
    assert_true(same_bits(get_f64_at(b, OFF_META + 32), m.train.epsilon_min));
    assert_true(same_bits(get_f64_at(b, OFF_META + 40), m.train.lr));
    assert_int_equal(get_u32_at(b, OFF_META + 48), 4000);
    /* normalisation and parameters follow the sizes */
    sslrl_mlp *net = saved_net();
    const int nin = nf(3);
    assert_int_equal(get_u32_at(b, OFF_SIZES), nin);
    double off[16], sc[16];
    sslrl_mlp_get_normalisation(net, off, sc);
    for (int i = 0; i < nin; i++) {
        assert_true(same_bits(get_f64_at(b, off_norm() + 8 * (size_t)i), off[i]));
        assert_true(same_bits(get_f64_at(b, off_norm() + 8 * (size_t)(nin + i)), sc[i]));
    }
    const double *prm = sslrl_mlp_params_const(net);
    for (size_t i = 0; i < sslrl_mlp_n_params(net); i++)
        assert_true(same_bits(get_f64_at(b, off_params() + 8 * i), prm[i]));
    /* then an empty calibration (no knots, 0 episodes, seed 0) and a lead
     * speed of 0 */
    const size_t cal = off_params() + 8 * sslrl_mlp_n_params(net);
    assert_int_equal(len, cal + 16 + 8 + 4);
    for (size_t i = 0; i < 16 + 8; i++)
        assert_int_equal(b[cal + i], 0);
    sslrl_mlp_destroy(net);
    uint32_t crc = sslrl_test_crc32(b, len - 4);
    const uint8_t crc_bytes[4] = {(uint8_t)crc, (uint8_t)(crc >> 8), (uint8_t)(crc >> 16),
                                  (uint8_t)(crc >> 24)};
    assert_memory_equal(b + len - 4, crc_bytes, 4);
    /* the CRC is the standard one */
    assert_true(sslrl_test_crc32((const uint8_t *)"123456789", 9) == 0xCBF43926u);
    free(b);
}

/* Saving leaves exactly the file: no temporary behind, mode 0644. */
static void test_save_atomic(void **state)
{
    fixture *f = *state;
    size_t len;
    free(saved_file(f->path, &len));
    free(saved_file(f->path, &len));
    DIR *d = opendir(f->dir);
    assert_non_null(d);
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        if (strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0) {
            n++;
            assert_string_equal(e->d_name, "exp.sslrlw");
        }
    closedir(d);
    assert_int_equal(n, 1);
    struct stat st;
    assert_int_equal(stat(f->path, &st), 0);
    assert_int_equal(st.st_mode & 0777, 0644);
}

static void test_save_invalid(void **state)
{
    fixture *f = *state;
    /* experiments 1 and 2 differ in their input counts */
    assert_true(nf(1) != nf(2));
    const int s3[] = {nf(1), 8, 1}, s7[] = {nf(2), 8, 1};
    sslrl_mlp *m3 = make_net(3, s3, 1), *m7 = make_net(3, s7, 1);
    sslrl_weights_meta meta, bad;
    fill_meta(&meta, 1);
    assert_int_equal(sslrl_weights_save(NULL, m3, &meta), SSLRL_EINVAL);
    assert_int_equal(sslrl_weights_save("", m3, &meta), SSLRL_EINVAL);
    assert_int_equal(sslrl_weights_save(f->path, NULL, &meta), SSLRL_EINVAL);
    assert_int_equal(sslrl_weights_save(f->path, m3, NULL), SSLRL_EINVAL);
    bad = meta, bad.experiment = 0;
    assert_int_equal(sslrl_weights_save(f->path, m3, &bad), SSLRL_EINVAL);
    bad = meta, bad.experiment = 7;
    assert_int_equal(sslrl_weights_save(f->path, m3, &bad), SSLRL_EINVAL);
    /* inputs must match the experiment's state variables */
    assert_int_equal(sslrl_weights_save(f->path, m7, &meta), SSLRL_EINVAL);
    bad = meta, bad.experiment = 2;
    assert_int_equal(sslrl_weights_save(f->path, m3, &bad), SSLRL_EINVAL);
    assert_int_equal(sslrl_weights_save(f->path, m7, &bad), SSLRL_OK);
    /* what load would refuse is not written */
    bad = meta, bad.world.kick_force = NAN;
    assert_int_equal(sslrl_weights_save(f->path, m3, &bad), SSLRL_EINVAL);
    bad = meta, bad.world.field.defense_depth = INFINITY;
    assert_int_equal(sslrl_weights_save(f->path, m3, &bad), SSLRL_EINVAL);
    bad = meta, bad.world.field.defense_shape = (sslrl_defense_shape)7;
    assert_int_equal(sslrl_weights_save(f->path, m3, &bad), SSLRL_EINVAL);
    bad = meta, bad.train.gamma = NAN;
    assert_int_equal(sslrl_weights_save(f->path, m3, &bad), SSLRL_EINVAL);
    bad = meta, bad.train.episodes = -1;
    assert_int_equal(sslrl_weights_save(f->path, m3, &bad), SSLRL_EINVAL);
    /* cannot create the temporary file */
    char nodir[192];
    snprintf(nodir, sizeof nodir, "%s/no/such/dir/x.sslrlw", f->dir);
    assert_int_equal(sslrl_weights_save(nodir, m3, &meta), SSLRL_EIO);
    /* cannot rename over a directory: the temporary is removed */
    char sub[192];
    snprintf(sub, sizeof sub, "%s/adir", f->dir);
    assert_int_equal(mkdir(sub, 0755), 0);
    char inner[224];
    snprintf(inner, sizeof inner, "%s/x", sub);
    assert_int_equal(mkdir(inner, 0755), 0);
    assert_int_equal(sslrl_weights_save(sub, m3, &meta), SSLRL_EIO);
    rmdir(inner);
    DIR *d = opendir(f->dir);
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        assert_null(strstr(e->d_name, ".tmp"));
    closedir(d);
    sslrl_mlp_destroy(m3);
    sslrl_mlp_destroy(m7);
}

/* ---- damaged files ------------------------------------------------------------------- */

static void test_truncated(void **state)
{
    fixture *f = *state;
    size_t len;
    uint8_t *b = saved_file(f->path, &len);
    const size_t cuts[] = {0, 4, 7, 8, 11, 12, 100, 243, 299, 339, 340, 342, 356, 370, 423, 424, 427, 471, 472, 475,
                           off_params(), off_params() + 300, len - 21, len - 20, len - 19, len - 5,
                           len - 4, len - 1};
    for (size_t i = 0; i < sizeof cuts / sizeof cuts[0]; i++) {
        write_all(f->path, b, cuts[i]);
        expect_load(f->path, 3, SSLRL_ETRUNCATED, "truncated");
    }
    /* a short file that is not the start of the magic is foreign */
    write_all(f->path, (const uint8_t *)"abc", 3);
    expect_load(f->path, 3, SSLRL_EFORMAT, "magic");
    free(b);
}

static void test_checksum(void **state)
{
    fixture *f = *state;
    size_t len;
    uint8_t *b = saved_file(f->path, &len);
    const size_t where[] = {OFF_WORLD + 3, OFF_META + 20, off_params() + 8 * 40 + 7, len - 5,
                            len - 1};
    for (size_t i = 0; i < sizeof where / sizeof where[0]; i++) {
        b[where[i]] ^= 0x10;
        write_all(f->path, b, len);
        expect_load(f->path, 3, SSLRL_ECHECKSUM, "checksum");
        b[where[i]] ^= 0x10;
    }
    write_all(f->path, b, len);
    sslrl_mlp *m;
    assert_int_equal(sslrl_weights_load(f->path, 3, 1, &m, NULL, NULL, 0), SSLRL_OK);
    sslrl_mlp_destroy(m);
    free(b);
}

static void test_bad_magic(void **state)
{
    fixture *f = *state;
    size_t len;
    uint8_t *b = saved_file(f->path, &len);
    b[0] = 'X';
    sslrl_test_fix_crc(b, len);
    write_all(f->path, b, len);
    expect_load(f->path, 3, SSLRL_EFORMAT, "magic");
    /* a text file */
    write_all(f->path, (const uint8_t *)"weights: 0.1 0.2 0.3\n", 21);
    expect_load(f->path, 0, SSLRL_EFORMAT, "magic");
    free(b);
}

static void test_version(void **state)
{
    fixture *f = *state;
    size_t len;
    uint8_t *b = saved_file(f->path, &len);
    /* 1: before the robot model; 2: before the SSL body; 6: after this build */
    const uint32_t versions[] = {1, 2, 6, 0, 0xFFFFFFFFu};
    for (size_t i = 0; i < 5; i++) {
        put_u32_at(b, OFF_VERSION, versions[i]);
        sslrl_test_fix_crc(b, len); /* only the version is wrong */
        write_all(f->path, b, len);
        expect_load(f->path, 3, SSLRL_EVERSION, "version");
    }
    /* a version-6 file is refused by its version even if it is shorter */
    write_all(f->path, b, 40);
    expect_load(f->path, 3, SSLRL_EVERSION, "version");
    free(b);
}

/* A version-4 file (no lead: its 8 bytes gone) and a version-3 file (no
 * calibration either: the 16 bytes of its empty head gone too) still load,
 * with the same net and record, no lead and no calibration; the version-3
 * bytes called version 4 are refused: their checksum is read as the knot
 * count. */
static void test_version_3_loads(void **state)
{
    fixture *f = *state;
    size_t len;
    uint8_t *b = saved_file(f->path, &len);
    sslrl_mlp *m4 = NULL, *m3 = NULL;
    sslrl_weights_meta meta4, meta3;
    assert_int_equal(sslrl_weights_load(f->path, 3, 1, &m4, &meta4, NULL, 0), SSLRL_OK);
    const size_t len4 = len - 8;
    write_as_version(f->path, b, len4, 4);
    memset(&meta3, 0x5A, sizeof meta3);
    assert_int_equal(sslrl_weights_load(f->path, 3, 1, &m3, &meta3, NULL, 0), SSLRL_OK);
    assert_true(meta3.lead_speed == 0);
    assert_meta_equal(&meta4, &meta3);
    sslrl_mlp_destroy(m3);
    m3 = NULL;
    len = len4;
    const size_t len3 = len - 16;
    write_as_version(f->path, b, len3, 3);
    memset(&meta3, 0x5A, sizeof meta3);
    assert_int_equal(sslrl_weights_load(f->path, 3, 1, &m3, &meta3, NULL, 0), SSLRL_OK);
    assert_int_equal(meta3.calib.n, 0);
    assert_meta_equal(&meta4, &meta3);
    assert_memory_equal(sslrl_mlp_params(m4), sslrl_mlp_params(m3),
                        sslrl_mlp_n_params(m4) * sizeof(double));
    write_as_version(f->path, b, len3, 4);
    expect_load(f->path, 3, SSLRL_EFORMAT, "knots");
    sslrl_mlp_destroy(m3);
    sslrl_mlp_destroy(m4);
    free(b);
}

/* ---- the value calibration ---------------------------------------------------------- */

/* Two time groups. From 0 s: the value 0.1 / 0.3 / 0.6 means cost 0.2 /
 * 0.5 / 1.1; from 2 s: the value 0.2 / 0.5 means cost 0.7 / 1.3. */
static void fill_calib(sslrl_value_calibration *c)
{
    const double t[] = {0, 0, 0, 2, 2}, v[] = {0.1, 0.3, 0.6, 0.2, 0.5},
                 cost[] = {0.2, 0.5, 1.1, 0.7, 1.3}, goal[] = {0.9, 0.6, 0.1, 0.5, 0.2},
                 steps[] = {20, 45, 80, 10, 30};
    sslrl_test_calibration(c, 5, 1500, t, v, cost, goal, steps);
    c->first_seed = 975000000ull;
}

/* Saved and loaded bit for bit; read within the group of the skill's time
 * as a step function: the first knot whose value is at least the value's,
 * the last above them all. */
static void test_calibration_round_trip(void **state)
{
    fixture *f = *state;
    sslrl_weights_meta meta, got;
    fill_meta(&meta, 3);
    fill_calib(&meta.calib);
    meta.calib.cost[1] = 0.5 / 3.0 + 0.3; /* not a short decimal */
    sslrl_mlp *m = saved_net(), *back = NULL;
    assert_int_equal(sslrl_weights_save(f->path, m, &meta), SSLRL_OK);
    size_t len;
    uint8_t *b = read_all(f->path, &len);
    const size_t cal = off_params() + 8 * sslrl_mlp_n_params(m);
    assert_int_equal(len, cal + 16 + 5 * 40 + 8 + 4);
    assert_int_equal(get_u32_at(b, cal), 5);
    assert_int_equal(get_u32_at(b, cal + 4), 1500);
    assert_true(same_bits(get_f64_at(b, cal + 16 + 40 + 16), meta.calib.cost[1]));
    assert_true(same_bits(get_f64_at(b, cal + 16 + 3 * 40), 2.0));
    free(b);
    assert_int_equal(sslrl_weights_load(f->path, 3, 1, &back, &got, NULL, 0), SSLRL_OK);
    assert_meta_equal(&meta, &got);

    sslrl_value_calibration c;
    fill_calib(&c);
    const struct { double v, t, cost, goal, steps; } at[] = {
        {0.1, 0, 0.2, 0.9, 20},  {0.2, 0.5, 0.5, 0.6, 45},   {0.45, 1.99, 1.1, 0.1, 80},
        {0.6, 0, 1.1, 0.1, 80},  {0.0, 0, 0.2, 0.9, 20},     {1.0, 1, 1.1, 0.1, 80},
        {0.2, 2, 0.7, 0.5, 10},  {0.35, 9, 1.3, 0.2, 30},    {0.9, 2.5, 1.3, 0.2, 30},
        {0.0, 50, 0.7, 0.5, 10}, {0.2, -1, 0.5, 0.6, 45},    {NAN, 0, 1.1, 0.1, 80},
        {nextafter(0.3, 1), 0, 1.1, 0.1, 80},
    };
    for (size_t i = 0; i < sizeof at / sizeof at[0]; i++) {
        sslrl_value_estimate e = sslrl_value_calibration_apply(&c, at[i].v, at[i].t);
        if (e.cost != at[i].cost || e.goal != at[i].goal || e.steps != at[i].steps)
            fail_msg("case %zu (value %g, time %g): %g %g %g", i, at[i].v, at[i].t, e.cost, e.goal,
                     e.steps);
    }
    c.n = 1;
    sslrl_value_estimate one = sslrl_value_calibration_apply(&c, 0.7, 3);
    assert_float_equal(one.cost, 0.2, 0);
    sslrl_mlp_destroy(back);
    sslrl_mlp_destroy(m);
}

/* Every impossible calibration: the check names the knot and the bound,
 * save refuses it, and a file carrying it (checksum fixed) is refused by
 * load with the same reason. */
static void test_calibration_refused(void **state)
{
    fixture *f = *state;
    struct {
        int field;      /* 0 time, 1 value, 2 cost, 3 goal, 4 steps, -1 the knot count, -2 episodes */
        int knot;
        double to;
        const char *says;
    } bad[] = {
        {1, 1, 0.1, "does not increase"}, {1, 2, 0.25, "does not increase"},
        {1, 4, 0.2, "does not increase"}, {2, 2, 0.4, "decreases"},
        {2, 4, 0.6, "decreases"},         {1, 0, -0.01, "outside"},
        {1, 2, 1.5, "outside"},           {2, 0, NAN, "outside"},
        {3, 1, 1.01, "outside"},          {4, 2, -1, "outside"},
        {2, 1, 101, "outside"},           {3, 0, INFINITY, "outside"},
        {0, 0, 0.5, "must start at 0"},   {0, 4, 1.5, "time 1.5 decreases"},
        {0, 3, 1001, "outside"},          {0, 1, -0.5, "outside"},
        {-1, 0, 65, "knots"},             {-1, 0, -1, "knots"},
        {-2, 0, 0, "episodes"},
    };
    sslrl_mlp *m = saved_net();
    sslrl_weights_meta good;
    fill_meta(&good, 3);
    fill_calib(&good.calib);
    assert_int_equal(sslrl_weights_save(f->path, m, &good), SSLRL_OK);
    size_t len;
    uint8_t *b = read_all(f->path, &len);
    const size_t cal = off_params() + 8 * sslrl_mlp_n_params(m);
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        sslrl_weights_meta meta = good;
        sslrl_value_calibration *c = &meta.calib;
        double *col[] = {c->time, c->value, c->cost, c->goal, c->steps};
        if (bad[i].field >= 0)
            col[bad[i].field][bad[i].knot] = bad[i].to;
        else if (bad[i].field == -1)
            c->n = (int)bad[i].to;
        else
            c->episodes = (int)bad[i].to;
        char why[128];
        assert_int_equal(sslrl_value_calibration_check(c, why, sizeof why), SSLRL_EINVAL);
        if (!strstr(why, bad[i].says))
            fail_msg("case %zu: \"%s\" does not say \"%s\"", i, why, bad[i].says);
        assert_int_equal(sslrl_weights_save(f->path, m, &meta), SSLRL_EINVAL);
        if (bad[i].field == -1)
            continue; /* another length: below */
        uint8_t *x = malloc(len);
        assert_non_null(x);
        memcpy(x, b, len);
        if (bad[i].field >= 0)
            put_f64_at(x, cal + 16 + 40 * (size_t)bad[i].knot + 8 * (size_t)bad[i].field, bad[i].to);
        else
            put_u32_at(x, cal + 4, (uint32_t)bad[i].to);
        sslrl_test_fix_crc(x, len);
        write_all(f->path, x, len);
        expect_load(f->path, 3, SSLRL_EFORMAT, bad[i].says);
        free(x);
    }
    /* a knot count beyond the maximum, before the length is taken from it */
    put_u32_at(b, cal, SSLRL_CALIBRATION_MAX_KNOTS + 1);
    sslrl_test_fix_crc(b, len);
    write_all(f->path, b, len);
    expect_load(f->path, 3, SSLRL_EFORMAT, "calibration of 65 knots");
    /* more knots than the file holds: cut inside the knots */
    put_u32_at(b, cal, 6);
    sslrl_test_fix_crc(b, len);
    write_all(f->path, b, len);
    expect_load(f->path, 3, SSLRL_ETRUNCATED, "truncated");
    assert_int_equal(sslrl_value_calibration_check(NULL, NULL, 0), SSLRL_EINVAL);
    free(b);
    sslrl_mlp_destroy(m);
}

static void test_wrong_experiment(void **state)
{
    fixture *f = *state;
    size_t len;
    uint8_t *b = saved_file(f->path, &len);
    expect_load(f->path, 1, SSLRL_EMISMATCH, "written for experiment 3, expected 1");
    expect_load(f->path, 4, SSLRL_EMISMATCH, "expected 4");
    /* experiment 2 has more state variables than the net has inputs */
    char text[64];
    snprintf(text, sizeof text, "%d inputs, experiment 2 needs %d", nf(3), nf(2));
    put_u32_at(b, OFF_EXPERIMENT, 2);
    sslrl_test_fix_crc(b, len);
    write_all(f->path, b, len);
    expect_load(f->path, 0, SSLRL_EMISMATCH, text);
    expect_load(f->path, 2, SSLRL_EMISMATCH, text);
    free(b);
}

/* Contents no trainer could have written, with a valid checksum. */
static void test_impossible_contents(void **state)
{
    fixture *f = *state;
    size_t len;
    uint8_t *orig = saved_file(f->path, &len);
    uint8_t *b = malloc(len + 16);
    assert_non_null(b);
    const size_t on = off_norm(), op = off_params(), sc0 = on + 8 * (size_t)nf(3);
    struct {
        size_t off;
        int is_double;
        double d;
        uint32_t u;
        const char *text;
    } cases[] = {
        {OFF_EXPERIMENT, 0, 0, 0, "experiment 0"},
        {OFF_EXPERIMENT, 0, 0, 7, "experiment 7"},
        {OFF_LAYERS, 0, 0, 1, "layers"},
        {OFF_LAYERS, 0, 0, 9, "layers"},
        {OFF_LAYERS, 0, 0, 0xFFFFFFFFu, "layers"},
        {OFF_SIZES + 4, 0, 0, 0, "units"},
        {OFF_SIZES + 4, 0, 0, SSLRL_MLP_MAX_WIDTH + 1, "units"},
        {OFF_SIZES + 12, 0, 0, 2, "units"}, /* output layer of 2 */
        {OFF_SHAPE, 0, 0, 2, "defense_shape"},
        {OFF_WORLD + 8, 1, NAN, 0, "field.width"},
        {OFF_WORLD + 6 * 8 + 4 + 3 * 8, 1, INFINITY, 0, "field.defense_depth"},
        {OFF_WORLD + 84 + 8 * 8, 1, -INFINITY, 0, "kick_force"},
        {OFF_META + 16 + 8, 1, NAN, 0, "train.epsilon"},
        {OFF_META + 8, 0, 0, 0xFFFFFFFFu, "train.episodes"},
        {on + 8, 1, NAN, 0, "normalisation of input 1"},        /* offset */
        {sc0, 1, 0.0, 0, "normalisation of input 0"},          /* zero scale */
        {sc0 + 16, 1, INFINITY, 0, "normalisation of input 2"},
        {op + 8 * 50, 1, NAN, 0, "parameter 50"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        memcpy(b, orig, len);
        if (cases[i].is_double)
            put_f64_at(b, cases[i].off, cases[i].d);
        else
            put_u32_at(b, cases[i].off, cases[i].u);
        sslrl_test_fix_crc(b, len);
        write_all(f->path, b, len);
        expect_load(f->path, 0, SSLRL_EFORMAT, cases[i].text);
    }
    /* data after the checksum */
    memcpy(b, orig, len);
    b[len] = 0;
    write_all(f->path, b, len + 1);
    expect_load(f->path, 3, SSLRL_EFORMAT, "after the checksum");
    free(b);
    free(orig);
}

/* ---- physically impossible contents (valid checksum) --------------------------- */

/* Byte offset of a world double in the file: the 6 field doubles, the
 * shape, the 4 defense doubles, then the 18 world doubles of world.h. */
static size_t world_at(int field_index, int world_index)
{
    if (field_index >= 0)
        return field_index < 6 ? OFF_WORLD + 8 * (size_t)field_index
                               : OFF_SHAPE + 4 + 8 * (size_t)(field_index - 6);
    return OFF_WORLD + 84 + 8 * (size_t)world_index;
}

enum { F_LENGTH, F_WIDTH, F_GOAL_WIDTH, F_GOAL_DEPTH, F_GOAL_WALL, F_BOUNDARY, F_DEF_RADIUS,
       F_DEF_STRETCH, F_DEF_WIDTH, F_DEF_DEPTH };
enum { W_BALL_RADIUS, W_BALL_MASS, W_BALL_DECEL, W_BALL_MAX_SPEED, W_ROBOT_RADIUS,
       W_ROBOT_HEIGHT, W_KICKER_HALF, W_KICK_REACH, W_KICK_FORCE, W_KICK_DURATION, W_SUBSTEP,
       W_DECISION, W_WALL_REST, W_ROBOT_REST, W_KEEPER_SPEED, W_KEEPER_ACCEL, W_KEEPER_REACT,
       W_EPISODE };

/* Files whose checksum is right but whose numbers no world can have: each
 * class of the header mutations that once aborted ODE, hung an episode's
 * start or were accepted silently. Every one is refused, with the field
 * and the bound in the message. */
static void test_unphysical_contents(void **state)
{
    fixture *f = *state;
    size_t len;
    uint8_t *orig = saved_file(f->path, &len);
    uint8_t *b = malloc(len);
    assert_non_null(b);
    const size_t sc0 = off_norm() + 8 * (size_t)nf(3);
    struct {
        const char *cls;
        size_t off;
        double d;
        const char *text;
    } cases[] = {
        {"mass", world_at(-1, W_BALL_MASS), 1e-300, "ball_mass = 1e-300 kg: outside its bounds [0.01, 1] kg"},
        {"mass", world_at(-1, W_BALL_MASS), 5e3, "ball_mass"},
        {"mass", world_at(-1, W_BALL_MASS), -0.046, "ball_mass"},
        {"size", world_at(-1, W_BALL_RADIUS), 1e-200, "ball_radius"},
        {"size", world_at(-1, W_BALL_RADIUS), 0.5, "ball_radius"},
        {"size", world_at(-1, W_ROBOT_RADIUS), 1e10, "robot_radius"},
        {"size", world_at(-1, W_ROBOT_HEIGHT), 0.0, "robot_height"},
        {"size", world_at(-1, W_KICKER_HALF), 0.2, "kicker_half_width"}, /* wider than the robot */
        {"field", world_at(F_LENGTH, -1), 1e-3, "field.length"},
        {"field", world_at(F_WIDTH, -1), 1e300, "field.width"},
        {"field", world_at(F_GOAL_WIDTH, -1), 1e-9, "field.goal_width"},
        {"field", world_at(F_GOAL_WIDTH, -1), 4.5, "narrower than field.width"},
        {"field", world_at(F_BOUNDARY, -1), -1.0, "field.boundary"},
        {"defense", world_at(F_DEF_DEPTH, -1), 3.0, "halfway line"},
        {"defense", world_at(F_DEF_DEPTH, -1), 1e9, "field.defense_depth"},
        {"defense", world_at(F_DEF_WIDTH, -1), 4.3, "field.defense_width"},
        {"steps", world_at(-1, W_SUBSTEP), 1e-300, "substep"},
        {"steps", world_at(-1, W_SUBSTEP), 0.0071, "whole number"},
        {"steps", world_at(-1, W_SUBSTEP), 1e-4, "decision_step"}, /* 333 substeps */
        {"steps", world_at(-1, W_DECISION), 1e300, "decision_step"},
        {"steps", world_at(-1, W_EPISODE), 1e300, "episode_limit"},
        {"steps", world_at(-1, W_EPISODE), 1e-3, "episode_limit"},
        {"steps", world_at(-1, W_KICK_DURATION), 0.09, "kick_duration"},
        {"keeper", world_at(-1, W_KEEPER_SPEED), 0.0, "keeper_max_speed"},
        {"keeper", world_at(-1, W_KEEPER_ACCEL), 1e9, "keeper_max_accel"},
        {"keeper", world_at(-1, W_KEEPER_REACT), -1.0, "keeper_reaction"},
        {"ball", world_at(-1, W_BALL_DECEL), -2.0, "ball_decel"},
        {"ball", world_at(-1, W_BALL_MAX_SPEED), 0.0, "ball_max_speed"},
        {"ball", world_at(-1, W_WALL_REST), 2.0, "wall_restitution"},
        {"ball", world_at(-1, W_ROBOT_REST), -0.5, "robot_restitution"},
        {"kick", world_at(-1, W_KICK_FORCE), 1e12, "kick_force"},
        {"kick", world_at(-1, W_KICK_REACH), 5.0, "kick_reach"},
        {"train", OFF_META + 16, 0.0, "train.gamma = 0 is outside (0, 1]"},
        {"train", OFF_META + 16, 1.5, "train.gamma"},
        {"train", OFF_META + 40, 1e9, "train.lr"},
        {"net", sc0, 1e-300, "normalisation of input 0"},
        {"net", off_params() + 8 * 3, 1e300, "parameter 3"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        memcpy(b, orig, len);
        put_f64_at(b, cases[i].off, cases[i].d);
        sslrl_test_fix_crc(b, len);
        write_all(f->path, b, len);
        expect_load(f->path, 0, SSLRL_EFORMAT, cases[i].text);
    }
    /* the rounded defense area of the paper's field, grown over the field */
    memcpy(b, orig, len);
    put_u32_at(b, OFF_SHAPE, SSLRL_DEFENSE_ROUNDED);
    put_f64_at(b, world_at(F_DEF_RADIUS, -1), 2.9);
    sslrl_test_fix_crc(b, len);
    write_all(f->path, b, len);
    expect_load(f->path, 0, SSLRL_EFORMAT, "field.defense_radius = 2.9 m: the defense area");
    free(b);
    free(orig);
}

/* A FIFO named like a weights file: refused at once, never waited on. */
static void test_fifo_refused(void **state)
{
    fixture *f = *state;
    char fifo[192];
    snprintf(fifo, sizeof fifo, "%s/exp1.sslrlw", f->dir);
    assert_int_equal(mkfifo(fifo, 0644), 0);
    alarm(10); /* before the fix, open() waited for a writer forever */
    expect_load(fifo, 0, SSLRL_EIO, "not a regular file");
    alarm(0);
    unlink(fifo);
}

/* The in-memory parser: the same result as the file, the same refusals. */
static void test_parse_buffer(void **state)
{
    fixture *f = *state;
    size_t len;
    uint8_t *b = saved_file(f->path, &len);
    sslrl_mlp *a = NULL, *m = NULL;
    sslrl_weights_meta ma, mb;
    char err[256];
    assert_int_equal(sslrl_weights_load(f->path, 3, 2, &a, &ma, err, sizeof err), SSLRL_OK);
    assert_int_equal(sslrl_weights_parse(b, len, "mem", 3, 2, &m, &mb, err, sizeof err),
                     SSLRL_OK);
    assert_string_equal(err, "");
    assert_meta_equal(&ma, &mb);
    assert_int_equal(sslrl_mlp_n_params(a), sslrl_mlp_n_params(m));
    assert_memory_equal(sslrl_mlp_params_const(a), sslrl_mlp_params_const(m),
                        sslrl_mlp_n_params(m) * sizeof(double));
    sslrl_mlp_destroy(a);
    sslrl_mlp_destroy(m);
    m = NULL;
    assert_int_equal(sslrl_weights_parse(b, len - 1, "mem", 3, 2, &m, NULL, err, sizeof err),
                     SSLRL_ETRUNCATED);
    assert_non_null(strstr(err, "mem: truncated"));
    assert_int_equal(sslrl_weights_parse(NULL, 0, NULL, 0, 1, &m, NULL, err, sizeof err),
                     SSLRL_ETRUNCATED);
    assert_non_null(strstr(err, "(buffer)"));
    assert_int_equal(sslrl_weights_parse(b, len, "mem", 1, 1, &m, NULL, err, sizeof err),
                     SSLRL_EMISMATCH);
    assert_int_equal(sslrl_weights_parse(NULL, 4, "mem", 0, 1, &m, NULL, err, sizeof err),
                     SSLRL_EINVAL);
    assert_int_equal(sslrl_weights_parse(b, len, "mem", 0, 0, &m, NULL, err, sizeof err),
                     SSLRL_EINVAL);
    assert_null(m);
    free(b);
}

static void test_unreadable(void **state)
{
    fixture *f = *state;
    char missing[192];
    snprintf(missing, sizeof missing, "%s/missing.sslrlw", f->dir);
    expect_load(missing, 0, SSLRL_EIO, "cannot open");
    expect_load(f->dir, 0, SSLRL_EIO, "regular file"); /* a directory */
    /* far larger than any weights file: refused without reading it */
    int fd = open(f->path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    assert_true(fd >= 0);
    assert_int_equal(write(fd, "SSLRLWTS", 8), 8);
    assert_int_equal(ftruncate(fd, (off_t)65 << 20), 0); /* sparse */
    close(fd);
    expect_load(f->path, 0, SSLRL_EFORMAT, "larger");
}

static void test_load_invalid(void **state)
{
    fixture *f = *state;
    size_t len;
    free(saved_file(f->path, &len));
    sslrl_mlp *m = NULL;
    char err[128];
    assert_int_equal(sslrl_weights_load(NULL, 0, 1, &m, NULL, err, sizeof err), SSLRL_EINVAL);
    assert_true(strlen(err) > 0);
    assert_int_equal(sslrl_weights_load(f->path, 0, 1, NULL, NULL, err, sizeof err), SSLRL_EINVAL);
    assert_non_null(strstr(err, f->path));
    assert_int_equal(sslrl_weights_load(f->path, 0, 0, &m, NULL, err, sizeof err), SSLRL_EINVAL);
    assert_int_equal(sslrl_weights_load(f->path, -1, 1, &m, NULL, err, sizeof err), SSLRL_EINVAL);
    assert_int_equal(sslrl_weights_load(f->path, 7, 1, &m, NULL, err, sizeof err), SSLRL_EINVAL);
    assert_null(m);
    /* a tiny message buffer is filled and terminated, never overrun */
    char tiny[6];
    memset(tiny, 'x', sizeof tiny);
    assert_int_equal(sslrl_weights_load(f->path, 1, 1, &m, NULL, tiny, sizeof tiny),
                     SSLRL_EMISMATCH);
    assert_int_equal(strlen(tiny), sizeof tiny - 1);
    assert_int_equal(sslrl_weights_load(f->path, 1, 1, &m, NULL, tiny, 0), SSLRL_EMISMATCH);
    assert_int_equal(sslrl_weights_load(f->path, 1, 1, &m, NULL, NULL, 99), SSLRL_EMISMATCH);
    assert_null(m);
}

/* ---- the lead speed ---------------------------------------------------------------- */

/* A moving-ball file carries its lead speed in the 8 bytes before the
 * checksum; it round-trips, reaches the loaded skill's experiment, and is
 * refused out of range or for a stationary ball, in a file and in a save. */
static void test_lead_speed(void **state)
{
    fixture *f = *state;
    sslrl_weights_meta meta, got;
    fill_meta(&meta, 2);
    meta.train.gamma = 1;
    meta.lead_speed = 1.25;
    const int sizes[] = {nf(2), 8, 1};
    sslrl_mlp *m = make_net(3, sizes, 3), *back = NULL;
    assert_int_equal(sslrl_weights_save(f->path, m, &meta), SSLRL_OK);
    size_t len;
    uint8_t *b = read_all(f->path, &len);
    assert_true(same_bits(get_f64_at(b, len - 12), 1.25));
    assert_int_equal(sslrl_weights_load(f->path, 2, 1, &back, &got, NULL, 0), SSLRL_OK);
    assert_meta_equal(&meta, &got);
    sslrl_mlp_destroy(back);
    sslrl_experiment e;
    assert_int_equal(sslrl_weights_experiment(&got, &e), SSLRL_OK);
    assert_true(e.lead_speed == 1.25 && e.moving_ball);
    sslrl_skill *k = NULL;
    assert_int_equal(sslrl_skill_load(f->path, 2, &k, NULL, NULL, 0), SSLRL_OK);
    assert_true(sslrl_skill_experiment(k)->lead_speed == 1.25);
    sslrl_skill_destroy(k);
    const double bad[] = {-1, 0.01, 11, NAN, INFINITY};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        put_f64_at(b, len - 12, bad[i]);
        sslrl_test_fix_crc(b, len);
        write_all(f->path, b, len);
        expect_load(f->path, 2, SSLRL_EFORMAT, "lead speed");
        meta.lead_speed = bad[i];
        assert_int_equal(sslrl_weights_save(f->path, m, &meta), SSLRL_EINVAL);
    }
    /* a stationary ball has nothing to lead */
    meta.lead_speed = 1.0;
    meta.experiment = 1;
    assert_int_equal(sslrl_weights_save(f->path, m, &meta), SSLRL_EINVAL);
    free(b);
    sslrl_mlp_destroy(m);
}

/* ---- the file tools -------------------------------------------------------------- */

/* tools/weights-upgrade turns a version-2 file (the version-5 bytes
 * without the SSL body, the calibration and the lead speed), a version-3
 * file (without the calibration and the lead) and a version-4 file
 * (without the lead) back into exactly the version-5 file that carries the
 * closed body, no calibration and no lead; tools/weights-set changes one
 * recorded parameter and nothing else (a calibration aside, which it
 * drops), sets a moving-ball file's lead speed, and refuses a name it does
 * not know and a lead in a file too old to hold one. */
static void test_file_tools(void **state)
{
    fixture *f = *state;
    sslrl_weights_meta meta, got;
    fill_meta(&meta, 3);
    sslrl_world_params_init(&meta.world, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    meta.world.capture_distance = 0; /* what a version-2 SSL file was */
    sslrl_experiment e;
    sslrl_experiment_for_world(3, &meta.world, &e);
    const int sizes[] = {e.n_features, 8, 6, 1};
    sslrl_mlp *m = make_net(4, sizes, 7);
    assert_int_equal(sslrl_weights_save(f->path, m, &meta), SSLRL_OK);
    size_t len;
    uint8_t *v5 = read_all(f->path, &len);
    uint8_t *old = malloc(len);
    assert_non_null(old);
    char cmd[512];
    snprintf(cmd, sizeof cmd, "tools/weights-upgrade %s > /dev/null", f->path);
    for (uint32_t version = 2; version <= 4; version++) {
        /* version 4: the lead's 8 bytes gone; 3: the calibration's 16-byte
         * head too; 2: the body too */
        const size_t body = version == 2 ? BODY_LEN : 0, n = len - 8 - (version < 4 ? 16 : 0) - body;
        memcpy(old, v5, OFF_BODY);
        memcpy(old + OFF_BODY, v5 + OFF_BODY + body, n - OFF_BODY);
        write_as_version(f->path, old, n, version);
        assert_int_equal(system(cmd), 0);
        assert_file_holds(f->path, v5, len);
    }
    size_t len2;
    uint8_t *up;

    snprintf(cmd, sizeof cmd, "tools/weights-set %s ball_decel=0.5 > /dev/null", f->path);
    assert_int_equal(system(cmd), 0);
    sslrl_mlp *back = NULL;
    assert_int_equal(sslrl_weights_load(f->path, 3, 1, &back, &got, NULL, 0), SSLRL_OK);
    assert_true(got.world.ball_decel == 0.5);
    got.world.ball_decel = meta.world.ball_decel;
    assert_meta_equal(&meta, &got);
    assert_memory_equal(sslrl_mlp_params(m), sslrl_mlp_params(back),
                        sslrl_mlp_n_params(m) * sizeof(double));
    sslrl_mlp_destroy(back);
    up = read_all(f->path, &len2);
    snprintf(cmd, sizeof cmd, "tools/weights-set %s no_such_thing=1 2> /dev/null", f->path);
    int rc = system(cmd);
    assert_true(WIFEXITED(rc) && WEXITSTATUS(rc) == 2);
    assert_file_holds(f->path, up, len2);
    free(up);
    /* a calibrated file: the calibration goes with the old world */
    meta.world.ball_decel = 0.5;
    fill_calib(&meta.calib);
    assert_int_equal(sslrl_weights_save(f->path, m, &meta), SSLRL_OK);
    snprintf(cmd, sizeof cmd, "tools/weights-set %s ball_decel=0.25 > /dev/null", f->path);
    assert_int_equal(system(cmd), 0);
    assert_int_equal(sslrl_weights_load(f->path, 3, 1, &back, &got, NULL, 0), SSLRL_OK);
    assert_true(got.world.ball_decel == 0.25);
    assert_int_equal(got.calib.n, 0);
    sslrl_mlp_destroy(back);
    /* sizes that do not add up (checksum fixed): refused with a message,
     * the file left alone */
    uint8_t *b = read_all(f->path, &len);
    put_u32_at(b, OFF_SIZES + 4, 900);
    sslrl_test_fix_crc(b, len);
    write_all(f->path, b, len);
    snprintf(cmd, sizeof cmd, "tools/weights-set %s ball_decel=0.25 > /dev/null 2>&1", f->path);
    rc = system(cmd);
    assert_true(WIFEXITED(rc) && WEXITSTATUS(rc) == 1);
    assert_file_holds(f->path, b, len);
    free(b);
    free(old);
    free(v5);
    sslrl_mlp_destroy(m);

    /* the lead speed of a moving-ball file, and none in a version-4 file */
    fill_meta(&meta, 2);
    meta.train.gamma = 1;
    fill_calib(&meta.calib);
    const int sizes2[] = {nf(2), 8, 1};
    m = make_net(3, sizes2, 9);
    assert_int_equal(sslrl_weights_save(f->path, m, &meta), SSLRL_OK);
    /* a calibrated version-4 file keeps its calibration through the upgrade */
    uint8_t *c5 = read_all(f->path, &len);
    uint8_t *c4 = malloc(len);
    assert_non_null(c4);
    memcpy(c4, c5, len - 12);
    write_as_version(f->path, c4, len - 8, 4);
    snprintf(cmd, sizeof cmd, "tools/weights-upgrade %s > /dev/null", f->path);
    assert_int_equal(system(cmd), 0);
    assert_file_holds(f->path, c5, len);
    free(c4);
    free(c5);
    snprintf(cmd, sizeof cmd, "tools/weights-set %s lead_speed=1.5 > /dev/null", f->path);
    assert_int_equal(system(cmd), 0);
    assert_int_equal(sslrl_weights_load(f->path, 2, 1, &back, &got, NULL, 0), SSLRL_OK);
    assert_true(got.lead_speed == 1.5);
    assert_int_equal(got.calib.n, 0);
    got.lead_speed = 0;
    memset(&got.calib, 0, sizeof got.calib);
    memset(&meta.calib, 0, sizeof meta.calib);
    assert_meta_equal(&meta, &got);
    sslrl_mlp_destroy(back);
    b = read_all(f->path, &len);
    write_as_version(f->path, b, len - 8, 4);
    snprintf(cmd, sizeof cmd, "tools/weights-set %s lead_speed=1 2> /dev/null", f->path);
    rc = system(cmd);
    assert_true(WIFEXITED(rc) && WEXITSTATUS(rc) == 2);
    free(b);
    sslrl_mlp_destroy(m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_round_trip, setup, teardown),
        cmocka_unit_test_setup_teardown(test_ssl_round_trip, setup, teardown),
        cmocka_unit_test_setup_teardown(test_layout, setup, teardown),
        cmocka_unit_test_setup_teardown(test_lead_speed, setup, teardown),
        cmocka_unit_test_setup_teardown(test_save_atomic, setup, teardown),
        cmocka_unit_test_setup_teardown(test_save_invalid, setup, teardown),
        cmocka_unit_test_setup_teardown(test_truncated, setup, teardown),
        cmocka_unit_test_setup_teardown(test_checksum, setup, teardown),
        cmocka_unit_test_setup_teardown(test_bad_magic, setup, teardown),
        cmocka_unit_test_setup_teardown(test_version, setup, teardown),
        cmocka_unit_test_setup_teardown(test_version_3_loads, setup, teardown),
        cmocka_unit_test_setup_teardown(test_calibration_round_trip, setup, teardown),
        cmocka_unit_test_setup_teardown(test_calibration_refused, setup, teardown),
        cmocka_unit_test_setup_teardown(test_wrong_experiment, setup, teardown),
        cmocka_unit_test_setup_teardown(test_impossible_contents, setup, teardown),
        cmocka_unit_test_setup_teardown(test_unphysical_contents, setup, teardown),
        cmocka_unit_test_setup_teardown(test_fifo_refused, setup, teardown),
        cmocka_unit_test_setup_teardown(test_parse_buffer, setup, teardown),
        cmocka_unit_test_setup_teardown(test_unreadable, setup, teardown),
        cmocka_unit_test_setup_teardown(test_load_invalid, setup, teardown),
        cmocka_unit_test_setup_teardown(test_file_tools, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
