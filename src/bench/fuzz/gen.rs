//! Random inputs shared by the fuzz targets: raw frames (valid, truncated, corrupted, with a
//! valid checksum over a random payload), messages of every type of the common dialect, and
//! hostile but well-formed mission-protocol, command and heartbeat traffic.
//!
//! The dialect's table (which message ids exist and their CRC_EXTRA) is learned once through
//! our own decoder: a frame of an unknown id is counted `unknown_id`, and of the 256 possible
//! CRC_EXTRA bytes exactly one makes a known id's checksum pass. So this module speaks only
//! our codec's public interface and never the rust-mavlink crate (an invariant tidy checks).

use std::sync::OnceLock;
use std::time::Duration;

use num_traits::FromPrimitive;
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::mavlink::codec::{encode_v1, encode_v2, Decoder, Frame};
use crate::mavlink::dialect::{self, MavCmd, MavMissionResult, MavMissionType, MavResult};
use crate::mavlink::items::MissionItem;
use crate::mavlink::{Endpoint, MissionKind, Msg};

pub const STX_V1: u8 = 0xFE;
pub const STX_V2: u8 = 0xFD;
/// Longest frame the decoder may have to hold: v2 header 10 + payload 255 + crc 2 + signature 13.
pub const MAX_FRAME: usize = 280;

/// The message ids of the dialect and their CRC_EXTRA bytes, learned through the decoder.
#[derive(Debug)]
pub struct Dialect {
    pub messages: Vec<(u32, u8)>,
}

impl Dialect {
    /// The table, learned on first use (about 120,000 tiny decodes).
    pub fn get() -> &'static Dialect {
        static TABLE: OnceLock<Dialect> = OnceLock::new();
        TABLE.get_or_init(Dialect::learn)
    }

    fn learn() -> Dialect {
        let mut messages = Vec::new();
        // The common dialect's ids are below 2^16 (MAVLink 2 allows 24 bits; none are used).
        for id in 0..=u32::from(u16::MAX) {
            let mut d = Decoder::new();
            d.push(&frame_v2(1, 1, 0, id, &[0], 0));
            while d.next_frame().is_some() {}
            if d.stats().unknown_id > 0 {
                continue;
            }
            let extra = (0..=u8::MAX).find(|&extra| {
                let mut d = Decoder::new();
                d.push(&frame_v2(1, 1, 0, id, &[0], extra));
                while d.next_frame().is_some() {}
                d.stats().bad_crc == 0
            });
            if let Some(extra) = extra {
                messages.push((id, extra));
            }
        }
        Dialect { messages }
    }
}

/// MAVLink's checksum (CRC-16/MCRF4XX, the X.25 variant) over `bytes`, then `extra`.
pub fn crc(bytes: &[u8], extra: u8) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in bytes.iter().chain(std::iter::once(&extra)) {
        let mut tmp = b ^ (crc & 0xFF) as u8;
        tmp ^= tmp << 4;
        let t = u16::from(tmp);
        crc = (crc >> 8) ^ (t << 8) ^ (t << 3) ^ (t >> 4);
    }
    crc
}

/// An unsigned MAVLink 2 frame of id `msgid` with this payload (at most 255 bytes used) and a
/// checksum computed with `extra`.
pub fn frame_v2(
    system: u8,
    component: u8,
    seq: u8,
    msgid: u32,
    payload: &[u8],
    extra: u8,
) -> Vec<u8> {
    let payload = &payload[..payload.len().min(255)];
    let id = msgid.to_le_bytes();
    let mut f = vec![
        STX_V2,
        payload.len() as u8,
        0,
        0,
        seq,
        system,
        component,
        id[0],
        id[1],
        id[2],
    ];
    f.extend_from_slice(payload);
    let c = crc(&f[1..], extra);
    f.extend_from_slice(&c.to_le_bytes());
    f
}

/// The one frame a clean decoder makes of `bytes`, if any.
pub fn decode_one(bytes: &[u8]) -> Option<Frame> {
    let mut d = Decoder::new();
    d.push(bytes);
    d.next_frame()
}

/// What the decoder holds undecoded. The decoder offers no accessor, so this reads its derived
/// `Debug` output (`Decoder { buf: [..], .. }`); tests and the benchmark only.
pub fn pending_bytes(d: &Decoder) -> usize {
    let text = format!("{d:?}");
    let Some(start) = text.find("buf: [") else {
        return usize::MAX;
    };
    let rest = &text[start + 6..];
    let body = &rest[..rest.find(']').unwrap_or(rest.len())];
    if body.trim().is_empty() {
        0
    } else {
        body.split(',').count()
    }
}

