/* sslrl-bench: decision latency of the lookahead per experiment and per
 * regime (ball out of reach, near, touching), on one thread or split over
 * several (--parts). */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sslrl/error.h"
#include "sslrl/skill.h"
#include "sslrl/weights.h"
#include "tool_common.h"

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* A test-episode start with the robot at distance d from the ball (the
 * SSL robot: d measured from its kicker plate when it faces the ball; in
 * the touch regime (`touching`) with the open body, the ball anywhere from
 * under the body to a wheel's face when it faces elsewhere; moving at up
 * to 2 m/s). */
static sslrl_state place(const sslrl_experiment *e, const sslrl_world_params *p, sslrl_rng *r, double dmin,
                         double dmax, int touching)
{
    const int ssl = p->robot_model == SSLRL_ROBOT_SSL;
    const sslrl_field *f = &p->field;
    for (;;) {
        sslrl_state s;
        sslrl_experiment_start(e, p, SSLRL_TEST_SEED_BASE + sslrl_rng_below(r, 1000000), &s);
        double d = sslrl_rng_range(r, dmin, dmax), a = sslrl_rng_range(r, -M_PI, M_PI);
        int facing = sslrl_rng_uniform(r) < 0.5;
        if (ssl && facing && dmin < p->robot_radius + p->ball_radius + 0.01)
            d += sslrl_world_front_distance(p) - (p->robot_radius + p->ball_radius);
        else if (ssl && touching && p->capture_distance > 0) /* from under the body to a wheel */
            d = sslrl_rng_range(r, p->capture_distance, dmax);
        double x = s.ball[0] - d * cos(a), y = s.ball[1] - d * sin(a);
        if (fabs(x) > f->length / 2 || fabs(y) > f->width / 2 || sslrl_field_in_defense(f, x, y))
            continue;
        s.robot[0] = x;
        s.robot[1] = y;
        /* Half of the touching states face the ball: the kick is then live. */
        s.robot[2] = facing ? a : sslrl_rng_range(r, -M_PI, M_PI);
        if (ssl) {
            double v = sslrl_rng_range(r, 0, 2), dir = sslrl_rng_range(r, -M_PI, M_PI);
            s.robot_vel[0] = v * cos(dir);
            s.robot_vel[1] = v * sin(dir);
            s.robot_vel[2] = sslrl_rng_range(r, -3, 3);
        }
        return s;
    }
}

/* One skill's handles, one per part, and the threads of parts 1..n-1,
 * which wait at `go` for a state and meet at `done` when their part is
 * prepared (--parts). */
typedef struct crew {
    int n;
    sslrl_skill *h[SSLRL_SKILL_MAX_PARTS];
    pthread_t th[SSLRL_SKILL_MAX_PARTS];
    struct crew_seat {
        struct crew *c;
        int part;
    } seat[SSLRL_SKILL_MAX_PARTS]; /* what thread i is told */
    pthread_barrier_t go, done;
    const sslrl_state *s; /* NULL: stop */
} crew;

static void *crew_main(void *arg)
{
    struct crew_seat *seat = arg;
    crew *c = seat->c;
    for (;;) {
        pthread_barrier_wait(&c->go);
        if (!c->s)
            break;
        sslrl_skill_decide_part(c->h[seat->part], c->s, seat->part, c->n);
        pthread_barrier_wait(&c->done);
    }
    sslrl_world_thread_cleanup();
    return NULL;
}

/* The decision from s: one handle's, or split over the crew. */
static int crew_decide(crew *c, const sslrl_state *s, sslrl_decision *d)
{
    if (c->n == 1)
        return sslrl_skill_decide(c->h[0], s, d);
    c->s = s;
    pthread_barrier_wait(&c->go);
    int rc = sslrl_skill_decide_part(c->h[0], s, 0, c->n);
    pthread_barrier_wait(&c->done);
    return rc == SSLRL_OK ? sslrl_skill_decide_join(c->h[0], s, c->h, c->n, d) : rc;
}

/* A skill for experiment id: the file DIR/expN.sslrlw (its world and
 * gamma), or an untrained net of the shipped shape. */
static int make_skill(const char *wdir, int id, const sslrl_world_params *p, sslrl_skill **k)
{
    if (wdir) {
        char path[4096], err[512];
        snprintf(path, sizeof path, "%s/exp%d.sslrlw", wdir, id);
        int rc = sslrl_skill_load(path, id, k, NULL, err, sizeof err);
        if (rc != SSLRL_OK)
            fprintf(stderr, "sslrl-bench: %s\n", err);
        return rc;
    }
    sslrl_experiment e;
    sslrl_experiment_for_world(id, p, &e);
    sslrl_mlp *net = NULL;
    int sizes[4] = {e.n_features, 32, 32, 1};
    int rc = sslrl_mlp_create(4, sizes, 1, 1, &net);
    if (rc == SSLRL_OK)
        rc = sslrl_skill_create(&e, p, net, 0.98, k);
    sslrl_mlp_destroy(net);
    if (rc != SSLRL_OK)
        fprintf(stderr, "sslrl-bench: %s\n", sslrl_strerror(rc));
    return rc;
}

