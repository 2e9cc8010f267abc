//! MAVLink 2 message signing (<https://mavlink.io/en/guide/message_signing.html>), sans-IO:
//! the caller passes the time. A signed frame carries a link id, a 48-bit timestamp in 10 µs
//! units since 2015-01-01 and the first 6 bytes of SHA-256(secret key || the frame up to and
//! including the timestamp). A receiver accepts a signature only if it matches and its timestamp
//! is newer than the last one of that (link id, system, component) stream; a new stream may be
//! at most one minute older than the newest time seen.
//!
//! Why our own and not rust-mavlink's `signing` feature: ours reports *why* a frame is refused
//! (unsigned, bad signature, replay: the link counts each), takes the time from its caller
//! instead of reading the system clock inside (tests use explicit timestamps), and works on the
//! sans-IO codec's frames rather than rust-mavlink's connection types.

use std::collections::HashMap;

use base64::Engine as _;
use mavlink::Message as _;
use sha2::{Digest, Sha256};

use super::codec::FrameSignature;
use super::Msg;

/// One minute in signing timestamp units (10 µs).
const NEW_STREAM_SLACK: u64 = 60 * 100_000;
const IFLAG_SIGNED: u8 = 0x01;

/// A 32-byte secret key. Its `Debug` never shows the key.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; 32]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(..)")
    }
}

/// Why a key file's text is not a key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyError {
    #[error("the key is empty")]
    Empty,
}

impl SigningKey {
    pub fn from_bytes(bytes: [u8; 32]) -> Self {
        Self(bytes)
    }

    /// A key from a key file's text (surrounding whitespace ignored): 64 hex digits, or base64
    /// of 32 bytes, or else a passphrase hashed with SHA-256 (as MAVProxy's `signing setup` and
    /// QGroundControl do).
    pub fn parse(text: &str) -> Result<Self, KeyError> {
        let t = text.trim();
        if t.is_empty() {
            return Err(KeyError::Empty);
        }
        if t.len() == 64 && t.bytes().all(|b| b.is_ascii_hexdigit()) {
            let mut k = [0u8; 32];
            for (i, byte) in k.iter_mut().enumerate() {
                // Two ASCII hex digits, checked above.
                *byte = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).unwrap_or(0);
            }
            return Ok(Self(k));
        }
        if let Ok(bytes) = base64::engine::general_purpose::STANDARD.decode(t) {
            if let Ok(k) = <[u8; 32]>::try_from(bytes.as_slice()) {
                return Ok(Self(k));
            }
        }
        Ok(Self(Sha256::digest(t.as_bytes()).into()))
    }

    fn signature(&self, signed_part: &[u8]) -> [u8; 6] {
        let mut h = Sha256::new();
        h.update(self.0);
        h.update(signed_part);
        let d = h.finalize();
        [d[0], d[1], d[2], d[3], d[4], d[5]]
    }
}

/// Signs outbound MAVLink 2 frames of one link.
#[derive(Debug, Clone)]
pub struct Signer {
    key: SigningKey,
    link_id: u8,
    last: u64,
}

impl Signer {
    pub fn new(key: SigningKey, link_id: u8) -> Self {
        Self {
            key,
            link_id,
            last: 0,
        }
    }

    /// Turns an unsigned MAVLink 2 frame (as `codec::encode_v2` makes it) into a signed one:
    /// sets the signed flag, recomputes the checksum, appends link id, timestamp and signature.
    /// `now` is the current time in signing units; timestamps never repeat or go back.
    pub fn sign(&mut self, frame: &mut Vec<u8>, now: u64) {
        if frame.len() < 12 || frame[0] != 0xFD {
            return;
        }
        frame[2] |= IFLAG_SIGNED;
        let crc_end = frame.len() - 2;
        let msgid = u32::from_le_bytes([frame[7], frame[8], frame[9], 0]);
        let crc = mavlink::calculate_crc(&frame[1..crc_end], Msg::extra_crc(msgid));
        frame[crc_end..].copy_from_slice(&crc.to_le_bytes());
        let ts = now.max(self.last + 1) & 0xFFFF_FFFF_FFFF;
        self.last = ts;
        frame.push(self.link_id);
        frame.extend_from_slice(&ts.to_le_bytes()[..6]);
        let sig = self.key.signature(frame);
        frame.extend_from_slice(&sig);
    }
}

/// What a received frame's signature says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignatureCheck {
    Valid,
    Unsigned,
    BadSignature,
    /// A valid signature with a timestamp not newer than its stream's last (or a new stream
    /// more than a minute in the past): a replay.
    Replayed,
}

/// Checks inbound signatures of one link, remembering each stream's last timestamp.
#[derive(Debug, Clone)]
pub struct Verifier {
    key: SigningKey,
    streams: HashMap<(u8, u8, u8), u64>,
    newest: u64,
}

impl Verifier {
    pub fn new(key: SigningKey) -> Self {
        Self {
            key,
            streams: HashMap::new(),
            newest: 0,
        }
    }

