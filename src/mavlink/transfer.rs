//! Ground-station side of the mission protocol as sans-IO state machines: upload, download and
//! clear, for any [`MissionKind`]. Each engine is fed every received message with its sender and
//! `now`, is told when its deadline passes, and hands out the messages to send. It ends in a
//! typed outcome, never a hang: every wait is bounded by `RetryConfig`.
//!
//! Loss handling: on silence an upload resends MISSION_COUNT (nothing requested yet) or the last
//! item sent (the request for the next one, or the final ACK, was lost; the vehicle answers the
//! duplicate by re-requesting or re-acknowledging); a download resends its last request.
//! Duplicate requests are answered again and count as retries; requests for a seq out of range,
//! and acceptance before every item was sent, are protocol errors.
//!
//! Owns the ground-station side's state per transfer and its retry count. May not touch the
//! vehicle side (it never names `server`), a link or the clock: it is fed messages and `now`
//! and hands out what to send (`link::session` runs one over a link).

use std::collections::VecDeque;
use std::time::Instant;

use num_traits::ToPrimitive;

use super::dialect::{self, MavMissionResult};
use super::items::MissionItem;
use super::{Endpoint, MissionKind, Msg, RetryConfig};

/// Why a transfer failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransferError {
    #[error("{kind} {op} timed out waiting for {waiting_for} after {retries} retries")]
    Timeout {
        kind: &'static str,
        op: &'static str,
        waiting_for: &'static str,
        retries: u32,
    },
    #[error("{kind} {op} denied by the vehicle: {result} ({code})")]
    Denied {
        kind: &'static str,
        op: &'static str,
        result: String,
        code: u8,
    },
    #[error("{kind} {op} protocol error: {detail}")]
    Protocol {
        kind: &'static str,
        op: &'static str,
        detail: String,
    },
    #[error("{kind} {op} cancelled")]
    Cancelled {
        kind: &'static str,
        op: &'static str,
    },
}

impl TransferError {
    /// The MAV_MISSION_RESULT of a denial, if that is what this is.
    pub fn denial(&self) -> Option<u8> {
        match self {
            TransferError::Denied { code, .. } => Some(*code),
            _ => None,
        }
    }
}

/// What a finished transfer produced.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Upload accepted (with the vehicle's opaque plan id, 0 when it has none) or clear done.
    Accepted { opaque_id: u32 },
    /// Download complete.
    Items(Vec<MissionItem>),
}

/// The shared contract of the three engines.
pub trait Transfer {
    /// Feed one received message and its sender.
    fn handle_message(&mut self, from: Endpoint, msg: &Msg, now: Instant);
    /// Call when `now >= poll_timeout()`.
    fn handle_timeout(&mut self, now: Instant);
    /// Next message to send, if any.
    fn poll_transmit(&mut self) -> Option<Msg>;
    /// When `handle_timeout` must next be called; `None` once finished.
    fn poll_timeout(&self) -> Option<Instant>;
    /// `Some` once the transfer has ended.
    fn outcome(&self) -> Option<&Result<Outcome, TransferError>>;
    /// Stop now: tell the vehicle and end with `Cancelled`.
    fn cancel(&mut self);
}

/// State shared by the engines: addressing, queue, deadline, retries, outcome.
#[derive(Debug)]
struct Core {
    me: Endpoint,
    target: Endpoint,
    kind: MissionKind,
    op: &'static str,
    cfg: RetryConfig,
    queue: VecDeque<Msg>,
    deadline: Option<Instant>,
    retries: u32,
    outcome: Option<Result<Outcome, TransferError>>,
}

impl Core {
    fn new(
        me: Endpoint,
        target: Endpoint,
        kind: MissionKind,
        op: &'static str,
        cfg: RetryConfig,
        now: Instant,
    ) -> Self {
        Self {
            me,
            target,
            kind,
            op,
            cfg,
            queue: VecDeque::new(),
            deadline: Some(now + cfg.step_timeout),
            retries: 0,
            outcome: None,
        }
    }

    /// Is `msg` from our vehicle, addressed to us, about our plan type?
    fn relevant(
        &self,
        from: Endpoint,
        target_system: u8,
        target_component: u8,
        mission_type: dialect::MavMissionType,
    ) -> bool {
        self.outcome.is_none()
            && from.system == self.target.system
            && (self.target.component == 0 || from.component == self.target.component)
            && self.me.accepts(target_system, target_component)
            && MissionKind::from_mav(mission_type) == Some(self.kind)
    }

