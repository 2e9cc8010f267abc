//! Both simulators sign as ArduPilot does (research notes §5, `GCS_Signing.cpp`), seen from a
//! raw socket: SETUP_SIGNING turns signing on with its key and timestamp, the link's channel is
//! the link id, channel 0 (SITL's serial0) still takes unsigned frames while another channel
//! takes only valid signatures, and the all-zero key turns signing off. PX4 ignores it.

use std::time::Duration;

use mavfleet::link::signing_now;
use mavfleet::mavlink::codec::{encode_v2, Decoder, Frame};
use mavfleet::mavlink::dialect::{self, MavCmd};
use mavfleet::mavlink::signing::{SignatureCheck, Signer, SigningKey, Verifier};
use mavfleet::mavlink::Msg;
use mavfleet::sim::Flavour;
use tokio::net::UdpSocket;

use crate::flavour_gcs::{connect_raw, Implementation, Running, SYSTEM};
use crate::mavlink_links::GCS;

const KEY: [u8; 32] = [0x5a; 32];

/// A raw ground-station socket connected to one vehicle, with its decoder and signer.
struct Raw {
    sock: UdpSocket,
    dec: Decoder,
    signer: Signer,
    seq: u8,
    _vehicle: Running,
}

impl Raw {
    async fn start(imp: Implementation, flavour: Flavour, mavlink_channel: u8) -> Self {
        let (sock, dec, _, vehicle) = connect_raw(imp, flavour, mavlink_channel).await;
        Self {
            sock,
            dec,
            signer: Signer::new(SigningKey::from_bytes(KEY), 0),
            seq: 0,
            _vehicle: vehicle,
        }
    }

    /// The next frame from the vehicle for which `pred` holds (at most 5 s away).
    async fn until(&mut self, mut pred: impl FnMut(&Frame) -> bool) -> Option<Frame> {
        let mut buf = [0u8; 2048];
        let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
        loop {
            while let Some(f) = self.dec.next_frame() {
                if pred(&f) {
                    return Some(f);
                }
            }
            let n = tokio::time::timeout_at(deadline, self.sock.recv(&mut buf))
                .await
                .ok()?
                .ok()?;
            self.dec.push(&buf[..n]);
        }
    }

    async fn heartbeat(&mut self) -> Frame {
        self.until(|f| matches!(f.msg, Msg::HEARTBEAT(_)))
            .await
            .expect("a HEARTBEAT")
    }

    async fn send(&mut self, msg: &Msg, signing: Signing) {
        self.send_at(msg, signing, signing_now()).await;
    }

    /// Sends `msg`, signed (if it is) at `now`, or just after our last signed frame.
    async fn send_at(&mut self, msg: &Msg, signing: Signing, now: u64) {
        let mut bytes = encode_v2(GCS.system, GCS.component, self.seq, msg);
        self.seq = self.seq.wrapping_add(1);
        match signing {
            Signing::Unsigned => {}
            Signing::Good => self.signer.sign(&mut bytes, now),
            Signing::WrongKey => {
                Signer::new(SigningKey::from_bytes([1; 32]), 0).sign(&mut bytes, now)
            }
        }
        self.sock.send(&bytes).await.unwrap();
    }

    /// The commands acknowledged up to and including `last`.
    async fn acks_until(&mut self, last: MavCmd) -> Vec<MavCmd> {
        let mut acks = Vec::new();
        let found = self
            .until(|f| match &f.msg {
                Msg::COMMAND_ACK(a) => {
                    acks.push(a.command);
                    a.command == last
                }
                _ => false,
            })
            .await;
        assert!(found.is_some(), "{last:?} answered: {acks:?}");
        acks
    }
}

#[derive(Clone, Copy)]
enum Signing {
    Unsigned,
    Good,
    WrongKey,
}

fn setup_signing(key: [u8; 32], initial_timestamp: u64) -> Msg {
    Msg::SETUP_SIGNING(dialect::SETUP_SIGNING_DATA {
        initial_timestamp,
        target_system: SYSTEM,
        target_component: 1,
        secret_key: key,
    })
}

fn command(cmd: MavCmd, p1: f32, p2: f32) -> Msg {
    Msg::COMMAND_LONG(dialect::COMMAND_LONG_DATA {
        command: cmd,
        param1: p1,
        param2: p2,
        target_system: SYSTEM,
        target_component: 1,
        ..Default::default()
    })
}

