//! The vehicle side's mission server (as autopilot and as the bridge's operator endpoint) fed
//! by three ground stations at once: uploads that follow the protocol half the time and
//! otherwise carry any count (65535 included), seqs out of order, items with NaN or out-of-range
//! fields, cancels, clears, download requests, messages of every type; silences; and, when the
//! owner confirms uploads, random acceptances and refusals.
//!
//! Invariants: no panic; a stored plan changes only with a `PlanReplaced` or `Cleared` event
//! (and, with `confirm_uploads`, only when the owner accepts); no stored plan is larger than
//! `max_items`; a deadline exactly while an upload is in progress; replies go to the ground
//! stations, a few per input; and after the last input, silence abandons every partial
//! upload within `(retries + 1)` step timeouts.

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::gen::{self, MissionTalk};
use super::transfer::NEAR;
use super::{check, Step};
use crate::mavlink::dialect::{self, MavMissionResult};
use crate::mavlink::items::MissionItem;
use crate::mavlink::server::{ItemRequests, MissionServer, ServerConfig, ServerEvent};
use crate::mavlink::{target_system, Endpoint, MissionKind, Msg, RetryConfig};

const KINDS: [MissionKind; 3] = [MissionKind::Mission, MissionKind::Fence, MissionKind::Rally];

/// One ground station talking to the server: what a correct one would send next.
#[derive(Debug, Clone, Copy)]
struct Station {
    me: Endpoint,
    kind: MissionKind,
    count: Option<u16>,
    next_seq: u16,
}

pub struct ServerEpisode {
    server: MissionServer,
    cfg: ServerConfig,
    stations: Vec<Station>,
    /// Uploads awaiting the owner's decision.
    awaiting: Vec<(Endpoint, MissionKind)>,
    now: Instant,
    seen: BTreeSet<&'static str>,
    inputs_left: u32,
}

impl ServerEpisode {
    pub fn new(rng: &mut ChaCha8Rng) -> Self {
        let cfg = ServerConfig {
            me: Endpoint::new(rng.gen_range(1..10), 1),
            retry: RetryConfig {
                step_timeout: Duration::from_millis(rng.gen_range(50..2_000)),
                retries: rng.gen_range(0..7),
            },
            requests: *[
                ItemRequests::Int,
                ItemRequests::Legacy,
                ItemRequests::LegacyFirst,
            ]
            .choose(rng)
            .unwrap_or(&ItemRequests::Int),
            confirm_uploads: rng.gen_bool(0.5),
            per_sender: rng.gen_bool(0.5),
            max_items: *[0u16, 5, 500, u16::MAX].choose(rng).unwrap_or(&500),
            home_slot: rng.gen_bool(0.3),
        };
        let now = Instant::now();
        let mut server = MissionServer::new(cfg);
        if rng.gen_bool(0.2) {
            server.refuse_uploads_until(now + Duration::from_millis(rng.gen_range(0..5_000)));
        }
        if rng.gen_bool(0.5) {
            server.set_home(NEAR.0, NEAR.1, gen::hostile_f32(rng));
        }
        if rng.gen_bool(0.3) {
            server.report_current(Some((MissionKind::Mission, rng.gen_range(0..5))));
        }
        let stations = (0..3)
            .map(|k| Station {
                me: Endpoint::new(250 + k, if k == 2 { 0 } else { 190 }),
                kind: *KINDS.choose(rng).unwrap_or(&MissionKind::Fence),
                count: None,
                next_seq: 0,
            })
            .collect();
        Self {
            server,
            cfg,
            stations,
            awaiting: Vec::new(),
            now,
            seen: BTreeSet::new(),
            inputs_left: rng.gen_range(1..150),
        }
    }

    /// What station `k` sends: the protocol's next step half the time, anything otherwise.
    fn station_message(&mut self, k: usize, rng: &mut ChaCha8Rng) -> Msg {
        let s = self.stations[k];
        let me = self.cfg.me;
        if rng.gen_bool(0.5) {
            return match s.count {
                None => {
                    let n = if rng.gen_bool(0.1) {
                        u16::MAX
                    } else {
                        rng.gen_range(0..8)
                    };
                    self.stations[k].count = Some(n);
                    Msg::MISSION_COUNT(dialect::MISSION_COUNT_DATA {
                        count: n,
                        target_system: me.system,
                        target_component: me.component,
                        mission_type: s.kind.to_mav(),
                        opaque_id: 0,
                    })
                }
                Some(_) => gen::item(rng, s.next_seq, NEAR)
                    .to_msg(me, s.kind)
                    .unwrap_or_else(|| gen::heartbeat(rng)),
            };
        }
        let talk = MissionTalk {
            to: me,
            kind: s.kind,
            seq: s.next_seq,
            count: s.count.unwrap_or(3),
            near: NEAR,
        };
        if rng.gen_bool(0.1) {
            gen::any_message(rng)
        } else {
            gen::mission_message(rng, talk)
        }
    }