/// Random bytes, `len` long, sometimes sprinkled with start markers.
pub fn junk(rng: &mut ChaCha8Rng, len: usize) -> Vec<u8> {
    let markers = rng.gen_bool(0.5);
    (0..len)
        .map(|_| {
            if markers && rng.gen_bool(0.1) {
                *[STX_V1, STX_V2].choose(rng).unwrap_or(&STX_V2)
            } else {
                rng.gen()
            }
        })
        .collect()
}

/// A payload of up to `max` bytes: random, mostly zero, or zero but a few bytes.
pub fn payload(rng: &mut ChaCha8Rng, max: usize) -> Vec<u8> {
    let len = rng.gen_range(0..=max);
    match rng.gen_range(0..3) {
        0 => (0..len).map(|_| rng.gen()).collect(),
        1 => (0..len)
            .map(|_| if rng.gen_bool(0.9) { 0 } else { rng.gen() })
            .collect(),
        _ => {
            let mut p = vec![0u8; len];
            for _ in 0..rng.gen_range(0..4) {
                if len > 0 {
                    let k = rng.gen_range(0..len);
                    p[k] = rng.gen();
                }
            }
            p
        }
    }
}

/// A frame with a valid checksum for a random known id over a random payload: (id, frame).
pub fn valid_crc_frame(rng: &mut ChaCha8Rng) -> (u32, Vec<u8>) {
    let table = &Dialect::get().messages;
    let &(id, extra) = table.choose(rng).unwrap_or(&(0, 50));
    let max = *[8usize, 64, 255].choose(rng).unwrap_or(&64);
    let p = payload(rng, max);
    (id, frame_v2(rng.gen(), rng.gen(), rng.gen(), id, &p, extra))
}

/// A message of any type of the dialect with random field values (random payload bytes that
/// the dialect accepts; a heartbeat when eight tries all hit an out-of-range enum value).
pub fn any_message(rng: &mut ChaCha8Rng) -> Msg {
    for _ in 0..8 {
        let (_, f) = valid_crc_frame(rng);
        if let Some(frame) = decode_one(&f) {
            return frame.msg;
        }
    }
    heartbeat(rng)
}

/// A valid frame of a random message, MAVLink 2 or (for ids below 256) MAVLink 1.
pub fn valid_frame(rng: &mut ChaCha8Rng) -> (Msg, Vec<u8>) {
    let msg = any_message(rng);
    let (sys, comp, seq) = (rng.gen(), rng.gen(), rng.gen());
    let v2 = encode_v2(sys, comp, seq, &msg);
    // Byte 7 is the low byte of the id; 8 and 9 are zero for ids below 256.
    let small_id = v2.len() > 9 && v2[8] == 0 && v2[9] == 0;
    if small_id && rng.gen_bool(0.3) {
        (msg.clone(), encode_v1(sys, comp, seq, &msg))
    } else {
        (msg, v2)
    }
}

/// A float a hostile sender might put anywhere: NaN, infinities, extremes, or ordinary.
pub fn hostile_f32(rng: &mut ChaCha8Rng) -> f32 {
    match rng.gen_range(0..10) {
        0 => f32::NAN,
        1 => f32::INFINITY,
        2 => f32::NEG_INFINITY,
        3 => *[
            0.0,
            -0.0,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
            f32::EPSILON,
        ]
        .choose(rng)
        .unwrap_or(&0.0),
        4 => f32::from_bits(rng.gen()),
        _ => rng.gen_range(-1000.0..1000.0),
    }
}

/// A latitude or longitude in degE7: in range near the test area, out of range, or any i32.
pub fn hostile_e7(rng: &mut ChaCha8Rng, near: i32) -> i32 {
    match rng.gen_range(0..6) {
        0 => rng.gen(),
        1 => *[
            900_000_001,
            -900_000_001,
            1_800_000_001,
            i32::MAX,
            i32::MIN,
            0,
        ]
        .choose(rng)
        .unwrap_or(&0),
        _ => near.saturating_add(rng.gen_range(-20_000..20_000)),
    }
}