static int crew_start(crew *c, const char *wdir, int id, const sslrl_world_params *p, int n)
{
    c->n = n;
    for (int i = 0; i < n; i++)
        if (make_skill(wdir, id, p, &c->h[i]) != SSLRL_OK)
            return -1;
    if (n == 1)
        return 0;
    if (!sslrl_skill_can_split(c->h[0])) {
        fprintf(stderr, "sslrl-bench: --parts: experiment %d's net runs on the Eigen forward here, "
                        "whose values depend on the batch (sslrl_skill_can_split)\n", id);
        return -1;
    }
    pthread_barrier_init(&c->go, NULL, (unsigned)n);
    pthread_barrier_init(&c->done, NULL, (unsigned)n);
    for (int i = 1; i < n; i++) {
        c->seat[i] = (struct crew_seat){c, i};
        if (pthread_create(&c->th[i], NULL, crew_main, &c->seat[i]) != 0) {
            fprintf(stderr, "sslrl-bench: cannot start a thread\n");
            return -1;
        }
    }
    return 0;
}

static void crew_stop(crew *c)
{
    if (c->n > 1) {
        c->s = NULL;
        pthread_barrier_wait(&c->go);
        for (int i = 1; i < c->n; i++)
            pthread_join(c->th[i], NULL);
        pthread_barrier_destroy(&c->go);
        pthread_barrier_destroy(&c->done);
    }
    for (int i = 0; i < c->n; i++)
        sslrl_skill_destroy(c->h[i]);
}

/* A regime: the robot lo..hi m from the ball (touch: half facing it). */
typedef struct regime {
    const char *name;
    double lo, hi;
    int touch;
} regime;

/* Times n decisions of the crew's skill (experiment id) from states of
 * regime rg, the fastest of `repeat` each, into t[0..n) (sorted after),
 * and writes each to csv if given. Returns the mean rollouts, or -1 if
 * the lookahead refused a state. */
static double time_regime(crew *cw, int id, const regime *rg, uint64_t seed, long n, long repeat,
                          double *t, FILE *csv)
{
    sslrl_skill *k = cw->h[0];
    const sslrl_world_params *kp = sslrl_world_params_of(sslrl_skill_world(k));
    sslrl_rng r;
    sslrl_rng_seed(&r, seed);
    long rollouts = 0;
    for (long i = 0; i < n; i++) {
        sslrl_state s = place(sslrl_skill_experiment(k), kp, &r, rg->lo, rg->hi, rg->touch);
        sslrl_decision d;
        t[i] = INFINITY;
        for (long j = 0; j < repeat; j++) {
            double t0 = tool_now();
            if (crew_decide(cw, &s, &d) != SSLRL_OK) {
                fprintf(stderr, "sslrl-bench: experiment %d: the lookahead refused a state\n", id);
                return -1;
            }
            t[i] = fmin(t[i], (tool_now() - t0) * 1e3);
        }
        rollouts += d.n_rollouts;
        if (csv)
            fprintf(csv, "%d,%s,%.4f,%d\n", id, rg->name, t[i], d.n_rollouts);
    }
    qsort(t, (size_t)n, sizeof(double), cmp_double);
    return (double)rollouts / (double)n;
}

