#!/usr/bin/env python3
"""The smallest DMM: ask sslrl-server once what one robot should do.

A team's decision-making module (its "AI process") sends the world state to
sslrl-server and gets back the robot command of the learned shooting skill.
This example sends one made-up state and prints the command, and what the
reply says the skill can expect from here: the chance of a goal and the
time to the skill's end, which the weights file's value calibration gives
(docs/SERVER.md). With --choose-shooter it asks the skill for two robots
of the same team (robot 0 half a metre behind the ball, robot 1 at the
ball facing the goal) and picks as the shooter the one with the higher
chance of a goal, or, if the weights carry no calibration, the lower
`value` (a ranking of positions within one skill).

Needs the `lcm` package from PyPI and the Python bindings of the
repository's message types. `make venv` puts the package into a virtual
environment, build/venv (a Debian system refuses a plain `pip install`):

    make venv
    lcm-gen -p --ppath build/python lcm/*.lcm
    PYTHONPATH=build/python build/venv/bin/python examples/dmm_example.py

with sslrl-server running (docs/SERVER.md).
"""
import argparse
import math
import select
import sys
import time

import lcm
from sslrl import skill_reply_t, skill_request_t

STATUS = ["ok", "superseded", "deadline", "late", "bad_number", "off_field",
          "unknown_robot", "unknown_skill", "terminal", "bad_request", "internal"]


BALL = (1.2, 0.3)   # our numbers attack +x (attack_sign flips them)
GOAL_X = 3.025      # the goal line of the paper's field


