/* sslrl-trace - the world models against grSim: the one-step (50 ms)
 * prediction error against a grSim trace (sslrl-grsim-record), for both
 * robot models; and the kicked ball's path error, followed open loop from
 * the kick decision, against kicks that sslrl-grsim recorded. With --fit,
 * a coordinate search of the SSL model's fitted parameters.
 *
 *   sslrl-trace [--fit] [--steps out.csv [--paper]] trace.csv [more.csv ...]
 *   sslrl-trace --decisions EXP [--fit] bridge.csv [more.csv ...]
 *   sslrl-trace --kicks [--fit] [--fit-keeper] kicks.csv [more.csv ...]
 *   sslrl-trace --cut-kicks EXP --out kicks.csv bridge.csv [more.csv ...]
 *
 * --steps writes every step's recorded start and end and the SSL model's
 * prediction (the paper model's with --paper), for tools/plot_trace.py.
 * --cut-kicks cuts the kicks out of `sslrl-grsim -e EXP --csv` files
 * (Division B, the SSL robot) into a kicks file. --fit-keeper fits the
 * keeper's limits and reaction to the keeper's paths on the kicks.
 * --decisions takes the server's decisions in such files as the steps
 * (trace_from_bridge): the one-step error in the closed loop.
 */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "trace.h"

static void print_errors(const char *name, const trace_errors *e)
{
    printf("%-10s %4d steps  robot %5.1f / %5.1f / %6.1f mm  heading %.4f / %.4f rad  "
           "ball %5.1f / %5.1f / %6.1f mm  moving ball (%d) %5.1f / %5.1f mm  "
           "velocity %.3f / %.3f m/s  turning %.2f / %.2f rad/s\n",
           name, e->n, 1e3 * e->robot_median, 1e3 * e->robot_p90, 1e3 * e->robot_max,
           e->heading_median, e->heading_p90, 1e3 * e->ball_median, 1e3 * e->ball_p90,
           1e3 * e->ball_max, e->n_ball_moving, 1e3 * e->moving_ball_median,
           1e3 * e->moving_ball_p90, e->vel_median, e->vel_p90, e->omega_median, e->omega_p90);
}

/* What the one-step fit minimises: medians and p90s of robot and
 * moving-ball error. */
static double step_loss(const void *data, const sslrl_world_params *p)
{
    trace_errors e;
    trace_replay(data, p, &e, NULL);
    return e.robot_median + e.robot_p90 + e.moving_ball_median + e.moving_ball_p90 +
           0.05 * (e.heading_median + e.heading_p90);
}

/* What the kick fits minimise: the mean path error of the ball, or of the
 * keeper. */
static double ball_loss(const void *data, const sslrl_world_params *p)
{
    kick_errors e;
    kicks_replay(data, p, &e);
    return e.ball.mean;
}

static double keeper_loss(const void *data, const sslrl_world_params *p)
{
    kick_errors e;
    kicks_replay(data, p, &e);
    return e.keeper.mean;
}

typedef struct fit_key {
    const char *name;
    double *v;
} fit_key;

/* Three rounds of a coordinate search of keys[0..n) on loss(data, p). */
static void fit(double (*loss)(const void *, const sslrl_world_params *), const void *data,
                sslrl_world_params *p, const fit_key *k, size_t n)
{
    double best = loss(data, p);
    for (int round = 0; round < 3; round++) {
        for (size_t i = 0; i < n; i++) {
            static const double f[] = {0.5, 0.7, 0.85, 0.95, 1.05, 1.15, 1.4, 2.0};
            double base = *k[i].v, best_v = base;
            for (size_t j = 0; j < sizeof f / sizeof f[0]; j++) {
                *k[i].v = base == 0 ? 0.05 * (double)j : base * f[j];
                if (sslrl_world_params_check(p) != 0)
                    continue;
                const double l = loss(data, p);
                if (l < best) {
                    best = l;
                    best_v = *k[i].v;
                }
            }
            *k[i].v = best_v;
        }
        printf("fit round %d: loss %.2f mm:", round, 1e3 * best);
        for (size_t i = 0; i < n; i++)
            printf(" %s=%.4g", k[i].name, *k[i].v);
        printf("\n");
    }
}

static void print_path(const char *name, const char *body, int kicks, const path_errors *e)
{
    printf("%-6s %-6s %4d kicks %5d steps  %5.1f / %5.1f / %5.1f / %6.1f mm  after 5 / 10 / 15 steps "
           "%5.1f / %5.1f / %5.1f mm\n",
           name, body, kicks, e->steps, 1e3 * e->mean, 1e3 * e->median, 1e3 * e->p90, 1e3 * e->max,
           1e3 * e->at[0], 1e3 * e->at[1], 1e3 * e->at[2]);
}