int main(int argc, char **argv)
{
    long n = 2000;
    const char *wdir = NULL, *field = "paper", *robot = "paper";
    static const struct option longopts[] = {{"decisions", required_argument, 0, 'n'},
                                             {"weights", required_argument, 0, 'w'},
                                             {"field", required_argument, 0, 'f'},
                                             {"robot", required_argument, 0, 'r'},
                                             {"experiment", required_argument, 0, 'e'},
                                             {"regime", required_argument, 0, 'g'},
                                             {"repeat", required_argument, 0, 'R'},
                                             {"parts", required_argument, 0, 'P'},
                                             {"csv", required_argument, 0, 'C'},
                                             {"help", no_argument, 0, 'h'},
                                             {0, 0, 0, 0}};
    int c;
    long only = 0, repeat = 1, parts = 1;
    const char *only_regime = NULL, *csv_path = NULL;
    while ((c = getopt_long(argc, argv, "n:w:f:r:e:g:R:P:C:h", longopts, NULL)) != -1) {
        if (c == 'C') {
            csv_path = optarg;
        } else if (c == 'P') {
            if (tool_int("--parts", optarg, 1, SSLRL_SKILL_MAX_PARTS, &parts))
                return 2;
        } else if (c == 'R') {
            if (tool_int("--repeat", optarg, 1, 1000, &repeat))
                return 2;
        } else if (c == 'g') {
            only_regime = optarg;
            if (strcmp(optarg, "far") && strcmp(optarg, "near") && strcmp(optarg, "touch")) {
                fprintf(stderr, "sslrl-bench: --regime is far, near or touch\n");
                return 2;
            }
        } else if (c == 'e') {
            if (tool_int("--experiment", optarg, 1, 6, &only))
                return 2;
        } else if (c == 'f') {
            field = optarg;
        } else if (c == 'r') {
            robot = optarg;
        } else if (c == 'n') {
            if (tool_int("--decisions", optarg, 10, 10000000, &n))
                return 2;
        } else if (c == 'w') {
            wdir = optarg;
        } else {
            fprintf(c == 'h' ? stdout : stderr,
                    "usage: sslrl-bench [-n DECISIONS] [-w WEIGHTS_DIR] [--field F] [--robot paper|ssl] [-e EXP]\n"
                    "                   [--regime far|near|touch] [--repeat R] [--parts N] [--csv FILE]\n"
                    "Times sslrl_skill_decide on one thread, per experiment and per regime:\n"
                    "  far:   robot 0.3-2.0 m from the ball (no action can reach it)\n"
                    "  near:  robot 0.12-0.25 m from the ball (some actions reach it)\n"
                    "  touch: robot touching the ball (0-4 mm gap, half of them facing it; the SSL\n"
                    "         robot's other half: the ball from under its body to a wheel)\n"
                    "With -w, the nets are DIR/expN.sslrlw; otherwise untrained 32-32 nets.\n"
                    "--repeat R decides each state R times and keeps its fastest time: the\n"
                    "decision's own cost, without the stalls a shared machine adds.\n"
                    "--parts N splits each decision over N threads, one handle each\n"
                    "(sslrl_skill_decide_part / _join: the same decisions).\n"
                    "--csv FILE writes every decision: exp,regime,ms,rollouts (tools/plot_bench.py\n"
                    "draws them).\n");
            return c == 'h' ? 0 : 2;
        }
    }
    sslrl_field_preset preset;
    sslrl_robot_model model;
    if (sslrl_field_preset_parse(field, &preset) != SSLRL_OK ||
        sslrl_robot_model_parse(robot, &model) != SSLRL_OK) {
        fprintf(stderr, "sslrl-bench: --field is paper, divb or diva; --robot is paper or ssl\n");
        return 2;
    }
    sslrl_world_params p;
    sslrl_world_params_init(&p, preset, model);
    double contact = p.robot_radius + p.ball_radius;
    const regime regimes[3] = {
        {"far", 0.3, 2.0, 0}, {"near", 0.12, 0.25, 0}, {"touch", contact, contact + 0.004, 1}};
    FILE *csv = NULL;
    if (csv_path) {
        if (!(csv = fopen(csv_path, "w"))) {
            fprintf(stderr, "sslrl-bench: %s: %s\n", csv_path, strerror(errno));
            return 1;
        }
        fprintf(csv, "exp,regime,ms,rollouts\n");
    }
    double *t = malloc(sizeof(double) * (size_t)n);
    printf("exp regime  decisions  p50_ms  p99_ms  max_ms  mean_rollouts\n");
    for (int id = 1; id <= 6; id++) {
        if (only && id != only)
            continue;
        crew cw;
        if (crew_start(&cw, wdir, id, &p, (int)parts) != 0)
            return 1;
        for (int g = 0; g < 3; g++) {
            if (only_regime && strcmp(only_regime, regimes[g].name) != 0)
                continue;
            double mean_rollouts = time_regime(&cw, id, &regimes[g], (uint64_t)(id * 10 + g), n, repeat, t, csv);
            if (mean_rollouts < 0)
                return 1;
            printf("%3d %-6s %10ld %7.3f %7.3f %7.3f %14.1f\n", id, regimes[g].name, n, t[n / 2],
                   t[(long)(0.99 * (double)(n - 1))], t[n - 1], mean_rollouts);
            fflush(stdout);
        }
        crew_stop(&cw);
    }
    free(t);
    if (csv && fclose(csv) != 0) {
        fprintf(stderr, "sslrl-bench: %s: %s\n", csv_path, strerror(errno));
        return 1;
    }
    return 0;
}
