#!/usr/bin/env python3
"""A pymavlink ground station for interop tests: it listens on a free UDP port (printed as
`PORT <n>` on the first line), waits for the vehicle's heartbeat, uploads a mission of --items
waypoints and a fence of --polygons exclusion polygons with the MAVLink mission protocol,
downloads both back, and prints one JSON line with what it sent, what it read back and whether
they match. Exit code 0 when both round trips are exact.

    python3 sitl/gcs.py --target-system N [--items 50] [--polygons 3] [--timeout 30]
    python3 sitl/gcs.py --target-system 245 --target-component 190 --fence-only="LAT,LON;LAT,LON;LAT,LON..."

With --fence-only it uploads one exclusion polygon with the given vertices (degrees) and exits
(an operator changing the no-fly zones of a bridge).
"""
import argparse
import json
import os
import sys
import time

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

mavutil.set_dialect("common")
m = mavutil.mavlink
GCS_SYS, GCS_COMP = 250, 190


def mission_items(n):
    # (seq, frame, command, param1, x, y, z): waypoints on a line near CMAC.
    return [(i, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, m.MAV_CMD_NAV_WAYPOINT, 0.0,
             -353632000 + 150 * i, 1491652000 + 90 * i, 20.0 + i % 7) for i in range(n)]


def fence_items(polygons):
    items = []
    for p in range(polygons):
        verts = 3 + p
        for v in range(verts):
            items.append((len(items), m.MAV_FRAME_GLOBAL_INT, m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                          float(verts), -353600000 + 1000 * p + 10 * v, 1491600000 + 700 * v, 0.0))
    return items


class Gcs:
    def __init__(self, timeout):
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=GCS_SYS, source_component=GCS_COMP)
        self.deadline = time.monotonic() + timeout

    def recv(self, types, target, step=1.5):
        end = min(time.monotonic() + step, self.deadline)
        while time.monotonic() < end:
            msg = self.conn.recv_match(type=types, blocking=True, timeout=0.05)
            if msg is not None and msg.get_srcSystem() == target:
                return msg
        return None

    def upload(self, target, mtype, items, comp=1):
        c = self.conn.mav
        for attempt in range(6):
            c.mission_count_send(target, comp, len(items), mtype)
            sent = set()
            while True:
                msg = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], target)
                if msg is None:
                    break  # silence: start over with the count
                if msg.get_type() == "MISSION_ACK":
                    if msg.mission_type != mtype:
                        continue
                    return msg.type == m.MAV_MISSION_ACCEPTED and len(sent) == len(items)
                if msg.mission_type != mtype:
                    continue
                seq, frame, cmd, p1, x, y, z = items[msg.seq]
                c.mission_item_int_send(target, comp, seq, frame, cmd, 0, 1, p1, 0.0, 0.0, 0.0, x, y, z, mtype)
                sent.add(msg.seq)
        return False

    def download(self, target, mtype):
        c = self.conn.mav
        count = None
        for _ in range(6):
            c.mission_request_list_send(target, 1, mtype)
            msg = self.recv(["MISSION_COUNT"], target)
            if msg is not None and msg.mission_type == mtype:
                count = msg.count
                break
        if count is None:
            return None
        got = []
        retries = 0
        while len(got) < count and retries < 6:
            c.mission_request_int_send(target, 1, len(got), mtype)
            msg = self.recv(["MISSION_ITEM_INT"], target)
            if msg is None or msg.mission_type != mtype or msg.seq != len(got):
                retries += 1
                continue
            retries = 0
            got.append((msg.seq, msg.frame, msg.command, msg.param1, msg.x, msg.y, msg.z))
        c.mission_ack_send(target, 1, m.MAV_MISSION_ACCEPTED, mtype)
        return got if len(got) == count else None


def same(a, b):
    return a is not None and len(a) == len(b) and all(
        x[:3] == y[:3] and abs(x[3] - y[3]) < 1e-6 and x[4:6] == y[4:6] and abs(x[6] - y[6]) < 1e-4 for x, y in zip(a, b))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--target-system", type=int, required=True)
    ap.add_argument("--items", type=int, default=50)
    ap.add_argument("--polygons", type=int, default=3)
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--target-component", type=int, default=1)
    ap.add_argument("--connect", help="udpout:HOST:PORT instead of listening on a free port")
    ap.add_argument("--fence-only", metavar="LAT,LON;LAT,LON;...")
    a = ap.parse_args()
    if a.fence_only:
        conn = mavutil.mavlink_connection(a.connect, source_system=GCS_SYS, source_component=GCS_COMP)
        g = Gcs.__new__(Gcs)
        g.conn, g.deadline = conn, time.monotonic() + a.timeout
        verts = [tuple(float(v) for v in p.split(",")) for p in a.fence_only.split(";")]
        items = [(i, m.MAV_FRAME_GLOBAL_INT, m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, float(len(verts)),
                  int(round(la * 1e7)), int(round(lo * 1e7)), 0.0) for i, (la, lo) in enumerate(verts)]
        # A heartbeat first, so the bridge knows where to answer.
        conn.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE)
        ok = g.upload(a.target_system, m.MAV_MISSION_TYPE_FENCE, items, comp=a.target_component)
        print(json.dumps({"ok": bool(ok)}), flush=True)
        return 0 if ok else 1
    g = Gcs(a.timeout)
    print("PORT %d" % g.conn.port.getsockname()[1], flush=True)
    if g.recv(["HEARTBEAT"], a.target_system, step=a.timeout) is None:
        print(json.dumps({"ok": False, "error": "no heartbeat"}), flush=True)
        return 1
    mission, fence = mission_items(a.items), fence_items(a.polygons)
    up_m = g.upload(a.target_system, m.MAV_MISSION_TYPE_MISSION, mission)
    up_f = g.upload(a.target_system, m.MAV_MISSION_TYPE_FENCE, fence)
    down_m = g.download(a.target_system, m.MAV_MISSION_TYPE_MISSION)
    down_f = g.download(a.target_system, m.MAV_MISSION_TYPE_FENCE)
    ok = up_m and up_f and same(down_m, mission) and same(down_f, fence)
    print(json.dumps({"ok": bool(ok), "uploaded": [up_m, up_f], "mission": mission, "fence": fence,
                      "mission_back": down_m, "fence_back": down_f}), flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