    /// Takes the replies and events of one input; `accepting` is the owner's decision made in it.
    #[allow(deprecated)] // MISSION_REQUEST
    fn settle(&mut self, before: &[Vec<MissionItem>], accepting: bool) -> Result<(), String> {
        let mut sent = 0;
        while let Some(m) = self.server.poll_transmit() {
            sent += 1;
            let to = target_system(&m);
            check(
                self.stations.iter().any(|s| Some(s.me.system) == to),
                || format!("reply to a system that sent nothing: {m:?}"),
            )?;
            let seq = match &m {
                Msg::MISSION_REQUEST_INT(r) => Some(r.seq),
                Msg::MISSION_REQUEST(r) => Some(r.seq),
                _ => None,
            };
            if let (Some(seq), Some(s)) = (
                seq,
                self.stations.iter_mut().find(|s| Some(s.me.system) == to),
            ) {
                s.next_seq = seq;
            }
            if let Msg::MISSION_ACK(a) = &m {
                if let Some(s) = self.stations.iter_mut().find(|s| Some(s.me.system) == to) {
                    s.count = None;
                }
                if a.mavtype != MavMissionResult::MAV_MISSION_ACCEPTED {
                    self.seen.insert("refused");
                }
            }
        }
        check(sent <= 8, || format!("{sent} replies to one input"))?;
        let mut changed_by_event = Vec::new();
        while let Some(ev) = self.server.poll_event() {
            let (name, kind) = match &ev {
                ServerEvent::PlanReplaced { kind, .. } => ("replaced", Some(*kind)),
                ServerEvent::Cleared { kind } => ("cleared", Some(*kind)),
                ServerEvent::UploadAbandoned { .. } => ("abandoned", None),
                ServerEvent::UploadTooLarge { .. } => ("too large", None),
                ServerEvent::Text { .. } => ("text", None),
                ServerEvent::UploadReceived { kind, from, .. } => {
                    self.awaiting.push((*from, *kind));
                    ("received", None)
                }
            };
            self.seen.insert(name);
            changed_by_event.extend(kind);
        }
        for (k, kind) in KINDS.iter().enumerate() {
            let now = self.server.items(*kind);
            if !gen::same_items(now, &before[k]) {
                check(changed_by_event.contains(kind), || {
                    format!("{kind:?} plan changed without an event")
                })?;
                check(!self.cfg.confirm_uploads || accepting, || {
                    format!("{kind:?} plan changed without the owner's acceptance")
                })?;
            }
            check(now.len() <= usize::from(self.cfg.max_items), || {
                format!(
                    "{} items stored, max_items {}",
                    now.len(),
                    self.cfg.max_items
                )
            })?;
        }
        check(
            self.server.poll_timeout().is_some() == self.server.is_receiving(),
            || "deadline and receiving disagree".into(),
        )
    }

    fn input(&mut self, rng: &mut ChaCha8Rng) -> Result<(), String> {
        let before: Vec<Vec<MissionItem>> = KINDS
            .iter()
            .map(|k| self.server.items(*k).to_vec())
            .collect();
        let mut accepting = false;
        match rng.gen_range(0..10) {
            0..=5 => {
                self.now += gen::pause(rng).min(self.cfg.retry.step_timeout / 2);
                let k = rng.gen_range(0..self.stations.len());
                let msg = self.station_message(k, rng);
                let from = self.stations[k].me;
                self.server.handle_message(from, &msg, self.now);
            }
            6 | 7 => {
                if let Some(d) = self.server.poll_timeout() {
                    self.now = self.now.max(d);
                    self.server.handle_timeout(self.now);
                }
            }
            _ => {
                if !self.awaiting.is_empty() {
                    let (from, kind) = self.awaiting.remove(rng.gen_range(0..self.awaiting.len()));
                    if rng.gen_bool(0.5) {
                        accepting = true;
                        self.server.accept_upload(from, kind);
                    } else {
                        self.server
                            .refuse_upload(from, kind, gen::mission_result(rng));
                    }
                }
            }
        }
        self.settle(&before, accepting)
    }

    fn silence(&mut self) -> Result<String, String> {
        let last_input = self.now;
        let rounds = (self.cfg.retry.retries + 2) * self.stations.len() as u32;
        for _ in 0..rounds {
            let Some(d) = self.server.poll_timeout() else {
                break;
            };
            let before: Vec<Vec<MissionItem>> = KINDS
                .iter()
                .map(|k| self.server.items(*k).to_vec())
                .collect();
            self.now = self.now.max(d);
            self.server.handle_timeout(self.now);
            self.settle(&before, false)?;
        }
        check(!self.server.is_receiving(), || {
            format!("an upload still in progress after {rounds} silent timeouts")
        })?;
        let bound = self.cfg.retry.step_timeout * (self.cfg.retry.retries + 1);
        check(self.now - last_input <= bound, || {
            format!(
                "silence took {:?} to end the uploads, bound {bound:?}",
                self.now - last_input
            )
        })?;
        let seen: Vec<&str> = self.seen.iter().copied().collect();
        Ok(if seen.is_empty() {
            "nothing".into()
        } else {
            seen.join("+")
        })
    }
}

impl super::Episode for ServerEpisode {
    fn step(&mut self, rng: &mut ChaCha8Rng) -> Result<Step, String> {
        self.input(rng)?;
        self.inputs_left -= 1;
        if self.inputs_left == 0 {
            return self.silence().map(Step::Ended);
        }
        Ok(Step::Continue)
    }
}
