#!/usr/bin/env python3
"""A simulated MAVLink vehicle built on pymavlink: an implementation independent of our Rust
code, so that our encoding, CRCs and protocol timing are checked against code nobody here wrote.

Behaves like `mavfleet sim`: HEARTBEAT at 1 Hz, GLOBAL_POSITION_INT at 5 Hz (ArduPilot flavour:
only after MAV_CMD_SET_MESSAGE_INTERVAL, zero lat/lon until the GPS is ready), MISSION_CURRENT
at 1 Hz, a mission server for MISSION and FENCE (upload and download), COMMAND_LONG for arm,
takeoff, mission start, set-current, mode and message interval with COMMAND_ACK, and flight of
the mission at its speed with MISSION_ITEM_REACHED.

    python3 sitl/vehicle.py --system-id N --connect udpout:127.0.0.1:14550 [--home LAT,LON,ALT]
        [--speed M_S] [--speedup X] [--loss FRACTION] [--seed S] [--count K] [--ardupilot]

pymavlink's common dialect predates some MAVLink 2 extension fields our Rust dialect has
(MISSION_COUNT/ACK opaque_id, MISSION_CURRENT ids); receivers zero-fill missing extensions, so
both sides interoperate, and that difference is part of what the interop tests exercise.
"""
import argparse
import math
import os
import random
import select
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavutil.set_dialect("common")
m = mavutil.mavlink

MODE_AUTO, MODE_GUIDED, MODE_LOITER, MODE_RTL, MODE_LAND = 3, 4, 5, 6, 9
WGS84_A = 6378137.0
WGS84_E2 = (1 / 298.257223563) * (2 - 1 / 298.257223563)


def enu_offset(home, lat, lon):
    """East/north metres of (lat, lon) from home, on the ellipsoid's local radii (ample for a sim)."""
    lat0 = math.radians(home[0])
    rn = WGS84_A / math.sqrt(1 - WGS84_E2 * math.sin(lat0) ** 2)
    rm = rn * (1 - WGS84_E2) / (1 - WGS84_E2 * math.sin(lat0) ** 2)
    return (math.radians(lon - home[1]) * rn * math.cos(lat0), math.radians(lat - home[0]) * rm)


def enu_to_latlon(home, e, n):
    lat0 = math.radians(home[0])
    rn = WGS84_A / math.sqrt(1 - WGS84_E2 * math.sin(lat0) ** 2)
    rm = rn * (1 - WGS84_E2) / (1 - WGS84_E2 * math.sin(lat0) ** 2)
    return (home[0] + math.degrees(n / rm), home[1] + math.degrees(e / (rn * math.cos(lat0))))


