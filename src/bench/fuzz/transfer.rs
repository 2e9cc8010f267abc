//! The ground side's upload, download and clear engines against a vehicle that answers
//! correctly half the time and otherwise with anything well-formed: counts up to 65535, seqs
//! out of range or repeated, any MAV_MISSION_RESULT, replies from other systems, for other
//! targets or other plan types, messages of every type; plus silences and cancels.
//!
//! Invariants: no panic; a deadline exactly while unfinished; an early `handle_timeout` does
//! nothing; everything sent is for the vehicle and of the plan type in play, at most a few
//! messages per input; an upload sends each item as given and is accepted only after sending
//! every item; a download's items are numbered 0..n; and after the last input, silence ends
//! the transfer (in a typed outcome) within its retries, `(retries + 1)` step timeouts.

use std::time::{Duration, Instant};

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::gen::{self, MissionTalk};
use super::{check, Step};
use crate::mavlink::codec::encode_v2;
use crate::mavlink::dialect::{self, MavMissionResult};
use crate::mavlink::items::MissionItem;
use crate::mavlink::transfer::{Clear, Download, Outcome, Transfer, TransferError, Upload};
use crate::mavlink::{target_system, Endpoint, MissionKind, Msg, RetryConfig};

/// Where the fuzzed positions are (degE7), near ArduPilot's default SITL home.
pub const NEAR: (i32, i32) = (-353_632_000, 1_491_652_000);

#[derive(Debug, Clone, Copy, PartialEq)]
enum Op {
    Upload,
    Download,
    Clear,
}

pub struct TransferEpisode {
    op: Op,
    engine: Box<dyn Transfer>,
    me: Endpoint,
    vehicle: Endpoint,
    kind: MissionKind,
    cfg: RetryConfig,
    now: Instant,
    /// Upload: the items; download: what the vehicle holds (its count).
    items: Vec<MissionItem>,
    /// Upload: each seq sent yet.
    sent: Vec<bool>,
    /// The seq a correct vehicle would ask for or send next.
    next_seq: u16,
    /// Download: the engine asked for an item, so it has the count.
    count_known: bool,
    inputs_left: u32,
}

fn random_setup(rng: &mut ChaCha8Rng) -> (Endpoint, Endpoint, MissionKind, RetryConfig, Instant) {
    let me = Endpoint::new(rng.gen_range(200..=255), 190);
    let vehicle = Endpoint::new(rng.gen_range(1..10), if rng.gen_bool(0.8) { 1 } else { 0 });
    let kind = [MissionKind::Mission, MissionKind::Fence, MissionKind::Rally][rng.gen_range(0..3)];
    let cfg = RetryConfig {
        step_timeout: Duration::from_millis(rng.gen_range(50..2_000)),
        retries: rng.gen_range(0..7),
    };
    (me, vehicle, kind, cfg, Instant::now())
}

impl TransferEpisode {
    fn with(op: Op, rng: &mut ChaCha8Rng) -> Self {
        let (me, vehicle, kind, cfg, now) = random_setup(rng);
        let n = match rng.gen_range(0..10) {
            0 => 0,
            1 => rng.gen_range(100..400),
            _ => rng.gen_range(1..12),
        };
        let items: Vec<MissionItem> = (0..n).map(|k| gen::item(rng, k, NEAR)).collect();
        let engine: Box<dyn Transfer> = match op {
            Op::Upload => Box::new(Upload::new(me, vehicle, kind, items.clone(), cfg, now)),
            Op::Download => Box::new(Download::new(me, vehicle, kind, cfg, now)),
            Op::Clear => Box::new(Clear::new(me, vehicle, kind, cfg, now)),
        };
        Self {
            op,
            engine,
            me,
            vehicle,
            kind,
            cfg,
            now,
            sent: vec![false; items.len()],
            items,
            next_seq: 0,
            count_known: false,
            inputs_left: rng.gen_range(1..120),
        }
    }

    pub fn upload(rng: &mut ChaCha8Rng) -> Self {
        Self::with(Op::Upload, rng)
    }

    pub fn download(rng: &mut ChaCha8Rng) -> Self {
        Self::with(Op::Download, rng)
    }

