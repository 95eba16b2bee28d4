/* sslrl-grsim-record - drives one grSim robot through scripted and random
 * commands and writes what vision saw, frame by frame, with the command of
 * every 50 ms decision: the traces the SSL robot model is checked against
 * (tests/test_trace.c, docs/MODEL.md).
 *
 *   sslrl-grsim-record [--field divb] [--seed N] [--segments N] [--kind K]
 *                      [--packets vision.bin] -o trace.csv
 *
 * Segments take kinds 0-5 in turn (0 driving and turning, 1 braking, 2
 * pushing the ball on the kicker, 3 kicking it, 4 a rolling ball beside a
 * driving robot, 5 approaching a still ball and kicking), or only kind K
 * (0-6; 6: pushing the ball with the side or the back).
 *
 * Run it inside the network namespace grSim runs in (tools/grsim-run).
 */
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "grsim_wire.h"
#include "sslrl/rng.h"
#include "sslrl/world.h"
#include "tool_common.h"

#define FRAMES_PER_DECISION GRSIM_FRAMES_PER_DECISION
#define SETTLE_FRAMES 12
#define SEGMENT_KINDS 7 /* kind 6 only with --kind 6: the cycle stays that of the committed traces */
#define CYCLE_KINDS 6

typedef struct rec {
    grsim_link link;
    FILE *out;
    sslrl_world_params p;
    sslrl_rng rng;
    double kick_speed;
} rec;

static int next_frame(rec *r, grsim_frame *f) { return grsim_link_frame(&r->link, f); }

static void send_cmd(rec *r, double fwd, double left, double ang, double kick)
{
    grsim_command c = {0, 0, fwd, left, ang, kick};
    if (grsim_link_command(&r->link, &c) < 0)
        perror("sslrl-grsim-record: send");
}

static void place(rec *r, const double ball[4], const double robot[3])
{
    grsim_placement pl;
    memset(&pl, 0, sizeof pl);
    pl.has_ball = 1;
    memcpy(pl.ball, ball, sizeof pl.ball);
    pl.n_robots = 2;
    pl.robots[0].id = 0;
    pl.robots[0].on = 1;
    pl.robots[0].x = robot[0];
    pl.robots[0].y = robot[1];
    pl.robots[0].heading = robot[2];
    pl.robots[1].id = 0; /* the yellow robot, parked off the field */
    pl.robots[1].yellow = 1;
    pl.robots[1].on = 1;
    pl.robots[1].x = -r->p.field.length / 2 - 0.2;
    pl.robots[1].y = r->p.field.width / 2 + 0.2;
    if (grsim_link_place(&r->link, &pl) < 0)
        perror("sslrl-grsim-record: send");
}

/* One decision of a segment: the command (theta, v, omega, kick) held for
 * three frames, its field direction fixed at the decision's heading. Logs
 * every frame. Returns 0 or -1 (vision lost). */
static int decide(rec *r, int seg, int step, grsim_frame *f, double theta, double v, double omega,
                  int kick)
{
    double h0 = f->robots[0][0].heading;
    int armed = kick;
    for (int k = 0; k < FRAMES_PER_DECISION; k++) {
        const grsim_robot *rb = &f->robots[0][0];
        fprintf(r->out, "%d,%d,%d,%u,%.4f,%.6f,%.6f,%.6f,%.6f,%.6f,%.4f,%.3f,%.4f,%d\n", seg, step,
                k == 0, f->frame, f->t_capture, rb->x, rb->y, rb->heading, f->ball[0], f->ball[1],
                theta, v, omega, kick);
        double rel = h0 + theta - rb->heading;
        send_cmd(r, v * cos(rel), v * sin(rel), omega, armed ? r->kick_speed : 0);
        double bx = f->ball[0], by = f->ball[1];
        if (next_frame(r, f) < 0)
            return -1;
        /* The kick has fired once the ball jumps: stop asking. */
        double sp = hypot(f->ball[0] - bx, f->ball[1] - by) * 60.0;
        if (armed && sp > 0.5 * r->kick_speed)
            armed = 0;
    }
    return 0;
}

static double pick(sslrl_rng *g, const double *v, int n) { return v[sslrl_rng_below(g, (uint32_t)n)]; }

