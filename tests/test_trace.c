/* The SSL robot model against recorded grSim traces, and the grSim wire
 * codec against recorded vision packets. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "../tools/grsim_wire.h"
#include "../tools/trace.h"
#include "sslrl/experiment.h"

#define DATA "tests/data/"

static void replay_with(const char *file, const sslrl_world_params *p, trace_errors *e)
{
    trace t;
    char err[256], path[256];
    snprintf(path, sizeof path, DATA "%s", file);
    if (trace_load(path, &t, err, sizeof err) != 0)
        fail_msg("%s", err);
    assert_int_equal(trace_replay(&t, p, e, NULL), 0);
    trace_free(&t);
}

static void replay(const char *file, sslrl_robot_model model, trace_errors *e)
{
    sslrl_world_params p;
    sslrl_world_params_init(&p, SSLRL_FIELD_DIV_B, model);
    replay_with(file, &p, e);
}

/* The held-out trace (not the one the parameters were fitted to): the
 * bars of docs/MODEL.md. */
static void test_ssl_model_predicts_grsim(void **state)
{
    (void)state;
    trace_errors e;
    replay("grsim_check.csv", SSLRL_ROBOT_SSL, &e);
    print_message("ssl model, %d steps: robot %.1f / %.1f mm, heading %.4f rad, ball %.1f / %.1f "
                  "mm, moving ball (%d) %.1f / %.1f mm\n",
                  e.n, 1e3 * e.robot_median, 1e3 * e.robot_p90, e.heading_median,
                  1e3 * e.ball_median, 1e3 * e.ball_p90, e.n_ball_moving,
                  1e3 * e.moving_ball_median, 1e3 * e.moving_ball_p90);
    assert_true(e.n >= 300);
    assert_true(e.n_ball_moving >= 100);
    assert_true(e.robot_median <= 0.005);
    assert_true(e.robot_p90 <= 0.015);
    assert_true(e.ball_median <= 0.005);
    assert_true(e.ball_p90 <= 0.015);
    assert_true(e.moving_ball_median <= 0.005);
    assert_true(e.moving_ball_p90 <= 0.015);
    assert_true(e.heading_median <= 0.02);
}

/* Pushing the ball with the side or the back (sslrl-grsim-record --kind
 * 6): grSim's ball passes between the wheels and under the chassis, so the
 * closed body (capture_distance 0, the SSL body of weights format 2) bats
 * it away at twice the robot's speed where grSim carries it; the open body
 * does not. */
