//! ArduPilot's MAVLink 2 signing as a simulated vehicle does it (`GCS_Signing.cpp`, research
//! notes §5), sans-IO: the link edge passes every decoded frame and every frame it is about to
//! send, with the time.
//!
//! - SETUP_SIGNING (addressed to the vehicle, or broadcast) stores its key and initial
//!   timestamp and turns signing on at once; an all-zero key with timestamp 0 turns it off. A
//!   key can also be stored before boot (`--signing-key`).
//! - While on, every frame sent is signed, with the link's channel number as link id and a
//!   timestamp that starts at the stored one, grows by one per frame, follows the newest valid
//!   timestamp received, and jumps to GPS time once the vehicle has a position
//!   (`update_signing_timestamp`).
//! - A frame received unsigned or badly signed is taken only on channel 0 (assumed secure: USB,
//!   and SITL's serial0, the link the research's SITL runs used for the ground station) or when
//!   it is RADIO_STATUS (ArduPilot's list also has RADIO, which the common dialect lacks). A
//!   replayed signature is refused on every channel.
//!
//! The PX4 flavour ignores SETUP_SIGNING (the research notes record no signing of PX4's); a key
//! stored before boot signs its link all the same, as a test harness needs.

use crate::mavlink::codec::Frame;
use crate::mavlink::signing::{SignatureCheck, Signer, SigningKey, Verifier};
use crate::mavlink::Msg;

/// What the signing state of a link said about a received frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reception {
    /// Taken: signing is off, the signature is valid, or the unsigned-accept rules let it in.
    Accepted,
    /// Dropped: unsigned or badly signed off channel 0, or replayed.
    Refused(SignatureCheck),
}

#[derive(Debug, Clone)]
struct Active {
    signer: Signer,
    verifier: Verifier,
    /// The timestamp signing continues from (10 µs units since 2015).
    base: u64,
}

/// One simulated link's signing.
#[derive(Debug, Clone)]
pub struct LinkSigning {
    channel: u8,
    takes_setup: bool,
    active: Option<Active>,
    refused: u64,
}

impl LinkSigning {
    /// A link on `channel` (its MAVLink channel number, 0 = serial0), with the key stored
    /// before boot and the timestamp to go on from, if any (ArduPilot saves its timestamp
    /// every 30 s, so a rebooted vehicle starts near the time it stopped); `takes_setup`:
    /// whether SETUP_SIGNING is honoured (`Flavour`).
    pub fn new(channel: u8, stored: Option<(SigningKey, u64)>, takes_setup: bool) -> Self {
        let mut s = Self {
            channel,
            takes_setup,
            active: None,
            refused: 0,
        };
        if let Some((key, timestamp)) = stored {
            s.activate(key, timestamp);
        }
        s
    }

    pub fn is_on(&self) -> bool {
        self.active.is_some()
    }

    /// Frames dropped by the signing rules so far.
    pub fn refused(&self) -> u64 {
        self.refused
    }

    fn activate(&mut self, key: SigningKey, timestamp: u64) {
        self.active = Some(Active {
            signer: Signer::new(key.clone(), self.channel),
            verifier: Verifier::new(key),
            base: timestamp,
        });
    }

    /// Checks a received frame (`now` in signing units, the vehicle's clock) and, when it is
    /// taken and is a SETUP_SIGNING for `system`, applies it.
    pub fn receive(&mut self, system: u8, frame: &Frame, now: u64) -> Reception {
        let reception = match &mut self.active {
            None => Reception::Accepted,
            Some(a) => {
                let check =
                    a.verifier
                        .check(frame.system, frame.component, frame.signature.as_ref(), now);
                match check {
                    SignatureCheck::Valid => {
                        if let Some(s) = &frame.signature {
                            a.base = a.base.max(s.timestamp);
                        }
                        Reception::Accepted
                    }
                    SignatureCheck::Unsigned | SignatureCheck::BadSignature
                        if self.channel == 0 || matches!(frame.msg, Msg::RADIO_STATUS(_)) =>
                    {
                        Reception::Accepted
                    }
                    refused => Reception::Refused(refused),
                }
            }
        };
        match (&reception, &frame.msg) {
            (Reception::Refused(_), _) => self.refused += 1,
            (Reception::Accepted, Msg::SETUP_SIGNING(d))
                if self.takes_setup && (d.target_system == system || d.target_system == 0) =>
            {
                if d.initial_timestamp == 0 && d.secret_key.iter().all(|b| *b == 0) {
                    self.active = None;
                } else {
                    self.activate(SigningKey::from_bytes(d.secret_key), d.initial_timestamp);
                }
            }
            _ => {}
        }
        reception
    }