def make_request(args, seq, robot_id, at_ball=False):
    """A robot half a metre behind the ball, facing it; at_ball: right
    behind the ball, facing the goal's centre, the ball at its front."""
    rq = skill_request_t()
    rq.seq = seq
    rq.timestamp_us = int(time.time() * 1e6)
    rq.robot_id = robot_id
    rq.skill = args.skill
    rq.attack_sign = args.attack_sign
    s = args.attack_sign
    rq.ball_x, rq.ball_y = s * BALL[0], s * BALL[1]
    rq.ball_vx = rq.ball_vy = 0.0
    if args.skill in (2, 5, 6):          # moving-ball skills
        rq.ball_vx, rq.ball_vy = s * 0.2, s * -0.6
    if at_ball:
        aim = math.atan2(0.0 - BALL[1], GOAL_X - BALL[0])
        d = 0.115                        # robot radius 0.09 + ball radius 0.0215, and a little
        x, y = BALL[0] - d * math.cos(aim), BALL[1] - d * math.sin(aim)
        heading = aim
    else:
        x, y = 0.7, 0.1
        heading = math.atan2(BALL[1] - y, BALL[0] - x)
    rq.robot_x, rq.robot_y = s * x, s * y
    rq.robot_heading = heading if s > 0 else heading + math.pi
    rq.robot_vx = rq.robot_vy = rq.robot_omega = 0.0
    rq.keeper_present = args.skill >= 3  # skills 3-6 play against a keeper
    rq.keeper_x, rq.keeper_y = s * 3.025, s * 0.05
    rq.keeper_vx = rq.keeper_vy = 0.0
    rq.keeper_home_known = False         # the server takes the keeper position
    rq.keeper_home_x = rq.keeper_home_y = 0.0
    rq.skill_time = 0.0                  # the skill starts now
    rq.touch_time = -1.0                 # the robot has not touched the ball yet
    return rq


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--request-url", default="udpm://239.255.76.67:7667?ttl=0")
    ap.add_argument("--reply-url", default="udpm://239.255.76.67:7668?ttl=0")
    ap.add_argument("--request-channel", default="SSLRL_REQUEST")
    ap.add_argument("--reply-channel", default="SSLRL_REPLY")
    ap.add_argument("--skill", type=int, default=1, help="experiment 1..6")
    ap.add_argument("--robot", type=int, default=0)
    ap.add_argument("--attack-sign", type=int, default=1, choices=(1, -1))
    ap.add_argument("--timeout", type=float, default=5.0, help="seconds")
    ap.add_argument("--choose-shooter", action="store_true",
                    help="ask for robots 0 and 1 and pick the one more likely to score")
    args = ap.parse_args()

    tx = lcm.LCM(args.request_url)
    rx = tx if args.reply_url == args.request_url else lcm.LCM(args.reply_url)
    got = []

    def on_reply(channel, data):
        got.append(skill_reply_t.decode(data))

    rx.subscribe(args.reply_channel, on_reply)
    seq = [int(time.time() * 1000) & 0x7FFFFFFF]

    def ask(robot_id, at_ball=False):
        """Sends the robot's state until its reply comes (or the timeout)."""
        end = time.monotonic() + args.timeout
        while time.monotonic() < end:
            seq[0] += 1
            rq = make_request(args, seq[0], robot_id, at_ball)
            sent = time.monotonic()
            tx.publish(args.request_channel, rq.encode())
            # Wait up to 0.25 s for the answer to this request, then ask again.
            while time.monotonic() - sent < 0.25:
                ready, _, _ = select.select([rx.fileno()], [], [], 0.05)
                if ready:
                    rx.handle()
                for r in got:
                    if r.seq == seq[0] and r.robot_id == robot_id:
                        got.clear()
                        return r, (time.monotonic() - sent) * 1e3
                got.clear()
        print("no reply from sslrl-server within %.1f s" % args.timeout, file=sys.stderr)
        return None, 0.0

    if args.choose_shooter:
        return choose_shooter(ask)
    reply, rtt_ms = ask(args.robot)
    if reply is None:
        return 1
    name = STATUS[reply.status] if 0 <= reply.status < len(STATUS) else "?"
    print("robot %d skill %d: status %d (%s), round trip %.2f ms"
          % (reply.robot_id, reply.skill, reply.status, name, rtt_ms))
    if name in ("ok", "late"):
        print("  command (robot frame): vx %.3f m/s  vy %.3f m/s  omega %.3f rad/s"
              % (reply.vx, reply.vy, reply.omega))
        print("  kick %s (%.2f m/s)  action %d  value %.4f"
              % ("yes" if reply.kick else "no", reply.kick_speed, reply.action, reply.value))
        if reply.goal_chance >= 0:
            print("  chance of a goal %.2f, about %.1f s to the skill's end, expected cost-to-go %.3f"
                  % (reply.goal_chance, reply.time_to_end, reply.expected_cost))
        else:
            print("  the weights carry no value calibration: value only ranks positions")
        print("  server: %d us queued, %d us deciding" % (reply.queue_us, reply.compute_us))
    return 0 if name == "ok" else 2


def choose_shooter(ask):
    """Robot 0 behind the ball, robot 1 at it: the one more likely to score
    shoots. Without a calibration in the weights (goal_chance -1) the lower
    value shoots: it ranks positions within one skill (0 a kick the
    lookahead followed into the goal, 1 a certain failure) but is no chance."""
    replies = {}
    for robot_id, at_ball in ((0, False), (1, True)):
        reply, _ = ask(robot_id, at_ball)
        if reply is None:
            return 1
        if STATUS[reply.status] not in ("ok", "late"):
            print("robot %d: status %d" % (robot_id, reply.status), file=sys.stderr)
            return 2
        replies[robot_id] = reply
        chance = (", chance of a goal %.2f" % reply.goal_chance) if reply.goal_chance >= 0 else ""
        print("robot %d: value %.4f%s, kick %s"
              % (robot_id, reply.value, chance, "yes" if reply.kick else "no"))
    if all(r.goal_chance >= 0 for r in replies.values()):
        shooter = max(replies, key=lambda i: (replies[i].goal_chance, -replies[i].value))
        print("robot %d shoots (the higher chance of a goal)" % shooter)
    else:
        shooter = min(replies, key=lambda i: replies[i].value)
        print("robot %d shoots (the lower value)" % shooter)
    return 0


if __name__ == "__main__":
    sys.exit(main())
