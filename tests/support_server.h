/* tests/support_server.h - the fixture the sslrl-server tests share
 * (test_server.c over LCM, test_service.c in process): a temporary
 * directory with weights files, the real sslrl-server binary as a
 * subprocess on its own pair of udpm:// ports, and a client of it that
 * builds its requests with the DMM client API (client/sslrl_dmm.h).
 * Linked into every test binary (tests/support_*.c).
 */
#ifndef SSLRL_TESTS_SUPPORT_SERVER_H
#define SSLRL_TESTS_SUPPORT_SERVER_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

#include <cmocka.h>
#include <lcm/lcm.h>

#include "sslrl/experiment.h"
#include "sslrl/skill.h"
#include "sslrl/world.h"
#include "sslrl_server_stats_t.h"
#include "sslrl_skill_reply_t.h"
#include "sslrl_skill_request_t.h"

#define ST_OK SSLRL_SKILL_REPLY_T_STATUS_OK
#define ST_SUPERSEDED SSLRL_SKILL_REPLY_T_STATUS_SUPERSEDED
#define ST_DEADLINE SSLRL_SKILL_REPLY_T_STATUS_DEADLINE
#define ST_LATE SSLRL_SKILL_REPLY_T_STATUS_LATE
#define ST_BAD_NUMBER SSLRL_SKILL_REPLY_T_STATUS_BAD_NUMBER
#define ST_OFF_FIELD SSLRL_SKILL_REPLY_T_STATUS_OFF_FIELD
#define ST_UNKNOWN_ROBOT SSLRL_SKILL_REPLY_T_STATUS_UNKNOWN_ROBOT
#define ST_UNKNOWN_SKILL SSLRL_SKILL_REPLY_T_STATUS_UNKNOWN_SKILL
#define ST_TERMINAL SSLRL_SKILL_REPLY_T_STATUS_TERMINAL
#define ST_BAD_REQUEST SSLRL_SKILL_REPLY_T_STATUS_BAD_REQUEST

#define MAX_REPLIES 8192

typedef struct fixture {
    char dir[128];
    char weights[160];  /* dir/weights */
    char log[160];      /* the server's stderr */
    char rq_url[96], rp_url[96];
    pid_t pid;
    lcm_t *rx, *tx;
    lcm_subscription_t *sub_reply, *sub_stats;
    sslrl_skill_reply_t replies[MAX_REPLIES];
    int n_replies;
    int64_t replies_seen;
    sslrl_server_stats_t stats; /* the latest, with by_status copied */
    int64_t stats_by_status[16];
    int n_stats;
    int64_t next_seq;
    sslrl_skill *local[SSLRL_EXPERIMENT_MAX + 1];
    sslrl_world_params params;
} fixture;

double fx_now_s(void);

void fx_sleep_ms(double ms);

int fx_sanitized(void);

/* Writes an untrained net for experiment e to path. */
void fx_make_weights(const char *path, int e, uint64_t seed, sslrl_field_preset preset);

void fx_weights_path(const fixture *f, int e, char *out, size_t n);

/* (Re)builds the local reference skill of experiment e from its file. */
void fx_load_local(fixture *f, int e);

int fx_setup(void **state);

void fx_stop_server(fixture *f, int sig);

int fx_teardown(void **state);

/* Starts the server with the fixture's URLs, the options `opts` and the
 * weights paths `paths` (both NULL-terminated; paths NULL: the fixture's
 * weights directory); stderr and stdout go to f->log. */
pid_t fx_spawn_server_args(fixture *f, const char *const *opts, const char *const *paths);
/* The same for another program of build/bin (sslrl-echo ...): its options
 * `opts`, then `args`, either NULL. */
pid_t fx_spawn(fixture *f, const char *program, const char *const *opts, const char *const *args);

/* The server's log so far (static buffer). */
const char *fx_server_log(const fixture *f);

void fx_request_from_state(const sslrl_state *s, int e, int robot, int sign,
                               sslrl_skill_request_t *rq);

void fx_start_state(const fixture *f, int e, uint64_t i, sslrl_state *s);

int64_t fx_send_request(fixture *f, sslrl_skill_request_t *rq);

/* Pumps LCM for up to ms milliseconds (or until `until` returns 1). */
void fx_pump(fixture *f, double ms);

/* Takes the reply to seq out of the buffer, waiting up to timeout_ms. */
int fx_wait_reply(fixture *f, int64_t seq, double timeout_ms, sslrl_skill_reply_t *out);

sslrl_skill_reply_t fx_rpc(fixture *f, sslrl_skill_request_t *rq);
/* Sends rq (numbered anew each time) every every_ms until a reply to it
 * comes, for up to give_up_s seconds: 1 and the reply, or 0. For a
 * receiver that may drop a message or is still starting. */
int fx_ask_until(fixture *f, sslrl_skill_request_t *rq, double every_ms, double give_up_s,
                 sslrl_skill_reply_t *out);

/* Starts the server and waits until it answers (a probe for robot -1).
 * Unless a test sets its own, the server gets a generous deadline (1 s):
 * the tests check decisions, not timing, and must pass on a loaded machine
 * and under the sanitizers. */
void fx_start_server(fixture *f, const char *const *extra);

void fx_write_all_weights(fixture *f, uint64_t seed);

/* The reply must carry exactly the local lookahead's decision on s (OK,
 * or LATE on a machine too loaded to decide within the deadline: both
 * carry the command). */
void fx_expect_same_decision(fixture *f, int e, const sslrl_state *s,
                                 const sslrl_skill_reply_t *rp);

#endif
