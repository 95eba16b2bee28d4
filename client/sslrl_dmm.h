/* client/sslrl_dmm.h - a DMM's side of the sslrl-server protocol, in C.
 *
 * A team's decision-making module (DMM) asks sslrl-server for a robot's
 * command with an sslrl_skill_request_t and reads the sslrl_skill_reply_t
 * that answers it (the .lcm files in lcm/; docs/SERVER.md has every field and status).
 * This file is the part every C DMM would otherwise write again: the state
 * into a request, the skill's clock (skill_time) and the robot's first
 * touch of the ball (touch_time) kept across decisions, and what a reply
 * means. It sends nothing: publish and subscribe with LCM as usual
 * (sslrl_skill_request_t_publish, sslrl_skill_reply_t_subscribe, or encode
 * and lcm_publish).
 *
 * Used by the simulated DMM (sslrl-dmm), the latency bench (sslrl-latency)
 * and the tests; links with the generated LCM types, not with libsslrl.
 */
#ifndef SSLRL_DMM_H
#define SSLRL_DMM_H

#include <stdint.h>

#include "sslrl/world.h"
#include "sslrl_skill_reply_t.h"
#include "sslrl_skill_request_t.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The defaults of both ends (docs/SERVER.md): requests and replies on
 * separate ports, ttl=0 so that nothing leaves the host. */
#define SSLRL_DMM_REQUEST_URL "udpm://239.255.76.67:7667?ttl=0"
#define SSLRL_DMM_REPLY_URL "udpm://239.255.76.67:7668?ttl=0"
#define SSLRL_DMM_REQUEST_CHANNEL "SSLRL_REQUEST"
#define SSLRL_DMM_REPLY_CHANNEL "SSLRL_REPLY"
#define SSLRL_DMM_STATS_CHANNEL "SSLRL_STATS"

/* Number of reply status codes (SSLRL_SKILL_REPLY_T_STATUS_*). */
#define SSLRL_DMM_N_STATUS 11

/* One robot playing one skill, as the DMM keeps it between decisions. */
typedef struct sslrl_dmm_robot {
    int32_t robot_id;
    int skill;          /* experiment 1..6 */
    int attack_sign;    /* +1: the DMM's frame attacks the goal at +x; -1: at -x */
    double skill_time;  /* seconds since the skill began */
    double touch_time;  /* skill_time of the robot's first touch of the ball, -1 before */
    int64_t seq;        /* of the last request filled; grows across skills */
} sslrl_dmm_robot;

/* Starts skill `skill` for robot `robot_id` in a frame that attacks the
 * goal at attack_sign * x: skill_time 0, no touch yet. The sequence number
 * goes on from where it was (zero-initialise the struct before the first
 * call). */
void sslrl_dmm_begin(sslrl_dmm_robot *r, int32_t robot_id, int skill, int attack_sign);

/* The skill's clock moves on by dt seconds; touched: the robot touched the
 * ball during them (the first touch is stamped at the end of dt). */
void sslrl_dmm_advance(sslrl_dmm_robot *r, double dt, int touched);

/* Takes skill_time and touch_time from a state whose time the DMM follows
 * itself (a simulation: s->time, s->touch_time). */
void sslrl_dmm_sync(sslrl_dmm_robot *r, const sslrl_state *s);

/* Fills *rq for state s as the DMM sees it, in its own frame (the one
 * attack_sign names; sslrl_state_mirror turns a library-frame state into
 * the frame of a DMM that attacks -x): ball, robot and, when
 * s->keeper_mode is not SSLRL_KEEPER_NONE, keeper and its home; skill_time
 * and touch_time from r (s->time and s->touch_time are not read); the next
 * sequence number, also kept in r->seq; timestamp_us as given. Returns the
 * sequence number. */
int64_t sslrl_dmm_fill_request(sslrl_dmm_robot *r, const sslrl_state *s, int64_t timestamp_us,
                               sslrl_skill_request_t *rq);

/* What a reply means to robot r. */
typedef enum {
    SSLRL_DMM_STRAY = 0,   /* not the answer to r's last request (another
                              robot's, an older one): ignore it */
    SSLRL_DMM_COMMAND = 1, /* OK or LATE: vx, vy, omega, kick, kick_speed and
                              action are the skill's command, in the robot's
                              frame */
    SSLRL_DMM_RETRY = 2,   /* SUPERSEDED or DEADLINE: no command; ask again
                              with a fresh state */
    SSLRL_DMM_REFUSED = 3  /* any other status: the state cannot be served
                              (off the field, terminal, bad numbers, unknown
                              skill ...); sslrl_dmm_status_name says which */
} sslrl_dmm_verdict;

/* Reads reply rp against r's last request (robot id and sequence number). */
sslrl_dmm_verdict sslrl_dmm_read_reply(const sslrl_dmm_robot *r, const sslrl_skill_reply_t *rp);

/* A short lower-case name of a reply status ("ok", "superseded", ...), or
 * "unknown". */
const char *sslrl_dmm_status_name(int status);

#ifdef __cplusplus
}
#endif
#endif
