"""The autopilot flavours of the pymavlink simulated vehicle (sitl/vehicle.py): everything in
which the generic, the ArduPilot and the PX4 vehicle differ, one class each, so that the vehicle
itself holds only the shared mechanics (mission server, flight, message rates).

Both simulators (this one and `mavfleet sim`) follow one flavour spec; its behaviours come from
the research notes (sections 9 and 9.1: a real ArduCopter SITL; 9.2: a real PX4 v1.15 SIH
SITL) and ArduPilot's AP_Mission.cpp storage rules. All delays are simulated seconds since boot
(`v.sim_t`); message rates are real time.

A flavour sees the vehicle `v` through a few attributes and methods: sim_t, armed, mode, pos,
activity, current, mission(), latlon(), status(), fly_mission(), set_index(), set_current(),
hold(), go(), stop_flight(), disarm().
"""
import dataclasses
import math
import os
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

import fence  # noqa: E402

mavutil.set_dialect("common")
m = mavutil.mavlink

# Flight modes as the vehicle knows them; each flavour maps them to its HEARTBEAT custom_mode.
STABILIZE, GUIDED, AUTO, LOITER, RTL, LAND, POSCTL = "STABILIZE", "GUIDED", "AUTO", "LOITER", "RTL", "LAND", "POSCTL"
ARDUCOPTER_MODES = {STABILIZE: 0, AUTO: 3, GUIDED: 4, LOITER: 5, RTL: 6, LAND: 9}
ARDUCOPTER_MODE_BY_NUMBER = {n: mode for mode, n in ARDUCOPTER_MODES.items()}

# Commands whose x/y/z are a position (ArduPilot stores their location, PX4 checks the first).
POSITIONAL = (m.MAV_CMD_NAV_WAYPOINT, m.MAV_CMD_NAV_LOITER_UNLIM, m.MAV_CMD_NAV_LOITER_TIME,
              m.MAV_CMD_NAV_LAND, m.MAV_CMD_NAV_TAKEOFF)
NAV_LAST = 95  # MAV_CMD_NAV_LAST: commands below it are navigation commands
EARTH_RADIUS = 6371000.0  # PX4's CONSTANTS_RADIUS_OF_EARTH, for its distance checks


@dataclasses.dataclass
class Item:
    """One stored plan item (what MISSION_ITEM_INT carries, without addressing and seq)."""
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float

    @classmethod
    def from_msg(cls, msg):
        return cls(msg.frame, msg.command, msg.current, msg.autocontinue,
                   msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z)


def haversine(a, b):
    """Great-circle metres between two (lat, lon) in degrees, as PX4 computes it."""
    la1, lo1, la2, lo2 = map(math.radians, (a[0], a[1], b[0], b[1]))
    h = math.sin((la2 - la1) / 2) ** 2 + math.cos(la1) * math.cos(la2) * math.sin((lo2 - lo1) / 2) ** 2
    return 2 * EARTH_RADIUS * math.atan2(math.sqrt(h), math.sqrt(1 - h))


