//! A sans-IO MAVLink frame codec over rust-mavlink's message definitions: bytes in, frames out,
//! with every malformed frame, bad checksum and unknown message id counted and skipped. Used
//! for datagrams and for byte streams alike (TCP, serial), fed in arbitrary chunks.

use mavlink::{calculate_crc, MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message};

use super::Msg;

const STX_V1: u8 = 0xFE;
const STX_V2: u8 = 0xFD;
const IFLAG_SIGNED: u8 = 0x01;
const SIGNATURE_LEN: usize = 13;
/// Longest frame: v2 header 10 + payload 255 + crc 2 + signature 13.
const MAX_FRAME: usize = 280;

/// A decoded frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub system: u8,
    pub component: u8,
    pub sequence: u8,
    pub version: MavlinkVersion,
    pub msg: Msg,
    /// The MAVLink 2 signature, when the frame is signed (checked by `signing::Verifier`).
    pub signature: Option<FrameSignature>,
}

/// What a signed frame carries for its signature to be checked.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameSignature {
    pub link_id: u8,
    /// 10 µs units since 2015-01-01 (48 bits).
    pub timestamp: u64,
    /// The 6-byte signature.
    pub value: [u8; 6],
    /// The bytes the signature covers: the frame from its start marker to the timestamp.
    pub signed_part: Vec<u8>,
}

/// What the decoder skipped, for diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeStats {
    pub frames: u64,
    pub bad_crc: u64,
    pub unknown_id: u64,
    /// Payloads the dialect rejected (e.g. an enum value out of range) and unsupported flags.
    pub malformed: u64,
    /// Bytes skipped while looking for a start marker.
    pub junk_bytes: u64,
}

impl DecodeStats {
    /// Adds what a decoder counted between two of its snapshots (several decoders, one total).
    pub fn add_progress(&mut self, before: DecodeStats, after: DecodeStats) {
        self.frames += after.frames - before.frames;
        self.bad_crc += after.bad_crc - before.bad_crc;
        self.unknown_id += after.unknown_id - before.unknown_id;
        self.malformed += after.malformed - before.malformed;
        self.junk_bytes += after.junk_bytes - before.junk_bytes;
    }
}

/// Incremental decoder: `push` bytes, then take frames with `next_frame`.
///
/// Bytes arrive in any chunks, with junk between frames; each whole frame comes out once:
///
/// ```
/// use mavfleet::mavlink::codec::{encode_v2, Decoder};
/// use mavfleet::mavlink::{dialect, heartbeat::gcs_heartbeat, MavlinkVersion, Msg};
///
/// let ping = Msg::PARAM_REQUEST_LIST(dialect::PARAM_REQUEST_LIST_DATA {
///     target_system: 1,
///     target_component: 1,
/// });
/// let mut bytes = vec![0x00, 0x42]; // line noise before the first start marker
/// bytes.extend(encode_v2(245, 190, 7, &gcs_heartbeat()));
/// bytes.extend(encode_v2(245, 190, 8, &ping));
///
/// let mut decoder = Decoder::new();
/// let mut frames = Vec::new();
/// for chunk in bytes.chunks(5) {
///     decoder.push(chunk);
///     while let Some(frame) = decoder.next_frame() {
///         frames.push(frame);
///     }
/// }
/// assert_eq!(frames.len(), 2);
/// assert_eq!((frames[0].system, frames[0].component), (245, 190));
/// assert_eq!(frames[0].version, MavlinkVersion::V2);
/// assert_eq!(frames[0].msg, gcs_heartbeat());
/// assert_eq!((frames[1].sequence, &frames[1].msg), (8, &ping));
/// assert_eq!(decoder.stats().frames, 2);
/// assert_eq!(decoder.stats().junk_bytes, 2);
/// ```
#[derive(Debug, Default)]
pub struct Decoder {
    buf: Vec<u8>,
    stats: DecodeStats,
}

