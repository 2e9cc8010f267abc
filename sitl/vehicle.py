#!/usr/bin/env python3
"""A simulated MAVLink vehicle built on pymavlink: an implementation independent of our Rust
code, so that our encoding, CRCs and protocol timing are checked against code nobody here wrote.

Behaves like `mavfleet sim`: HEARTBEAT at 1 Hz, GLOBAL_POSITION_INT at 5 Hz, MISSION_CURRENT
at 1 Hz, a mission server for MISSION and FENCE (upload and download), COMMAND_LONG for arm,
takeoff, mission start, set-current, mode, speed and message interval with COMMAND_ACK, and
flight of the mission at the cruise speed with MISSION_ITEM_REACHED. DO_CHANGE_SPEED (as a
mission item or a command) sets the cruise speed from its param2 (m/s, when > 0).

    python3 sitl/vehicle.py --system-id N --connect udpout:127.0.0.1:14550 [--home LAT,LON,ALT]
        [--speed M_S] [--speedup X] [--loss FRACTION] [--seed S] [--count K]
        [--ardupilot | --px4] [--arm-after S] [--position-after S]
        [--signing-key FILE] [--mavlink-channel N] [--local-port PORT]
        [--fs-gcs-timeout S [--fs-gcs-action rtl|land] [--sysid-mygcs N]]

Signing is ArduPilot's, on pymavlink's own implementation (sitl/signing.py): SETUP_SIGNING
turns it on (a zero key with timestamp 0 off; not on --px4); --signing-key FILE stores a key
before boot (the key file as the bridge reads it: 64 hex digits, base64 of 32 bytes, or a
passphrase hashed with SHA-256). While on, every frame is signed with --mavlink-channel N as link
id (default 0, SITL's serial0); channel 0 still takes unsigned frames, any other only validly
signed ones (and RADIO_STATUS).

Flavours (one spec shared with `mavfleet sim`; the rules live in sitl/flavours.py; delays are
simulated seconds since boot, message rates real time):
- generic (no flag): the vehicle as it always was; ArduCopter mode numbers, LOITER at boot.
- --ardupilot: ArduCopter as observed on a real SITL (research notes sections 9 and 9.1, and
  AP_Mission.cpp's storage rules): autopilot ARDUPILOTMEGA, STABILIZE at boot; no position
  until SET_MESSAGE_INTERVAL(33), zero lat/lon and uploads refused with NO_SPACE until the GPS
  is ready at 2 s; items requested with MISSION_REQUEST; seq 0 is home; missions stored (read
  back and flown) by AP_Mission's rules (frames 6/5/11 -> 3/0/10, non-positional items without
  a location, whole-second hold and loiter times, altitudes to the centimetre, current 0 and
  autocontinue 1); arming FAILED until --arm-after (default 4.8 s) with the boot-time
  STATUSTEXT reasons, and in AUTO; MISSION_START only with params 0, armed, from a resume index
  or seq 1, and from the ground only into a NAV_TAKEOFF; DO_SET_MISSION_CURRENT flies to seq
  in AUTO, else sets the resume index.
- --px4: PX4 v1.15 SIH as observed (section 9.2): each vehicle sends from 18570 + system id - 1
  (PX4 SITL's ground-station link of instance i, --local-port 0 for ephemeral ports); autopilot PX4, custom_mode main << 16 |
  sub << 24, AUTO/LOITER at boot; position at 5 Hz unasked but none before --position-after
  (default 30 s); arming TEMPORARILY_REJECTED until --arm-after (default position-after + 2)
  and an armed vehicle that never climbs disarms itself after 10 s; seq 0 requested with
  MISSION_REQUEST, later ones with MISSION_REQUEST_INT, seq 0 a real item; a mission whose first
  positional item is 900 m or more away (MIS_DIST_1WP) cannot be started; read-back as uploaded
  with `current` on the mission index, fences as GLOBAL_INT; MISSION_START(param1) starts at
  param1, also in flight; DO_SET_MISSION_CURRENT unsupported (MISSION_SET_CURRENT works); cruise
  5 m/s by default; the last MISSION_ITEM_REACHED repeated every second until a new mission.

--fs-gcs-timeout S enables ArduCopter's GCS failsafe (ArduCopter events.cpp, as `mavfleet sim`
does; off by default, FS_GCS_ENABLE = 0 as on ArduCopter since 4.0): only HEARTBEATs from system
--sysid-mygcs (SYSID_MYGCS, default 255) count; nothing happens before that system was heard once;
after S seconds (FS_GCS_TIMEOUT, 2 to 120; real time, like the message rates) without one it
triggers once: disarmed it only says "GCS Failsafe", armed on the ground it disarms ("GCS Failsafe
- Disarming"), flying it takes --fs-gcs-action (rtl, the default, or land) whatever it was doing;
heard again it says "GCS Failsafe Cleared" and stays in that mode.

A mission replaced while the vehicle flies it changes the items after the one being flown, not
that one (ArduPilot keeps its active command in memory, `AP_Mission::replace_cmd`; the generic
vehicle does the same); PX4 restarts at the new mission's first item.

Each flavour's mission-server rules (wrong, busy and oversized transfers, capacity, retry
timing, plan ids) are in sitl/mission_server.py, ArduCopter's geofence (DO_FENCE_ENABLE,
FENCE_STATUS, RTL on a breach) in sitl/fence.py.

pymavlink's common dialect predates some MAVLink 2 extension fields our Rust dialect has
(MISSION_COUNT/ACK opaque_id, MISSION_CURRENT ids): the vehicle packs them after the fields
pymavlink knows (mission_server.with_extension); receivers zero-fill missing extensions.
"""
import argparse
import base64
import binascii
import hashlib
import math
import os
import random
import select
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