class Generic:
    """Exactly the vehicle the project had before the flavours (and `mavfleet sim` without
    flags): ArduCopter mode numbers, LOITER at boot, a position at 5 Hz from boot, items
    requested with MISSION_REQUEST_INT, plans read back as uploaded, arming always accepted,
    MISSION_START(param1) starts at param1, DO_SET_MISSION_CURRENT always accepted."""
    name = "generic"
    autopilot = m.MAV_AUTOPILOT_GENERIC
    boot_mode = LOITER
    default_speed = 10.0
    streams_position = True  # GLOBAL_POSITION_INT at 5 Hz without being asked
    # The mission server's rules (sitl/mission_server.py): whose protocol, plan capacity per
    # mission type, ("retries", every s, times) or ("silence", every s, give up s after the last
    # item), and whether plan ids (CRC32) are reported.
    protocol = "spec"
    capacity = {m.MAV_MISSION_TYPE_MISSION: 65535, m.MAV_MISSION_TYPE_FENCE: 65535, m.MAV_MISSION_TYPE_RALLY: 65535}
    timing = ("retries", 1.5, 5)
    plan_ids = True
    enforces_fence = False  # a geofence (DO_FENCE_ENABLE, sitl/fence.py)
    takes_setup_signing = True  # ArduPilot's GCS_Signing.cpp (sitl/signing.py)

    def __init__(self, arm_after=None, position_after=None):
        self.arm_after = arm_after
        self.position_after = position_after

    # --- what the vehicle reports ------------------------------------------------------
    def custom_mode(self, mode):
        return ARDUCOPTER_MODES[mode]

    def position_exists(self, v):
        """Whether any GLOBAL_POSITION_INT is sent yet."""
        return True

    def gps_ready(self, v):
        """Whether the position sent has a latitude/longitude (else both are 0)."""
        return True

    # --- mission protocol --------------------------------------------------------------
    def refuse_upload(self, v):
        """A MISSION_RESULT refusing a MISSION_COUNT now, or None."""
        return None

    def request(self, src, mtype, seq):
        return m.MAVLink_mission_request_int_message(src[0], src[1], seq, mtype)

    def store(self, mtype, items):
        """The items kept (read back and flown) when an upload completes."""
        return items

    def check_item(self, mtype, item):
        """None, or (MAV_MISSION_RESULT, [(severity, text)]) refusing an item as it arrives."""
        return None

    def check_plan(self, mtype, items):
        """None, or (MAV_MISSION_RESULT, [(severity, text)]) refusing a complete upload."""
        return None

    def read_back(self, v, mtype, seq, item):
        return item

    def upload_complete(self, v, mtype):
        """Called after a completed upload (or a cleared plan) has been acknowledged."""

    # --- commands ----------------------------------------------------------------------
    def arm(self, v, force=False):
        """COMPONENT_ARM_DISARM(1); `force` is param2 = 21196."""
        v.armed = True
        return m.MAV_RESULT_ACCEPTED

    def disarm(self, v):
        v.armed = False
        return m.MAV_RESULT_ACCEPTED

    def set_mode(self, v, p1, p2, p3):
        mode = ARDUCOPTER_MODE_BY_NUMBER.get(int(p2)) if math.isfinite(p2) else None
        if mode == AUTO:
            return self.mission_start(v, 0, 0)
        if mode in (GUIDED, LOITER):
            v.hold(mode)
        elif mode == RTL:
            v.go(RTL, ("rtl",))
        elif mode == LAND:
            v.go(LAND, ("land",))
        else:
            return m.MAV_RESULT_UNSUPPORTED
        return m.MAV_RESULT_ACCEPTED

    def mission_start(self, v, p1, p2):
        seq = int(p1) if math.isfinite(p1) else 0
        if not 0 <= seq < len(v.mission()):
            return m.MAV_RESULT_DENIED
        v.mode = AUTO
        v.set_current(seq)
        return m.MAV_RESULT_ACCEPTED

    def set_mission_current(self, v, seq):
        """MAV_CMD_DO_SET_MISSION_CURRENT (seq -1 when param1 is not a number)."""
        if not 0 <= seq <= 0xFFFF:
            return m.MAV_RESULT_DENIED
        v.set_current(seq)
        return m.MAV_RESULT_ACCEPTED

    def mission_set_current_msg(self, v, seq):
        """The MISSION_SET_CURRENT message (the generic vehicle ignores it)."""

    # --- flight ------------------------------------------------------------------------
    def mission_stopped(self, v, seq, completed):
        """The mission flight ended at `seq`: completed, or interrupted (mode change, disarm)."""

    def reached(self, v, seq):
        """MISSION_ITEM_REACHED(seq) was just sent."""

    def tick(self, v, now):
        """Once per vehicle tick (real time `now`), after the simulation stepped."""

    def once_a_second(self, v):
        """With each HEARTBEAT: SYSTEM_TIME (no wall clock: time_unix_usec 0, unknown)."""
        v.send(m.MAVLink_system_time_message(0, int(v.sim_t * 1000) & 0xFFFFFFFF))