    /// Checks the signature (if any) of a frame from `system`/`component`; `now` in signing
    /// units.
    pub fn check(
        &mut self,
        system: u8,
        component: u8,
        signature: Option<&FrameSignature>,
        now: u64,
    ) -> SignatureCheck {
        let Some(s) = signature else {
            return SignatureCheck::Unsigned;
        };
        if self.key.signature(&s.signed_part) != s.value {
            return SignatureCheck::BadSignature;
        }
        self.newest = self.newest.max(now);
        let stream = (s.link_id, system, component);
        let fresh = match self.streams.get(&stream) {
            Some(&last) => s.timestamp > last,
            None => s.timestamp + NEW_STREAM_SLACK >= self.newest,
        };
        if !fresh {
            return SignatureCheck::Replayed;
        }
        self.streams.insert(stream, s.timestamp);
        self.newest = self.newest.max(s.timestamp);
        SignatureCheck::Valid
    }
}

/// Signing time (10 µs units since 2015-01-01 00:00 UTC) of a Unix time in microseconds.
pub fn timestamp_from_unix_micros(us: u128) -> u64 {
    const EPOCH_2015_US: u128 = 1_420_070_400 * 1_000_000;
    (us.saturating_sub(EPOCH_2015_US) / 10) as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::codec::{encode_v2, Decoder};
    use crate::mavlink::dialect;

    fn heartbeat() -> Msg {
        Msg::HEARTBEAT(dialect::HEARTBEAT_DATA::default())
    }

    fn decode(bytes: &[u8]) -> crate::mavlink::codec::Frame {
        let mut d = Decoder::new();
        d.push(bytes);
        d.next_frame().expect("a valid frame")
    }

    #[test]
    fn key_files_take_hex_base64_or_a_passphrase() {
        let hex = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";
        let k = SigningKey::parse(&format!("  {hex}\n")).unwrap();
        assert_eq!(k.0[1], 0x11);
        assert_eq!(k.0[31], 0xff);
        let b64 = base64::engine::general_purpose::STANDARD.encode(k.0);
        assert_eq!(SigningKey::parse(&b64).unwrap(), k);
        // SHA-256("abc"), the FIPS 180-2 example: a passphrase is hashed.
        let abc = SigningKey::parse("abc").unwrap();
        assert_eq!(abc.0[..4], [0xba, 0x78, 0x16, 0xbf]);
        assert_eq!(SigningKey::parse(" \n"), Err(KeyError::Empty));
        assert_eq!(format!("{k:?}"), "SigningKey(..)");
    }

    #[test]
    fn a_signed_frame_verifies_once_and_a_tampered_or_replayed_one_does_not() {
        let key = SigningKey::parse("mavfleet").unwrap();
        let mut signer = Signer::new(key.clone(), 3);
        let now = 1_000_000_000;
        let mut bytes = encode_v2(1, 1, 0, &heartbeat());
        signer.sign(&mut bytes, now);
        let frame = decode(&bytes);
        let sig = frame.signature.clone().expect("signed");
        assert_eq!((sig.link_id, sig.timestamp), (3, now));
        let mut v = Verifier::new(key.clone());
        assert_eq!(v.check(1, 1, Some(&sig), now), SignatureCheck::Valid);
        assert_eq!(v.check(1, 1, Some(&sig), now), SignatureCheck::Replayed);
        assert_eq!(v.check(1, 1, None, now), SignatureCheck::Unsigned);
        // The next frame is newer, even when the clock has not moved.
        let mut next = encode_v2(1, 1, 1, &heartbeat());
        signer.sign(&mut next, now);
        let sig2 = decode(&next).signature.unwrap();
        assert_eq!(sig2.timestamp, now + 1);
        assert_eq!(v.check(1, 1, Some(&sig2), now), SignatureCheck::Valid);
        // Another key, or one flipped bit of the signed part, fails.
        let mut other = Verifier::new(SigningKey::parse("other").unwrap());
        assert_eq!(
            other.check(1, 1, Some(&sig2), now),
            SignatureCheck::BadSignature
        );
        let mut flipped = sig2.clone();
        flipped.signed_part[4] ^= 1;
        assert_eq!(
            v.check(1, 1, Some(&flipped), now),
            SignatureCheck::BadSignature
        );
    }

    #[test]
    fn a_new_stream_more_than_a_minute_old_is_a_replay() {
        let key = SigningKey::parse("mavfleet").unwrap();
        let now = 5_000_000_000;
        let old = |ts: u64, sys: u8| {
            let mut b = encode_v2(sys, 1, 0, &heartbeat());
            Signer::new(key.clone(), 0).sign(&mut b, ts);
            decode(&b).signature.unwrap()
        };
        let mut v = Verifier::new(key.clone());
        assert_eq!(
            v.check(1, 1, Some(&old(now - NEW_STREAM_SLACK - 1, 1)), now),
            SignatureCheck::Replayed
        );
        assert_eq!(
            v.check(2, 1, Some(&old(now - NEW_STREAM_SLACK, 2)), now),
            SignatureCheck::Valid
        );
    }
}