class Vehicle:
    def __init__(self, sysid, connect, home, speed, speedup, loss, seed, ardupilot):
        self.sysid = sysid
        self.conn = mavutil.mavlink_connection(connect, source_system=sysid, source_component=1)
        self.home = home
        self.speed = speed
        self.speedup = speedup
        self.loss = loss
        self.rng = random.Random(seed * 1000 + sysid)
        self.ardupilot = ardupilot
        self.boot = time.monotonic()
        self.last = self.boot
        self.sim_t = 0.0
        self.pos = [0.0, 0.0, 0.0]
        self.armed = False
        self.mode = 0 if ardupilot else MODE_LOITER
        self.plans = {m.MAV_MISSION_TYPE_MISSION: [], m.MAV_MISSION_TYPE_FENCE: [], m.MAV_MISSION_TYPE_RALLY: []}
        self.rx = None  # upload in progress: dict(src, type, count, items, deadline, retries)
        self.current = 0
        self.activity = None  # ("mission", seq, hold_until) | ("climb", z) | ("rtl",) | ("land",)
        self.pos_period = None if ardupilot else 0.2
        self.next_hb = self.next_pos = self.next_cur = self.boot

    # --- sending with loss -------------------------------------------------------------
    def send(self, msg):
        if self.loss > 0 and self.rng.random() < self.loss:
            return
        self.conn.mav.send(msg)

    def gps_ready(self):
        return not self.ardupilot or self.sim_t >= 2.0

    # --- receiving ---------------------------------------------------------------------
    def handle(self, msg):
        if self.loss > 0 and self.rng.random() < self.loss:
            return
        t = msg.get_type()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        tgt = getattr(msg, "target_system", None)
        if tgt is not None and tgt not in (0, self.sysid):
            return
        tc = getattr(msg, "target_component", 0)
        if tc not in (0, 1):
            return
        if t == "MISSION_COUNT":
            self.on_count(src, msg)
        elif t == "MISSION_ITEM_INT":
            self.on_item(src, msg)
        elif t == "MISSION_REQUEST_LIST":
            items = self.plans.get(msg.mission_type, [])
            self.send(m.MAVLink_mission_count_message(src[0], src[1], len(items), msg.mission_type))
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self.serve(src, msg.mission_type, msg.seq)
        elif t == "MISSION_CLEAR_ALL":
            kinds = list(self.plans) if msg.mission_type == m.MAV_MISSION_TYPE_ALL else [msg.mission_type]
            for k in kinds:
                self.plans[k] = []
            self.send(m.MAVLink_mission_ack_message(src[0], src[1], m.MAV_MISSION_ACCEPTED, msg.mission_type))
        elif t == "COMMAND_LONG":
            self.on_command(src, msg)

    def on_count(self, src, msg):
        if self.rx and self.rx["src"] != src:
            self.send(m.MAVLink_mission_ack_message(src[0], src[1], m.MAV_MISSION_DENIED, msg.mission_type))
            return
        if self.ardupilot and self.sim_t < 1.0:
            self.send(m.MAVLink_mission_ack_message(src[0], src[1], m.MAV_MISSION_NO_SPACE, msg.mission_type))
            return
        if msg.count == 0:
            self.plans[msg.mission_type] = []
            self.rx = None
            self.send(m.MAVLink_mission_ack_message(src[0], src[1], m.MAV_MISSION_ACCEPTED, msg.mission_type))
            return
        self.rx = dict(src=src, type=msg.mission_type, count=msg.count, items=[], deadline=time.monotonic() + 1.5, retries=0)
        self.request(src, msg.mission_type, 0)
        self.last_done = None

    def request(self, src, mtype, seq):
        if self.ardupilot:
            self.send(m.MAVLink_mission_request_message(src[0], src[1], seq, mtype))
        else:
            self.send(m.MAVLink_mission_request_int_message(src[0], src[1], seq, mtype))

    def on_item(self, src, msg):
        rx = self.rx
        if not rx or rx["src"] != src or rx["type"] != msg.mission_type:
            done = getattr(self, "last_done", None)
            if done and done == (src, msg.mission_type, msg.seq + 1):
                self.send(m.MAVLink_mission_ack_message(src[0], src[1], m.MAV_MISSION_ACCEPTED, msg.mission_type))
            return
        expected = len(rx["items"])
        if msg.seq != expected:
            self.request(src, rx["type"], expected)
            return
        rx["items"].append(msg)
        rx["retries"] = 0
        rx["deadline"] = time.monotonic() + 1.5
        if len(rx["items"]) == rx["count"]:
            self.plans[rx["type"]] = rx["items"]
            self.last_done = (src, rx["type"], rx["count"])
            self.rx = None
            self.send(m.MAVLink_mission_ack_message(src[0], src[1], m.MAV_MISSION_ACCEPTED, msg.mission_type))
        else:
            self.request(src, rx["type"], expected + 1)

    def serve(self, src, mtype, seq):
        items = self.plans.get(mtype, [])
        if seq >= len(items):
            self.send(m.MAVLink_mission_ack_message(src[0], src[1], m.MAV_MISSION_INVALID_SEQUENCE, mtype))
            return
        it = items[seq]
        x, y, z = it.x, it.y, it.z
        if self.ardupilot and mtype == m.MAV_MISSION_TYPE_MISSION and seq == 0:
            x, y = (int(round(self.home[0] * 1e7)), int(round(self.home[1] * 1e7))) if self.gps_ready() else (0, 0)
            z = self.home[2]
        self.send(m.MAVLink_mission_item_int_message(
            src[0], src[1], seq, it.frame, it.command, it.current, it.autocontinue,
            it.param1, it.param2, it.param3, it.param4, x, y, z, mtype))

    def on_command(self, src, c):
        cmd = c.command
        res = m.MAV_RESULT_UNSUPPORTED
        if cmd == m.MAV_CMD_COMPONENT_ARM_DISARM:
            if c.param1 < 0.5:
                self.armed, res = False, m.MAV_RESULT_ACCEPTED
            elif self.ardupilot and self.sim_t < 3.0:
                res = m.MAV_RESULT_TEMPORARILY_REJECTED
                self.send(m.MAVLink_statustext_message(m.MAV_SEVERITY_WARNING, b"PreArm: Need Position Estimate", 0, 0))
            elif self.ardupilot and self.mode == MODE_AUTO:
                res = m.MAV_RESULT_DENIED
            else:
                self.armed, res = True, m.MAV_RESULT_ACCEPTED
        elif cmd == m.MAV_CMD_DO_SET_MODE:
            res = self.set_mode(int(c.param2))
        elif cmd == m.MAV_CMD_NAV_TAKEOFF:
            if self.armed and self.mode == MODE_GUIDED:
                self.activity, res = ("climb", max(1.0, c.param7)), m.MAV_RESULT_ACCEPTED
            else:
                res = m.MAV_RESULT_DENIED
        elif cmd == m.MAV_CMD_MISSION_START:
            res = self.start(int(c.param1))
        elif cmd == m.MAV_CMD_DO_SET_MISSION_CURRENT:
            self.set_current(int(c.param1))
            res = m.MAV_RESULT_ACCEPTED
        elif cmd == m.MAV_CMD_SET_MESSAGE_INTERVAL:
            if int(c.param1) == 33:
                self.pos_period = c.param2 / 1e6 if c.param2 > 0 else None
                res = m.MAV_RESULT_ACCEPTED
        self.send(m.MAVLink_command_ack_message(cmd, res, 0, 0, src[0], src[1]))

    def set_mode(self, mode):
        if mode == MODE_AUTO:
            return self.start(0)
        if mode in (MODE_GUIDED, MODE_LOITER):
            self.mode = mode
            if self.activity and self.activity[0] in ("mission", "rtl"):
                self.activity = None
            return m.MAV_RESULT_ACCEPTED
        if mode == MODE_RTL:
            self.mode, self.activity = mode, ("rtl",)
            return m.MAV_RESULT_ACCEPTED
        if mode == MODE_LAND:
            self.mode, self.activity = mode, ("land",)
            return m.MAV_RESULT_ACCEPTED
        return m.MAV_RESULT_UNSUPPORTED

    def start(self, seq):
        items = self.plans[m.MAV_MISSION_TYPE_MISSION]
        first = seq if seq else (1 if self.ardupilot else 0)
        if first >= len(items):
            return m.MAV_RESULT_DENIED
        if self.ardupilot:
            if not self.armed:
                return m.MAV_RESULT_DENIED
            if self.pos[2] < 0.5 and items[first].command != m.MAV_CMD_NAV_TAKEOFF:
                return m.MAV_RESULT_DENIED
        self.mode = MODE_AUTO
        self.set_current(first)
        return m.MAV_RESULT_ACCEPTED

    def set_current(self, seq):
        self.current = seq
        if self.mode == MODE_AUTO and seq < len(self.plans[m.MAV_MISSION_TYPE_MISSION]):
            self.activity = ("mission", seq, None)
        self.send_current()

    # --- flight ------------------------------------------------------------------------
    def fly(self, target, dt):
        d = [target[i] - self.pos[i] for i in range(3)]
        dist = math.sqrt(sum(v * v for v in d))
        step = self.speed * dt
        if dist <= step:
            self.pos = list(target)
        else:
            self.pos = [self.pos[i] + d[i] * step / dist for i in range(3)]
        return math.dist(self.pos, target) <= 1.0

    def item_target(self, it):
        if it.x == 0 and it.y == 0:
            return (self.pos[0], self.pos[1], it.z)
        e, n = enu_offset(self.home, it.x / 1e7, it.y / 1e7)
        return (e, n, it.z)

    def step(self, dt):
        a = self.activity
        if a is None:
            return
        if a[0] == "climb":
            if self.fly((self.pos[0], self.pos[1], a[1]), dt):
                self.activity = None
        elif a[0] == "rtl":
            if self.fly((0.0, 0.0, self.pos[2]), dt):
                self.activity = ("land",)
        elif a[0] == "land":
            if self.fly((self.pos[0], self.pos[1], 0.0), dt):
                self.activity, self.armed = None, False
        elif a[0] == "mission":
            self.step_mission(a[1], a[2], dt)

    def step_mission(self, seq, hold, dt):
        items = self.plans[m.MAV_MISSION_TYPE_MISSION]
        if not self.armed or seq >= len(items):
            self.activity = None
            return
        it = items[seq]
        c = it.command
        if c == m.MAV_CMD_NAV_TAKEOFF:
            done = self.fly((self.pos[0], self.pos[1], it.z), dt)
        elif c == m.MAV_CMD_NAV_WAYPOINT:
            done = self.fly(self.item_target(it), dt)
        elif c in (m.MAV_CMD_NAV_LOITER_TIME, m.MAV_CMD_NAV_DELAY):
            arrived = c == m.MAV_CMD_NAV_DELAY or self.fly(self.item_target(it), dt)
            if not arrived:
                done = False
            elif hold is None:
                self.activity = ("mission", seq, self.sim_t + max(0.0, it.param1))
                done = False
            else:
                done = self.sim_t >= hold
        elif c == m.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.reached(seq)
            self.mode, self.activity = MODE_RTL, ("rtl",)
            return
        elif c == m.MAV_CMD_NAV_LAND:
            self.reached(seq)
            self.mode, self.activity = MODE_LAND, ("land",)
            return
        elif c == m.MAV_CMD_NAV_LOITER_UNLIM:
            if self.fly(self.item_target(it), dt):
                self.reached(seq)
                self.mode, self.activity = MODE_LOITER, None
            return
        else:
            done = True
        if done:
            self.reached(seq)
            self.current = seq + 1
            self.send_current()
            self.activity = ("mission", seq + 1, None) if seq + 1 < len(items) else None

    def reached(self, seq):
        self.send(m.MAVLink_mission_item_reached_message(seq))

    # --- periodic ----------------------------------------------------------------------
    def send_current(self):
        items = self.plans[m.MAV_MISSION_TYPE_MISSION]
        if not items:
            state = m.MISSION_STATE_NO_MISSION
        elif self.activity and self.activity[0] == "mission":
            state = m.MISSION_STATE_ACTIVE
        elif self.current >= len(items):
            state = m.MISSION_STATE_COMPLETE
        else:
            state = m.MISSION_STATE_NOT_STARTED
        self.send(m.MAVLink_mission_current_message(self.current, len(items), state, int(self.mode == MODE_AUTO)))

    def tick(self, now):
        dt_real = now - self.last
        self.last = now
        remaining = dt_real * self.speedup
        while remaining > 0:
            dt = min(remaining, 0.05)
            remaining -= dt
            self.sim_t += dt
            self.step(dt)
        if self.rx and now >= self.rx["deadline"]:
            if self.rx["retries"] >= 5:
                rx, self.rx = self.rx, None
                self.send(m.MAVLink_mission_ack_message(rx["src"][0], rx["src"][1], m.MAV_MISSION_OPERATION_CANCELLED, rx["type"]))
            else:
                self.rx["retries"] += 1
                self.rx["deadline"] = now + 1.5
                self.request(self.rx["src"], self.rx["type"], len(self.rx["items"]))
        if now >= self.next_hb:
            self.next_hb = now + 1.0
            base = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (m.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
            autopilot = m.MAV_AUTOPILOT_ARDUPILOTMEGA if self.ardupilot else m.MAV_AUTOPILOT_GENERIC
            self.send(m.MAVLink_heartbeat_message(m.MAV_TYPE_QUADROTOR, autopilot, base, self.mode,
                                                   m.MAV_STATE_ACTIVE if self.armed else m.MAV_STATE_STANDBY, 3))
        if self.pos_period and now >= self.next_pos:
            self.next_pos = now + self.pos_period
            lat, lon = enu_to_latlon(self.home, self.pos[0], self.pos[1]) if self.gps_ready() else (0.0, 0.0)
            self.send(m.MAVLink_global_position_int_message(
                int(self.sim_t * 1000) & 0xFFFFFFFF, int(round(lat * 1e7)), int(round(lon * 1e7)),
                int((self.home[2] + self.pos[2]) * 1000), int(self.pos[2] * 1000), 0, 0, 0, 65535))
        if now >= self.next_cur:
            self.next_cur = now + 1.0
            self.send_current()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--system-id", type=int, action="append", required=True)
    ap.add_argument("--count", type=int, default=1, help="vehicles from the first --system-id on")
    ap.add_argument("--connect", required=True, help="udpout:HOST:PORT")
    ap.add_argument("--home", default="-35.3632,149.1652,584.0")
    ap.add_argument("--speed", type=float, default=10.0)
    ap.add_argument("--speedup", type=float, default=1.0)
    ap.add_argument("--loss", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ardupilot", action="store_true")
    a = ap.parse_args()
    if not a.connect.startswith("udpout:"):
        ap.error("--connect must be udpout:HOST:PORT")
    try:
        home = tuple(float(v) for v in a.home.split(","))
        assert len(home) == 3
    except (ValueError, AssertionError):
        ap.error("--home must be LAT,LON,ALT")
    if not 0.0 <= a.loss < 1.0:
        ap.error("--loss must be in [0, 1)")
    ids = a.system_id if len(a.system_id) > 1 else list(range(a.system_id[0], a.system_id[0] + a.count))
    if any(not 1 <= i <= 254 for i in ids):
        ap.error("system ids must be 1..254")
    vehicles = [Vehicle(i, a.connect, home, a.speed, a.speedup, a.loss, a.seed, a.ardupilot) for i in ids]
    socks = {v.conn.port.fileno(): v for v in vehicles}
    print("vehicles %s sending to %s" % (ids, a.connect), flush=True)
    while True:
        now = time.monotonic()
        for v in vehicles:
            v.tick(now)
        ready, _, _ = select.select(list(socks), [], [], 0.02)
        for fd in ready:
            v = socks[fd]
            while True:
                msg = v.conn.recv_msg()
                if msg is None:
                    break
                if msg.get_type() != "BAD_DATA":
                    v.handle(msg)


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        sys.exit(0)