class ArduPilot(Generic):
    """ArduCopter as observed (research notes 9, 9.1; AP_Mission.cpp storage rules)."""
    name = "ardupilot"
    autopilot = m.MAV_AUTOPILOT_ARDUPILOTMEGA
    boot_mode = STABILIZE
    default_speed = 10.0  # WPNAV_SPEED 1000 cm/s
    streams_position = False  # only after SET_MESSAGE_INTERVAL(33)
    gps_after = 2.0  # first valid position; uploads before it get NO_SPACE
    default_arm_after = 4.8
    # StorageManager's copter layout (16 KiB+ boards): 15-byte commands in 9758 bytes, 8-byte
    # fence points in 560, 15-byte rally points in 690; MissionItemProtocol's 1 s / 8 s.
    protocol = "ardupilot"
    capacity = {m.MAV_MISSION_TYPE_MISSION: 650, m.MAV_MISSION_TYPE_FENCE: fence.CAPACITY, m.MAV_MISSION_TYPE_RALLY: 46}
    timing = ("silence", 1.0, 8.0)
    plan_ids = False
    enforces_fence = True

    # AP_Mission keeps the non-INT frame numbers; x/y/z only for positional commands.
    STORED_FRAME = {m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: m.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                    m.MAV_FRAME_GLOBAL_INT: m.MAV_FRAME_GLOBAL,
                    m.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: m.MAV_FRAME_GLOBAL_TERRAIN_ALT}
    # What each command keeps of params 1-4 (any other command keeps them all).
    STORED_PARAMS = {
        m.MAV_CMD_NAV_WAYPOINT: lambda p: (whole(p[0]), 0.0, 0.0, 0.0),
        m.MAV_CMD_NAV_LOITER_UNLIM: lambda p: (0.0, 0.0, p[2], 0.0),
        m.MAV_CMD_NAV_LOITER_TIME: lambda p: (whole(p[0]), 0.0, -1.0 if p[2] < 0 else 1.0, 0.0),
        m.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda p: (0.0, 0.0, 0.0, 0.0),
        m.MAV_CMD_NAV_LAND: lambda p: (p[0], 0.0, 0.0, 1.0),
        m.MAV_CMD_NAV_TAKEOFF: lambda p: (p[0], 0.0, 0.0, 0.0),
        m.MAV_CMD_DO_CHANGE_SPEED: lambda p: (whole(p[0]), p[1], p[2], 0.0),
    }

    def __init__(self, arm_after=None, position_after=None):
        super().__init__(self.default_arm_after if arm_after is None else arm_after)
        self.resume = None  # the mission index start_or_resume resumes at
        self.said_prearm = self.said_origin = False  # the boot texts, sent once each

    def gps_ready(self, v):
        return v.sim_t >= self.gps_after

    def refuse_upload(self, v):
        return m.MAV_MISSION_NO_SPACE if v.sim_t < self.gps_after else None

    def request(self, src, mtype, seq):
        return m.MAVLink_mission_request_message(src[0], src[1], seq, mtype)

    def check_item(self, mtype, item):
        return fence.item_check(mtype, item)

    def check_plan(self, mtype, items):
        return fence.plan_check(mtype, items)

    def store(self, mtype, items):
        if mtype != m.MAV_MISSION_TYPE_MISSION:
            return items  # fence and rally points verbatim
        return [self.stored(it) for it in items]

    def stored(self, it):
        if it.command in POSITIONAL:
            frame, x, y, z = self.STORED_FRAME.get(it.frame, it.frame), it.x, it.y, centimetres(it.z)
        else:
            frame, x, y, z = m.MAV_FRAME_GLOBAL, 0, 0, 0.0
        rule = self.STORED_PARAMS.get(it.command)
        params = (it.param1, it.param2, it.param3, it.param4)
        return Item(frame, it.command, 0, 1, *(rule(params) if rule else params), x, y, z)

    def read_back(self, v, mtype, seq, item):
        if mtype != m.MAV_MISSION_TYPE_MISSION or seq != 0:
            return item
        # Seq 0 is home, as AP_Mission reads it: a NAV_WAYPOINT at the absolute home location.
        x, y, z = (0, 0, 0.0)
        if self.gps_ready(v):
            x, y, z = int(round(v.home[0] * 1e7)), int(round(v.home[1] * 1e7)), centimetres(v.home[2])
        return Item(m.MAV_FRAME_GLOBAL, m.MAV_CMD_NAV_WAYPOINT, 0, 1, 0.0, 0.0, 0.0, 0.0, x, y, z)

    def once_a_second(self, v):
        """No SYSTEM_TIME unasked (nor any stream); the boot texts: "PreArm: Need Position
        Estimate" before the GPS, the EKF's origin at 4.0 of the measured 4.8 s to arming."""
        if not self.said_prearm and not self.gps_ready(v):
            self.said_prearm = True
            v.status(m.MAV_SEVERITY_CRITICAL, "PreArm: Need Position Estimate")
        if not self.said_origin and v.sim_t >= self.arm_after * 4.0 / 4.8:
            self.said_origin = True
            v.status(m.MAV_SEVERITY_INFO, "EKF3 IMU0 origin set")
            v.status(m.MAV_SEVERITY_INFO, "EKF3 IMU0 is using GPS")

    def set_mode(self, v, p1, p2, p3):
        # Copter enters AUTO disarmed (and then refuses to arm in it); armed, AUTO starts.
        if math.isfinite(p2) and int(p2) == ARDUCOPTER_MODES[AUTO] and not v.armed:
            v.hold(AUTO)
            return m.MAV_RESULT_ACCEPTED
        return super().set_mode(v, p1, p2, p3)

    def arm(self, v, force=False):
        if v.armed:
            return m.MAV_RESULT_ACCEPTED  # AP_Arming::arm: already armed
        t = v.sim_t
        if force:
            v.armed = True  # 21196: the arming checks skipped
            return m.MAV_RESULT_ACCEPTED
        if t < self.arm_after:
            if t < 0.25 * self.arm_after:
                reason = "Arm: System not initialised"
            elif t < 0.6 * self.arm_after:
                reason = "Arm: Accels inconsistent"
            else:
                reason = "Arm: Gyros inconsistent"
            v.status(m.MAV_SEVERITY_CRITICAL, reason)
            return m.MAV_RESULT_FAILED
        if v.mode == AUTO:
            v.status(m.MAV_SEVERITY_CRITICAL, "Arm: Mode not armable")
            return m.MAV_RESULT_FAILED
        v.armed = True
        return m.MAV_RESULT_ACCEPTED

    def disarm(self, v):
        v.stop_flight()
        return super().disarm(v)

    def mission_start(self, v, p1, p2):
        if p1 != 0 or p2 != 0:
            v.status(m.MAV_SEVERITY_CRITICAL, "Mission start: first-item/last item not supported")
            return m.MAV_RESULT_DENIED
        return self.start_or_resume(v)

    def start_or_resume(self, v):
        """MISSION_START(0, 0) and DO_SET_MODE(AUTO): Copter's AUTO entry, then start_or_resume."""
        if not v.armed:
            return m.MAV_RESULT_DENIED
        if v.mode == AUTO and v.flying_mission():
            return m.MAV_RESULT_ACCEPTED  # a running mission goes on
        items = v.mission()
        first = self.resume if self.resume is not None and self.resume < len(items) else 1
        if first >= len(items):
            return m.MAV_RESULT_DENIED
        if v.pos[2] < 0.5:
            nav = next((it for it in items[first:] if it.command < NAV_LAST and it.command != m.MAV_CMD_NAV_DELAY), None)
            if nav is None or nav.command != m.MAV_CMD_NAV_TAKEOFF:
                v.status(m.MAV_SEVERITY_CRITICAL, "Auto: Missing Takeoff Cmd")
                return m.MAV_RESULT_DENIED
        v.mode = AUTO
        v.fly_mission(first)
        return m.MAV_RESULT_ACCEPTED

    def set_mission_current(self, v, seq):
        if not 0 <= seq < len(v.mission()):
            return m.MAV_RESULT_DENIED
        seq = max(seq, 1)  # 0 "completely restarts the mission" (AP_Mission::set_current_cmd): from seq 1
        if v.mode == AUTO and v.armed and seq < len(v.mission()):
            v.fly_mission(seq)
        else:
            self.resume = seq
            v.set_index(seq)
        return m.MAV_RESULT_ACCEPTED

    def mission_set_current_msg(self, v, seq):
        self.set_mission_current(v, seq)

    def mission_stopped(self, v, seq, completed):
        self.resume = None if completed else seq


