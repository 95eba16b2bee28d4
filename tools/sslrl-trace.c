/* sslrl-trace - the one-step (50 ms) prediction error of the world models
 * against a grSim trace (sslrl-grsim-record), for both robot models; with
 * --fit, a coordinate search of the SSL model's fitted parameters.
 *
 *   sslrl-trace [--fit] [--steps out.csv [--paper]] trace.csv [more.csv ...]
 *
 * --steps writes every step's recorded start and end and the SSL model's
 * prediction (the paper model's with --paper), for tools/plot_trace.py.
 */
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "trace.h"

static void print_errors(const char *name, const trace_errors *e)
{
    printf("%-10s %4d steps  robot %5.1f / %5.1f / %6.1f mm  heading %.4f / %.4f rad  "
           "ball %5.1f / %5.1f / %6.1f mm  moving ball (%d) %5.1f / %5.1f mm\n",
           name, e->n, 1e3 * e->robot_median, 1e3 * e->robot_p90, 1e3 * e->robot_max,
           e->heading_median, e->heading_p90, 1e3 * e->ball_median, 1e3 * e->ball_p90,
           1e3 * e->ball_max, e->n_ball_moving, 1e3 * e->moving_ball_median,
           1e3 * e->moving_ball_p90);
}

/* What the fit minimises: medians and p90s of robot and moving-ball error. */
static double loss(const trace_errors *e)
{
    return e->robot_median + e->robot_p90 + e->moving_ball_median + e->moving_ball_p90 +
           0.05 * (e->heading_median + e->heading_p90);
}

static void fit(const trace *t, sslrl_world_params *p)
{
    struct { const char *name; double *v; } k[] = {
        {"robot_accel", &p->robot_accel},       {"robot_alpha", &p->robot_alpha},
        {"ball_decel", &p->ball_decel},         {"ball_slide_decel", &p->ball_slide_decel},
        {"ball_drag", &p->ball_drag},           {"robot_friction", &p->robot_friction},
        {"robot_restitution", &p->robot_restitution}, {"wheel_friction", &p->wheel_friction},
    };
    trace_errors e;
    trace_replay(t, p, &e, NULL);
    double best = loss(&e);
    for (int round = 0; round < 3; round++) {
        for (size_t i = 0; i < sizeof k / sizeof k[0]; i++) {
            static const double f[] = {0.5, 0.7, 0.85, 0.95, 1.05, 1.15, 1.4, 2.0};
            double base = *k[i].v, best_v = base;
            for (size_t j = 0; j < sizeof f / sizeof f[0]; j++) {
                *k[i].v = base == 0 ? 0.05 * (double)j : base * f[j];
                if (sslrl_world_params_check(p) != 0)
                    continue;
                trace_replay(t, p, &e, NULL);
                if (loss(&e) < best) {
                    best = loss(&e);
                    best_v = *k[i].v;
                }
            }
            *k[i].v = best_v;
        }
        printf("fit round %d: loss %.2f mm:", round, 1e3 * best);
        for (size_t i = 0; i < sizeof k / sizeof k[0]; i++)
            printf(" %s=%.4g", k[i].name, *k[i].v);
        printf("\n");
    }
}

int main(int argc, char **argv)
{
    int do_fit = 0, paper_steps = 0;
    const char *steps_out = NULL;
    static const struct option opts[] = {
        {"fit", 0, 0, 'f'}, {"steps", 1, 0, 's'}, {"paper", 0, 0, 'p'}, {"help", 0, 0, 'h'}, {0, 0, 0, 0}};
    int o;
    while ((o = getopt_long(argc, argv, "fs:ph", opts, NULL)) != -1) {
        if (o == 'f')
            do_fit = 1;
        else if (o == 'p')
            paper_steps = 1;
        else if (o == 's')
            steps_out = optarg;
        else {
            fprintf(stderr, "usage: sslrl-trace [--fit] [--steps out.csv [--paper]] trace.csv [...]\n");
            return o == 'h' ? 0 : 2;
        }
    }
    if (optind >= argc) {
        fprintf(stderr, "sslrl-trace: no trace given\n");
        return 2;
    }
    trace all = {NULL, 0};
    for (int i = optind; i < argc; i++) {
        trace t;
        char err[256];
        if (trace_load(argv[i], &t, err, sizeof err) != 0) {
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
    sslrl_world_params paper, ssl;
    sslrl_world_params_init(&paper, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_PAPER);
    sslrl_world_params_init(&ssl, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    if (do_fit)
        fit(&all, &ssl);
    trace_errors e;
    printf("one-step (50 ms) prediction error, median / p90 / max:\n");
    sslrl_state *pred = malloc((size_t)all.n * sizeof *pred);
    trace_replay(&all, &paper, &e, paper_steps ? pred : NULL);
    print_errors("paper", &e);
    trace_replay(&all, &ssl, &e, paper_steps ? NULL : pred);
    print_errors("ssl", &e);
    sslrl_world_params closed = ssl; /* the SSL body of weights format 2 */
    closed.capture_distance = 0;
    trace_replay(&all, &closed, &e, NULL);
    print_errors("ssl-closed", &e);
    if (steps_out && pred) {
        FILE *f = fopen(steps_out, "w");
        if (!f) {
            fprintf(stderr, "sslrl-trace: cannot write %s\n", steps_out);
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
