/* server/request.h - a DMM's side of the mapping: an sslrl_state (the
 * library's frame, attacking +x) as the skill_request_t a DMM attacking the
 * goal at attack_sign * x would send. Header-only, for the latency harness
 * and the tests; the server's inverse is srv_state_from_request(). */
#ifndef SSLRL_SERVER_REQUEST_H
#define SSLRL_SERVER_REQUEST_H

#include <math.h>
#include <string.h>

#include "sslrl/world.h"
#include "sslrl_skill_request_t.h"

/* The defaults both ends use (docs/SERVER.md): requests and replies on
 * separate ports, ttl=0 so nothing leaves the host. */
#define SRV_DEFAULT_REQUEST_URL "udpm://239.255.76.67:7667?ttl=0"
#define SRV_DEFAULT_REPLY_URL "udpm://239.255.76.67:7668?ttl=0"
#define SRV_DEFAULT_REQUEST_CHANNEL "SSLRL_REQUEST"
#define SRV_DEFAULT_REPLY_CHANNEL "SSLRL_REPLY"
#define SRV_DEFAULT_STATS_CHANNEL "SSLRL_STATS"

/* Fills every field but seq and timestamp_us (zeroed). */
static inline void srv_request_from_state(const sslrl_state *s, int skill, int robot_id, int attack_sign,
                                          sslrl_skill_request_t *rq)
{
    const double g = attack_sign;
    memset(rq, 0, sizeof *rq);
    rq->robot_id = robot_id;
    rq->skill = (int8_t)skill;
    rq->attack_sign = (int8_t)attack_sign;
    rq->ball_x = g * s->ball[0];
    rq->ball_y = g * s->ball[1];
    rq->ball_vx = g * s->ball[2];
    rq->ball_vy = g * s->ball[3];
    rq->robot_x = g * s->robot[0];
    rq->robot_y = g * s->robot[1];
    rq->robot_heading = g > 0 ? s->robot[2] : sslrl_wrap_angle(s->robot[2] + M_PI);
    rq->robot_vx = g * s->robot_vel[0];
    rq->robot_vy = g * s->robot_vel[1];
    rq->robot_omega = s->robot_vel[2];
    rq->keeper_present = s->keeper_mode != SSLRL_KEEPER_NONE;
    rq->keeper_x = g * s->keeper[0];
    rq->keeper_y = g * s->keeper[1];
    rq->keeper_vx = g * s->keeper[2];
    rq->keeper_vy = g * s->keeper[3];
    rq->keeper_home_known = 1;
    rq->keeper_home_x = g * s->keeper_home[0];
    rq->keeper_home_y = g * s->keeper_home[1];
    rq->skill_time = s->time;
    rq->touch_time = s->touch_time;
}

#endif