class PX4(Generic):
    """PX4 v1.15 SIH as observed (research notes 9.2)."""
    name = "px4"
    autopilot = m.MAV_AUTOPILOT_PX4
    boot_mode = LOITER
    default_speed = 5.0  # MPC_XY_CRUISE
    default_position_after = 30.0
    takes_setup_signing = False  # the research notes record no signing of PX4's
    first_wp_max = 900.0  # MIS_DIST_1WP
    preflight_disarm_after = 10.0  # COM_DISARM_PRFLT
    # dataman.h: CONFIG_NUM_MISSION_ITMES_SUPPORTED's generic 500, 64 fence, 32 safe points;
    # mavlink_mission.h: MAVLINK_MISSION_RETRY_TIMEOUT_DEFAULT 250 ms, PROTOCOL_TIMEOUT 5 s.
    protocol = "px4"
    capacity = {m.MAV_MISSION_TYPE_MISSION: 500, m.MAV_MISSION_TYPE_FENCE: 64, m.MAV_MISSION_TYPE_RALLY: 32}
    timing = ("silence", 0.25, 5.0)
    # custom_mode = main << 16 | sub << 24
    MODES = {POSCTL: (3, 0), LOITER: (4, 3), AUTO: (4, 4), RTL: (4, 5), LAND: (4, 6)}

    def __init__(self, arm_after=None, position_after=None):
        position_after = self.default_position_after if position_after is None else position_after
        super().__init__(position_after + 2.0 if arm_after is None else arm_after, position_after)
        self.armed_at = None
        self.climbed = False
        self.repeat_seq = None  # the last reached seq, repeated until a new mission
        self.next_repeat = 0.0

    def custom_mode(self, mode):
        main, sub = self.MODES[mode]
        return (main << 16) | (sub << 24)

    def position_exists(self, v):
        return v.sim_t >= self.position_after

    def request(self, src, mtype, seq):
        if seq == 0:
            return m.MAVLink_mission_request_message(src[0], src[1], seq, mtype)
        return m.MAVLink_mission_request_int_message(src[0], src[1], seq, mtype)

    def check_item(self, mtype, item):
        """handle_mission_item_both: a fence command in a mission, or a polygon vertex count
        (param1 + 0.5) below 3 ("Fence: too few vertices"): ERROR, the upload ends."""
        fence_cmd = fence.RETURN_POINT <= item.command <= fence.CIRCLE_EXCL
        if mtype == m.MAV_MISSION_TYPE_MISSION and fence_cmd:
            return (m.MAV_MISSION_ERROR, [])
        if mtype == m.MAV_MISSION_TYPE_FENCE and item.command in fence.POLYGONS and int(item.param1 + 0.5) < 3:
            return (m.MAV_MISSION_ERROR, [])
        return None

    def read_back(self, v, mtype, seq, item):
        if mtype == m.MAV_MISSION_TYPE_MISSION:
            return dataclasses.replace(item, current=int(seq == v.current))
        if mtype == m.MAV_MISSION_TYPE_FENCE:
            return dataclasses.replace(item, frame=m.MAV_FRAME_GLOBAL_INT, autocontinue=0, current=int(seq == 0))
        return item

    def upload_complete(self, v, mtype):
        if mtype != m.MAV_MISSION_TYPE_MISSION:
            return
        self.repeat_seq = None
        problem = self.mission_problem(v)
        if problem:
            v.status(m.MAV_SEVERITY_CRITICAL, problem)
        v.current = 0
        if problem is not None:
            v.stop_flight()  # (when flying the old one in mission mode)
        if not self.follow_mission(v):
            v.set_index(0)

    def mission_problem(self, v):
        """None when the mission can be started, else the STATUSTEXT saying why not ("" = none):
        the first positional item (x = y = 0 is latitude 0, longitude 0) must be within 900 m
        of the vehicle, and there must be a position and an item at all."""
        items = v.mission()
        if not items:
            return ""
        first = next((it for it in items if it.command in POSITIONAL), None)
        if first is None:
            return None
        if not self.position_exists(v):
            return ""  # nothing to measure from (the research notes record no text for it)
        d = haversine(v.latlon(), (first.x / 1e7, first.y / 1e7))
        if d >= self.first_wp_max:  # PX4: valid when dist < MIS_DIST_1WP; the text truncates to int
            return "First waypoint too far away: %dm, %d max" % (int(d), int(self.first_wp_max))
        return None

    def mission_valid(self, v):
        if self.mission_problem(v) is None:
            return True
        v.status(m.MAV_SEVERITY_CRITICAL, "Mission start denied! No valid mission")
        return False

    def follow_mission(self, v):
        """Armed in mission mode, the vehicle flies the (valid) mission from its index."""
        if v.armed and v.mode == AUTO and v.current < len(v.mission()) and self.mission_problem(v) is None:
            v.fly_mission(v.current)
            return True
        return False

    def arm(self, v, force=False):
        if v.sim_t < self.arm_after:
            if not self.position_exists(v):
                v.status(m.MAV_SEVERITY_WARNING, "Preflight Fail: vertical velocity unstable")
            v.status(m.MAV_SEVERITY_CRITICAL, "Arming denied: Resolve system health failures first")
            return m.MAV_RESULT_TEMPORARILY_REJECTED
        if not v.armed:
            v.armed, self.armed_at, self.climbed = True, v.sim_t, False
            if not v.flying_mission():
                self.follow_mission(v)
        return m.MAV_RESULT_ACCEPTED

    def disarm(self, v):
        v.stop_flight()
        return super().disarm(v)

    def set_mode(self, v, p1, p2, p3):
        main = int(p2) if math.isfinite(p2) else -1
        sub = int(p3) if math.isfinite(p3) else -1
        if main == 3:
            v.go(POSCTL, None)  # hold where it is, whatever it was doing
        elif main == 4 and sub == 3:
            v.go(LOITER, None)
        elif main == 4 and sub in (4, 0):
            if not self.mission_valid(v):
                return m.MAV_RESULT_DENIED
            v.mode = AUTO
            if not v.flying_mission():
                self.follow_mission(v)
        elif main == 4 and sub == 5:
            v.go(RTL, ("rtl",))
        elif main == 4 and sub == 6:
            v.go(LAND, ("land",))
        else:
            return m.MAV_RESULT_UNSUPPORTED
        return m.MAV_RESULT_ACCEPTED

    def mission_start(self, v, p1, p2):
        if not self.mission_valid(v):
            return m.MAV_RESULT_DENIED
        seq = int(p1) if math.isfinite(p1) and p1 >= 0 else v.current
        if seq >= len(v.mission()):
            return m.MAV_RESULT_DENIED
        v.mode, v.current = AUTO, seq
        if not self.follow_mission(v):
            v.set_index(seq)
        return m.MAV_RESULT_ACCEPTED

    def set_mission_current(self, v, seq):
        return m.MAV_RESULT_UNSUPPORTED

    def mission_set_current_msg(self, v, seq):
        if seq >= len(v.mission()):
            v.status(m.MAV_SEVERITY_CRITICAL, "WPM: WP CURR CMD: Not in list")
            return
        v.current = seq
        if not self.follow_mission(v):
            v.set_index(seq)

    def reached(self, v, seq):
        self.repeat_seq, self.next_repeat = seq, time.monotonic() + 1.0

    def tick(self, v, now):
        if v.armed and v.pos[2] > 0.0:
            self.climbed = True
        if v.armed and not self.climbed and v.sim_t - self.armed_at >= self.preflight_disarm_after:
            v.disarm()
            v.status(m.MAV_SEVERITY_INFO, "Disarmed by auto preflight disarming")
        if self.repeat_seq is not None and now >= self.next_repeat:
            self.next_repeat = now + 1.0
            v.send(m.MAVLink_mission_item_reached_message(self.repeat_seq))


FLAVOURS = {f.name: f for f in (Generic, ArduPilot, PX4)}


def whole(v):
    """Whole seconds (or units) as AP_Mission's integer fields keep them: truncated."""
    return float(math.trunc(v)) if math.isfinite(v) else 0.0


def centimetres(z):
    """An altitude as AP_Mission keeps it (Location.alt in cm): to whole centimetres."""
    return round(z * 100.0) / 100.0 if math.isfinite(z) else z