    fn finish(&mut self, r: Result<Outcome, TransferError>) {
        self.outcome = Some(r);
        self.deadline = None;
    }

    fn fail_ack(&mut self, result: MavMissionResult) {
        let err = if result == MavMissionResult::MAV_MISSION_OPERATION_CANCELLED {
            TransferError::Cancelled {
                kind: self.kind.as_str(),
                op: self.op,
            }
        } else {
            TransferError::Denied {
                kind: self.kind.as_str(),
                op: self.op,
                result: format!("{result:?}"),
                code: result.to_u8().unwrap_or(u8::MAX),
            }
        };
        self.finish(Err(err));
    }

    fn protocol(&mut self, detail: String) {
        let e = TransferError::Protocol {
            kind: self.kind.as_str(),
            op: self.op,
            detail,
        };
        self.finish(Err(e));
    }

    /// Counts a retry at `now`; false (and a timeout outcome) when the budget is spent.
    fn retry(&mut self, now: Instant, waiting_for: &'static str) -> bool {
        if self.retries >= self.cfg.retries {
            let e = TransferError::Timeout {
                kind: self.kind.as_str(),
                op: self.op,
                waiting_for,
                retries: self.retries,
            };
            self.finish(Err(e));
            return false;
        }
        self.retries += 1;
        self.deadline = Some(now + self.cfg.step_timeout);
        true
    }

    fn progress(&mut self, now: Instant) {
        self.retries = 0;
        self.deadline = Some(now + self.cfg.step_timeout);
    }

    fn ack(&self, result: MavMissionResult) -> Msg {
        Msg::MISSION_ACK(dialect::MISSION_ACK_DATA {
            target_system: self.target.system,
            target_component: self.target.component,
            mavtype: result,
            mission_type: self.kind.to_mav(),
            opaque_id: 0,
        })
    }

    fn cancel(&mut self) {
        if self.outcome.is_none() {
            let ack = self.ack(MavMissionResult::MAV_MISSION_OPERATION_CANCELLED);
            self.queue.push_back(ack);
            self.finish(Err(TransferError::Cancelled {
                kind: self.kind.as_str(),
                op: self.op,
            }));
        }
    }
}

macro_rules! delegate_common {
    () => {
        fn poll_transmit(&mut self) -> Option<Msg> {
            self.core.queue.pop_front()
        }
        fn poll_timeout(&self) -> Option<Instant> {
            self.core.deadline
        }
        fn outcome(&self) -> Option<&Result<Outcome, TransferError>> {
            self.core.outcome.as_ref()
        }
        fn cancel(&mut self) {
            self.core.cancel()
        }
    };
}

/// Uploads a plan: MISSION_COUNT, then one MISSION_ITEM_INT per request, until MISSION_ACK.
#[derive(Debug)]
pub struct Upload {
    core: Core,
    items: Vec<MissionItem>,
    /// The seq most recently sent in answer to a request.
    last_sent: Option<u16>,
    /// Every seq has been sent at least once.
    sent_all: Vec<bool>,
}

impl Upload {
    /// Items must be numbered 0..n in order (checked: a gap is a protocol error at once).
    pub fn new(
        me: Endpoint,
        target: Endpoint,
        kind: MissionKind,
        items: Vec<MissionItem>,
        cfg: RetryConfig,
        now: Instant,
    ) -> Self {
        let mut core = Core::new(me, target, kind, "upload", cfg, now);
        let n = items.len();
        if let Some(bad) = items
            .iter()
            .enumerate()
            .find(|(i, it)| it.seq as usize != *i)
        {
            core.protocol(format!("item {} carries seq {}", bad.0, bad.1.seq));
        } else if n > usize::from(u16::MAX) {
            core.protocol(format!("{n} items exceed the protocol's 65535"));
        } else if let Some(bad) = items.iter().find(|it| it.to_msg(target, kind).is_none()) {
            core.protocol(format!(
                "item {} has a command or frame outside the dialect",
                bad.seq
            ));
        } else {
            core.queue.push_back(count_msg(target, kind, n as u16));
        }
        Self {
            core,
            sent_all: vec![false; n],
            items,
            last_sent: None,
        }
    }

    fn send_item(&mut self, seq: u16) {
        // Every item was checked to encode in `new`.
        if let Some(m) = self.items[seq as usize].to_msg(self.core.target, self.core.kind) {
            self.core.queue.push_back(m);
        }
        self.sent_all[seq as usize] = true;
        self.last_sent = Some(seq);
    }

