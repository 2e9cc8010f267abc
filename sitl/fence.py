"""ArduCopter's geofence for the pymavlink simulated vehicle (sitl/vehicle.py), written
independently of the Rust one (src/sim/fence.rs) from the same ArduPilot sources
(MissionItemProtocol_Fence.cpp, AC_PolyFence_loader.cpp, AC_Fence.cpp, ArduCopter fence.cpp):

- as a fence item arrives: the global frames only (UNSUPPORTED_FRAME), a finite param1 and a
  vertex count of 0-255 (INVALID_PARAM1), the five fence commands (UNSUPPORTED);
- a complete fence is validated whole (validate_fence: polygons of 3 or more vertices sent whole
  with one count, positive radii, one return point, valid positions; then the 560-byte storage)
  and refused with ERROR and ArduPilot's texts, the stored fence unchanged;
- enforced only once enabled (MAV_CMD_DO_FENCE_ENABLE; an uploaded fence alone changes nothing)
  and once the GPS has a position: with FENCE_TYPE 7 (max altitude 100 m, the 300 m circle
  around home, the polygon zones), a breach is being inside any exclusion zone or outside any
  inclusion zone (outside all of them with FENCE_OPTIONS' INCLUSION_UNION);
- a new breach sends FENCE_STATUS (at most once a second; also streamed at the interval
  SET_MESSAGE_INTERVAL(162) asks for while a fence is enabled) and, armed, switches to RTL (in
  the air) or disarms (on the ground): FENCE_ACTION 1.
"""
import math

from pymavlink import mavutil

mavutil.set_dialect("common")
m = mavutil.mavlink

ALT_MAX, CIRCLE, POLYGON, ALT_MIN = 1, 2, 4, 8
ALL_TYPES = ALT_MAX | CIRCLE | POLYGON | ALT_MIN
STORAGE_BYTES = 560  # StorageManager's copter fence areas: 48 + 256 + 256
CAPACITY = STORAGE_BYTES // 8  # AC_PolyFence_loader::max_items: 8 bytes a point
RETURN_POINT, POLY_INCL, POLY_EXCL, CIRCLE_INCL, CIRCLE_EXCL = 5000, 5001, 5002, 5003, 5004
POLYGONS = (POLY_INCL, POLY_EXCL)
# AC_PolyFenceType as its texts print it.
POLY_TYPE = {POLY_INCL: 98, POLY_EXCL: 97, RETURN_POINT: 95, CIRCLE_EXCL: 93, CIRCLE_INCL: 92}


def item_check(mtype, it):
    """ArduPilot's convert_MISSION_ITEM_INT_to_AC_PolyFenceItem for fence items; for mission
    items, a fence command is one AP_Mission does not know (UNSUPPORTED). None, or (result,
    texts)."""
    if mtype == m.MAV_MISSION_TYPE_MISSION and RETURN_POINT <= it.command <= CIRCLE_EXCL:
        return (m.MAV_MISSION_UNSUPPORTED, [])
    if mtype != m.MAV_MISSION_TYPE_FENCE:
        return None
    if it.frame not in (0, 3, 10, 5, 6, 11):
        return (m.MAV_MISSION_UNSUPPORTED_FRAME, [])
    if not math.isfinite(it.param1):
        return (m.MAV_MISSION_INVALID_PARAM1, [])
    if it.command in POLYGONS:
        return None if 0 <= it.param1 <= 255 else (m.MAV_MISSION_INVALID_PARAM1, [])
    if it.command in (RETURN_POINT, CIRCLE_INCL, CIRCLE_EXCL):
        return None
    return (m.MAV_MISSION_UNSUPPORTED, [])


def validation_problem(plan):
    """validate_fence's first complaint, or None."""
    want, left, count, seen_return = None, 0, 0, False
    for it in plan:
        n = int(it.param1)  # static_cast<uint8_t>: truncated
        if it.command in POLYGONS:
            if n < 3:
                return "Invalid vertex count (%d)" % n
            if left == 0:
                want, left, count = it.command, n, n
            elif it.command != want:
                return "Received incorrect vertex type (want=%d got=%d)" % (POLY_TYPE[want], POLY_TYPE[it.command])
            elif n != count:
                return "Unexpected vertex count want=%d got=%d" % (count, n)
            left -= 1
        else:
            if left:
                return "Received incorrect type (want=%d got=%d)" % (POLY_TYPE[want], POLY_TYPE[it.command])
            if it.command == RETURN_POINT:
                if seen_return:
                    return "Multiple return points"
                seen_return = True
            elif it.param1 <= 0:
                return "Non-positive circle radius"
        if abs(it.x) > 900000000 or abs(it.y) > 1800000000:
            return "Bad lat or lon"
    return "Incorrect item count" if left else None


def storage_bytes(plan):
    """fence_storage_space_required."""
    total, i = 4, 0
    while i < len(plan):
        it = plan[i]
        if it.command in POLYGONS:
            n = max(1, int(it.param1))
            total += 2 + 8 * n
            i += n
        else:
            total += 1 + (8 if it.command == RETURN_POINT else 12)
            i += 1
    return total


def plan_check(mtype, plan):
    """write_fence: None, or (MAV_MISSION_ERROR, texts)."""
    if mtype != m.MAV_MISSION_TYPE_FENCE:
        return None
    problem = validation_problem(plan)
    if problem:
        warn = m.MAV_SEVERITY_WARNING
        return (m.MAV_MISSION_ERROR, [(warn, problem), (warn, "Fence validation failed")])
    if storage_bytes(plan) > STORAGE_BYTES:
        return (m.MAV_MISSION_ERROR, [(m.MAV_SEVERITY_WARNING, "Fence exceeds storage size")])
    return None