// A decoded frame is moved out at once; boxing it would allocate per frame.
#[allow(clippy::large_enum_variant)]
enum Step {
    Frame(Frame, usize),
    /// Not a frame at offset 0: skip this many bytes.
    Skip(usize),
    NeedMore,
}

impl Decoder {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    pub fn stats(&self) -> DecodeStats {
        self.stats
    }

    /// The next complete, valid frame, skipping (and counting) anything else.
    pub fn next_frame(&mut self) -> Option<Frame> {
        loop {
            let start = self.buf.iter().position(|&b| b == STX_V1 || b == STX_V2);
            match start {
                None => {
                    self.stats.junk_bytes += self.buf.len() as u64;
                    self.buf.clear();
                    return None;
                }
                Some(s) if s > 0 => {
                    self.stats.junk_bytes += s as u64;
                    self.buf.drain(..s);
                }
                Some(_) => {}
            }
            match self.try_frame() {
                Step::Frame(f, len) => {
                    self.buf.drain(..len);
                    self.stats.frames += 1;
                    return Some(f);
                }
                // Resynchronise one byte on: a marker inside a bad frame may start a good one.
                Step::Skip(n) => {
                    self.buf.drain(..n);
                }
                Step::NeedMore => return None,
            }
        }
    }

    fn try_frame(&mut self) -> Step {
        let b = &self.buf;
        let (version, header_len) = if b[0] == STX_V2 {
            (MavlinkVersion::V2, 10)
        } else {
            (MavlinkVersion::V1, 6)
        };
        if b.len() < header_len {
            return Step::NeedMore;
        }
        let payload_len = b[1] as usize;
        let (flags, seq, sys, comp, msgid) = match version {
            MavlinkVersion::V2 => (
                b[2],
                b[4],
                b[5],
                b[6],
                u32::from_le_bytes([b[7], b[8], b[9], 0]),
            ),
            MavlinkVersion::V1 => (0, b[2], b[3], b[4], u32::from(b[5])),
        };
        let signed = flags & IFLAG_SIGNED != 0;
        let total = header_len + payload_len + 2 + if signed { SIGNATURE_LEN } else { 0 };
        if total > MAX_FRAME {
            self.stats.malformed += 1;
            return Step::Skip(1);
        }
        if b.len() < total {
            return Step::NeedMore;
        }
        let known = Msg::default_message_from_id(msgid).is_some();
        let crc_end = header_len + payload_len;
        let crc = u16::from_le_bytes([b[crc_end], b[crc_end + 1]]);
        let extra = Msg::extra_crc(msgid);
        if !known {
            // Without the CRC_EXTRA of an unknown message its checksum cannot be checked; skip
            // the whole frame so its payload is not searched for markers.
            self.stats.unknown_id += 1;
            return Step::Skip(total);
        }
        if calculate_crc(&b[1..crc_end], extra) != crc {
            self.stats.bad_crc += 1;
            return Step::Skip(1);
        }
        if flags & !IFLAG_SIGNED != 0 {
            // Incompatibility flags we do not implement (e.g. 32-bit system ids).
            self.stats.malformed += 1;
            return Step::Skip(total);
        }
        let signature = signed.then(|| {
            let s = crc_end + 2;
            let mut ts = [0u8; 8];
            ts[..6].copy_from_slice(&b[s + 1..s + 7]);
            let mut value = [0u8; 6];
            value.copy_from_slice(&b[s + 7..total]);
            FrameSignature {
                link_id: b[s],
                timestamp: u64::from_le_bytes(ts),
                value,
                signed_part: b[..s + 7].to_vec(),
            }
        });
        match Msg::parse(version, msgid, &b[header_len..crc_end]) {
            Ok(msg) => Step::Frame(
                Frame {
                    system: sys,
                    component: comp,
                    sequence: seq,
                    version,
                    msg,
                    signature,
                },
                total,
            ),
            Err(_) => {
                self.stats.malformed += 1;
                Step::Skip(total)
            }
        }
    }
}