/* A random place for the robot well inside the field. */
static void random_robot(rec *r, double out[3])
{
    double hx = r->p.field.length / 2 - 1.2, hy = r->p.field.width / 2 - 1.2;
    out[0] = sslrl_rng_range(&r->rng, -hx, hx);
    out[1] = sslrl_rng_range(&r->rng, -hy, hy);
    out[2] = sslrl_rng_range(&r->rng, -M_PI, M_PI);
}

/* One segment: placement, settling, then `n` decisions of kind `kind`. */
static int segment(rec *r, int seg, int kind)
{
    static const double speeds[] = {0, 0.5, 1.0, 2.0};
    static const double omegas[] = {0, M_PI / 8, -M_PI / 8, M_PI / 4, -M_PI / 4, M_PI / 2, -M_PI / 2,
                                    M_PI, -M_PI};
    double robot[3], ball[4] = {0, 0, 0, 0}, side = 0;
    random_robot(r, robot);
    double c = cos(robot[2]), s = sin(robot[2]);
    const double front = 0.103; /* the ball resting on the kicker plate */
    switch (kind) {
    case 0: /* driving and turning, the ball far away */
    case 1: /* braking */
    case 4: /* rolling ball beside a robot that drives */
        ball[0] = robot[0] + 0.8 * cos(robot[2] + 2.0);
        ball[1] = robot[1] + 0.8 * sin(robot[2] + 2.0);
        if (kind == 4) {
            double a = sslrl_rng_range(&r->rng, -M_PI, M_PI), v = sslrl_rng_range(&r->rng, 0.5, 2.0);
            ball[2] = v * cos(a);
            ball[3] = v * sin(a);
        }
        break;
    case 2: /* pushing the ball resting on the kicker */
    case 3: /* kicking it */
        ball[0] = robot[0] + front * c;
        ball[1] = robot[1] + front * s;
        break;
    case 6: /* pushing the ball with the side or the back */
        side = sslrl_rng_range(&r->rng, 0.7, 2 * M_PI - 0.7);
        ball[0] = robot[0] + 0.114 * cos(robot[2] + side);
        ball[1] = robot[1] + 0.114 * sin(robot[2] + side);
        break;
    case 5: /* approaching a still ball from 0.3-0.6 m */
        ball[0] = robot[0] + sslrl_rng_range(&r->rng, 0.3, 0.6) * c;
        ball[1] = robot[1] + sslrl_rng_range(&r->rng, 0.3, 0.6) * s;
        break;
    }
    grsim_frame f;
    for (int i = 0; i < SETTLE_FRAMES; i++) {
        place(r, ball, robot);
        send_cmd(r, 0, 0, 0, 0);
        if (next_frame(r, &f) < 0)
            return -1;
    }
    for (int i = 0; i < 4; i++) { /* let the placed ball land */
        send_cmd(r, 0, 0, 0, 0);
        if (next_frame(r, &f) < 0)
            return -1;
    }
    int n = 16;
    for (int step = 0; step < n; step++) {
        double theta = 0, v = 0, om = 0;
        int kick = 0;
        switch (kind) {
        case 0:
            theta = sslrl_rng_range(&r->rng, -M_PI, M_PI);
            v = pick(&r->rng, speeds, 4);
            om = pick(&r->rng, omegas, 9);
            break;
        case 1:
            v = step < 9 ? 2.0 : 0.0;
            theta = step < 9 ? 0.3 : 0;
            om = step < 9 ? 0 : pick(&r->rng, omegas, 9);
            break;
        case 2:
            v = step < 10 ? pick(&r->rng, speeds + 1, 2) : 0.0;
            theta = sslrl_rng_range(&r->rng, -0.15, 0.15);
            om = step % 4 == 3 ? pick(&r->rng, omegas, 5) : 0;
            break;
        case 3:
            kick = step == 1;
            om = step == 0 ? pick(&r->rng, omegas, 3) : 0;
            break;
        case 4:
            theta = sslrl_rng_range(&r->rng, -M_PI, M_PI);
            v = pick(&r->rng, speeds, 3);
            break;
        case 6: /* towards the ball's side, pressing it or sweeping past */
            theta = sslrl_wrap_angle(side + sslrl_rng_range(&r->rng, -1.0, 1.0));
            v = pick(&r->rng, speeds + 1, 2);
            om = step % 4 == 3 ? pick(&r->rng, omegas, 5) : 0;
            break;
        case 5:
            theta = sslrl_rng_range(&r->rng, -0.3, 0.3);
            v = pick(&r->rng, speeds + 1, 3);
            om = pick(&r->rng, omegas, 5);
            kick = step > 4 && sslrl_rng_uniform(&r->rng) < 0.3;
            break;
        }
        if (!f.has_robot[0][0] || !f.has_ball) {
            fprintf(stderr, "sslrl-grsim-record: segment %d: robot or ball not seen\n", seg);
            return 0;
        }
        if (decide(r, seg, step, &f, theta, v, om, kick) < 0)
            return -1;
        const double *fl = &r->p.field.length;
        if (fabs(f.robots[0][0].x) > *fl / 2 - 0.3 || fabs(f.robots[0][0].y) > r->p.field.width / 2 - 0.3)
            break;
    }
    return 0;
}