async fn ardupilot_signing(imp: Implementation, channel: u8) {
    let mut raw = Raw::start(imp, Flavour::ArduPilot, channel).await;
    assert!(
        raw.heartbeat().await.signature.is_none(),
        "{imp:?}: unsigned at boot"
    );
    let t0 = signing_now();
    raw.send(&setup_signing(KEY, t0), Signing::Unsigned).await;
    // Frames sent before the setup arrived may still be on their way.
    let first = raw
        .until(|f| f.signature.is_some())
        .await
        .unwrap_or_else(|| panic!("{imp:?}: signed after SETUP_SIGNING"));
    let mut verifier = Verifier::new(SigningKey::from_bytes(KEY));
    let mut last = 0;
    for f in [first, raw.heartbeat().await, raw.heartbeat().await] {
        let sig = f.signature.clone().expect("every frame signed now");
        assert_eq!(sig.link_id, channel, "{imp:?}: the channel is the link id");
        assert!(
            sig.timestamp >= t0 && sig.timestamp > last,
            "{imp:?}: {sig:?}"
        );
        last = sig.timestamp;
        assert_eq!(
            verifier.check(f.system, f.component, f.signature.as_ref(), signing_now()),
            SignatureCheck::Valid,
            "{imp:?}"
        );
    }
    // Unsigned and wrongly signed commands, then a validly signed one with the wrongly signed
    // one's timestamp: a bad signature is refused before its timestamp counts, so it does not
    // make the valid frame a replay (`mavlink_signature_check` in the C library ArduPilot uses).
    let speed = command(MavCmd::MAV_CMD_DO_CHANGE_SPEED, 1.0, 3.0);
    let takeoff_mode = command(MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 5.0);
    let interval = command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 33.0, 200_000.0);
    raw.send(&speed, Signing::Unsigned).await;
    let t1 = signing_now();
    raw.send_at(&takeoff_mode, Signing::WrongKey, t1).await;
    raw.send_at(&interval, Signing::Good, t1).await;
    let acks = raw.acks_until(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL).await;
    let expected = if channel == 0 {
        // Channel 0 is taken as secure: everything gets in.
        vec![
            MavCmd::MAV_CMD_DO_CHANGE_SPEED,
            MavCmd::MAV_CMD_DO_SET_MODE,
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        ]
    } else {
        vec![MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL]
    };
    assert_eq!(acks, expected, "{imp:?} on channel {channel}");
    // The all-zero key with timestamp 0 (signed, so that channel 1 takes it) turns signing off.
    raw.send(&setup_signing([0; 32], 0), Signing::Good).await;
    raw.until(|f| f.signature.is_none())
        .await
        .unwrap_or_else(|| panic!("{imp:?}: unsigned again"));
    for _ in 0..2 {
        assert!(raw.heartbeat().await.signature.is_none(), "{imp:?}: off");
    }
    raw.send(&speed, Signing::Unsigned).await;
    assert_eq!(
        raw.acks_until(MavCmd::MAV_CMD_DO_CHANGE_SPEED).await,
        vec![MavCmd::MAV_CMD_DO_CHANGE_SPEED],
        "{imp:?}: unsigned frames taken again"
    );
}

async fn px4_ignores_setup_signing(imp: Implementation) {
    let mut raw = Raw::start(imp, Flavour::Px4, 0).await;
    raw.send(&setup_signing(KEY, signing_now()), Signing::Unsigned)
        .await;
    // Acknowledged commands show the setup has been read (frames arrive in order).
    let interval = command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 33.0, 200_000.0);
    raw.send(&interval, Signing::Unsigned).await;
    raw.acks_until(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL).await;
    for _ in 0..3 {
        assert!(raw.heartbeat().await.signature.is_none(), "{imp:?}");
    }
}

#[tokio::test]
async fn the_rust_sim_signs_like_ardupilot_on_a_secure_channel_0() {
    ardupilot_signing(Implementation::Rust, 0).await;
}

#[tokio::test]
async fn the_rust_sim_signs_like_ardupilot_and_takes_only_signed_frames_on_channel_1() {
    ardupilot_signing(Implementation::Rust, 1).await;
}

#[tokio::test]
async fn the_pymavlink_sim_signs_like_ardupilot_on_a_secure_channel_0() {
    ardupilot_signing(Implementation::Pymavlink, 0).await;
}

#[tokio::test]
async fn the_pymavlink_sim_signs_like_ardupilot_and_takes_only_signed_frames_on_channel_1() {
    ardupilot_signing(Implementation::Pymavlink, 1).await;
}

#[tokio::test]
async fn both_px4_sims_ignore_setup_signing() {
    px4_ignores_setup_signing(Implementation::Rust).await;
    px4_ignores_setup_signing(Implementation::Pymavlink).await;
}
