"""ArduPilot's MAVLink 2 signing for the simulated vehicle (`GCS_Signing.cpp`, research notes
section 5), on pymavlink's own signing, written apart from the Rust simulator's `sim::signing`:

- SETUP_SIGNING (to this vehicle or broadcast) stores its key and initial timestamp and turns
  signing on at once; an all-zero key with timestamp 0 turns it off. --signing-key stores a key
  before boot (signing from the start, the timestamp going on from the wall clock, as a vehicle
  that saves its timestamp every 30 s does).
- While on, every frame sent is signed with the link's channel as link id; the timestamp grows
  by one per frame (pymavlink), follows the newest valid one received (pymavlink), and jumps to
  GPS time once the vehicle has a position (`update_signing_timestamp`).
- Unsigned or badly signed frames are taken only on channel 0 (assumed secure: USB, SITL's
  serial0) or when they are RADIO_STATUS or RADIO; replays are refused on every channel.
- A frame's signature is checked before its timestamp, and only a valid one moves its stream's
  timestamp, as in the C library ArduPilot uses (`mavlink_signature_check`, mavlink_helpers.h).
  pymavlink records the timestamp first: a badly signed frame would then make a validly signed
  one with the same or an older timestamp (another sender, or the same 10 us tick) a replay.
- The PX4 flavour ignores SETUP_SIGNING (the research notes record no signing of PX4's).
"""
import hashlib
import time

EPOCH_2015 = 1420070400
RADIO_STATUS, RADIO = 109, 166


def signature_matches(key, msgbuf):
    """Whether a signed frame's 48-bit signature is SHA-256(key + the frame up to it)."""
    return hashlib.sha256(bytes(key) + bytes(msgbuf[:-6])).digest()[:6] == bytes(msgbuf[-6:])


def check_signature_first(mav, msgbuf, src_system, src_component):
    """pymavlink's check (replay rules, stream and own timestamps) for a valid signature only."""
    if not signature_matches(mav.signing.secret_key, msgbuf):
        return False
    return type(mav).check_signature(mav, msgbuf, src_system, src_component)


def now_timestamp():
    """The wall clock in signing units (10 microseconds since 2015-01-01)."""
    return int((time.time() - EPOCH_2015) * 100000)


class LinkSigning:
    def __init__(self, conn, channel, stored_key, takes_setup):
        self.conn = conn
        self.channel = channel
        self.takes_setup = takes_setup
        if stored_key is not None:
            self.activate(stored_key, now_timestamp())

    def accept_unsigned(self, _mav, msg_id):
        return self.channel == 0 or msg_id in (RADIO_STATUS, RADIO)

    def activate(self, key, timestamp):
        self.conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=self.accept_unsigned,
                                initial_timestamp=timestamp, link_id=self.channel)
        mav = self.conn.mav
        mav.check_signature = lambda msgbuf, sys_id, comp_id: check_signature_first(mav, msgbuf, sys_id, comp_id)

    def is_on(self):
        return self.conn.mav.signing.sign_outgoing

    def setup(self, msg):
        """A SETUP_SIGNING addressed to the vehicle."""
        if not self.takes_setup:
            return
        key = bytes(msg.secret_key)
        if msg.initial_timestamp == 0 and not any(key):
            self.conn.disable_signing()
        else:
            self.activate(key, msg.initial_timestamp)

    def tick(self, gps_ready):
        if self.is_on() and gps_ready:
            s = self.conn.mav.signing
            s.timestamp = max(s.timestamp, now_timestamp())
