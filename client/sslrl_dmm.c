/* The DMM's side of the protocol: requests from states, replies read. */
#include "sslrl_dmm.h"

#include <string.h>

void sslrl_dmm_begin(sslrl_dmm_robot *r, int32_t robot_id, int skill, int attack_sign)
{
    r->robot_id = robot_id;
    r->skill = skill;
    r->attack_sign = attack_sign < 0 ? -1 : 1;
    r->skill_time = 0;
    r->touch_time = -1;
}

void sslrl_dmm_advance(sslrl_dmm_robot *r, double dt, int touched)
{
    r->skill_time += dt;
    if (touched && r->touch_time < 0)
        r->touch_time = r->skill_time;
}

void sslrl_dmm_sync(sslrl_dmm_robot *r, const sslrl_state *s)
{
    r->skill_time = s->time;
    r->touch_time = s->touch_time >= 0 ? s->touch_time : -1;
}

int64_t sslrl_dmm_fill_request(sslrl_dmm_robot *r, const sslrl_state *s, int64_t timestamp_us,
                               sslrl_skill_request_t *rq)
{
    memset(rq, 0, sizeof *rq);
    rq->seq = ++r->seq;
    rq->timestamp_us = timestamp_us;
    rq->robot_id = r->robot_id;
    rq->skill = (int8_t)r->skill;
    rq->attack_sign = (int8_t)r->attack_sign;
    rq->ball_x = s->ball[0];
    rq->ball_y = s->ball[1];
    rq->ball_vx = s->ball[2];
    rq->ball_vy = s->ball[3];
    rq->robot_x = s->robot[0];
    rq->robot_y = s->robot[1];
    rq->robot_heading = s->robot[2];
    rq->robot_vx = s->robot_vel[0];
    rq->robot_vy = s->robot_vel[1];
    rq->robot_omega = s->robot_vel[2];
    if (s->keeper_mode != SSLRL_KEEPER_NONE) {
        rq->keeper_present = 1;
        rq->keeper_x = s->keeper[0];
        rq->keeper_y = s->keeper[1];
        rq->keeper_vx = s->keeper[2];
        rq->keeper_vy = s->keeper[3];
        rq->keeper_home_known = 1;
        rq->keeper_home_x = s->keeper_home[0];
        rq->keeper_home_y = s->keeper_home[1];
    }
    rq->skill_time = r->skill_time;
    rq->touch_time = r->touch_time;
    return rq->seq;
}

sslrl_dmm_verdict sslrl_dmm_read_reply(const sslrl_dmm_robot *r, const sslrl_skill_reply_t *rp)
{
    if (rp->robot_id != r->robot_id || rp->seq != r->seq)
        return SSLRL_DMM_STRAY;
    switch (rp->status) {
    case SSLRL_SKILL_REPLY_T_STATUS_OK:
    case SSLRL_SKILL_REPLY_T_STATUS_LATE: return SSLRL_DMM_COMMAND;
    case SSLRL_SKILL_REPLY_T_STATUS_SUPERSEDED:
    case SSLRL_SKILL_REPLY_T_STATUS_DEADLINE: return SSLRL_DMM_RETRY;
    default: return SSLRL_DMM_REFUSED;
    }
}

const char *sslrl_dmm_status_name(int status)
{
    static const char *names[SSLRL_DMM_N_STATUS] = {
        "ok",      "superseded",    "deadline",      "late",     "bad_number", "off_field",
        "unknown_robot", "unknown_skill", "terminal", "bad_request", "internal"};
    return status >= 0 && status < SSLRL_DMM_N_STATUS ? names[status] : "unknown";
}