    pub fn clear(rng: &mut ChaCha8Rng) -> Self {
        Self::with(Op::Clear, rng)
    }

    /// What a correct vehicle would send now.
    fn correct_reply(&self) -> Msg {
        let (ts, tc, mt) = (self.me.system, self.me.component, self.kind.to_mav());
        let all_sent = self.sent.iter().all(|&s| s);
        match self.op {
            Op::Upload if !all_sent => {
                Msg::MISSION_REQUEST_INT(dialect::MISSION_REQUEST_INT_DATA {
                    seq: self.next_seq,
                    target_system: ts,
                    target_component: tc,
                    mission_type: mt,
                })
            }
            Op::Download if !self.count_known => Msg::MISSION_COUNT(dialect::MISSION_COUNT_DATA {
                count: self.items.len() as u16,
                target_system: ts,
                target_component: tc,
                mission_type: mt,
                opaque_id: 0,
            }),
            Op::Download => match self.items.get(usize::from(self.next_seq)) {
                Some(it) => it.to_msg(self.me, self.kind).unwrap_or_else(|| self.ack()),
                None => self.ack(),
            },
            _ => self.ack(),
        }
    }

    fn ack(&self) -> Msg {
        Msg::MISSION_ACK(dialect::MISSION_ACK_DATA {
            target_system: self.me.system,
            target_component: self.me.component,
            mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
            mission_type: self.kind.to_mav(),
            opaque_id: 0,
        })
    }

    /// Takes what the engine sends and checks it.
    #[allow(deprecated)] // MISSION_REQUEST
    fn drain(&mut self) -> Result<(), String> {
        let mut n = 0;
        while let Some(m) = self.engine.poll_transmit() {
            n += 1;
            check(target_system(&m) == Some(self.vehicle.system), || {
                format!(
                    "{:?} sent to another system than vehicle {}: {m:?}",
                    self.op, self.vehicle.system
                )
            })?;
            let mt = match &m {
                Msg::MISSION_COUNT(c) => c.mission_type,
                Msg::MISSION_ITEM_INT(i) => i.mission_type,
                Msg::MISSION_REQUEST_INT(r) => r.mission_type,
                Msg::MISSION_REQUEST_LIST(r) => r.mission_type,
                Msg::MISSION_CLEAR_ALL(c) => c.mission_type,
                Msg::MISSION_ACK(a) => a.mission_type,
                other => return Err(format!("{:?} sent {other:?}", self.op)),
            };
            check(mt == self.kind.to_mav(), || {
                format!("sent for plan type {mt:?}: {m:?}")
            })?;
            match &m {
                Msg::MISSION_ITEM_INT(d) => {
                    let k = usize::from(d.seq);
                    let want = self
                        .items
                        .get(k)
                        .and_then(|it| it.to_msg(self.vehicle, self.kind));
                    // Compared as bytes: items may carry NaN, which is never equal to itself.
                    let same =
                        want.is_some_and(|w| encode_v2(0, 0, 0, &w) == encode_v2(0, 0, 0, &m));
                    check(self.op == Op::Upload && same, || {
                        format!("item {k} sent is not the item given: {m:?}")
                    })?;
                    self.sent[k] = true;
                    if d.seq == self.next_seq {
                        self.next_seq = self.next_seq.saturating_add(1);
                    }
                }
                Msg::MISSION_REQUEST_INT(r) => {
                    self.next_seq = r.seq;
                    self.count_known = true;
                }
                _ => {}
            }
        }
        check(n <= 3, || format!("{n} messages sent for one input"))
    }

    fn invariants(&self) -> Result<(), String> {
        check(
            self.engine.outcome().is_some() == self.engine.poll_timeout().is_none(),
            || {
                format!(
                    "outcome {:?} with deadline {:?}",
                    self.engine.outcome(),
                    self.engine.poll_timeout()
                )
            },
        )
    }

