"""The mission server of the pymavlink simulated vehicle (sitl/vehicle.py): uploads, downloads
and clears of MISSION, FENCE and RALLY plans, by the rules of the vehicle's flavour. Written
independently of the Rust server (src/mavlink/server.rs), from the same sources:

- spec (generic): a wrong item is re-requested; another sender's MISSION_COUNT is DENIED;
  requests repeated every 1.5 s, 5 times, then OPERATION_CANCELLED; plans replaced whole.
- ardupilot (ArduPilot's MissionItemProtocol.cpp): a transfer per plan type; a wrong-seq item
  gets MISSION_ACK(INVALID_SEQUENCE) and the upload goes on; another sender's item DENIED; a
  download (REQUEST_LIST, REQUEST_INT) of the type being uploaded DENIED; fence and rally
  transfers over MAVLink 1 get UNSUPPORTED and "Need mavlink2 for item transfer"; a count above
  capacity NO_SPACE and "Only N items are supported"; missions written item by item as they
  arrive (not atomic: truncated to the new count at MISSION_COUNT), fences only when complete;
  a clear during an upload of its type, or of the mission flying in AUTO, ERROR; requests
  every 1 s, OPERATION_CANCELLED 8 s after the last item ("Fence upload timeout" for fences);
  a ground station's cancel is not understood; no opaque ids.
- px4 (PX4's mavlink_mission.cpp): one transfer at a time; a MISSION_COUNT during an upload
  re-requests item 0 if none came yet, else gets ERROR (sent to the upload's partner) and
  "WPM: REJ. CMD: Busy"; a wrong-seq item ignored; a download request during an upload ignored
  with "Mission download request ignored, already active"; a clear then ignored with "WPM: IGN
  CLEAR CMD: Busy"; requests every 250 ms, the upload dropped 5 s after the last item with
  "Operation timeout" and no MISSION_ACK; a cancel ends the upload; plan ids are CRC32s.

Plan ids (MISSION_ACK/MISSION_COUNT opaque_id, MISSION_CURRENT mission_id...) are extension
fields pymavlink 2.4.50's common dialect predates: they are packed after the fields it knows
(`with_extension`), as the MAVLink 2 wire format appends extensions.
"""
import struct
import time
import zlib

from pymavlink import mavutil

from flavours import AUTO, Item

mavutil.set_dialect("common")
m = mavutil.mavlink

MISSION, FENCE, RALLY = m.MAV_MISSION_TYPE_MISSION, m.MAV_MISSION_TYPE_FENCE, m.MAV_MISSION_TYPE_RALLY


def plan_crc32(items):
    """CRC32 (zlib's) chained over each item's command, frame, autocontinue, param1-4, x, y, z,
    little-endian: the plan id PX4 reports; 0 for no plan (the Rust `plan_crc32` alike)."""
    crc = 0
    for it in items:
        crc = zlib.crc32(struct.pack("<HBBffffiif", it.command, it.frame, it.autocontinue, it.param1,
                                     it.param2, it.param3, it.param4, it.x, it.y, it.z), crc)
    return crc


def with_extension(msg, fmt, *values):
    """`msg` packed with extension fields pymavlink's dialect lacks, appended after the ones it
    knows (MAVLink 2 strips the trailing zeros)."""
    known = msg.unpacker.pack(*(getattr(msg, f) for f in msg.ordered_fieldnames))

    def pack(mav, force_mavlink1=False):
        return msg._pack(mav, msg.crc_extra, known + struct.pack(fmt, *values), force_mavlink1=force_mavlink1)
    msg.pack = pack
    return msg


def ack(src, result, mtype, opaque_id=0):
    return with_extension(m.MAVLink_mission_ack_message(src[0], src[1], result, mtype), "<I", opaque_id)


def is_mavlink1(msg):
    buf = msg.get_msgbuf()
    return bool(buf) and buf[0] == 0xFE