int main(int argc, char **argv)
{
    const char *out = NULL, *packets = NULL, *field = "divb";
    long segments = 24, only = -1;
    uint64_t seed = 1;
    static const struct option opts[] = {
        {"field", 1, 0, 'f'}, {"seed", 1, 0, 's'}, {"segments", 1, 0, 'n'},
        {"kind", 1, 0, 'k'}, {"packets", 1, 0, 'p'}, {"output", 1, 0, 'o'}, {"help", 0, 0, 'h'}, {0, 0, 0, 0},
    };
    int o;
    while ((o = getopt_long(argc, argv, "f:s:n:k:p:o:h", opts, NULL)) != -1) {
        if (o == 'f') field = optarg;
        else if (o == 's' && tool_u64("--seed", optarg, &seed) == 0) continue;
        else if (o == 'n' && tool_int("--segments", optarg, 1, 10000, &segments) == 0) continue;
        else if (o == 'k' && tool_int("--kind", optarg, 0, SEGMENT_KINDS - 1, &only) == 0) continue;
        else if (o == 'p') packets = optarg;
        else if (o == 'o') out = optarg;
        else {
            fprintf(stderr, "usage: sslrl-grsim-record [--field paper|divb|diva] [--seed N] "
                            "[--segments N] [--kind K] [--packets vision.bin] -o trace.csv\n");
            return o == 'h' ? 0 : 2;
        }
    }
    rec r;
    memset(&r, 0, sizeof r);
    sslrl_field_preset preset;
    if (!out || sslrl_field_preset_parse(field, &preset) != 0) {
        fprintf(stderr, "sslrl-grsim-record: need -o FILE and a field of paper, divb, diva\n");
        return 2;
    }
    sslrl_world_params_init(&r.p, preset, SSLRL_ROBOT_SSL);
    r.kick_speed = r.p.kick_speed;
    sslrl_rng_seed(&r.rng, seed);
    int linked = grsim_link_open(&r.link, 2000);
    r.out = fopen(out, "w");
    if (packets) {
        r.link.dump = fopen(packets, "wb");
        r.link.dump_left = 48;
    }
    if (linked < 0 || !r.out || (packets && !r.link.dump)) {
        fprintf(stderr, "sslrl-grsim-record: cannot open the sockets or the output files\n");
        return 1;
    }
    fprintf(r.out, "# grSim trace: sslrl-grsim-record --field %s --seed %llu --segments %ld", field,
            (unsigned long long)seed, segments);
    if (only >= 0)
        fprintf(r.out, " --kind %ld", only);
    fprintf(r.out, "\n");
    fprintf(r.out, "# one row per vision frame (1/60 s); decision = 1 at the first frame of a 50 ms "
                   "decision; the command is held for its 3 frames, direction = heading at the "
                   "decision + theta; kick speed %.2f m/s\n", r.kick_speed);
    fprintf(r.out, "segment,step,decision,frame,t,rx,ry,rh,bx,by,theta,v,omega,kick\n");
    for (int seg = 0; seg < segments; seg++) {
        int kind = only >= 0 ? (int)only : seg % CYCLE_KINDS;
        if (segment(&r, seg, kind) < 0) {
            fprintf(stderr, "sslrl-grsim-record: no vision from grSim (is it running in this "
                            "network namespace?)\n");
            return 1;
        }
        fprintf(stderr, "\rsslrl-grsim-record: segment %d/%ld", seg + 1, segments);
    }
    fprintf(stderr, "\n");
    send_cmd(&r, 0, 0, 0, 0);
    fclose(r.out);
    if (r.link.dump)
        fclose(r.link.dump);
    grsim_link_close(&r.link);
    return 0;
}
