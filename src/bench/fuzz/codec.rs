//! The frame decoder under junk, truncated, corrupted and valid frames of every message type
//! (MAVLink 1 and 2), valid-checksum frames over random payloads, and frames split in pieces.
//!
//! Invariants after every input: no panic; the decoder never holds a complete frame's worth of
//! bytes (at most `MAX_FRAME - 1` undecoded); its counters never go back and `frames` counts
//! exactly the frames it returned; and, whenever it held nothing before the input, exactly what
//! the input implies: a valid frame comes out as sent (same header, same bytes re-encoded), a
//! valid-checksum frame comes out or is counted malformed, a truncated frame stays pending in
//! full, a corrupted frame never comes out as the original, and 280 zero bytes leave nothing
//! pending.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::gen::{self, MAX_FRAME};
use super::{check, Step};
use crate::mavlink::codec::{encode_v2, DecodeStats, Decoder, Frame};

pub struct DecoderEpisode {
    decoder: Decoder,
    /// Frames returned so far.
    frames: u64,
    last: DecodeStats,
    inputs_left: u32,
}

impl DecoderEpisode {
    pub fn new(rng: &mut ChaCha8Rng) -> Self {
        Self {
            decoder: Decoder::new(),
            frames: 0,
            last: DecodeStats::default(),
            inputs_left: rng.gen_range(1..400),
        }
    }

    fn drain(&mut self) -> Vec<Frame> {
        let mut out = Vec::new();
        while let Some(f) = self.decoder.next_frame() {
            out.push(f);
        }
        self.frames += out.len() as u64;
        out
    }
}

/// The same frame: header fields and the message's bytes (NaN-safe, unlike `==` on floats).
fn same(a: &Frame, b: &Frame) -> bool {
    a.system == b.system
        && a.component == b.component
        && a.sequence == b.sequence
        && a.version == b.version
        && encode_v2(0, 0, 0, &a.msg) == encode_v2(0, 0, 0, &b.msg)
}

impl super::Episode for DecoderEpisode {
    fn step(&mut self, rng: &mut ChaCha8Rng) -> Result<Step, String> {
        let clean = gen::pending_bytes(&self.decoder) == 0;
        let kind = rng.gen_range(0..7);
        match kind {
            0 => {
                let len = rng.gen_range(0..80);
                self.decoder.push(&gen::junk(rng, len));
                self.drain();
            }
            1 | 2 => {
                let (_, bytes) = gen::valid_frame(rng);
                let want = gen::decode_one(&bytes)
                    .ok_or_else(|| format!("an encoded frame does not decode: {bytes:02x?}"))?;
                // In pieces, with the decoder asked after each.
                let cut = if kind == 2 {
                    rng.gen_range(0..=bytes.len())
                } else {
                    bytes.len()
                };
                self.decoder.push(&bytes[..cut]);
                let mut got = self.drain();
                self.decoder.push(&bytes[cut..]);
                got.extend(self.drain());
                if clean {
                    check(got.len() == 1 && same(&got[0], &want), || {
                        format!("valid frame {bytes:02x?} decoded as {got:?}")
                    })?;
                }
            }
            3 => {
                let (id, bytes) = gen::valid_crc_frame(rng);
                self.decoder.push(&bytes);
                let got = self.drain();
                if clean {
                    let malformed = self.decoder.stats().malformed - self.last.malformed;
                    check(got.len() + malformed as usize == 1, || {
                        format!("valid-checksum frame of id {id} gave {got:?} and {malformed} malformed")
                    })?;
                    if let Some(f) = got.first() {
                        let again =
                            gen::decode_one(&encode_v2(f.system, f.component, f.sequence, &f.msg));
                        check(again.is_some_and(|a| same(&a, f)), || {
                            format!("id {id}: decoded message does not survive re-encoding")
                        })?;
                    }
                }
            }
            4 => {
                let (_, bytes) = gen::valid_frame(rng);
                let cut = rng.gen_range(1..bytes.len());
                self.decoder.push(&bytes[..cut]);
                let got = self.drain();
                if clean {
                    let pending = gen::pending_bytes(&self.decoder);
                    check(got.is_empty() && pending == cut, || {
                        format!("a {cut}-byte prefix left {pending} pending and gave {got:?}")
                    })?;
                }
            }
            5 => {
                let (_, mut bytes) = gen::valid_frame(rng);
                let original = gen::decode_one(&bytes);
                let k = rng.gen_range(1..bytes.len());
                bytes[k] ^= rng.gen_range(1..=u8::MAX);
                self.decoder.push(&bytes);
                let mut got = self.drain();
                self.decoder.push(&[0u8; MAX_FRAME]);
                got.extend(self.drain());
                if let (true, Some(o)) = (clean, original) {
                    check(!got.iter().any(|f| same(f, &o)), || {
                        format!("byte {k} corrupted, yet the original came out: {bytes:02x?}")
                    })?;
                }
            }
            _ => {
                self.decoder.push(&[0u8; MAX_FRAME]);
                self.drain();
                let pending = gen::pending_bytes(&self.decoder);
                check(pending == 0, || {
                    format!("{pending} bytes pending after {MAX_FRAME} zeros")
                })?;
            }
        }
        self.invariants()?;
        self.inputs_left -= 1;
        if self.inputs_left == 0 {
            let s = self.decoder.stats();
            let seen = [
                (s.frames > 0, "frames"),
                (s.bad_crc > 0, "bad_crc"),
                (s.unknown_id > 0, "unknown_id"),
                (s.malformed > 0, "malformed"),
                (s.junk_bytes > 0, "junk"),
            ];
            let label: Vec<&str> = seen.iter().filter(|(y, _)| *y).map(|(_, n)| *n).collect();
            let label = label.join("+");
            return Ok(Step::Ended(label));
        }
        Ok(Step::Continue)
    }
}

impl DecoderEpisode {
    fn invariants(&mut self) -> Result<(), String> {
        let s = self.decoder.stats();
        let l = self.last;
        check(
            s.frames >= l.frames
                && s.bad_crc >= l.bad_crc
                && s.unknown_id >= l.unknown_id
                && s.malformed >= l.malformed
                && s.junk_bytes >= l.junk_bytes,
            || format!("counters went back: {l:?} -> {s:?}"),
        )?;
        check(s.frames == self.frames, || {
            format!(
                "stats say {} frames, {} were returned",
                s.frames, self.frames
            )
        })?;
        let pending = gen::pending_bytes(&self.decoder);
        check(pending < MAX_FRAME, || {
            format!("{pending} bytes held undecoded")
        })?;
        self.last = s;
        Ok(())
    }
}