/// Commands that mission and fence items carry, plus now and then any command of the dialect.
const ITEM_COMMANDS: [u16; 12] = [16, 17, 19, 20, 21, 22, 93, 178, 5000, 5001, 5002, 5003];
/// Frames items use (global, relative, terrain, their INT forms, mission).
const ITEM_FRAMES: [u8; 7] = [0, 2, 3, 5, 6, 10, 11];

/// A mission item that encodes (its command and frame are in the dialect), hostile in content.
pub fn item(rng: &mut ChaCha8Rng, seq: u16, near: (i32, i32)) -> MissionItem {
    let command = if rng.gen_bool(0.9) {
        *ITEM_COMMANDS.choose(rng).unwrap_or(&16)
    } else {
        let c: u16 = rng.gen();
        if MavCmd::from_u16(c).is_some() {
            c
        } else {
            16
        }
    };
    let (lat, lon) = near;
    MissionItem {
        seq,
        frame: *ITEM_FRAMES.choose(rng).unwrap_or(&6),
        command,
        current: rng.gen_range(0..3),
        autocontinue: rng.gen_range(0..3),
        param1: if rng.gen_bool(0.5) {
            rng.gen_range(0.0..20.0_f32).floor()
        } else {
            hostile_f32(rng)
        },
        param2: hostile_f32(rng),
        param3: hostile_f32(rng),
        param4: hostile_f32(rng),
        x: hostile_e7(rng, lat),
        y: hostile_e7(rng, lon),
        z: if rng.gen_bool(0.7) {
            rng.gen_range(0.0..100.0)
        } else {
            hostile_f32(rng)
        },
    }
}

/// The same items, field by field as bits (NaN equals NaN here, unlike `==`).
pub fn same_items(a: &[MissionItem], b: &[MissionItem]) -> bool {
    let bits = |it: &MissionItem| {
        (
            (
                it.seq,
                it.frame,
                it.command,
                it.current,
                it.autocontinue,
                it.x,
                it.y,
            ),
            [it.param1, it.param2, it.param3, it.param4, it.z].map(f32::to_bits),
        )
    };
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| bits(x) == bits(y))
}

/// Who a message says it is for: usually `to`, sometimes broadcast, sometimes someone else.
fn addressed(rng: &mut ChaCha8Rng, to: Endpoint) -> (u8, u8) {
    match rng.gen_range(0..10) {
        0 => (0, 0),
        1 => (rng.gen(), rng.gen()),
        2 => (to.system, rng.gen()),
        _ => (to.system, to.component),
    }
}

/// Usually the plan type in play, sometimes another one or MAV_MISSION_TYPE_ALL.
fn mission_type(rng: &mut ChaCha8Rng, kind: MissionKind) -> MavMissionType {
    if rng.gen_bool(0.85) {
        return kind.to_mav();
    }
    let t = *[0u8, 1, 2, 255].choose(rng).unwrap_or(&0);
    MavMissionType::from_u8(t).unwrap_or(kind.to_mav())
}

/// Any MAV_MISSION_RESULT, ACCEPTED half the time.
pub fn mission_result(rng: &mut ChaCha8Rng) -> MavMissionResult {
    if rng.gen_bool(0.5) {
        return MavMissionResult::MAV_MISSION_ACCEPTED;
    }
    MavMissionResult::from_u8(rng.gen_range(0..16)).unwrap_or(MavMissionResult::MAV_MISSION_ERROR)
}

/// A seq near `hint` (the one a correct peer would use), or an extreme one.
fn seq_near(rng: &mut ChaCha8Rng, hint: u16) -> u16 {
    match rng.gen_range(0..8) {
        0 => rng.gen(),
        1 => *[0, u16::MAX, u16::MAX - 1].choose(rng).unwrap_or(&0),
        2 => hint.wrapping_sub(1),
        3 => hint.wrapping_add(1),
        _ => hint,
    }
}

/// What a peer's mission-protocol traffic is about: who it is for, the plan type, the seq and
/// count a correct peer would send next, and where positions are.
#[derive(Debug, Clone, Copy)]
pub struct MissionTalk {
    pub to: Endpoint,
    pub kind: MissionKind,
    pub seq: u16,
    pub count: u16,
    pub near: (i32, i32),
}