static void test_ssl_model_side_push(void **state)
{
    (void)state;
    trace_errors e;
    replay("grsim_side.csv", SSLRL_ROBOT_SSL, &e);
    print_message("ssl model, side pushes, %d steps: ball %.1f / %.1f / %.1f mm\n", e.n,
                  1e3 * e.ball_median, 1e3 * e.ball_p90, 1e3 * e.ball_max);
    assert_true(e.n >= 300);
    assert_true(e.n_ball_moving >= 250);
    assert_true(e.robot_median <= 0.005 && e.robot_p90 <= 0.015);
    assert_true(e.heading_median <= 0.02);
    assert_true(e.ball_median <= 0.005);
    assert_true(e.ball_p90 <= 0.015);
    assert_true(e.ball_max <= 0.05);
    sslrl_world_params closed;
    sslrl_world_params_init(&closed, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    closed.capture_distance = 0;
    replay_with("grsim_side.csv", &closed, &e);
    assert_true(e.ball_p90 > 0.03);
}

/* The fit trace holds too, and the paper model does not: the test can
 * tell a robot that is not grSim's. */
static void test_paper_model_does_not(void **state)
{
    (void)state;
    trace_errors ssl, paper;
    replay("grsim_fit.csv", SSLRL_ROBOT_SSL, &ssl);
    replay("grsim_fit.csv", SSLRL_ROBOT_PAPER, &paper);
    assert_true(ssl.robot_median <= 0.005 && ssl.robot_p90 <= 0.015);
    assert_true(paper.robot_median > 0.010);
    assert_true(paper.robot_p90 > 3 * ssl.robot_p90);
    assert_true(paper.moving_ball_p90 > ssl.moving_ball_p90);
}

static void test_trace_errors(void **state)
{
    (void)state;
    trace t;
    char err[256];
    assert_int_equal(trace_load(DATA "no-such-trace.csv", &t, err, sizeof err), -1);
    assert_non_null(strstr(err, "cannot open"));
    FILE *f = fopen("build/bad-trace.csv", "w");
    assert_non_null(f);
    fprintf(f, "segment,step\n0,1,2,oops\n");
    fclose(f);
    assert_int_equal(trace_load("build/bad-trace.csv", &t, err, sizeof err), -1);
    assert_non_null(strstr(err, "not a trace row"));
}

/* ---- kicked balls ------------------------------------------------------------- */

static void load_kicks(kick_set *ks)
{
    char err[256];
    ks->k = NULL;
    ks->n = 0;
    if (kicks_load(DATA "grsim_kicks.csv", ks, err, sizeof err) != 0)
        fail_msg("%s", err);
}

/* The held-out kicks (not those the ball's slide was fitted to; experiments
 * 4 and 6 in grSim, grSim's keeper following the model's as sslrl-grsim
 * drives it), followed open loop from the kick decision: the bars of
 * docs/MODEL.md, for the ball and the keeper. The slide of the one-step
 * fit, which never sees a ball slide for more than one step, misses them. */
static void test_kicked_ball_follows_grsim(void **state)
{
    (void)state;
    kick_set ks;
    load_kicks(&ks);
    sslrl_world_params p;
    sslrl_world_params_init(&p, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    kick_errors e, before;
    assert_int_equal(kicks_replay(&ks, &p, &e), 0);
    const path_errors *b = &e.ball;
    print_message("%d kicks, %d steps: ball median %.1f p90 %.1f mm, after 10 steps %.1f mm (%d); "
                  "keeper median %.1f p90 %.1f mm\n",
                  e.kicks, b->steps, 1e3 * b->median, 1e3 * b->p90, 1e3 * b->at[1], b->n_at[1],
                  1e3 * e.keeper.median, 1e3 * e.keeper.p90);
    assert_true(e.kicks >= 50 && b->n_at[1] >= 30);
    assert_true(b->median <= 0.025 && b->p90 <= 0.05 && b->at[1] <= 0.04);
    assert_true(e.keeper.steps >= 1000);
    assert_true(e.keeper.median <= 0.025 && e.keeper.at[1] <= 0.08);
    p.ball_slide_decel = 8.55;
    p.ball_spin_gain = 2.5;
    assert_int_equal(kicks_replay(&ks, &p, &before), 0);
    print_message("with the one-step fit's slide: ball median %.1f p90 %.1f mm, after 10 steps %.1f mm\n",
                  1e3 * before.ball.median, 1e3 * before.ball.p90, 1e3 * before.ball.at[1]);
    assert_true(before.ball.at[1] > 0.06 && before.ball.median > 2 * b->median);
    kicks_free(&ks);
}

/* A kick cut out of a bridge CSV: the decision row of a kick action with
 * the ball at the kicker, the frame after it (the kick fired), then every
 * third frame until the ball nears the keeper. */
static void test_kicks_cut_and_round_trip(void **state)
{
    (void)state;
    sslrl_world_params p;
    sslrl_world_params_init(&p, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    sslrl_experiment e;
    assert_int_equal(sslrl_experiment_for_world(4, &p, &e), 0);
    const int kick = e.n_actions - SSLRL_N_OMEGAS + 4, walk = 0;
    const double bx = p.kicker_distance + p.ball_radius;
    FILE *f = fopen("build/bridge-kick.csv", "w");
    assert_non_null(f);
    fprintf(f, "seed,frame,bx,by,rx,ry,rh,kx,ky,kick_armed,bvx,bvy,rvx,rvy,romega,kvx,kvy,touch,kicked,action,value\n");
    for (int fr = 10; fr <= 40; fr++) {
        const double x = fr == 10 ? bx : bx + 0.1 * (fr - 10); /* 6 m/s from frame 11 */
        fprintf(f, "7,%d,%.4f,0,0,0,0,%.4f,0,0,0,0,0,0,0,0,0,0.1,0,%d,0.2\n", fr, x, 1.6,
                fr == 10 ? kick : fr == 25 ? walk : -1);
    }
    fclose(f);
    kick_set ks = {NULL, 0};
    char err[256];
    assert_int_equal(kicks_from_bridge("build/bridge-kick.csv", 4, &p, &ks, err, sizeof err), 0);
    assert_int_equal(ks.n, 1);
    const kick_path *k = &ks.k[0];
    /* frames 13, 16, 19 and 22; at frame 25 the ball is within 0.25 m of the keeper at 1.6 m */
    assert_int_equal(k->n, 4);
    assert_true(fabs(k->ball[0][0] - (bx + 0.3)) < 1e-4 && fabs(k->ball[3][0] - (bx + 1.2)) < 1e-4);
    assert_true(k->cmd.kick == 1 && k->start.keeper_mode == SSLRL_KEEPER_SMARTER);
    assert_true(k->start.keeper[0] == 1.6 && fabs(k->keeper[3][0] - 1.6) < 1e-9);
    assert_true(fabs(k->start.time - 9 / 60.0) < 1e-12 && k->start.touch_time == 0.1);
    assert_int_equal(kicks_save("build/kicks.csv", &ks), 0);
    kick_set back = {NULL, 0};
    assert_int_equal(kicks_load("build/kicks.csv", &back, err, sizeof err), 0);
    assert_int_equal(back.n, 1);
    assert_int_equal(back.k[0].n, 4);
    assert_true(back.k[0].seed == 7 && back.k[0].ball[3][0] == k->ball[3][0]);
    assert_true(back.k[0].cmd.omega == k->cmd.omega && back.k[0].start.ball[0] == k->start.ball[0]);
    kicks_free(&back);
    kicks_free(&ks);
    assert_int_equal(kicks_from_bridge("build/bridge-kick.csv", 9, &p, &ks, err, sizeof err), -1);
    assert_non_null(strstr(err, "no such experiment"));
}

/* The server's decisions in a bridge CSV as trace steps: a move decision
 * with its frame three on becomes one step, which the model that made it
 * replays to within the CSV's rounding; a kick action, and a decision
 * whose step the file does not hold, do not. */
static void test_decisions_from_bridge(void **state)
{
    (void)state;
    sslrl_world_params p;
    sslrl_world_params_init(&p, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    sslrl_experiment e;
    assert_int_equal(sslrl_experiment_for_world(1, &p, &e), 0);
    const int move = 100, kick = e.n_actions - SSLRL_N_OMEGAS;
    sslrl_state s0, s1;
    memset(&s0, 0, sizeof s0);
    s0.touch_time = -1;
    s0.robot[2] = 0.3;
    s0.robot_vel[0] = 0.2;
    s0.robot_vel[2] = 0.5;
    s0.ball[0] = 1.5;
    s0.ball[1] = 1.0;
    sslrl_command c;
    assert_int_equal(sslrl_experiment_action(&e, move, &c), 0);
    sslrl_world *w;
    assert_int_equal(sslrl_world_create(&p, &w), 0);
    assert_int_equal(sslrl_world_set_state(w, &s0), 0);
    sslrl_world_step(w, &c);
    sslrl_world_get_state(w, &s1);
    sslrl_world_destroy(w);
    FILE *f = fopen("build/bridge-decisions.csv", "w");
    assert_non_null(f);
    fprintf(f, "seed,frame,bx,by,rx,ry,rh,kx,ky,kick_armed,bvx,bvy,rvx,rvy,romega,kvx,kvy,touch,kicked,action,value\n");
    const struct { int frame, action; const sslrl_state *s; } rows[] = {
        {10, move, &s0}, {11, -1, &s0}, {12, -1, &s0}, {13, -1, &s1}, /* one step */
        {20, kick, &s0}, {21, -1, &s0}, {22, -1, &s0}, {23, -1, &s1}, /* a kick: not a step */
        {30, move, &s0}, {31, -1, &s0},                               /* no frame 33 */
    };
    for (size_t i = 0; i < sizeof rows / sizeof rows[0]; i++) {
        const sslrl_state *x = rows[i].s;
        fprintf(f, "5,%d,%.4f,%.4f,%.4f,%.4f,%.4f,0,0,0,0,0,%.4f,%.4f,%.4f,0,0,-1,0,%d,0.3\n",
                rows[i].frame, x->ball[0], x->ball[1], x->robot[0], x->robot[1], x->robot[2],
                x->robot_vel[0], x->robot_vel[1], x->robot_vel[2], rows[i].action);
    }
    fclose(f);
    trace t = {NULL, 0};
    char err[256];
    assert_int_equal(trace_from_bridge("build/bridge-decisions.csv", 1, &p, &t, err, sizeof err), 0);
    assert_int_equal(t.n, 1);
    assert_true(t.steps[0].cmd.v == c.v && t.steps[0].cmd.omega == c.omega && !t.steps[0].ball_moving);
    trace_errors te;
    assert_int_equal(trace_replay(&t, &p, &te, NULL), 0);
    print_message("robot %.2f mm, heading %.5f rad off the model that made it\n", 1e3 * te.robot_max,
                  te.heading_median);
    assert_true(hypot(s1.robot[0] - s0.robot[0], s1.robot[1] - s0.robot[1]) > 0.01); /* it moved */
    assert_true(te.robot_max < 5e-4 && te.heading_median < 1e-3);
    /* the velocity at the step's end: the file's row 3 frames on, to its 4 decimals */
    assert_true(te.vel_p90 < 2e-4 && te.omega_p90 < 2e-4);
    /* appended to: the same file again gives two */
    assert_int_equal(trace_from_bridge("build/bridge-decisions.csv", 1, &p, &t, err, sizeof err), 0);
    assert_int_equal(t.n, 2);
    trace_free(&t);
    assert_int_equal(trace_from_bridge("build/bridge-decisions.csv", 9, &p, &t, err, sizeof err), -1);
    assert_non_null(strstr(err, "no such experiment"));
    assert_int_equal(trace_from_bridge(DATA "no-such-run.csv", 1, &p, &t, err, sizeof err), -1);
    assert_non_null(strstr(err, "cannot open"));
    f = fopen("build/bridge-kicks-only.csv", "w");
    assert_non_null(f);
    fprintf(f, "5,20,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,-1,0,%d,0.3\n5,23,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,-1,0,-1,0\n", kick);
    fclose(f);
    assert_int_equal(trace_from_bridge("build/bridge-kicks-only.csv", 1, &p, &t, err, sizeof err), -1);
    assert_non_null(strstr(err, "no decision"));
    trace_free(&t);
}

static void test_kicks_errors(void **state)
{
    (void)state;
    sslrl_world_params p;
    sslrl_world_params_init(&p, SSLRL_FIELD_DIV_B, SSLRL_ROBOT_SSL);
    kick_set ks = {NULL, 0};
    char err[256];
    assert_int_equal(kicks_load(DATA "no-such-kicks.csv", &ks, err, sizeof err), -1);
    assert_non_null(strstr(err, "cannot open"));
    assert_int_equal(kicks_from_bridge(DATA "no-such-run.csv", 4, &p, &ks, err, sizeof err), -1);
    assert_non_null(strstr(err, "cannot open"));
    /* a kick's 23 numbers before its step count: seed, state, command, keeper, clock */
#define HEAD "1,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0,"
    static const char *bad[] = {
        HEAD "2,0.5,0,0,0\n",             /* two steps promised, one given */
        HEAD "0\n",                       /* no step */
        HEAD "1,0.5,nan,0,0\n",           /* not a number */
        HEAD "1,0.5,0,0,0,9\n",           /* more than promised */
        "1,0,0,0,0,0,0,0,0,0,0,0,0,0,7,0,0,0,0,0,0,0,0,1,0.5,0,0,0\n", /* no such keeper */
        "1,0,0\n",                        /* cut short */
    };
#undef HEAD
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        FILE *f = fopen("build/bad-kicks.csv", "w");
        assert_non_null(f);
        fprintf(f, "# a comment\n%s", bad[i]);
        fclose(f);
        assert_int_equal(kicks_load("build/bad-kicks.csv", &ks, err, sizeof err), -1);
        assert_non_null(strstr(err, ":2: not a kick"));
    }
    FILE *f = fopen("build/bad-run.csv", "w");
    assert_non_null(f);
    fprintf(f, "seed,frame\n1,2,oops\n");
    fclose(f);
    assert_int_equal(kicks_from_bridge("build/bad-run.csv", 4, &p, &ks, err, sizeof err), -1);
    assert_non_null(strstr(err, ":2: not an sslrl-grsim --csv row"));
}

/* ---- the wire codec ------------------------------------------------------------ */

typedef struct {
    uint8_t *buf[64];
    size_t len[64];
    int n;
} packets;

static void load_packets(packets *p)
{
    FILE *f = fopen(DATA "grsim_vision.bin", "rb");
    assert_non_null(f);
    p->n = 0;
    uint32_t len;
    while (p->n < 64 && fread(&len, 4, 1, f) == 1) {
        assert_true(len > 0 && len < 65536);
        p->buf[p->n] = malloc(len);
        assert_int_equal(fread(p->buf[p->n], 1, len, f), len);
        p->len[p->n++] = len;
    }
    fclose(f);
}

static void free_packets(packets *p)
{
    for (int i = 0; i < p->n; i++)
        free(p->buf[i]);
}

/* Recorded packets: four cameras a frame, frame numbers rising, the robot
 * and the ball seen, positions on the field in metres. */
static void test_vision_decode(void **state)
{
    (void)state;
    packets p;
    load_packets(&p);
    assert_true(p.n >= 40);
    grsim_merger m;
    memset(&m, 0, sizeof m);
    int frames = 0;
    uint32_t last = 0;
    unsigned cams = 0;
    for (int i = 0; i < p.n; i++) {
        grsim_detection d;
        assert_int_equal(grsim_decode_vision(p.buf[i], p.len[i], &d), 1);
        assert_true(d.camera < 4);
        cams |= 1u << d.camera;
        assert_true(d.t_capture > 0);
        grsim_frame fr;
        if (grsim_merge(&m, &d, &fr)) {
            if (frames > 0)
                assert_int_equal(fr.frame, last + 1);
            last = fr.frame;
            frames++;
            assert_true(fr.has_ball);
            assert_true(fr.has_robot[0][0]);
            assert_true(fabs(fr.ball[0]) < 5 && fabs(fr.ball[1]) < 3.5);
            assert_true(fabs(fr.robots[0][0].x) < 5 && fabs(fr.robots[0][0].heading) <= M_PI + 1e-6);
        }
    }
    assert_int_equal(cams, 0xf);
    assert_true(frames >= p.n / 4 - 1);
    free_packets(&p);
}

/* Every truncation and a flipped byte give an answer, never a crash; a
 * truncation inside the detection is refused. */
static void test_vision_damaged(void **state)
{
    (void)state;
    packets p;
    load_packets(&p);
    int refused = 0;
    for (int i = 0; i < 8; i++) {
        for (size_t n = 0; n < p.len[i]; n++) {
            grsim_detection d;
            int r = grsim_decode_vision(p.buf[i], n, &d);
            assert_true(r >= -1 && r <= 1);
            refused += r == -1;
        }
        uint8_t copy[65536];
        memcpy(copy, p.buf[i], p.len[i]);
        for (size_t n = 0; n < p.len[i]; n++) {
            copy[n] ^= 0xff;
            grsim_detection d;
            int r = grsim_decode_vision(copy, p.len[i], &d);
            assert_true(r >= -1 && r <= 1);
            copy[n] ^= 0xff;
        }
    }
    assert_true(refused > 0);
    grsim_detection d;
    assert_int_equal(grsim_decode_vision(NULL, 0, &d), -1);
    const uint8_t junk[] = {0x0a, 0x7f, 0x01};
    assert_int_equal(grsim_decode_vision(junk, sizeof junk, &d), -1);
    free_packets(&p);
}

/* Reads one protobuf varint at *p. */
static uint64_t varint(const uint8_t **p)
{
    uint64_t v = 0;
    for (int s = 0;; s += 7) {
        uint8_t b = *(*p)++;
        v |= (uint64_t)(b & 0x7f) << s;
        if (!(b & 0x80))
            return v;
    }
}

/* The command packet, read back by hand: grSim_Packet.commands (1) ->
 * robot_commands (3) -> id, kickspeedx, veltangent, velnormal, velangular. */
static void test_command_encode(void **state)
{
    (void)state;
    grsim_command c = {3, 1, 1.25, -0.5, 2.0, 6.0};
    uint8_t buf[256];
    size_t n = grsim_encode_command(&c, 12.5, buf, sizeof buf);
    assert_true(n > 20);
    const uint8_t *p = buf;
    assert_int_equal(*p++, 0x0a); /* field 1, length-delimited */
    assert_int_equal(varint(&p), n - 2);
    assert_int_equal(*p++, 0x09); /* timestamp: field 1, fixed64 */
    double ts;
    memcpy(&ts, p, 8);
    p += 8;
    assert_true(ts == 12.5);
    assert_int_equal(*p++, 0x10); /* isteamyellow */
    assert_int_equal(*p++, 1);
    assert_int_equal(*p++, 0x1a); /* robot_commands */
    size_t body = varint(&p);
    const uint8_t *end = p + body;
    assert_true(end == buf + n);
    float want[7] = {0, 6.0f, 0, 1.25f, -0.5f, 2.0f, 0};
    int seen = 0;
    while (p < end) {
        uint64_t key = varint(&p);
        int field = (int)(key >> 3), type = (int)(key & 7);
        if (type == 0) {
            uint64_t v = varint(&p);
            if (field == 1)
                assert_int_equal(v, 3);
        } else {
            assert_int_equal(type, 5);
            float f;
            memcpy(&f, p, 4);
            p += 4;
            assert_true(field >= 2 && field <= 6);
            assert_true(f == want[field - 1]);
        }
        seen |= 1 << field;
    }
    assert_int_equal(seen, 0x1fe); /* fields 1..8, the required ones */
    assert_int_equal(grsim_encode_command(&c, 0, buf, 10), 0);
}

/* The bridge's command heading: the heading half a frame on, the turning
 * rate moving towards the commanded one within its acceleration. */
static void test_command_heading(void **state)
{
    (void)state;
    const double fps = 60, alpha = 33;
    /* not turning: the heading itself */
    assert_true(grsim_command_heading(1.0, 0, 0, alpha, fps) == 1.0);
    /* turning steadily at 2 rad/s: a sixtieth of a second on, half of it */
    assert_float_equal(grsim_command_heading(1.0, 2, 2, alpha, fps), 1.0 + 2.0 / 120, 1e-15);
    /* from rest, asked for 10 rad/s: the rate grows by at most 33 / 60 in a frame */
    assert_float_equal(grsim_command_heading(0.0, 0, 10, alpha, fps), 0.5 / 60 * 0.5 * (33.0 / 60), 1e-15);
    assert_float_equal(grsim_command_heading(0.0, 0, -10, alpha, fps), -0.5 / 60 * 0.5 * (33.0 / 60), 1e-15);
    /* braking a turn: within reach, the commanded rate */
    assert_float_equal(grsim_command_heading(0.0, 0.2, 0, alpha, fps), 0.5 / 60 * 0.5 * 0.2, 1e-15);
}

/* The bridge's ramp: the SSL model robot's velocity some time after a
 * command, within its acceleration (a vector) and turning limits. */
static void test_ramp(void **state)
{
    (void)state;
    const double v0[3] = {1.0, 0.0, 2.0};
    /* within reach: the command itself */
    double v[3] = {1.1, 0.05, 2.5};
    grsim_ramp(v0, 2.3, 33, 0.05, v);
    assert_true(v[0] == 1.1 && v[1] == 0.05 && v[2] == 2.5);
    /* turned round: 2.3 m/s^2 x 0.1 s along the change, not along the command */
    double w[3] = {-1.0, 0.0, -10.0};
    grsim_ramp(v0, 2.3, 33, 0.1, w);
    assert_float_equal(w[0], 1.0 - 0.23, 1e-12);
    assert_float_equal(w[1], 0.0, 1e-12);
    assert_float_equal(w[2], 2.0 - 3.3, 1e-12);
    /* sideways: the change is limited as a vector, its direction kept */
    double u[3] = {1.0, 2.0, 2.0};
    grsim_ramp(v0, 2.0, 33, 0.5, u);
    assert_float_equal(u[0], 1.0, 1e-12);
    assert_float_equal(u[1], 1.0, 1e-12);
    assert_float_equal(hypot(u[0] - v0[0], u[1] - v0[1]), 1.0, 1e-12);
    /* no time: the velocity it has */
    double z[3] = {3.0, -3.0, 9.0};
    grsim_ramp(v0, 2.3, 33, 0, z);
    assert_true(z[0] == v0[0] && z[1] == v0[1] && z[2] == v0[2]);
}

static void test_placement_encode(void **state)
{
    (void)state;
    grsim_placement pl;
    memset(&pl, 0, sizeof pl);
    pl.has_ball = 1;
    pl.ball[0] = 1.5;
    pl.n_robots = 1;
    pl.robots[0].heading = M_PI / 2;
    pl.robots[0].on = 1;
    uint8_t buf[512];
    size_t n = grsim_encode_placement(&pl, buf, sizeof buf);
    const uint8_t *p = buf;
    assert_int_equal(*p++, 0x12); /* field 2: replacement */
    assert_int_equal(varint(&p), n - 2);
    assert_int_equal(*p++, 0x0a); /* ball */
    size_t bl = varint(&p);
    assert_int_equal(bl, 4 * 9);
    double x;
    memcpy(&x, p + 1, 8);
    assert_true(x == 1.5);
    p += bl;
    assert_int_equal(*p++, 0x12); /* robots */
    size_t rl = varint(&p);
    double dir;
    memcpy(&dir, p + 2 * 9 + 1, 8);
    assert_true(fabs(dir - 90.0) < 1e-12); /* grSim takes degrees */
    assert_true(p + rl == buf + n);
    assert_int_equal(grsim_encode_placement(&pl, buf, 16), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_ssl_model_predicts_grsim),
        cmocka_unit_test(test_ssl_model_side_push),
        cmocka_unit_test(test_paper_model_does_not),
        cmocka_unit_test(test_trace_errors),
        cmocka_unit_test(test_kicked_ball_follows_grsim),
        cmocka_unit_test(test_kicks_cut_and_round_trip),
        cmocka_unit_test(test_kicks_errors),
        cmocka_unit_test(test_decisions_from_bridge),
        cmocka_unit_test(test_vision_decode),
        cmocka_unit_test(test_vision_damaged),
        cmocka_unit_test(test_command_encode),
        cmocka_unit_test(test_placement_encode),
        cmocka_unit_test(test_command_heading),
        cmocka_unit_test(test_ramp),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
