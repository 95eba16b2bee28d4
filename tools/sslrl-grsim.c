/* sslrl-grsim - plays an experiment's test episodes in grSim, the league's
 * simulator, through sslrl-server: SSL-Vision packets in, LCM requests to
 * and replies from the server, grSim commands out every frame. Starts come
 * from the fixed evaluation conditions and the project's test seeds, are
 * placed with grSim's replacement packet, the experiment's keeper is driven
 * in grSim by the project's keeper rules, and outcomes are judged by the
 * project's own terminal rules. One line per episode, then a summary with
 * its Wilson interval, like sslrl-eval. --shooter plays the hand-written
 * shooter (tools/shooter.c) on the same starts instead of the server.
 *
 * Run it, grSim and sslrl-server in one private network namespace
 * (tools/grsim-eval does all three).
 */
#include <getopt.h>
#include <lcm/lcm.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "grsim_wire.h"
#include "shooter.h"
#include "sslrl/error.h"
#include "sslrl/experiment.h"
#include "sslrl_dmm.h"
#include "tool_common.h"

#define FPS GRSIM_FPS
#define FRAMES_PER_DECISION GRSIM_FRAMES_PER_DECISION
#define SETTLE_FRAMES 20         /* after a placement */
#define REPLY_TIMEOUT_MS 40
#define KEEPER_SUBSTEPS 4   /* the model keeper's moves a frame */
#define KEEPER_LEAD 4       /* frames: grSim's robot starts to follow a command this late */
#define KEEPER_GAIN 2.0     /* 1/s: grSim's keeper's pull onto the model keeper's path */
#define KEEPER_RESYNC 0.3   /* m: further off (held by the agent), the model keeper restarts there */

typedef struct options {
    int exp, episodes, first, robot_id, yellow, keeper_id, shooter, quiet, keeper_direct;
    double ramp; /* --ramp LEAD: -1 off, or the frames by which the model's velocity is led */
    const char *field, *request_url, *reply_url, *request_channel, *reply_channel, *csv;
} options;

/* What vision says of one robot over the last three frames. */
typedef struct track {
    int n;
    double x[3][3]; /* newest first: x, y, heading */
} track;

typedef struct bridge {
    options o;
    sslrl_world_params p;
    /* --keeper-direct: p with the keeper's acceleration cut to what
     * grSim's robot really reaches (the SSL model's robot_accel): its
     * braking profile then stops it where the keeper rules put it */
    sslrl_world_params keeper_p;
    /* otherwise the model's keeper (x y vx vy), moved by the keeper rules
     * beside grSim's, which follows it; km_on 0: not yet placed */
    double km[4];
    int km_on;
    sslrl_experiment e;
    grsim_link link;
    lcm_t *tx, *rx;
    sslrl_dmm_robot dmm;
    int have_reply;
    sslrl_skill_reply_t reply;
    track robot, keeper, ball;
    FILE *csv;
} bridge;

/* ---- vision --------------------------------------------------------------- */

static void track_push(track *t, double x, double y, double h)
{
    memmove(&t->x[1], &t->x[0], 2 * sizeof t->x[0]);
    t->x[0][0] = x;
    t->x[0][1] = y;
    t->x[0][2] = h;
    if (t->n < 3)
        t->n++;
}

/* Velocity (vx, vy, omega) from the last three frames (zero before). */
static void track_velocity(const track *t, double v[3])
{
    v[0] = v[1] = v[2] = 0;
    if (t->n < 3)
        return;
    for (int k = 0; k < 2; k++)
        v[k] = grsim_velocity3(t->x[0][k], t->x[1][k], t->x[2][k], FPS);
    double h1 = t->x[0][2] - sslrl_wrap_angle(t->x[0][2] - t->x[1][2]);
    double h2 = h1 - sslrl_wrap_angle(t->x[1][2] - t->x[2][2]);
    v[2] = grsim_velocity3(t->x[0][2], h1, h2, FPS);
}

/* Reads one frame into the tracks. Returns 0, or -1 (vision lost, or the
 * agent or ball not seen). */