class MissionServer:
    """The vehicle's plans live in `v.plans` (the flavours read them); this holds the
    transfers. `v` gives send(), status(), flavour, mode, flying_mission()."""

    def __init__(self, v):
        self.v = v
        self.f = v.flavour
        self.rx = None  # upload in progress: dict(src, type, count, items, asked, heard, retries)
        self.last_done = None
        self.ids = {MISSION: 0, FENCE: 0, RALLY: 0}

    # --- dispatch ----------------------------------------------------------------------
    def handle(self, src, msg):
        """Handles a mission-protocol message; False for any other message."""
        t = msg.get_type()
        if t not in ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT",
                     "MISSION_REQUEST", "MISSION_CLEAR_ALL", "MISSION_ACK"):
            return False
        mtype = msg.mission_type
        if (self.f.protocol == "ardupilot" and mtype in (FENCE, RALLY) and is_mavlink1(msg)
                and t in ("MISSION_COUNT", "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST")):
            self.v.status(m.MAV_SEVERITY_WARNING, "Need mavlink2 for item transfer")
            self.v.send(ack(src, m.MAV_MISSION_UNSUPPORTED, mtype))
            return True
        if t == "MISSION_COUNT":
            self.on_count(src, mtype, msg.count)
        elif t == "MISSION_ITEM_INT":
            self.on_item(src, msg)
        elif t == "MISSION_REQUEST_LIST":
            self.on_list(src, mtype)
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if t == "MISSION_REQUEST_INT" and self.f.protocol == "ardupilot" and self.receiving(mtype):
                self.v.send(ack(src, m.MAV_MISSION_DENIED, mtype))
            else:
                self.serve(src, mtype, msg.seq)
        elif t == "MISSION_CLEAR_ALL":
            self.on_clear(src, mtype)
        elif msg.type == m.MAV_MISSION_OPERATION_CANCELLED and self.f.protocol != "ardupilot":
            if self.rx and self.rx["src"] == src:
                self.rx = None
        return True

    def receiving(self, mtype=None):
        return self.rx is not None and (mtype is None or self.rx["type"] == mtype)

    # --- uploads -----------------------------------------------------------------------
    def on_count(self, src, mtype, count):
        rx = self.rx
        if rx and self.f.protocol == "px4":
            # GETLIST: our request 0 may have been lost; once items came, busy.
            if rx["items"]:
                self.v.status(m.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy")
                self.v.send(ack(rx["src"], m.MAV_MISSION_ERROR, rx["type"]))
            else:
                self.request(rx["src"], rx["type"], 0)
            return
        if rx and rx["src"] != src and (self.f.protocol != "ardupilot" or rx["type"] == mtype):
            self.v.send(ack(src, m.MAV_MISSION_DENIED, mtype))
            return
        refusal = self.f.refuse_upload(self.v)
        if refusal is not None:
            self.v.send(ack(src, refusal, mtype))
            return
        capacity = self.f.capacity[mtype] if mtype in (MISSION, FENCE, RALLY) else 0
        if count > capacity:
            self.v.send(ack(src, m.MAV_MISSION_NO_SPACE, mtype))
            if self.f.protocol == "ardupilot":
                self.v.status(m.MAV_SEVERITY_WARNING, "Only %d items are supported" % capacity)
            return
        self.rx = None
        self.last_done = None
        if self.written_as_received(mtype):
            del self.v.plans[mtype][count:]  # AP_Mission::truncate at MISSION_COUNT
        if count == 0:
            self.complete(src, mtype, [])
            return
        now = time.monotonic()
        self.rx = dict(src=src, type=mtype, count=count, items=[], asked=now, heard=now, retries=0)
        self.request(src, mtype, 0)

    def written_as_received(self, mtype):
        return self.f.protocol == "ardupilot" and mtype == MISSION

    def request(self, src, mtype, seq):
        self.v.send(self.f.request(src, mtype, seq))

    def on_item(self, src, msg):
        rx, mtype = self.rx, msg.mission_type
        if not rx or rx["src"] != src or rx["type"] != mtype:
            if self.f.protocol == "ardupilot" and rx and rx["type"] == mtype:
                wrong = msg.seq != len(rx["items"])
                self.v.send(ack(src, m.MAV_MISSION_INVALID_SEQUENCE if wrong else m.MAV_MISSION_DENIED, mtype))
                return
            if self.last_done and self.last_done == (src, mtype, msg.seq + 1):
                self.v.send(ack(src, m.MAV_MISSION_ACCEPTED, mtype, self.ids.get(mtype, 0)))
            return
        now = time.monotonic()
        if self.f.protocol == "px4":
            rx["heard"] = now
        expected = len(rx["items"])
        if msg.seq != expected:
            if self.f.protocol == "spec":
                self.request(src, mtype, expected)
            elif self.f.protocol == "ardupilot":
                self.v.send(ack(src, m.MAV_MISSION_INVALID_SEQUENCE, mtype))
            return  # px4 ignores it
        item = Item.from_msg(msg)
        refusal = self.f.check_item(mtype, item)
        if refusal is not None:
            self.rx = None
            self.refuse(src, mtype, refusal)
            return
        if self.written_as_received(mtype):
            plan, stored = self.v.plans[mtype], self.f.store(mtype, [item])[0]
            if msg.seq < len(plan):
                plan[msg.seq] = stored
            else:
                plan.append(stored)
        rx["items"].append(item)
        rx["retries"], rx["heard"], rx["asked"] = 0, now, now
        if len(rx["items"]) == rx["count"]:
            self.rx = None
            self.complete(src, mtype, rx["items"])
        else:
            self.request(src, mtype, expected + 1)

    def complete(self, src, mtype, items):
        """A complete upload: checked whole, stored by the flavour's rules, acknowledged."""
        refusal = self.f.check_plan(mtype, items)
        if refusal is not None:
            self.refuse(src, mtype, refusal)
            return
        self.ids[mtype] = plan_crc32(items) if self.f.plan_ids else 0
        self.last_done = (src, mtype, len(items))
        self.v.plans[mtype] = self.f.store(mtype, items)
        self.v.send(ack(src, m.MAV_MISSION_ACCEPTED, mtype, self.ids[mtype]))
        self.v.plan_changed(mtype)

    def refuse(self, src, mtype, refusal):
        result, texts = refusal
        for severity, text in texts:
            self.v.status(severity, text)
        self.v.send(ack(src, result, mtype))

    def tick(self, now):
        rx = self.rx
        if not rx:
            return
        by, resend, limit = self.f.timing
        if by == "retries":  # `limit` re-requests `resend` s apart
            if now < rx["asked"] + resend:
                return
            if rx["retries"] >= limit:
                self.give_up(rx)
                return
        else:  # "silence": re-requests `resend` s apart until `limit` s after the last item
            if now >= rx["heard"] + limit:
                self.give_up(rx)
                return
            if now < rx["asked"] + resend:
                return
        rx["retries"] += 1
        rx["asked"] = now
        self.request(rx["src"], rx["type"], len(rx["items"]))

    def give_up(self, rx):
        self.rx = None
        if self.f.protocol == "px4":
            self.v.status(m.MAV_SEVERITY_CRITICAL, "Operation timeout")
            return
        if self.f.protocol == "ardupilot" and rx["type"] == FENCE:
            self.v.status(m.MAV_SEVERITY_WARNING, "Fence upload timeout")
        self.v.send(ack(rx["src"], m.MAV_MISSION_OPERATION_CANCELLED, rx["type"]))

    # --- downloads and clears ----------------------------------------------------------
    def on_list(self, src, mtype):
        if self.f.protocol == "ardupilot" and self.receiving(mtype):
            self.v.send(ack(src, m.MAV_MISSION_DENIED, mtype))
            return
        if self.f.protocol == "px4" and self.receiving():
            self.v.status(m.MAV_SEVERITY_INFO, "Mission download request ignored, already active")
            return
        items = self.v.plans.get(mtype, [])
        count = m.MAVLink_mission_count_message(src[0], src[1], len(items), mtype)
        self.v.send(with_extension(count, "<I", self.ids.get(mtype, 0)))

    def serve(self, src, mtype, seq):
        items = self.v.plans.get(mtype, [])
        if seq >= len(items):
            self.v.send(ack(src, m.MAV_MISSION_INVALID_SEQUENCE, mtype))
            return
        it = self.f.read_back(self.v, mtype, seq, items[seq])
        self.v.send(m.MAVLink_mission_item_int_message(
            src[0], src[1], seq, it.frame, it.command, it.current, it.autocontinue,
            it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, mtype))

    def on_clear(self, src, mtype):
        kinds = list(self.v.plans) if mtype == m.MAV_MISSION_TYPE_ALL else [mtype]
        if self.f.protocol == "ardupilot":
            running = self.v.mode == AUTO and self.v.flying_mission()
            if any(self.receiving(k) for k in kinds) or (MISSION in kinds and running):
                self.v.send(ack(src, m.MAV_MISSION_ERROR, mtype))
                return
        if self.f.protocol == "px4" and self.receiving():
            self.v.status(m.MAV_SEVERITY_CRITICAL, "WPM: IGN CLEAR CMD: Busy")
            return
        for k in kinds:
            self.v.plans[k] = []
            self.ids[k] = 0
        self.v.send(ack(src, m.MAV_MISSION_ACCEPTED, mtype))
        for k in kinds:
            self.v.plan_changed(k)
