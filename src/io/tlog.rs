//! Telemetry logs in the `.tlog` format MAVProxy, pymavlink (`mavlogdump.py`) and
//! QGroundControl write and replay: for every MAVLink frame, 8 bytes of big-endian microseconds
//! since the Unix epoch, then the frame's bytes as they were on the wire. Nothing else: no
//! header, no direction (frames from the ground station carry its system id, 245 by default).
//!
//! The links hand raw chunks (a datagram, or whatever a stream read returned) to a recorder
//! task through a channel, so a slow disk never holds up a link; the recorder cuts the chunks
//! into frames (by MAVLink's start byte and length; the link's decoder has already checked
//! them), keeping an incomplete tail per source until the rest arrives.

use std::collections::HashMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use tokio::sync::mpsc;

pub use crate::link::{RawChunk, RawTap};

/// A log that cannot be written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot write the telemetry log: {source}")]
pub struct TlogError {
    pub path: PathBuf,
    pub source: std::io::Error,
}

const MAGIC_V1: u8 = 0xFE;
const MAGIC_V2: u8 = 0xFD;
/// MAVLink 2 incompatibility flag: the frame carries a 13-byte signature.
const IFLAG_SIGNED: u8 = 0x01;

/// The length of the frame starting at `bytes[0]`, if `bytes` holds its header.
fn frame_len(bytes: &[u8]) -> Option<usize> {
    match *bytes.first()? {
        MAGIC_V1 => Some(usize::from(*bytes.get(1)?) + 8),
        MAGIC_V2 => {
            let len = usize::from(*bytes.get(1)?);
            let signed = bytes.get(2)? & IFLAG_SIGNED != 0;
            Some(len + 12 + if signed { 13 } else { 0 })
        }
        _ => None,
    }
}

/// Cuts `pending` into whole frames (returned) and leaves the incomplete tail in it. Bytes
/// before a start byte are dropped (the decoder skipped them too).
fn split_frames(pending: &mut Vec<u8>) -> Vec<Vec<u8>> {
    let mut frames = Vec::new();
    let mut at = 0;
    while at < pending.len() {
        if !matches!(pending[at], MAGIC_V1 | MAGIC_V2) {
            at += 1;
            continue;
        }
        match frame_len(&pending[at..]) {
            Some(n) if at + n <= pending.len() => {
                frames.push(pending[at..at + n].to_vec());
                at += n;
            }
            _ => break,
        }
    }
    pending.drain(..at);
    frames
}

/// One log record: the timestamp and the frame.
pub fn record(at: SystemTime, frame: &[u8]) -> Vec<u8> {
    // Clocks before 1970 do not occur on a ground station; they would log as 0.
    let us = at.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_micros()) as u64;
    let mut out = Vec::with_capacity(8 + frame.len());
    out.extend_from_slice(&us.to_be_bytes());
    out.extend_from_slice(frame);
    out
}

/// Creates the log file and starts the recorder; every chunk sent to the returned tap is
/// written (flushed after each chunk, so the log is complete up to a crash or a kill). The
/// recorder ends when every tap is dropped.
pub fn start(path: &Path) -> Result<RawTap, TlogError> {
    let err = |source| TlogError {
        path: path.to_owned(),
        source,
    };
    let file = std::fs::File::create(path).map_err(err)?;
    let (tx, mut rx) = mpsc::unbounded_channel::<RawChunk>();
    tokio::task::spawn_blocking(move || {
        let mut out = std::io::BufWriter::new(file);
        let mut pending: HashMap<u64, Vec<u8>> = HashMap::new();
        // Links stamp their chunks, then queue them: two links can queue out of stamp order.
        // Readers expect a tlog in time order, so a late chunk takes the latest time so far.
        let mut latest = std::time::UNIX_EPOCH;
        while let Some(mut chunk) = rx.blocking_recv() {
            latest = latest.max(chunk.at);
            chunk.at = latest;
            let buf = pending.entry(chunk.source).or_default();
            buf.extend_from_slice(&chunk.bytes);
            for frame in split_frames(buf) {
                // A full disk must not stop the fleet: the log just ends early.
                if out.write_all(&record(chunk.at, &frame)).is_err() {
                    return;
                }
            }
            if out.flush().is_err() {
                return;
            }
        }
    });
    Ok(tx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_are_cut_into_frames_and_tails_wait_for_the_rest() {
        // A v2 frame with a 3-byte payload (15 bytes), a signed one (28), a v1 frame (11).
        let v2: Vec<u8> = [MAGIC_V2, 3, 0]
            .into_iter()
            .chain(std::iter::repeat_n(7, 12))
            .collect();
        let signed: Vec<u8> = [MAGIC_V2, 3, IFLAG_SIGNED]
            .into_iter()
            .chain(std::iter::repeat_n(8, 25))
            .collect();
        let v1: Vec<u8> = [MAGIC_V1, 3]
            .into_iter()
            .chain(std::iter::repeat_n(9, 9))
            .collect();
        let mut all = vec![0x55];
        all.extend(&v2);
        all.extend(&signed);
        all.extend(&v1);
        let mut pending = all[..20].to_vec();
        assert_eq!(split_frames(&mut pending), vec![v2.clone()]);
        assert_eq!(pending, all[16..20]);
        pending.extend_from_slice(&all[20..]);
        assert_eq!(split_frames(&mut pending), vec![signed, v1]);
        assert!(pending.is_empty());
    }

    #[test]
    fn a_record_is_big_endian_microseconds_then_the_frame() {
        let at = UNIX_EPOCH + std::time::Duration::from_micros(0x0102_0304_0506);
        assert_eq!(record(at, &[0xFD, 0]), [0, 0, 1, 2, 3, 4, 5, 6, 0xFD, 0]);
    }
}