static int see(bridge *g)
{
    grsim_frame f;
    if (grsim_link_frame(&g->link, &f) < 0)
        return -1;
    int team = g->o.yellow, other = !team;
    if (!f.has_ball || !f.has_robot[team][g->o.robot_id])
        return -1;
    const grsim_robot *r = &f.robots[team][g->o.robot_id];
    track_push(&g->robot, r->x, r->y, r->heading);
    track_push(&g->ball, f.ball[0], f.ball[1], 0);
    if (f.has_robot[other][g->o.keeper_id]) {
        const grsim_robot *k = &f.robots[other][g->o.keeper_id];
        track_push(&g->keeper, k->x, k->y, k->heading);
    }
    return 0;
}

/* The state as vision sees it, in the library's frame (grSim's, attacking
 * +x), with the episode's clock, touch and kick. */
static void vision_state(const bridge *g, const sslrl_state *start, double time, double touch,
                         int kicked, sslrl_state *s)
{
    *s = *start;
    double v[3];
    s->ball[0] = g->ball.x[0][0];
    s->ball[1] = g->ball.x[0][1];
    track_velocity(&g->ball, v);
    s->ball[2] = v[0];
    s->ball[3] = v[1];
    sslrl_state_assume_rolling(s); /* vision cannot see spin */
    memcpy(s->robot, g->robot.x[0], sizeof s->robot);
    track_velocity(&g->robot, s->robot_vel);
    if (s->keeper_mode != SSLRL_KEEPER_NONE && g->keeper.n > 0) {
        s->keeper[0] = g->keeper.x[0][0];
        s->keeper[1] = g->keeper.x[0][1];
        track_velocity(&g->keeper, v);
        s->keeper[2] = v[0];
        s->keeper[3] = v[1];
    }
    s->time = time;
    s->touch_time = touch;
    s->kicked = kicked;
    s->outcome = SSLRL_OUTCOME_NONE;
}

/* ---- grSim commands -------------------------------------------------------------- */

/* A field-frame velocity as grSim's robot-frame command at heading h. */
static void command(bridge *g, int id, int yellow, double vx, double vy, double omega, double h,
                    double kick)
{
    double c = cos(h), s = sin(h);
    grsim_command cmd = {id, yellow, vx * c + vy * s, -vx * s + vy * c, omega, kick};
    grsim_link_command(&g->link, &cmd);
}

/* Places the start: ball, agent, and the keeper (or parks it off the
 * field). A moving ball is given the speed that slides down to the start's
 * rolling speed (grSim's placed ball has no spin). */
static void place(bridge *g, const sslrl_state *s)
{
    grsim_placement pl;
    memset(&pl, 0, sizeof pl);
    pl.has_ball = 1;
    double g_roll = g->p.ball_spin_gain / (1 + g->p.ball_spin_gain);
    pl.ball[0] = s->ball[0];
    pl.ball[1] = s->ball[1];
    pl.ball[2] = s->ball[2] / g_roll;
    pl.ball[3] = s->ball[3] / g_roll;
    pl.n_robots = 2;
    pl.robots[0].id = g->o.robot_id;
    pl.robots[0].yellow = g->o.yellow;
    pl.robots[0].on = 1;
    pl.robots[0].x = s->robot[0];
    pl.robots[0].y = s->robot[1];
    pl.robots[0].heading = s->robot[2];
    pl.robots[1].id = g->o.keeper_id;
    pl.robots[1].yellow = !g->o.yellow;
    pl.robots[1].on = 1;
    pl.robots[1].heading = M_PI; /* facing the field */
    if (s->keeper_mode != SSLRL_KEEPER_NONE) {
        pl.robots[1].x = s->keeper[0];
        pl.robots[1].y = s->keeper[1];
    } else {
        pl.robots[1].x = -g->p.field.length / 2 - 0.2;
        pl.robots[1].y = g->p.field.width / 2 + 0.2;
    }
    grsim_link_place(&g->link, &pl);
}

/* ---- the server ---------------------------------------------------------------- */

static void on_reply(const lcm_recv_buf_t *rb, const char *channel, const sslrl_skill_reply_t *rp,
                     void *user)
{
    (void)rb;
    (void)channel;
    bridge *g = user;
    if (sslrl_dmm_read_reply(&g->dmm, rp) == SSLRL_DMM_STRAY)
        return;
    g->reply = *rp;
    g->have_reply = 1;
}

/* Asks the server for state s. Returns 1 with g->reply holding a command,
 * 0 when none came (refused, retry, or no answer in time). */