    /// One input: a reply, a silence until the deadline, an early timeout call, or a cancel.
    fn input(&mut self, rng: &mut ChaCha8Rng) -> Result<(), String> {
        self.drain()?;
        match rng.gen_range(0..20) {
            0..=12 => {
                self.now += gen::pause(rng).min(self.cfg.step_timeout / 2);
                let msg = if rng.gen_bool(0.5) {
                    self.correct_reply()
                } else if rng.gen_bool(0.9) {
                    let talk = MissionTalk {
                        to: self.me,
                        kind: self.kind,
                        seq: self.next_seq,
                        count: self.items.len() as u16,
                        near: NEAR,
                    };
                    gen::mission_message(rng, talk)
                } else {
                    gen::any_message(rng)
                };
                let from = match rng.gen_range(0..10) {
                    0 => Endpoint::new(rng.gen(), rng.gen()),
                    1 => Endpoint::new(self.vehicle.system, rng.gen()),
                    _ => Endpoint::new(self.vehicle.system, self.vehicle.component.max(1)),
                };
                self.engine.handle_message(from, &msg, self.now);
            }
            13..=17 => {
                if let Some(d) = self.engine.poll_timeout() {
                    self.now = self.now.max(d);
                    self.engine.handle_timeout(self.now);
                }
            }
            18 => {
                let before = self.engine.poll_timeout();
                if let Some(d) = before.filter(|&d| d > self.now) {
                    let early = self.now + (d - self.now) / 2;
                    self.engine.handle_timeout(early);
                    check(
                        self.engine.poll_transmit().is_none()
                            && self.engine.poll_timeout() == before,
                        || "handle_timeout before the deadline acted".into(),
                    )?;
                }
            }
            _ => {
                if rng.gen_bool(0.2) {
                    let running = self.engine.outcome().is_none();
                    self.engine.cancel();
                    let cancelled = matches!(
                        self.engine.outcome(),
                        Some(Err(TransferError::Cancelled { .. }))
                    );
                    check(!running || cancelled, || {
                        "cancel did not end in Cancelled".into()
                    })?;
                }
            }
        }
        self.drain()?;
        self.invariants()
    }

    /// Silence from now on: the engine must end within its retries.
    fn silence(&mut self) -> Result<String, String> {
        let last_input = self.now;
        for _ in 0..=self.cfg.retries + 1 {
            let Some(d) = self.engine.poll_timeout() else {
                break;
            };
            self.now = self.now.max(d);
            self.engine.handle_timeout(self.now);
            self.drain()?;
        }
        let Some(outcome) = self.engine.outcome().cloned() else {
            return Err(format!(
                "{:?} still running after {} silent timeouts",
                self.op,
                self.cfg.retries + 2
            ));
        };
        let bound = self.cfg.step_timeout * (self.cfg.retries + 1);
        check(self.now - last_input <= bound, || {
            format!(
                "silence took {:?} to end it, bound {bound:?}",
                self.now - last_input
            )
        })?;
        self.judge(&outcome)
    }

    fn judge(&self, outcome: &Result<Outcome, TransferError>) -> Result<String, String> {
        let op = format!("{:?}", self.op).to_lowercase();
        match outcome {
            Ok(Outcome::Accepted { .. }) => {
                check(
                    self.op != Op::Upload || self.sent.iter().all(|&s| s),
                    || "upload accepted before every item was sent".into(),
                )?;
                Ok(format!("{op}: accepted"))
            }
            Ok(Outcome::Items(items)) => {
                check(self.op == Op::Download, || {
                    "items from an upload or clear".into()
                })?;
                check(
                    items
                        .iter()
                        .enumerate()
                        .all(|(k, it)| usize::from(it.seq) == k),
                    || "download items out of order".into(),
                )?;
                Ok(format!("{op}: items"))
            }
            Err(TransferError::Timeout { waiting_for, .. }) => {
                Ok(format!("{op}: timeout ({waiting_for})"))
            }
            Err(TransferError::Denied { result, .. }) => Ok(format!("{op}: denied {result}")),
            Err(TransferError::Protocol { .. }) => Ok(format!("{op}: protocol error")),
            Err(TransferError::Cancelled { .. }) => Ok(format!("{op}: cancelled")),
        }
    }
}

impl super::Episode for TransferEpisode {
    fn step(&mut self, rng: &mut ChaCha8Rng) -> Result<Step, String> {
        self.input(rng)?;
        self.inputs_left -= 1;
        if self.inputs_left == 0 || self.engine.outcome().is_some() {
            return self.silence().map(Step::Ended);
        }
        Ok(Step::Continue)
    }
}
