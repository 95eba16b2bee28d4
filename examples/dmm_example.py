#!/usr/bin/env python3
"""The smallest DMM: ask sslrl-server once what one robot should do.

A team's decision-making module (its "AI process") sends the world state to
sslrl-server and gets back the robot command of the learned shooting skill.
This example sends one made-up state and prints the command.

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


def make_request(args, seq):
    """A robot behind the ball, facing roughly at the +x goal."""
    rq = skill_request_t()
    rq.seq = seq
    rq.timestamp_us = int(time.time() * 1e6)
    rq.robot_id = args.robot
    rq.skill = args.skill
    rq.attack_sign = args.attack_sign
    s = args.attack_sign                 # our numbers below attack +x
    rq.ball_x, rq.ball_y = s * 1.2, s * 0.3
    rq.ball_vx = rq.ball_vy = 0.0
    if args.skill in (2, 5, 6):          # moving-ball skills
        rq.ball_vx, rq.ball_vy = s * 0.2, s * -0.6
    rq.robot_x, rq.robot_y = s * 0.7, s * 0.1
    heading = math.atan2(0.3 - 0.1, 1.2 - 0.7)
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
    args = ap.parse_args()

    tx = lcm.LCM(args.request_url)
    rx = tx if args.reply_url == args.request_url else lcm.LCM(args.reply_url)
    got = []

    def on_reply(channel, data):
        got.append(skill_reply_t.decode(data))

    rx.subscribe(args.reply_channel, on_reply)

    seq = int(time.time() * 1000) & 0x7FFFFFFF
    end = time.monotonic() + args.timeout
    reply = None
    while reply is None and time.monotonic() < end:
        seq += 1
        rq = make_request(args, seq)
        sent = time.monotonic()
        tx.publish(args.request_channel, rq.encode())
        # Wait up to 0.25 s for the answer to this request, then ask again.
        while reply is None and time.monotonic() - sent < 0.25:
            ready, _, _ = select.select([rx.fileno()], [], [], 0.05)
            if ready:
                rx.handle()
            for r in got:
                if r.seq == seq and r.robot_id == args.robot:
                    reply = r
            got.clear()
    if reply is None:
        print("no reply from sslrl-server within %.1f s" % args.timeout, file=sys.stderr)
        return 1

    rtt_ms = (time.monotonic() - sent) * 1e3
    name = STATUS[reply.status] if 0 <= reply.status < len(STATUS) else "?"
    print("robot %d skill %d: status %d (%s), round trip %.2f ms"
          % (reply.robot_id, reply.skill, reply.status, name, rtt_ms))
    if name in ("ok", "late"):
        print("  command (robot frame): vx %.3f m/s  vy %.3f m/s  omega %.3f rad/s"
              % (reply.vx, reply.vy, reply.omega))
        print("  kick %s (%.2f m/s)  action %d  predicted cost-to-go %.4f"
              % ("yes" if reply.kick else "no", reply.kick_speed, reply.action, reply.value))
        print("  server: %d us queued, %d us deciding" % (reply.queue_us, reply.compute_us))
    return 0 if name == "ok" else 2


if __name__ == "__main__":
    sys.exit(main())