sys.dont_write_bytecode = True  # no sitl/__pycache__ in the work tree from importing flavours
from fence import Fence  # noqa: E402
from flavours import AUTO, FLAVOURS, GUIDED, LAND, LOITER, RTL  # noqa: E402
from mission_server import MissionServer, with_extension  # noqa: E402
from signing import LinkSigning  # noqa: E402

mavutil.set_dialect("common")
m = mavutil.mavlink

WGS84_A = 6378137.0
WGS84_E2 = (1 / 298.257223563) * (2 - 1 / 298.257223563)
STATUSTEXT_LEN = 50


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
    def __init__(self, sysid, connect, home, speed, speedup, loss, seed, flavour, failsafe=None,
                 channel=0, signing_key=None, local_port=None):
        self.sysid = sysid
        self.conn = mavutil.mavlink_connection(connect, source_system=sysid, source_component=1)
        if local_port is not None:
            # PX4 SITL instance i sends from 18570 + i (research 7 and 9.2).
            self.conn.port.bind(("127.0.0.1", local_port))
        # Like ArduPilot SITL: replies are taken only from the address it sends to (research 9).
        self.conn.port.connect(self.conn.destination_addr)
        self.signing = LinkSigning(self.conn, channel, signing_key, flavour.takes_setup_signing)
        self.home = home
        self.flavour = flavour
        self.speed = flavour.default_speed if speed is None else speed
        self.speedup = speedup
        self.loss = loss
        self.rng = random.Random(seed * 1000 + sysid)
        self.boot = time.monotonic()
        self.last = self.boot
        self.sim_t = 0.0
        self.pos = [0.0, 0.0, 0.0]
        self.vel = [0.0, 0.0, 0.0]  # east, north, up m/s, in the last step
        self.armed = False
        self.mode = flavour.boot_mode
        self.plans = {m.MAV_MISSION_TYPE_MISSION: [], m.MAV_MISSION_TYPE_FENCE: [], m.MAV_MISSION_TYPE_RALLY: []}
        self.server = MissionServer(self)
        self.fence = Fence(self) if flavour.enforces_fence else None
        self.current = 0
        # ("mission", seq, hold_until, item) | ("climb", z) | ("rtl",) | ("land",); a mission
        # activity keeps the item as it was stored when begun.
        self.activity = None
        self.pos_period = 0.2 if flavour.streams_position else None
        self.next_hb = self.next_pos = self.next_cur = self.boot
        self.statustext_id = 0
        self.failsafe = failsafe  # None, or dict(timeout=S, action="rtl"|"land", gcs=SYSID_MYGCS)
        self.gcs_seen = None  # monotonic time of SYSID_MYGCS's last HEARTBEAT
        self.in_failsafe = False

    # --- sending with loss -------------------------------------------------------------
    def send(self, msg):
        if self.loss > 0 and self.rng.random() < self.loss:
            return
        self.conn.mav.send(msg)

    def status(self, severity, text):
        """STATUSTEXT; a text over 50 bytes goes in MAVLink 2 chunks (id != 0, chunk_seq 0, 1...)."""
        data = text.encode()
        if len(data) <= STATUSTEXT_LEN:
            self.send(m.MAVLink_statustext_message(severity, data, 0, 0))
            return
        self.statustext_id = self.statustext_id % 65535 + 1
        # The last chunk is the one shorter than 50 bytes (an empty one if the text fills them all).
        for i in range(len(data) // STATUSTEXT_LEN + 1):
            chunk = data[i * STATUSTEXT_LEN:(i + 1) * STATUSTEXT_LEN]
            self.send(m.MAVLink_statustext_message(severity, chunk, self.statustext_id, i))

    # --- what flavours see -------------------------------------------------------------
    def mission(self):
        return self.plans[m.MAV_MISSION_TYPE_MISSION]

    def latlon(self):
        return enu_to_latlon(self.home, self.pos[0], self.pos[1])

    def flying_mission(self):
        return bool(self.activity and self.activity[0] == "mission")

    # --- receiving ---------------------------------------------------------------------
    def handle(self, msg):
        if self.loss > 0 and self.rng.random() < self.loss:
            return
        t = msg.get_type()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if t == "HEARTBEAT" and self.failsafe and src[0] == self.failsafe["gcs"]:
            self.gcs_heard()
        tgt = getattr(msg, "target_system", None)
        if tgt is not None and tgt not in (0, self.sysid):
            return
        tc = getattr(msg, "target_component", 0)
        if tc not in (0, 1):
            return
        if self.server.handle(src, msg):
            return
        if t == "SETUP_SIGNING":
            self.signing.setup(msg)
        elif t == "MISSION_SET_CURRENT":
            self.flavour.mission_set_current_msg(self, msg.seq)
        elif t == "COMMAND_LONG":
            self.on_command(src, msg)

    def plan_changed(self, mtype):
        """A completed upload or a clear of a plan (called by the mission server)."""
        if mtype == m.MAV_MISSION_TYPE_FENCE and self.fence:
            self.fence.plan_changed(self.plans[mtype], lambda lat, lon: enu_offset(self.home, lat, lon))
        self.flavour.upload_complete(self, mtype)

    def on_command(self, src, c):
        cmd = c.command
        res = m.MAV_RESULT_UNSUPPORTED
        if cmd == m.MAV_CMD_COMPONENT_ARM_DISARM:
            res = self.disarm() if c.param1 < 0.5 else self.flavour.arm(self, force=c.param2 == 21196)
        elif cmd == m.MAV_CMD_DO_SET_MODE:
            res = self.flavour.set_mode(self, c.param1, c.param2, c.param3)
        elif cmd == m.MAV_CMD_NAV_TAKEOFF:
            if self.armed and self.mode == GUIDED:
                self.activity, res = ("climb", max(1.0, c.param7)), m.MAV_RESULT_ACCEPTED
            else:
                res = m.MAV_RESULT_DENIED
        elif cmd == m.MAV_CMD_MISSION_START:
            res = self.flavour.mission_start(self, c.param1, c.param2)
        elif cmd == m.MAV_CMD_DO_SET_MISSION_CURRENT:
            res = self.flavour.set_mission_current(self, int(c.param1) if math.isfinite(c.param1) else -1)
        elif cmd == m.MAV_CMD_DO_CHANGE_SPEED:
            self.change_speed(c.param2)
            res = m.MAV_RESULT_ACCEPTED
        elif cmd == m.MAV_CMD_SET_MESSAGE_INTERVAL:
            if int(c.param1) == 33:
                self.pos_period = c.param2 / 1e6 if c.param2 > 0 else None
                res = m.MAV_RESULT_ACCEPTED
            elif int(c.param1) == 162 and self.fence:
                res = self.fence.set_interval(c.param2, time.monotonic())
        elif cmd == m.MAV_CMD_DO_FENCE_ENABLE and self.fence:
            res = self.fence.enable(c.param1, c.param2)
        self.send(m.MAVLink_command_ack_message(cmd, res, 0, 0, src[0], src[1]))

    # --- modes and the mission index (used by the flavours) ----------------------------
    def disarm(self):
        return self.flavour.disarm(self)

    def change_speed(self, speed):
        """DO_CHANGE_SPEED param2: the new cruise speed in m/s; <= 0 (or -1) keeps it."""
        if math.isfinite(speed) and speed > 0:
            self.speed = speed

    def stop_flight(self):
        """Ends whatever the vehicle is doing; a mission flight is interrupted at its item."""
        a, self.activity = self.activity, None
        if a and a[0] == "mission":
            self.flavour.mission_stopped(self, a[1], completed=False)

    def hold(self, mode):
        """A holding mode (GUIDED, LOITER): stops flying the mission or returning."""
        self.mode = mode
        if self.activity and self.activity[0] in ("mission", "rtl"):
            self.stop_flight()

    def go(self, mode, activity):
        """A mode with its own activity (RTL, LAND; None = hover): whatever ran before ends."""
        self.stop_flight()
        self.mode, self.activity = mode, activity

    def set_index(self, seq):
        """Points the mission index at seq (without flying) and broadcasts MISSION_CURRENT."""
        self.current = seq
        self.send_current()

    def fly_item(self, seq):
        """Begins flying item seq of the stored mission, as it is stored now."""
        items = self.mission()
        self.activity = ("mission", seq, None, items[seq]) if seq < len(items) else None

    def fly_mission(self, seq):
        self.current = seq
        self.fly_item(seq)
        self.send_current()

    def set_current(self, seq):
        """The generic rule: the index moves to seq, and in AUTO the vehicle flies there."""
        self.current = seq
        if self.mode == AUTO and seq < len(self.mission()):
            self.fly_item(seq)
        self.send_current()

    # --- the GCS failsafe (ArduCopter events.cpp) ----------------------------------------
    def gcs_heard(self):
        self.gcs_seen = time.monotonic()
        if self.in_failsafe:
            self.in_failsafe = False
            self.status(m.MAV_SEVERITY_WARNING, "GCS Failsafe Cleared")

    def check_failsafe(self, now):
        fs = self.failsafe
        if not fs or self.gcs_seen is None or self.in_failsafe or now - self.gcs_seen <= fs["timeout"]:
            return
        self.in_failsafe = True
        if not self.armed:
            self.status(m.MAV_SEVERITY_WARNING, "GCS Failsafe")
        elif self.pos[2] < 0.5:
            self.status(m.MAV_SEVERITY_WARNING, "GCS Failsafe - Disarming")
            self.stop_flight()
            self.disarm()
        else:
            self.status(m.MAV_SEVERITY_WARNING, "GCS Failsafe")
            if fs["action"] == "land":
                self.go(LAND, ("land",))
            else:
                self.go(RTL, ("rtl",))

    # --- flight ------------------------------------------------------------------------
    def fly(self, target, dt):
        d = [target[i] - self.pos[i] for i in range(3)]
        dist = math.sqrt(sum(v * v for v in d))
        step = self.speed * dt
        if dist <= step:
            self.pos = list(target)
        else:
            self.pos = [self.pos[i] + d[i] * step / dist for i in range(3)]
            self.vel = [d[i] * self.speed / dist for i in range(3)]
        return math.dist(self.pos, target) <= 1.0

    def item_target(self, it):
        if it.x == 0 and it.y == 0:
            return (self.pos[0], self.pos[1], it.z)
        e, n = enu_offset(self.home, it.x / 1e7, it.y / 1e7)
        return (e, n, it.z)

    def step(self, dt):
        a = self.activity
        self.vel = [0.0, 0.0, 0.0]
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
                # Touchdown: on the ground (not hovering within the 1 m acceptance), disarmed.
                self.pos[2] = 0.0
                self.activity, self.armed = None, False
        elif a[0] == "mission":
            self.step_mission(a[1], a[2], a[3], dt)

    def end_mission(self, seq, completed, mode=None, activity=None):
        if mode is not None:
            self.mode = mode
        self.activity = activity
        self.flavour.mission_stopped(self, seq, completed)

    def step_mission(self, seq, hold, it, dt):
        items = self.mission()
        if not self.armed:
            self.end_mission(seq, completed=False)
            return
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
                self.activity = ("mission", seq, self.sim_t + max(0.0, it.param1), it)
                done = False
            else:
                done = self.sim_t >= hold
        elif c == m.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.reached(seq)
            self.end_mission(seq, True, RTL, ("rtl",))
            return
        elif c == m.MAV_CMD_NAV_LAND:
            self.reached(seq)
            self.end_mission(seq, True, LAND, ("land",))
            return
        elif c == m.MAV_CMD_NAV_LOITER_UNLIM:
            if self.fly(self.item_target(it), dt):
                self.reached(seq)
                self.end_mission(seq, False, LOITER)
            return
        else:
            if c == m.MAV_CMD_DO_CHANGE_SPEED:
                self.change_speed(it.param2)
            done = True
        if done:
            self.reached(seq)
            self.current = seq + 1
            self.send_current()
            if seq + 1 < len(items):
                self.fly_item(seq + 1)
            else:
                self.end_mission(seq, completed=True)

    def reached(self, seq):
        self.send(m.MAVLink_mission_item_reached_message(seq))
        self.flavour.reached(self, seq)

    # --- periodic ----------------------------------------------------------------------
    def send_current(self):
        items = self.mission()
        if not items:
            state = m.MISSION_STATE_NO_MISSION
        elif self.flying_mission():
            state = m.MISSION_STATE_ACTIVE
        elif self.current >= len(items):
            state = m.MISSION_STATE_COMPLETE
        else:
            state = m.MISSION_STATE_NOT_STARTED
        ids = [self.server.ids[k] for k in (m.MAV_MISSION_TYPE_MISSION, m.MAV_MISSION_TYPE_FENCE, m.MAV_MISSION_TYPE_RALLY)]
        cur = m.MAVLink_mission_current_message(self.current, len(items), state, int(self.mode == AUTO))
        self.send(with_extension(cur, "<III", *ids))

    def tick(self, now):
        dt_real = now - self.last
        self.last = now
        remaining = dt_real * self.speedup
        while remaining > 0:
            dt = min(remaining, 0.05)
            remaining -= dt
            self.sim_t += dt
            self.step(dt)
            if self.fence:
                self.fence.check(now)
        self.flavour.tick(self, now)
        self.signing.tick(self.flavour.gps_ready(self))
        self.check_failsafe(now)
        self.server.tick(now)
        if self.fence:
            self.fence.tick(now)
        if now >= self.next_hb:
            self.next_hb = now + 1.0
            base = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (m.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
            self.send(m.MAVLink_heartbeat_message(m.MAV_TYPE_QUADROTOR, self.flavour.autopilot, base,
                                                   self.flavour.custom_mode(self.mode),
                                                   m.MAV_STATE_ACTIVE if self.armed else m.MAV_STATE_STANDBY, 3))
            self.flavour.once_a_second(self)
        if self.pos_period and now >= self.next_pos and self.flavour.position_exists(self):
            self.next_pos = now + self.pos_period
            lat, lon = self.latlon() if self.flavour.gps_ready(self) else (0.0, 0.0)
            self.send(m.MAVLink_global_position_int_message(
                int(self.sim_t * 1000) & 0xFFFFFFFF, int(round(lat * 1e7)), int(round(lon * 1e7)),
                int((self.home[2] + self.pos[2]) * 1000), int(self.pos[2] * 1000),
                # north, east, down cm/s; heading from the horizontal velocity
                int(self.vel[1] * 100), int(self.vel[0] * 100), int(-self.vel[2] * 100),
                int(math.degrees(math.atan2(self.vel[0], self.vel[1])) % 360 * 100)
                if math.hypot(self.vel[0], self.vel[1]) > 0.1 else 65535))
        if now >= self.next_cur:
            self.next_cur = now + 1.0
            self.send_current()


def seconds(text):
    """argparse type: a finite, non-negative number of simulated seconds."""
    v = float(text)
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError("%r is not a non-negative number of seconds" % text)
    return v


def positive(text):
    """argparse type: a finite number above zero."""
    v = float(text)
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError("%r is not a number above zero" % text)
    return v


def signing_key(path):
    """The 32-byte key of a key file, read by the same rules as the bridge's."""
    text = open(path).read().strip()
    if not text:
        raise argparse.ArgumentTypeError("%s: the key is empty" % path)
    if len(text) == 64 and all(c in "0123456789abcdefABCDEF" for c in text):
        return bytes.fromhex(text)
    try:
        raw = base64.b64decode(text, validate=True)
        if len(raw) == 32:
            return raw
    except (binascii.Error, ValueError):
        pass
    return hashlib.sha256(text.encode()).digest()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--system-id", type=int, action="append", required=True)
    ap.add_argument("--count", type=int, default=1, help="vehicles from the first --system-id on")
    ap.add_argument("--connect", required=True, help="udpout:HOST:PORT")
    ap.add_argument("--home", default="-35.3632,149.1652,584.0")
    ap.add_argument("--speed", type=positive, default=None,
                    help="cruise speed in m/s until a DO_CHANGE_SPEED (default: generic 10, ardupilot 10, px4 5)")
    ap.add_argument("--speedup", type=positive, default=1.0)
    ap.add_argument("--loss", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=0)
    flavour = ap.add_mutually_exclusive_group()
    flavour.add_argument("--ardupilot", action="store_true", help="behave like ArduCopter's SITL")
    flavour.add_argument("--px4", action="store_true", help="behave like PX4 v1.15's SIH SITL")
    ap.add_argument("--arm-after", type=seconds, default=None,
                    help="simulated seconds after boot before arming is accepted (ardupilot 4.8, px4 position-after + 2)")
    ap.add_argument("--signing-key", type=signing_key, default=None, metavar="FILE",
                    help="a signing key stored before boot: sign every frame (pymavlink's signing)")
    ap.add_argument("--local-port", type=int, default=None, metavar="PORT",
                    help="the port system id 1 sends from, the others counting up (default with --px4: "
                         "18570, PX4 SITL's 18570 + instance; 0 or otherwise: ephemeral)")
    ap.add_argument("--mavlink-channel", type=int, default=0, metavar="N",
                    help="the link's channel: link id when signing; 0 (serial0) takes unsigned frames too")
    ap.add_argument("--position-after", type=seconds, default=None,
                    help="px4: simulated seconds after boot before any GLOBAL_POSITION_INT (default 30)")
    ap.add_argument("--fs-gcs-timeout", type=float, default=None, metavar="S",
                    help="enable ArduCopter's GCS failsafe after S seconds without SYSID_MYGCS (FS_GCS_TIMEOUT, 2-120)")
    ap.add_argument("--fs-gcs-action", choices=("rtl", "land"), default="rtl",
                    help="what the failsafe does in flight (FS_GCS_ENABLE 1 or 5; default rtl)")
    ap.add_argument("--sysid-mygcs", type=int, default=255,
                    help="the system whose HEARTBEATs count for the GCS failsafe (SYSID_MYGCS, default 255)")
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
    name = "ardupilot" if a.ardupilot else "px4" if a.px4 else "generic"
    if a.position_after is not None and name != "px4":
        ap.error("--position-after needs --px4")
    if a.arm_after is not None and name == "generic":
        ap.error("--arm-after needs --ardupilot or --px4 (the generic vehicle arms at once)")
    ids = a.system_id if len(a.system_id) > 1 else list(range(a.system_id[0], a.system_id[0] + a.count))
    if any(not 1 <= i <= 254 for i in ids):
        ap.error("system ids must be 1..254")
    failsafe = None
    if a.fs_gcs_timeout is not None:
        if not 2.0 <= a.fs_gcs_timeout <= 120.0:
            ap.error("--fs-gcs-timeout must be within ArduCopter's FS_GCS_TIMEOUT range, 2 to 120 s")
        if not 1 <= a.sysid_mygcs <= 255:
            ap.error("--sysid-mygcs must be 1..255")
        failsafe = dict(timeout=a.fs_gcs_timeout, action=a.fs_gcs_action, gcs=a.sysid_mygcs)
    if not 0 <= a.mavlink_channel <= 255:
        ap.error("--mavlink-channel must be 0..255")
    base = a.local_port if a.local_port is not None else (18570 if name == "px4" else 0)
    if not 0 <= base <= 65535 or (base and base + max(ids) - 1 > 65535):
        ap.error("--local-port %d: every vehicle's port (PORT + system id - 1) must be 1..65535" % base)
    vehicles = [Vehicle(i, a.connect, home, a.speed, a.speedup, a.loss, a.seed,
                        FLAVOURS[name](a.arm_after, a.position_after), failsafe,
                        a.mavlink_channel, a.signing_key, base + i - 1 if base else None) for i in ids]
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