    fn on_request(&mut self, seq: u16, now: Instant) {
        if usize::from(seq) >= self.items.len() {
            let n = self.items.len();
            self.core
                .protocol(format!("vehicle requested item {seq} of a {n}-item plan"));
            return;
        }
        if self.sent_all[seq as usize] {
            // A repeated request (our item was lost) or one going back: it counts against the
            // retry budget, so a vehicle cycling through old requests cannot hold us forever.
            if !self.core.retry(now, "the next item request") {
                return;
            }
        } else {
            self.core.progress(now);
        }
        self.send_item(seq);
    }
}

impl Transfer for Upload {
    // MISSION_REQUEST is deprecated, but ArduPilot still requests items with it.
    #[allow(deprecated)]
    fn handle_message(&mut self, from: Endpoint, msg: &Msg, now: Instant) {
        let Some((ts, tc, mt)) = mission_addressing(msg) else {
            return;
        };
        if !self.core.relevant(from, ts, tc, mt) {
            return;
        }
        match msg {
            Msg::MISSION_REQUEST_INT(r) => self.on_request(r.seq, now),
            // ArduPilot requests with the deprecated MISSION_REQUEST and accepts ITEM_INT answers.
            Msg::MISSION_REQUEST(r) => self.on_request(r.seq, now),
            // ArduPilot NACKs an item it did not expect (our resend of one it already has)
            // with INVALID_SEQUENCE and keeps waiting for the right one: a NACK does not end
            // its upload (research §1.3); its next request moves on, our retries bound it.
            Msg::MISSION_ACK(a)
                if a.mavtype == MavMissionResult::MAV_MISSION_INVALID_SEQUENCE
                    && self.last_sent.is_some() => {}
            Msg::MISSION_ACK(a) if a.mavtype != MavMissionResult::MAV_MISSION_ACCEPTED => {
                self.core.fail_ack(a.mavtype)
            }
            Msg::MISSION_ACK(a) => {
                if self.sent_all.iter().all(|&s| s) {
                    self.core.finish(Ok(Outcome::Accepted {
                        opaque_id: a.opaque_id,
                    }));
                } else {
                    let missing = self.sent_all.iter().position(|s| !s).unwrap_or(0);
                    self.core
                        .protocol(format!("accepted before item {missing} was requested"));
                }
            }
            _ => {}
        }
    }

    fn handle_timeout(&mut self, now: Instant) {
        if self.core.deadline.is_none_or(|d| now < d) {
            return;
        }
        match self.last_sent {
            None => {
                if self.core.retry(now, "the first item request") {
                    let n = self.items.len() as u16;
                    self.core
                        .queue
                        .push_back(count_msg(self.core.target, self.core.kind, n));
                }
            }
            Some(seq) => {
                if self
                    .core
                    .retry(now, "the next item request or the acknowledgement")
                {
                    self.send_item(seq);
                }
            }
        }
    }

    delegate_common!();
}

/// Downloads a plan: MISSION_REQUEST_LIST, MISSION_COUNT, then MISSION_REQUEST_INT per item,
/// and a final MISSION_ACK.
#[derive(Debug)]
pub struct Download {
    core: Core,
    count: Option<u16>,
    items: Vec<MissionItem>,
}

impl Download {
    pub fn new(
        me: Endpoint,
        target: Endpoint,
        kind: MissionKind,
        cfg: RetryConfig,
        now: Instant,
    ) -> Self {
        let mut core = Core::new(me, target, kind, "download", cfg, now);
        core.queue.push_back(request_list_msg(target, kind));
        Self {
            core,
            count: None,
            items: Vec::new(),
        }
    }

    fn request_next(&mut self) {
        let seq = self.items.len() as u16;
        self.core.queue.push_back(Msg::MISSION_REQUEST_INT(
            dialect::MISSION_REQUEST_INT_DATA {
                seq,
                target_system: self.core.target.system,
                target_component: self.core.target.component,
                mission_type: self.core.kind.to_mav(),
            },
        ));
    }

    fn complete_if_done(&mut self) {
        if self.count == Some(self.items.len() as u16) {
            let ack = self.core.ack(MavMissionResult::MAV_MISSION_ACCEPTED);
            self.core.queue.push_back(ack);
            let items = std::mem::take(&mut self.items);
            self.core.finish(Ok(Outcome::Items(items)));
        }
    }
}