static int ask(bridge *g, const sslrl_state *s)
{
    sslrl_skill_request_t rq;
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    sslrl_dmm_sync(&g->dmm, s);
    sslrl_dmm_fill_request(&g->dmm, s, (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000, &rq);
    g->have_reply = 0;
    sslrl_skill_request_t_publish(g->tx, g->o.request_channel, &rq);
    double t0 = tool_now();
    while (!g->have_reply) {
        int left = REPLY_TIMEOUT_MS - (int)((tool_now() - t0) * 1e3);
        if (left <= 0 || lcm_handle_timeout(g->rx, left) <= 0)
            break;
    }
    return g->have_reply && sslrl_dmm_read_reply(&g->dmm, &g->reply) == SSLRL_DMM_COMMAND;
}

/* ---- one episode ------------------------------------------------------------------- */

/* How far grSim's keeper stood from the model's, over frames (m). */
typedef struct keeper_gap {
    double sum, most;
    long frames;
} keeper_gap;

static void gap_add(keeper_gap *g, double sum, double most, long frames)
{
    g->sum += sum;
    g->most = most > g->most ? most : g->most;
    g->frames += frames;
}

typedef struct episode_result {
    sslrl_outcome outcome;
    int decisions, missed;
    int kicked; /* the agent's kick fired */
    double time;
    double start_chance; /* the server's goal_chance at the first decision; -1: none */
    keeper_gap keeper;
} episode_result;

/* The project's terminal rules on what vision sees, plus the keeper's
 * touch (the ball within reach of its body). */
static sslrl_outcome judge(const bridge *g, const sslrl_state *s)
{
    sslrl_outcome o = SSLRL_OUTCOME_NONE;
    if (sslrl_state_check(&g->p, s, &o) != SSLRL_OK)
        return SSLRL_OUTCOME_OUT;
    if (o == SSLRL_OUTCOME_NONE && s->keeper_mode != SSLRL_KEEPER_NONE &&
        hypot(s->ball[0] - s->keeper[0], s->ball[1] - s->keeper[1]) <
            g->p.robot_radius + g->p.ball_radius + 0.003)
        o = SSLRL_OUTCOME_KEEPER;
    return o;
}

/* One frame of --csv: the state the bridge saw (before the frame's
 * commands), whether the kick was armed, the frame's decision: the chosen
 * action and its value, action -1 when no decision was asked for in this
 * frame (or none came), and where the model's keeper that grSim's follows
 * is to be a frame on (mkx, mky; 0, 0 with --keeper-direct or without a
 * keeper). */
static const char csv_header[] = "seed,frame,bx,by,rx,ry,rh,kx,ky,kick_armed,bvx,bvy,rvx,rvy,"
                                 "romega,kvx,kvy,touch,kicked,action,value,mkx,mky\n";

static void write_csv_row(bridge *g, uint64_t seed, int frame, const sslrl_state *s, int armed,
                          int action)
{
    fprintf(g->csv,
            "%llu,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,"
            "%.4f,%d,%d,%.5f,%.4f,%.4f\n",
            (unsigned long long)seed, frame, s->ball[0], s->ball[1], s->robot[0], s->robot[1],
            s->robot[2], s->keeper[0], s->keeper[1], armed, s->ball[2], s->ball[3],
            s->robot_vel[0], s->robot_vel[1], s->robot_vel[2], s->keeper[2], s->keeper[3],
            s->touch_time, s->kicked, action, action >= 0 ? g->reply.value : 0.0, g->km[0], g->km[1]);
}

/* The command for grSim's keeper at vision state s (kv, field frame) and
 * how far grSim's keeper stands from the model's (err, m). By default it
 * follows the model's keeper, the one the server plans with: that keeper
 * moves a frame on by the keeper rules (sslrl_world_keeper_move), and
 * grSim's is commanded the velocity that keeper will have KEEPER_LEAD
 * frames on (grSim's robot starts to follow a command that late: on the
 * runs of 2026-12-22 its keeper trailed the model's by four frames and ran
 * 12 cm past its stop), plus a pull onto its path; so grSim's keeper does
 * what the lookahead expects, not a late copy of it. --keeper-direct
 * commands the rules' wish at grSim's keeper's own position instead
 * (sslrl_world_keeper_command; the runs before 2026-12-22 noon). */
static void keeper_drive(bridge *g, const sslrl_state *s, double kv[2], double *err)
{
    if (g->o.keeper_direct) {
        sslrl_world_keeper_command(&g->keeper_p, s, 1.0 / FPS, kv);
        *err = 0;
        return;
    }
    *err = g->km_on ? hypot(g->km[0] - s->keeper[0], g->km[1] - s->keeper[1]) : 0;
    if (!g->km_on || *err > KEEPER_RESYNC) {
        memcpy(g->km, s->keeper, sizeof g->km);
        g->km_on = 1;
    }
    sslrl_state m = *s, lead;
    memcpy(m.keeper, g->km, sizeof m.keeper);
    const double dt = 1.0 / FPS / KEEPER_SUBSTEPS;
    for (int f = 0; f < KEEPER_LEAD; f++) {
        for (int i = 0; i < KEEPER_SUBSTEPS; i++, m.time += dt)
            sslrl_world_keeper_move(&g->p, &m, dt);
        if (f == 0)
            lead = m; /* the model keeper a frame on: kept */
    }
    /* the velocity the model keeper will have when grSim's robot acts on
     * this command, and a pull from where grSim's is to where it should be */
    for (int k = 0; k < 2; k++)
        kv[k] = m.keeper[2 + k] + KEEPER_GAIN * (g->km[k] - s->keeper[k]);
    memcpy(g->km, lead.keeper, sizeof g->km);
}

static int play_episode(bridge *g, uint64_t seed, episode_result *res)
{
    sslrl_state start, s;
    memset(res, 0, sizeof *res);
    res->start_chance = -1;
    if (sslrl_experiment_start(&g->e, &g->p, seed, &start) != SSLRL_OK)
        return -1;
    memset(&g->robot, 0, sizeof g->robot);
    memset(&g->keeper, 0, sizeof g->keeper);
    memset(&g->ball, 0, sizeof g->ball);
    g->km_on = 0;
    const int moving = g->e.moving_ball;
    for (int i = 0; i < SETTLE_FRAMES; i++) {
        /* A moving ball is placed once, then left to slide into rolling. */
        if (!moving || i == 0)
            place(g, &start);
        command(g, g->o.robot_id, g->o.yellow, 0, 0, 0, 0, 0);
        command(g, g->o.keeper_id, !g->o.yellow, 0, 0, 0, 0, 0);
        if (see(g) < 0)
            return -1;
        if (moving && i >= 5)
            break;
    }
    sslrl_dmm_begin(&g->dmm, g->o.robot_id, g->o.exp, 1);
    double touch = -1, field_dir = 0, speed = 0, omega = 0, kick_speed = 0;
    int kicked = 0, armed = 0, frame = 0;
    double v0[3] = {0, 0, 0}; /* --ramp: the velocity seen at the decision */
    for (;;) {
        double t = frame / FPS;
        vision_state(g, &start, t, touch, kicked, &s);
        /* The agent's first touch: the ball within reach of its body. */
        if (touch < 0 && hypot(s.ball[0] - s.robot[0], s.ball[1] - s.robot[1]) <
                             g->p.robot_radius + g->p.ball_radius + 0.005)
            touch = s.touch_time = t;
        sslrl_outcome o = judge(g, &s);
        if (o != SSLRL_OUTCOME_NONE) {
            res->outcome = o;
            break;
        }
        int decided = -1;
        if (frame % FRAMES_PER_DECISION == 0) {
            res->decisions++;
            memcpy(v0, s.robot_vel, sizeof v0);
            double vx = 0, vy = 0;
            int kick = 0;
            if (g->o.shooter) {
                shooter_command sc;
                shooter_decide(&g->e, &g->p, &s, &sc);
                vx = sc.vx;
                vy = sc.vy;
                omega = sc.omega;
                kick = sc.kick;
                kick_speed = sslrl_world_kick_speed(&g->p);
            } else if (ask(g, &s)) {
                if (res->decisions == 1)
                    res->start_chance = g->reply.goal_chance;
                double c = cos(s.robot[2]), sn = sin(s.robot[2]);
                vx = g->reply.vx * c - g->reply.vy * sn;
                vy = g->reply.vx * sn + g->reply.vy * c;
                omega = g->reply.omega;
                kick = g->reply.kick;
                kick_speed = g->reply.kick_speed;
                decided = g->reply.action;
            } else {
                res->missed++; /* no answer in time: keep the last command */
                vx = speed * cos(field_dir);
                vy = speed * sin(field_dir);
                kick = armed;
            }
            field_dir = atan2(vy, vx);
            speed = hypot(vx, vy);
            armed = kick && !kicked;
        }
        double v[3] = {speed * cos(field_dir), speed * sin(field_dir), omega};
        if (g->o.ramp >= 0) /* the model robot's velocity, ramp frames on */
            grsim_ramp(v0, g->p.robot_accel, g->p.robot_alpha,
                       (frame % FRAMES_PER_DECISION + 1 + g->o.ramp) / FPS, v);
        const double h = grsim_command_heading(s.robot[2], s.robot_vel[2], v[2], g->p.robot_alpha, FPS);
        command(g, g->o.robot_id, g->o.yellow, v[0], v[1], v[2], h, armed ? kick_speed : 0);
        if (s.keeper_mode != SSLRL_KEEPER_NONE) {
            double kv[2], err;
            keeper_drive(g, &s, kv, &err);
            gap_add(&res->keeper, err, err, 1);
            command(g, g->o.keeper_id, !g->o.yellow, kv[0], kv[1], 0,
                    g->keeper.n ? g->keeper.x[0][2] : M_PI, 0);
        }
        const double before[2] = {s.ball[0], s.ball[1]};
        if (see(g) < 0)
            return -1;
        frame++;
        /* The kick has fired once the ball jumps away: stop asking. */
        if (armed && grsim_kick_fired(before, g->ball.x[0], kick_speed)) {
            armed = 0;
            kicked = 1;
            if (touch < 0)
                touch = frame / FPS;
        }
        if (g->csv)
            write_csv_row(g, seed, frame, &s, armed, decided);
    }
    command(g, g->o.robot_id, g->o.yellow, 0, 0, 0, 0, 0);
    res->time = s.time;
    res->kicked = kicked;
    return 0;
}

/* ---- the program -------------------------------------------------------------------- */

static void usage(FILE *f)
{
    fprintf(f, "usage: sslrl-grsim -e EXP [-n EPISODES] [--first N] [--field divb|diva|paper]\n"
               "                   [--robot-id ID] [--yellow] [--keeper-id ID] [--shooter]\n"
               "                   [--request-url URL] [--reply-url URL] [--request-channel C]\n"
               "                   [--reply-channel C] [--csv FILE] [--keeper-direct]\n"
               "                   [--ramp LEAD] [-q]\n"
               "Plays test episodes SSLRL_TEST_SEED_BASE + first + 0..n-1 of experiment EXP in\n"
               "grSim through sslrl-server (or the hand-written shooter), judged by the\n"
               "project's terminal rules. The agent attacks the goal at +x; the keeper is\n"
               "robot --keeper-id of the other team. Defaults: -n 200, divb, robot 0 blue,\n"
               "the server's default URLs and channels. --csv writes every frame: the state\n"
               "the bridge saw, whether the kick was armed, and the frame's decision\n"
               "(action, value; -1 when none); sslrl-trace --cut-kicks reads it. grSim's\n"
               "keeper follows the model's keeper (the one the server plans with), moved by\n"
               "the keeper rules beside it; --keeper-direct commands it the rules' wish at\n"
               "its own position instead. --ramp LEAD sends the agent, every frame, the\n"
               "velocity the SSL model's robot has LEAD frames after that frame, from the\n"
               "velocity vision saw at the decision (grSim's robot then follows the model's\n"
               "acceleration and turning; alone it limits only a command's change of speed).\n");
}

static int parse(int argc, char **argv, options *o)
{
    memset(o, 0, sizeof *o);
    o->episodes = 200;
    o->ramp = -1;
    o->field = "divb";
    o->request_url = SSLRL_DMM_REQUEST_URL;
    o->reply_url = SSLRL_DMM_REPLY_URL;
    o->request_channel = SSLRL_DMM_REQUEST_CHANNEL;
    o->reply_channel = SSLRL_DMM_REPLY_CHANNEL;
    enum { O_FIRST = 256, O_ROBOT, O_YELLOW, O_KEEPER, O_SHOOTER, O_RQU, O_RPU, O_RQC, O_RPC, O_CSV, O_DIRECT, O_RAMP };
    static const struct option opts[] = {
        {"experiment", 1, 0, 'e'}, {"episodes", 1, 0, 'n'},     {"first", 1, 0, O_FIRST},
        {"field", 1, 0, 'f'},      {"robot-id", 1, 0, O_ROBOT},  {"yellow", 0, 0, O_YELLOW},
        {"keeper-id", 1, 0, O_KEEPER}, {"shooter", 0, 0, O_SHOOTER},
        {"request-url", 1, 0, O_RQU}, {"reply-url", 1, 0, O_RPU},
        {"request-channel", 1, 0, O_RQC}, {"reply-channel", 1, 0, O_RPC},
        {"csv", 1, 0, O_CSV},      {"keeper-direct", 0, 0, O_DIRECT},
        {"ramp", 1, 0, O_RAMP},
        {"quiet", 0, 0, 'q'},      {"help", 0, 0, 'h'},
        {0, 0, 0, 0},
    };
    int c;
    long v;
    while ((c = getopt_long(argc, argv, "e:n:f:qh", opts, NULL)) != -1) {
        switch (c) {
        case 'e': if (tool_int("--experiment", optarg, 1, 6, &v)) return 2; o->exp = (int)v; break;
        case 'n': if (tool_int("--episodes", optarg, 1, 1000000, &v)) return 2; o->episodes = (int)v; break;
        case O_FIRST: if (tool_int("--first", optarg, 0, 100000000, &v)) return 2; o->first = (int)v; break;
        case O_ROBOT: if (tool_int("--robot-id", optarg, 0, GRSIM_MAX_ROBOTS - 1, &v)) return 2; o->robot_id = (int)v; break;
        case O_KEEPER: if (tool_int("--keeper-id", optarg, 0, GRSIM_MAX_ROBOTS - 1, &v)) return 2; o->keeper_id = (int)v; break;
        case 'f': o->field = optarg; break;
        case O_YELLOW: o->yellow = 1; break;
        case O_SHOOTER: o->shooter = 1; break;
        case O_RQU: o->request_url = optarg; break;
        case O_RPU: o->reply_url = optarg; break;
        case O_RQC: o->request_channel = optarg; break;
        case O_RPC: o->reply_channel = optarg; break;
        case O_CSV: o->csv = optarg; break;
        case O_DIRECT: o->keeper_direct = 1; break;
        case O_RAMP:
            if (tool_double("--ramp", optarg, 0, 10, &o->ramp))
                return 2;
            break;
        case 'q': o->quiet = 1; break;
        case 'h': usage(stdout); return 1;
        default: usage(stderr); return 2;
        }
    }
    if (optind != argc || o->exp == 0) {
        if (o->exp == 0)
            fprintf(stderr, "sslrl-grsim: --experiment is required\n");
        usage(stderr);
        return 2;
    }
    return 0;
}

static int setup(bridge *g)
{
    sslrl_field_preset preset;
    if (sslrl_field_preset_parse(g->o.field, &preset) != SSLRL_OK) {
        fprintf(stderr, "sslrl-grsim: --field: unknown field '%s' (paper, divb, diva)\n", g->o.field);
        return -1;
    }
    sslrl_world_params_init(&g->p, preset, SSLRL_ROBOT_SSL);
    g->keeper_p = g->p;
    if (g->keeper_p.keeper_max_accel > g->p.robot_accel)
        g->keeper_p.keeper_max_accel = g->p.robot_accel;
    sslrl_experiment_for_world(g->o.exp, &g->p, &g->e);
    if (grsim_link_open(&g->link, 2000) < 0)
        return -1;
    if (!g->o.shooter) {
        g->rx = lcm_create(g->o.reply_url);
        g->tx = g->rx && strcmp(g->o.request_url, g->o.reply_url) ? lcm_create(g->o.request_url) : g->rx;
        if (!g->rx || !g->tx) {
            fprintf(stderr, "sslrl-grsim: cannot open LCM on %s / %s\n", g->o.request_url,
                    g->o.reply_url);
            return -1;
        }
        sslrl_skill_reply_t_subscribe(g->rx, g->o.reply_channel, on_reply, g);
    }
    if (g->o.csv && !(g->csv = fopen(g->o.csv, "w"))) {
        fprintf(stderr, "sslrl-grsim: cannot write %s\n", g->o.csv);
        return -1;
    }
    if (g->csv)
        fputs(csv_header, g->csv);
    return 0;
}

/* What the episodes of a run came to. */
typedef struct tally {
    int counts[SSLRL_OUTCOME_COUNT];
    int goals;
    int unkicked;  /* failures without a kick */
    double chance; /* the sum of the server's goal chances at the start, */
    int n_chance;  /* over this many episodes */
    keeper_gap keeper;
} tally;

static int run(bridge *g, tally *t)
{
    for (int i = 0; i < g->o.episodes; i++) {
        uint64_t seed = SSLRL_TEST_SEED_BASE + (uint64_t)g->o.first + (uint64_t)i;
        episode_result r;
        if (play_episode(g, seed, &r) < 0) {
            fprintf(stderr, "sslrl-grsim: no vision of the ball and robot %d from grSim (is it "
                            "running in this network namespace, with --robots > %d?)\n",
                    g->o.robot_id, g->o.robot_id > g->o.keeper_id ? g->o.robot_id : g->o.keeper_id);
            return -1;
        }
        t->counts[r.outcome]++;
        t->goals += r.outcome == SSLRL_OUTCOME_GOAL;
        t->unkicked += r.outcome != SSLRL_OUTCOME_GOAL && !r.kicked;
        if (r.start_chance >= 0) {
            t->chance += r.start_chance;
            t->n_chance++;
        }
        gap_add(&t->keeper, r.keeper.sum, r.keeper.most, r.keeper.frames);
        if (!g->o.quiet) {
            printf("episode %d seed %llu: %-9s %5.2f s, %3d decisions%s", i,
                   (unsigned long long)seed, sslrl_outcome_name(r.outcome), r.time, r.decisions,
                   r.kicked ? "" : ", no kick");
            if (r.start_chance >= 0)
                printf(", goal chance at the start %.3f", r.start_chance);
            printf("%s\n", r.missed ? " (some unanswered in time)" : "");
        }
        fflush(stdout);
    }
    return 0;
}

static void report(const bridge *g, const tally *t)
{
    double lo, hi;
    const int goals = t->goals;
    tool_wilson(goals, g->o.episodes, &lo, &hi);
    printf("experiment %d in grSim (%s, %s): %d/%d goals = %.1f %% (95 %% Wilson %.1f-%.1f %%)\n",
           g->o.exp, g->o.field, g->o.shooter ? "hand-written shooter" : "sslrl-server", goals,
           g->o.episodes, 100.0 * goals / g->o.episodes, 100 * lo, 100 * hi);
    for (int o = 1; o < SSLRL_OUTCOME_COUNT; o++)
        if (t->counts[o] && o != SSLRL_OUTCOME_GOAL)
            printf("  %-10s %d\n", sslrl_outcome_name((sslrl_outcome)o), t->counts[o]);
    printf("  failures without a kick: %d of %d\n", t->unkicked, g->o.episodes - goals);
    if (t->n_chance > 0) /* what the weights' value calibration promised, in its model world */
        printf("  mean goal chance the server gave at the start: %.3f (%d episodes)\n",
               t->chance / t->n_chance, t->n_chance);
    if (t->keeper.frames > 0 && !g->o.keeper_direct)
        printf("  grSim's keeper from the model's: mean %.1f mm, most %.1f mm (%ld frames)\n",
               1000 * t->keeper.sum / t->keeper.frames, 1000 * t->keeper.most, t->keeper.frames);
}

int main(int argc, char **argv)
{
    bridge g;
    memset(&g, 0, sizeof g);
    int rc = parse(argc, argv, &g.o);
    if (rc)
        return rc == 1 ? 0 : rc;
    if (setup(&g) < 0)
        return 1;
    tally t;
    memset(&t, 0, sizeof t);
    rc = run(&g, &t);
    if (rc == 0)
        report(&g, &t);
    if (g.csv)
        fclose(g.csv);
    if (g.tx && g.tx != g.rx)
        lcm_destroy(g.tx);
    if (g.rx)
        lcm_destroy(g.rx);
    grsim_link_close(&g.link);
    return rc == 0 ? 0 : 1;
}