    /// Signs an encoded MAVLink 2 frame about to be sent, when signing is on. `gps_time` is
    /// the signing time of the vehicle's clock once it has a position, else `None`.
    pub fn sign(&mut self, frame: &mut Vec<u8>, gps_time: Option<u64>) {
        if let Some(a) = &mut self.active {
            a.base = a.base.max(gps_time.unwrap_or(0));
            a.signer.sign(frame, a.base);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::codec::{encode_v2, Decoder};
    use crate::mavlink::dialect;

    fn key(b: u8) -> SigningKey {
        SigningKey::from_bytes([b; 32])
    }

    fn frame(bytes: &[u8]) -> Frame {
        let mut d = Decoder::new();
        d.push(bytes);
        d.next_frame().expect("a frame")
    }

    fn heartbeat_from_gcs(signer: Option<(&mut Signer, u64)>) -> Frame {
        let mut bytes = encode_v2(
            255,
            190,
            0,
            &Msg::HEARTBEAT(dialect::HEARTBEAT_DATA::default()),
        );
        if let Some((s, t)) = signer {
            s.sign(&mut bytes, t);
        }
        frame(&bytes)
    }

    fn setup(k: [u8; 32], timestamp: u64, target: u8) -> Frame {
        frame(&encode_v2(
            255,
            190,
            0,
            &Msg::SETUP_SIGNING(dialect::SETUP_SIGNING_DATA {
                initial_timestamp: timestamp,
                target_system: target,
                target_component: 1,
                secret_key: k,
            }),
        ))
    }

    fn signed_timestamp(s: &mut LinkSigning, gps: Option<u64>) -> Option<(u8, u64)> {
        let mut bytes = encode_v2(7, 1, 0, &Msg::HEARTBEAT(dialect::HEARTBEAT_DATA::default()));
        s.sign(&mut bytes, gps);
        frame(&bytes)
            .signature
            .map(|sig| (sig.link_id, sig.timestamp))
    }

    #[test]
    fn setup_signing_turns_signing_on_from_its_timestamp_and_a_zero_key_turns_it_off() {
        let mut s = LinkSigning::new(2, None, true);
        assert_eq!(signed_timestamp(&mut s, None), None);
        // Addressed to another vehicle: ignored.
        s.receive(7, &setup([9; 32], 1_000, 8), 0);
        assert!(!s.is_on());
        s.receive(7, &setup([9; 32], 1_000, 7), 0);
        assert_eq!(signed_timestamp(&mut s, None), Some((2, 1_000)));
        assert_eq!(signed_timestamp(&mut s, None), Some((2, 1_001)));
        // GPS time moves it on, never back.
        assert_eq!(signed_timestamp(&mut s, Some(50_000)), Some((2, 50_000)));
        assert_eq!(signed_timestamp(&mut s, Some(40_000)), Some((2, 50_001)));
        // The zero key with timestamp 0 must come signed now (channel 2 is not secure).
        let mut gcs = Signer::new(key(9), 0);
        let mut off = encode_v2(
            255,
            190,
            0,
            &Msg::SETUP_SIGNING(dialect::SETUP_SIGNING_DATA {
                initial_timestamp: 0,
                target_system: 7,
                target_component: 1,
                secret_key: [0; 32],
            }),
        );
        assert!(matches!(
            s.receive(7, &setup([0; 32], 0, 7), 0),
            Reception::Refused(SignatureCheck::Unsigned)
        ));
        assert!(s.is_on());
        gcs.sign(&mut off, 60_000);
        assert_eq!(s.receive(7, &frame(&off), 0), Reception::Accepted);
        assert!(!s.is_on());
        assert_eq!(signed_timestamp(&mut s, Some(70_000)), None);
        // A flavour that does not take SETUP_SIGNING stays unsigned.
        let mut px4 = LinkSigning::new(0, None, false);
        px4.receive(7, &setup([9; 32], 1_000, 7), 0);
        assert!(!px4.is_on());
    }

    #[test]
    fn off_channel_zero_only_valid_signatures_and_radio_status_are_taken() {
        let mut s = LinkSigning::new(1, Some((key(3), 0)), true);
        let mut good = Signer::new(key(3), 0);
        let mut wrong = Signer::new(key(4), 0);
        assert_eq!(
            s.receive(7, &heartbeat_from_gcs(None), 0),
            Reception::Refused(SignatureCheck::Unsigned)
        );
        assert_eq!(
            s.receive(7, &heartbeat_from_gcs(Some((&mut wrong, 10))), 0),
            Reception::Refused(SignatureCheck::BadSignature)
        );
        assert_eq!(
            s.receive(7, &heartbeat_from_gcs(Some((&mut good, 10))), 0),
            Reception::Accepted
        );
        // The same timestamp again is a replay.
        let mut replay = Signer::new(key(3), 0);
        assert_eq!(
            s.receive(7, &heartbeat_from_gcs(Some((&mut replay, 10))), 0),
            Reception::Refused(SignatureCheck::Replayed)
        );
        let radio = frame(&encode_v2(
            51,
            68,
            0,
            &Msg::RADIO_STATUS(dialect::RADIO_STATUS_DATA::default()),
        ));
        assert_eq!(s.receive(7, &radio, 0), Reception::Accepted);
        assert_eq!(s.refused(), 3);
        // The received timestamp moves the vehicle's own on.
        assert_eq!(signed_timestamp(&mut s, None), Some((1, 10)));
    }

    #[test]
    fn channel_zero_takes_unsigned_and_badly_signed_frames_but_signs_its_own() {
        let mut s = LinkSigning::new(0, Some((key(3), 0)), true);
        let mut wrong = Signer::new(key(4), 0);
        assert_eq!(
            s.receive(7, &heartbeat_from_gcs(None), 0),
            Reception::Accepted
        );
        assert_eq!(
            s.receive(7, &heartbeat_from_gcs(Some((&mut wrong, 10))), 0),
            Reception::Accepted
        );
        assert_eq!(s.refused(), 0);
        assert!(signed_timestamp(&mut s, None).is_some());
    }
}