/// Serialises one MAVLink 2 frame.
pub fn encode_v2(system: u8, component: u8, sequence: u8, msg: &Msg) -> Vec<u8> {
    let mut raw = MAVLinkV2MessageRaw::new();
    raw.serialize_message(
        MavHeader {
            system_id: u32::from(system),
            component_id: component,
            sequence,
        },
        msg,
    );
    raw.raw_bytes().to_vec()
}

/// Serialises one MAVLink 1 frame (for tests of v1 input and for v1-only peers).
pub fn encode_v1(system: u8, component: u8, sequence: u8, msg: &Msg) -> Vec<u8> {
    let mut raw = mavlink::MAVLinkV1MessageRaw::new();
    raw.serialize_message(
        MavHeader {
            system_id: u32::from(system),
            component_id: component,
            sequence,
        },
        msg,
    );
    raw.raw_bytes().to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::dialect;

    fn heartbeat() -> Msg {
        Msg::HEARTBEAT(dialect::HEARTBEAT_DATA {
            custom_mode: 4,
            mavtype: dialect::MavType::MAV_TYPE_QUADROTOR,
            autopilot: dialect::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: dialect::MavModeFlag::empty(),
            system_status: dialect::MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    #[test]
    fn decodes_frames_fed_in_every_chunk_size() {
        let mut bytes = encode_v2(7, 1, 0, &heartbeat());
        bytes.extend(encode_v1(8, 1, 1, &heartbeat()));
        bytes.extend(encode_v2(9, 1, 2, &heartbeat()));
        for chunk in 1..=bytes.len() {
            let mut d = Decoder::new();
            let mut got = Vec::new();
            for c in bytes.chunks(chunk) {
                d.push(c);
                while let Some(f) = d.next_frame() {
                    got.push((f.system, f.version));
                }
            }
            assert_eq!(
                got,
                vec![
                    (7, MavlinkVersion::V2),
                    (8, MavlinkVersion::V1),
                    (9, MavlinkVersion::V2)
                ],
                "chunk {chunk}"
            );
        }
    }

    #[test]
    fn bad_crc_unknown_ids_and_junk_are_counted_and_skipped() {
        let good = encode_v2(1, 1, 0, &heartbeat());
        let mut corrupt = good.clone();
        let n = corrupt.len();
        corrupt[n - 1] ^= 0xFF;
        // A frame with message id 0xABCDE (not in the dialect), valid-looking header.
        let unknown = vec![
            STX_V2, 2, 0, 0, 0, 1, 1, 0xDE, 0xBC, 0x0A, 0x11, 0x22, 0x33, 0x44,
        ];
        let mut bytes = vec![0x00, 0x42, 0x13];
        bytes.extend(&corrupt);
        bytes.extend(&unknown);
        bytes.extend(&good);
        let mut d = Decoder::new();
        d.push(&bytes);
        let f = d.next_frame().expect("the good frame survives");
        assert_eq!(f.msg, heartbeat());
        assert!(d.next_frame().is_none());
        let s = d.stats();
        assert_eq!(s.frames, 1);
        assert_eq!(s.bad_crc, 1);
        assert_eq!(s.unknown_id, 1);
        assert!(s.junk_bytes >= 3);
    }

    #[test]
    fn random_garbage_never_panics() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut d = Decoder::new();
        for _ in 0..2000 {
            let len = rng.gen_range(0..64);
            let mut chunk: Vec<u8> = (0..len).map(|_| rng.gen()).collect();
            if rng.gen_bool(0.2) {
                chunk.insert(0, STX_V2);
            }
            d.push(&chunk);
            while d.next_frame().is_some() {}
        }
        // Whatever came before (even a pending frame that claims 255 bytes), a good frame that
        // follows enough bytes decodes.
        d.push(&[0u8; MAX_FRAME]);
        d.push(&encode_v2(1, 1, 0, &heartbeat()));
        let mut found = false;
        while let Some(f) = d.next_frame() {
            found |= f.msg == heartbeat();
        }
        assert!(found);
    }
}