/// One mission-protocol message of any kind, well-formed but possibly hostile: counts up to
/// 65535, seqs out of range or repeated, any result, wrong addressing or plan type.
#[allow(deprecated)] // MISSION_REQUEST: still sent by ArduPilot, so it must be fuzzed too
pub fn mission_message(rng: &mut ChaCha8Rng, talk: MissionTalk) -> Msg {
    let (target_system, target_component) = addressed(rng, talk.to);
    let mission_type = mission_type(rng, talk.kind);
    let seq = seq_near(rng, talk.seq);
    match rng.gen_range(0..8) {
        0 => Msg::MISSION_COUNT(dialect::MISSION_COUNT_DATA {
            count: seq_near(rng, talk.count),
            target_system,
            target_component,
            mission_type,
            opaque_id: rng.gen(),
        }),
        1 => Msg::MISSION_REQUEST(dialect::MISSION_REQUEST_DATA {
            seq,
            target_system,
            target_component,
            mission_type,
        }),
        2 | 3 => Msg::MISSION_REQUEST_INT(dialect::MISSION_REQUEST_INT_DATA {
            seq,
            target_system,
            target_component,
            mission_type,
        }),
        4 => Msg::MISSION_ACK(dialect::MISSION_ACK_DATA {
            target_system,
            target_component,
            mavtype: mission_result(rng),
            mission_type,
            opaque_id: rng.gen(),
        }),
        5 => Msg::MISSION_REQUEST_LIST(dialect::MISSION_REQUEST_LIST_DATA {
            target_system,
            target_component,
            mission_type,
        }),
        6 if rng.gen_bool(0.3) => Msg::MISSION_CLEAR_ALL(dialect::MISSION_CLEAR_ALL_DATA {
            target_system,
            target_component,
            mission_type,
        }),
        _ => {
            let it = item(rng, seq, talk.near);
            match it.to_msg(Endpoint::new(target_system, target_component), talk.kind) {
                Some(Msg::MISSION_ITEM_INT(mut d)) => {
                    d.mission_type = mission_type;
                    Msg::MISSION_ITEM_INT(d)
                }
                _ => any_message(rng),
            }
        }
    }
}

/// A vehicle's (or a ground station's) HEARTBEAT with random type, autopilot and armed flag.
pub fn heartbeat(rng: &mut ChaCha8Rng) -> Msg {
    let mavtype = if rng.gen_bool(0.2) {
        dialect::MavType::MAV_TYPE_GCS
    } else {
        dialect::MavType::from_u8(rng.gen_range(0..40))
            .unwrap_or(dialect::MavType::MAV_TYPE_QUADROTOR)
    };
    let autopilot = *[0u8, 3, 8, 12, rng.gen_range(0..20)]
        .choose(rng)
        .unwrap_or(&3);
    Msg::HEARTBEAT(dialect::HEARTBEAT_DATA {
        custom_mode: rng.gen(),
        mavtype,
        autopilot: dialect::MavAutopilot::from_u8(autopilot)
            .unwrap_or(dialect::MavAutopilot::MAV_AUTOPILOT_GENERIC),
        base_mode: dialect::MavModeFlag::from_bits_truncate(rng.gen()),
        system_status: dialect::MavState::from_u8(rng.gen_range(0..9))
            .unwrap_or(dialect::MavState::MAV_STATE_STANDBY),
        mavlink_version: 3,
    })
}

/// A COMMAND_ACK for `command` (or another one), from anyone to `to` (or someone else).
pub fn command_ack(rng: &mut ChaCha8Rng, command: MavCmd, to: Endpoint) -> Msg {
    let command = if rng.gen_bool(0.7) {
        command
    } else {
        MavCmd::from_u16(rng.gen_range(0..600)).unwrap_or(MavCmd::MAV_CMD_NAV_WAYPOINT)
    };
    let (target_system, target_component) = addressed(rng, to);
    Msg::COMMAND_ACK(dialect::COMMAND_ACK_DATA {
        command,
        result: MavResult::from_u8(rng.gen_range(0..10)).unwrap_or(MavResult::MAV_RESULT_ACCEPTED),
        progress: rng.gen(),
        result_param2: rng.gen(),
        target_system,
        target_component,
    })
}

/// A pause before the next input: none, a few milliseconds, about a protocol step, or long.
pub fn pause(rng: &mut ChaCha8Rng) -> Duration {
    match rng.gen_range(0..8) {
        0 => Duration::ZERO,
        1..=4 => Duration::from_millis(rng.gen_range(1..100)),
        5 | 6 => Duration::from_millis(rng.gen_range(100..3_000)),
        _ => Duration::from_secs(rng.gen_range(3..120)),
    }
}