def inside(ring, p):
    """Crossing-number point-in-polygon test."""
    c, n = False, len(ring)
    for i in range(n):
        (ax, ay), (bx, by) = ring[i], ring[i - 1]
        if (ay > p[1]) != (by > p[1]) and p[0] < (bx - ax) * (p[1] - ay) / (by - ay) + ax:
            c = not c
    return c


class Zones:
    """A fence plan's polygons and circles as (east, north) metres from home."""

    def __init__(self, plan, to_enu):
        self.incl, self.excl, self.incl_c, self.excl_c = [], [], [], []
        i = 0
        while i < len(plan):
            it = plan[i]
            if it.command in POLYGONS:
                n = max(1, int(it.param1))
                ring = [to_enu(v.x / 1e7, v.y / 1e7) for v in plan[i:i + n]]
                (self.incl if it.command == POLY_INCL else self.excl).append(ring)
                i += n
                continue
            if it.command in (CIRCLE_INCL, CIRCLE_EXCL):
                e, n_ = to_enu(it.x / 1e7, it.y / 1e7)
                (self.incl_c if it.command == CIRCLE_INCL else self.excl_c).append((e, n_, it.param1))
            i += 1

    def empty(self):
        return not (self.incl or self.excl or self.incl_c or self.excl_c)

    def breached(self, p, union):
        if any(inside(r, p) for r in self.excl) or any(math.hypot(p[0] - e, p[1] - n) < r for e, n, r in self.excl_c):
            return True
        total = len(self.incl) + len(self.incl_c)
        outside = sum(not inside(r, p) for r in self.incl) + sum(
            math.hypot(p[0] - e, p[1] - n) > r for e, n, r in self.incl_c)
        return total > 0 and outside == total if union else outside > 0


class Fence:
    """The vehicle's fence state (ArduCopter's FENCE_* defaults)."""
    types = ALT_MAX | CIRCLE | POLYGON  # FENCE_TYPE 7
    alt_max = 100.0  # FENCE_ALT_MAX
    radius = 300.0  # FENCE_RADIUS
    union = False  # FENCE_OPTIONS bit 1
    rtl_on_breach = True  # FENCE_ACTION 1

    def __init__(self, v):
        self.v = v
        self.enabled = self.breached = self.count = self.breach_ms = 0
        self.zones = Zones([], None)
        self.interval = self.next_status = self.notified = None

    def present(self):
        mask = CIRCLE | ALT_MIN | ALT_MAX | (0 if self.zones.empty() else POLYGON)
        return self.types & mask

    def plan_changed(self, plan, to_enu):
        self.zones = Zones(plan, to_enu)

    def enable(self, p1, p2):
        """MAV_CMD_DO_FENCE_ENABLE: param1 0 off, 1 on, 2 floor off; param2 the types (0 all)."""
        types = (int(p2) if math.isfinite(p2) and p2 > 0 else 0) & ALL_TYPES or ALL_TYPES
        action = int(p1) if math.isfinite(p1) and p1 > 0 else 0
        if action == 1 and not self.present():
            return m.MAV_RESULT_FAILED
        if action not in (0, 1, 2):
            return m.MAV_RESULT_FAILED
        on, types = (action == 1, ALT_MIN if action == 2 else types)
        t = self.types & types
        if on:
            self.enabled |= t
        else:
            self.enabled &= ~t
            self.breached &= ~t
        return m.MAV_RESULT_ACCEPTED

    def set_interval(self, us, now):
        self.interval = us / 1e6 if us > 0 else None
        self.next_status = now if self.interval else None
        return m.MAV_RESULT_ACCEPTED

    def check(self, now):
        """After each simulation step: breaches, FENCE_STATUS and the action on a new one."""
        v = self.v
        if not self.enabled or not v.flavour.gps_ready(v):
            return
        on = self.enabled & self.present()
        b = 0
        if on & ALT_MAX and v.pos[2] >= self.alt_max:
            b |= ALT_MAX
        if on & CIRCLE and math.hypot(v.pos[0], v.pos[1]) >= self.radius:
            b |= CIRCLE
        if on & POLYGON and self.zones.breached((v.pos[0], v.pos[1]), self.union):
            b |= POLYGON
        new = b & ~self.breached
        if new and not self.breached:
            self.breach_ms = int(v.sim_t * 1000)
        if new:
            self.count = min(65500, self.count + bin(new).count("1"))
        self.breached = b
        if not new:
            return
        if self.notified is None or now >= self.notified + 1.0:
            self.notified = now
            v.send(self.status())
        if v.armed and self.rtl_on_breach:
            if v.pos[2] < 0.5:
                v.disarm()
            else:
                v.flavour.set_mode(v, 1, 6, 0)  # RTL

    def tick(self, now):
        if self.interval and now >= self.next_status:
            self.next_status = now + self.interval
            if self.enabled:
                self.v.send(self.status())

    def status(self):
        b = self.breached
        kind = (m.FENCE_BREACH_BOUNDARY if b & (CIRCLE | POLYGON) else m.FENCE_BREACH_MAXALT if b & ALT_MAX
                else m.FENCE_BREACH_MINALT if b & ALT_MIN else m.FENCE_BREACH_NONE)
        return m.MAVLink_fence_status_message(int(b != 0), self.count, kind, self.breach_ms, m.FENCE_MITIGATE_NONE)