impl Transfer for Download {
    fn handle_message(&mut self, from: Endpoint, msg: &Msg, now: Instant) {
        let Some((ts, tc, mt)) = mission_addressing(msg) else {
            return;
        };
        if !self.core.relevant(from, ts, tc, mt) {
            return;
        }
        match msg {
            Msg::MISSION_COUNT(c) if self.count.is_none() => {
                self.count = Some(c.count);
                self.core.progress(now);
                self.complete_if_done();
                if self.core.outcome.is_none() {
                    self.request_next();
                }
            }
            // Duplicates and items ahead of the one requested are ignored; the request is
            // repeated on the next timeout.
            Msg::MISSION_ITEM_INT(it)
                if self.count.is_some() && usize::from(it.seq) == self.items.len() =>
            {
                self.items.push(MissionItem::from_data(it));
                self.core.progress(now);
                self.complete_if_done();
                if self.core.outcome.is_none() {
                    self.request_next();
                }
            }
            Msg::MISSION_ACK(a) if a.mavtype != MavMissionResult::MAV_MISSION_ACCEPTED => {
                self.core.fail_ack(a.mavtype);
            }
            _ => {}
        }
    }

    fn handle_timeout(&mut self, now: Instant) {
        if self.core.deadline.is_none_or(|d| now < d) {
            return;
        }
        match self.count {
            None => {
                if self.core.retry(now, "the item count") {
                    self.core
                        .queue
                        .push_back(request_list_msg(self.core.target, self.core.kind));
                }
            }
            Some(_) => {
                if self.core.retry(now, "the requested item") {
                    self.request_next();
                }
            }
        }
    }

    delegate_common!();
}

/// Clears a plan: MISSION_CLEAR_ALL until MISSION_ACK.
#[derive(Debug)]
pub struct Clear {
    core: Core,
}

impl Clear {
    pub fn new(
        me: Endpoint,
        target: Endpoint,
        kind: MissionKind,
        cfg: RetryConfig,
        now: Instant,
    ) -> Self {
        let mut core = Core::new(me, target, kind, "clear", cfg, now);
        core.queue.push_back(clear_msg(target, kind));
        Self { core }
    }
}

impl Transfer for Clear {
    fn handle_message(&mut self, from: Endpoint, msg: &Msg, _now: Instant) {
        let Some((ts, tc, mt)) = mission_addressing(msg) else {
            return;
        };
        if let Msg::MISSION_ACK(a) = msg {
            if !self.core.relevant(from, ts, tc, mt) {
                return;
            }
            if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED {
                self.core.finish(Ok(Outcome::Accepted {
                    opaque_id: a.opaque_id,
                }));
            } else {
                self.core.fail_ack(a.mavtype);
            }
        }
    }

    fn handle_timeout(&mut self, now: Instant) {
        if self.core.deadline.is_some_and(|d| now >= d)
            && self.core.retry(now, "the acknowledgement")
        {
            self.core
                .queue
                .push_back(clear_msg(self.core.target, self.core.kind));
        }
    }

    delegate_common!();
}

/// Target system, target component and mission type of the mission-protocol messages a
/// ground station receives.
#[allow(deprecated)] // MISSION_REQUEST: still sent by ArduPilot
fn mission_addressing(msg: &Msg) -> Option<(u8, u8, dialect::MavMissionType)> {
    match msg {
        Msg::MISSION_COUNT(c) => Some((c.target_system, c.target_component, c.mission_type)),
        Msg::MISSION_ITEM_INT(i) => Some((i.target_system, i.target_component, i.mission_type)),
        Msg::MISSION_ACK(a) => Some((a.target_system, a.target_component, a.mission_type)),
        Msg::MISSION_REQUEST_INT(r) => Some((r.target_system, r.target_component, r.mission_type)),
        Msg::MISSION_REQUEST(r) => Some((r.target_system, r.target_component, r.mission_type)),
        _ => None,
    }
}

fn count_msg(target: Endpoint, kind: MissionKind, count: u16) -> Msg {
    Msg::MISSION_COUNT(dialect::MISSION_COUNT_DATA {
        count,
        target_system: target.system,
        target_component: target.component,
        mission_type: kind.to_mav(),
        opaque_id: 0,
    })
}

fn request_list_msg(target: Endpoint, kind: MissionKind) -> Msg {
    Msg::MISSION_REQUEST_LIST(dialect::MISSION_REQUEST_LIST_DATA {
        target_system: target.system,
        target_component: target.component,
        mission_type: kind.to_mav(),
    })
}

fn clear_msg(target: Endpoint, kind: MissionKind) -> Msg {
    Msg::MISSION_CLEAR_ALL(dialect::MISSION_CLEAR_ALL_DATA {
        target_system: target.system,
        target_component: target.component,
        mission_type: kind.to_mav(),
    })
}

#[cfg(test)]
mod tests;