static void print_kick_errors(const char *name, const kick_errors *e)
{
    print_path(name, "ball", e->kicks, &e->ball);
    if (e->keeper.steps)
        print_path(name, "keeper", e->kicks, &e->keeper);
}

typedef struct options {
    int fit, fit_keeper, paper_steps, kicks, cut_exp, decisions_exp;
    const char *steps_out, *out;
    char **files;
    int n_files;
} options;

static int run_steps(const options *o)
{
    trace all = {NULL, 0};
    sslrl_world_params paper, ssl;
    sslrl_world_params_init(&paper, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_PAPER);
    sslrl_world_params_init(&ssl, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    for (int i = 0; i < o->n_files; i++) {
        trace t;
        char err[256];
        if (o->decisions_exp) {
            if (trace_from_bridge(o->files[i], o->decisions_exp, &ssl, &all, err, sizeof err) == 0)
                continue;
            fprintf(stderr, "sslrl-trace: %s\n", err);
            free(all.steps);
            return 1;
        }
        if (trace_load(o->files[i], &t, err, sizeof err) != 0) {
            fprintf(stderr, "sslrl-trace: %s\n", err);
            return 1;
        }
        trace_step *m = realloc(all.steps, (size_t)(all.n + t.n) * sizeof *m);
        if (!m)
            return 1;
        memcpy(m + all.n, t.steps, (size_t)t.n * sizeof *m);
        all.steps = m;
        all.n += t.n;
        trace_free(&t);
    }
    if (o->fit) {
        const fit_key k[] = {
            {"robot_accel", &ssl.robot_accel},       {"robot_alpha", &ssl.robot_alpha},
            {"ball_decel", &ssl.ball_decel},         {"ball_slide_decel", &ssl.ball_slide_decel},
            {"ball_drag", &ssl.ball_drag},           {"robot_friction", &ssl.robot_friction},
            {"robot_restitution", &ssl.robot_restitution}, {"wheel_friction", &ssl.wheel_friction},
        };
        fit(step_loss, &all, &ssl, k, sizeof k / sizeof k[0]);
    }
    trace_errors e;
    printf("one-step (50 ms) prediction error%s, median / p90 / max:\n",
           o->decisions_exp ? " of the server's decisions" : "");
    sslrl_state *pred = malloc((size_t)all.n * sizeof *pred);
    trace_replay(&all, &paper, &e, o->paper_steps ? pred : NULL);
    print_errors("paper", &e);
    trace_replay(&all, &ssl, &e, o->paper_steps ? NULL : pred);
    print_errors("ssl", &e);
    sslrl_world_params closed = ssl; /* the SSL body of weights format 2 */
    closed.capture_distance = 0;
    trace_replay(&all, &closed, &e, NULL);
    print_errors("ssl-closed", &e);
    if (o->steps_out && pred) {
        FILE *f = fopen(o->steps_out, "w");
        if (!f) {
            fprintf(stderr, "sslrl-trace: cannot write %s\n", o->steps_out);
            return 1;
        }
        fprintf(f, "segment,rx0,ry0,rx1,ry1,prx,pry,bx0,by0,bx1,by1,pbx,pby\n");
        for (int i = 0; i < all.n; i++) {
            const trace_step *s = &all.steps[i];
            fprintf(f, "%d,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f\n", s->segment,
                    s->start.robot[0], s->start.robot[1], s->robot_end[0], s->robot_end[1],
                    pred[i].robot[0], pred[i].robot[1], s->start.ball[0], s->start.ball[1],
                    s->ball_end[0], s->ball_end[1], pred[i].ball[0], pred[i].ball[1]);
        }
        fclose(f);
    }
    free(pred);
    free(all.steps);
    return 0;
}

/* The kicks of every file, in one set; sslrl-grsim --csv files when
 * cut_exp > 0. */
static int read_kicks(const options *o, const sslrl_world_params *p, kick_set *all)
{
    memset(all, 0, sizeof *all);
    for (int i = 0; i < o->n_files; i++) {
        char err[256];
        int rc = o->cut_exp ? kicks_from_bridge(o->files[i], o->cut_exp, p, all, err, sizeof err)
                            : kicks_load(o->files[i], all, err, sizeof err);
        if (rc != 0) {
            fprintf(stderr, "sslrl-trace: %s\n", err);
            kicks_free(all);
            return -1;
        }
    }
    return 0;
}

static int run_kicks(const options *o)
{
    sslrl_world_params ssl, paper;
    sslrl_world_params_init(&ssl, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    sslrl_world_params_init(&paper, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_PAPER);
    kick_set all;
    if (read_kicks(o, &ssl, &all) != 0)
        return 1;
    if (o->cut_exp) {
        if (kicks_save(o->out, &all) != 0) {
            fprintf(stderr, "sslrl-trace: cannot write %s\n", o->out);
            kicks_free(&all);
            return 1;
        }
        printf("%d kicks -> %s\n", all.n, o->out);
    } else {
        if (o->fit) {
            const fit_key k[] = {{"ball_slide_decel", &ssl.ball_slide_decel},
                                 {"ball_spin_gain", &ssl.ball_spin_gain},
                                 {"ball_decel", &ssl.ball_decel}};
            fit(ball_loss, &all, &ssl, k, sizeof k / sizeof k[0]);
        }
        if (o->fit_keeper) {
            const fit_key k[] = {{"keeper_max_accel", &ssl.keeper_max_accel},
                                 {"keeper_max_speed", &ssl.keeper_max_speed},
                                 {"keeper_reaction", &ssl.keeper_reaction}};
            fit(keeper_loss, &all, &ssl, k, sizeof k / sizeof k[0]);
        }
        kick_errors e;
        printf("the kicked ball and the keeper, followed open loop from the kick decision, "
               "mean / median / p90 / max:\n");
        kicks_replay(&all, &paper, &e);
        print_kick_errors("paper", &e);
        kicks_replay(&all, &ssl, &e);
        print_kick_errors("ssl", &e);
    }
    kicks_free(&all);
    return 0;
}

static void usage(FILE *f)
{
    fprintf(f, "usage: sslrl-trace [--fit] [--steps out.csv [--paper]] trace.csv [...]\n"
               "       sslrl-trace --decisions EXP [--fit] bridge.csv [...]\n"
               "       sslrl-trace --kicks [--fit] [--fit-keeper] kicks.csv [...]\n"
               "       sslrl-trace --cut-kicks EXP --out kicks.csv bridge.csv [...]\n");
}

int main(int argc, char **argv)
{
    options o = {0};
    enum { O_KICKS = 256, O_CUT, O_OUT, O_FIT_KEEPER, O_DECISIONS };
    static const struct option opts[] = {
        {"fit", 0, 0, 'f'},       {"steps", 1, 0, 's'},   {"paper", 0, 0, 'p'},
        {"kicks", 0, 0, O_KICKS}, {"cut-kicks", 1, 0, O_CUT}, {"out", 1, 0, O_OUT},
        {"fit-keeper", 0, 0, O_FIT_KEEPER}, {"decisions", 1, 0, O_DECISIONS},
        {"help", 0, 0, 'h'},      {0, 0, 0, 0}};
    int c;
    while ((c = getopt_long(argc, argv, "fs:ph", opts, NULL)) != -1) {
        if (c == 'f')
            o.fit = 1;
        else if (c == 'p')
            o.paper_steps = 1;
        else if (c == 's')
            o.steps_out = optarg;
        else if (c == O_KICKS)
            o.kicks = 1;
        else if (c == O_CUT && (o.cut_exp = atoi(optarg)) >= 1 && o.cut_exp <= 6)
            o.kicks = 1;
        else if (c == O_DECISIONS && (o.decisions_exp = atoi(optarg)) >= 1 && o.decisions_exp <= 6)
            continue;
        else if (c == O_OUT)
            o.out = optarg;
        else if (c == O_FIT_KEEPER)
            o.fit_keeper = o.kicks = 1;
        else {
            if (c == O_CUT || c == O_DECISIONS)
                fprintf(stderr, "sslrl-trace: --%s %s: an experiment 1..6\n",
                        c == O_CUT ? "cut-kicks" : "decisions", optarg);
            usage(c == 'h' ? stdout : stderr);
            return c == 'h' ? 0 : 2;
        }
    }
    o.files = argv + optind;
    o.n_files = argc - optind;
    if (o.n_files == 0 || (o.cut_exp && !o.out)) {
        fprintf(stderr, o.n_files ? "sslrl-trace: --cut-kicks needs --out\n" : "sslrl-trace: no trace given\n");
        return 2;
    }
    return o.kicks ? run_kicks(&o) : run_steps(&o);
}
