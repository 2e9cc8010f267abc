//! The upload side of the mission server: MISSION_COUNT, each MISSION_ITEM_INT, the repeated
//! requests and the giving up, and the completed plan's checks and storage, by the server's
//! [`Rules`](super::Rules).

use std::time::Instant;

use super::rules::{Protocol, Refusal, Timing};
use super::{MissionServer, Receiving, ServerEvent, Stored};
use crate::mavlink::dialect::{MavMissionResult, MavSeverity};
use crate::mavlink::items::MissionItem;
use crate::mavlink::{Endpoint, MissionKind};

impl MissionServer {
    /// Re-requests items on silence; an upload silent past the rules' limit is given up (a
    /// partial upload never holds a slot for long).
    pub fn handle_timeout(&mut self, now: Instant) {
        let mut k = 0;
        while k < self.receiving.len() {
            let r = &self.receiving[k];
            if now < r.deadline {
                k += 1;
                continue;
            }
            let (from, kind, seq) = (r.from, r.kind, r.items.len() as u16);
            let give_up = match self.rules.timing {
                Timing::Retries(rc) => r.retries >= rc.retries,
                Timing::Silence { give_up, .. } => now >= r.heard_at + give_up,
            };
            if give_up {
                self.receiving.remove(k);
                self.give_up(from, kind);
                continue;
            }
            let r = &mut self.receiving[k];
            r.retries += 1;
            r.requested_at = now;
            r.deadline = next_deadline(self.rules.timing, r);
            self.request(from, kind, seq);
            k += 1;
        }
    }

    /// An upload silent too long: the sender is told (OPERATION_CANCELLED), except by PX4,
    /// which says "Operation timeout" and goes idle.
    fn give_up(&mut self, from: Endpoint, kind: MissionKind) {
        match self.rules.protocol {
            Protocol::Px4 => self.text(MavSeverity::MAV_SEVERITY_CRITICAL, "Operation timeout"),
            Protocol::ArduPilot | Protocol::Spec => {
                if self.rules.protocol == Protocol::ArduPilot && kind == MissionKind::Fence {
                    self.text(MavSeverity::MAV_SEVERITY_WARNING, "Fence upload timeout");
                }
                self.ack(
                    from,
                    kind.to_mav(),
                    MavMissionResult::MAV_MISSION_OPERATION_CANCELLED,
                    0,
                );
            }
        }
        self.events
            .push_back(ServerEvent::UploadAbandoned { kind, from });
    }

    /// The upload that makes this sender's MISSION_COUNT wait, if any: another sender's (of
    /// the same kind for ArduPilot, of any kind otherwise), or for PX4 any upload at all.
    fn busy_with(&self, from: Endpoint, kind: MissionKind) -> Option<usize> {
        if self.cfg.per_sender {
            return None;
        }
        self.receiving
            .iter()
            .position(|r| match self.rules.protocol {
                Protocol::Px4 => true,
                Protocol::ArduPilot => r.from != from && r.kind == kind,
                Protocol::Spec => r.from != from,
            })
    }

    pub(super) fn on_count(&mut self, from: Endpoint, kind: MissionKind, count: u16, now: Instant) {
        if let Some(k) = self.busy_with(from, kind) {
            self.on_busy_count(from, kind, k);
            return;
        }
        if self.refuse_uploads_until.is_some_and(|t| now < t) {
            self.ack(
                from,
                kind.to_mav(),
                MavMissionResult::MAV_MISSION_NO_SPACE,
                0,
            );
            return;
        }
        let capacity = self.rules.capacity(kind);
        if count > capacity {
            self.ack(
                from,
                kind.to_mav(),
                MavMissionResult::MAV_MISSION_NO_SPACE,
                0,
            );
            if self.rules.protocol == Protocol::ArduPilot {
                let text = format!("Only {capacity} items are supported");
                self.text(MavSeverity::MAV_SEVERITY_WARNING, text);
            }
            self.events
                .push_back(ServerEvent::UploadTooLarge { kind, from, count });
            return;
        }
        // The same sender may restart its own upload.
        self.receiving.retain(|r| r.from != from);
        if self.rules.written_as_received(kind) {
            // AP_Mission::truncate at MISSION_COUNT: the old mission beyond `count` is gone.
            if let Some(p) = self.plans.get_mut(&kind) {
                p.items.truncate(usize::from(count));
            }
        }
        if count == 0 {
            self.complete(from, kind, Vec::new());
            return;
        }
        let mut r = Receiving {
            from,
            kind,
            count,
            items: Vec::with_capacity(usize::from(count)),
            deadline: now,
            requested_at: now,
            heard_at: now,
            retries: 0,
        };
        r.deadline = next_deadline(self.rules.timing, &r);
        self.receiving.push(r);
        self.request(from, kind, 0);
    }

    /// A MISSION_COUNT while upload `k` is in progress.
    fn on_busy_count(&mut self, from: Endpoint, kind: MissionKind, k: usize) {
        if self.rules.protocol != Protocol::Px4 {
            // One transfer at a time; the same sender may restart its own.
            self.ack(from, kind.to_mav(), MavMissionResult::MAV_MISSION_DENIED, 0);
            return;
        }
        // PX4 in GETLIST: before the first item it re-requests it ("our MISSION_REQUEST was
        // lost"); after, it answers ERROR to the transfer's partner and carries on.
        let (partner, partner_kind, started) = {
            let r = &self.receiving[k];
            (r.from, r.kind, !r.items.is_empty())
        };
        if started {
            self.text(MavSeverity::MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Busy");
            self.ack(
                partner,
                partner_kind.to_mav(),
                MavMissionResult::MAV_MISSION_ERROR,
                0,
            );
        } else {
            self.request(partner, partner_kind, 0);
        }
    }

    pub(super) fn on_item(
        &mut self,
        from: Endpoint,
        kind: MissionKind,
        item: MissionItem,
        now: Instant,
    ) {
        let slot = self.slot(from).filter(|&k| self.receiving[k].kind == kind);
        let Some(k) = slot else {
            self.on_stray_item(from, kind, item);
            return;
        };
        let expected = self.receiving[k].items.len() as u16;
        if self.rules.protocol == Protocol::Px4 {
            self.receiving[k].heard_at = now;
        }
        if item.seq != expected {
            match self.rules.protocol {
                // Out of order or a duplicate: ask again for the one we need.
                Protocol::Spec => self.request(from, kind, expected),
                // A NACK that does not end the upload: the right item is still awaited.
                Protocol::ArduPilot => self.ack(
                    from,
                    kind.to_mav(),
                    MavMissionResult::MAV_MISSION_INVALID_SEQUENCE,
                    0,
                ),
                // "Item sequence not expected, ignore item" (the 250 ms re-request follows).
                Protocol::Px4 => {}
            }
            return;
        }
        if let Some(Err(refusal)) = self.rules.item_check.map(|c| c(kind, &item)) {
            self.receiving.remove(k);
            self.refuse(from, kind, refusal);
            return;
        }
        if self.rules.written_as_received(kind) {
            let stored = self.rules.store(kind, &item);
            let plan = &mut self.plans.entry(kind).or_default().items;
            match plan.get_mut(usize::from(item.seq)) {
                Some(slot) => *slot = stored,
                None => plan.push(stored),
            }
        }
        let timing = self.rules.timing;
        let r = &mut self.receiving[k];
        r.items.push(item);
        r.retries = 0;
        (r.heard_at, r.requested_at) = (now, now);
        r.deadline = next_deadline(timing, r);
        if r.items.len() == usize::from(r.count) {
            let items = std::mem::take(&mut r.items);
            self.receiving.remove(k);
            self.complete(from, kind, items);
        } else {
            self.request(from, kind, expected + 1);
        }
    }

    /// An item from a sender with no upload of its kind in progress.
    fn on_stray_item(&mut self, from: Endpoint, kind: MissionKind, item: MissionItem) {
        if self.rules.protocol == Protocol::ArduPilot {
            // Someone else's upload of this kind: the sequence is checked first, then the
            // sender ("make sure the item is coming from the system that initiated the upload").
            if let Some(r) = self.receiving.iter().find(|r| r.kind == kind) {
                let result = if item.seq != r.items.len() as u16 {
                    MavMissionResult::MAV_MISSION_INVALID_SEQUENCE
                } else {
                    MavMissionResult::MAV_MISSION_DENIED
                };
                self.ack(from, kind.to_mav(), result, 0);
                return;
            }
        }
        // The final ACK was lost and the sender repeated its last item: acknowledge again.
        if let Some((f, k, count)) = self.last_completed {
            if f == from && k == kind && u32::from(item.seq) + 1 == u32::from(count) {
                let id = self.opaque_id(kind);
                self.ack(
                    from,
                    kind.to_mav(),
                    MavMissionResult::MAV_MISSION_ACCEPTED,
                    id,
                );
            }
        }
    }

    pub(super) fn slot(&self, from: Endpoint) -> Option<usize> {
        self.receiving.iter().position(|r| r.from == from)
    }

    /// A complete upload: decided by the owner, or stored at once.
    pub(super) fn complete(&mut self, from: Endpoint, kind: MissionKind, items: Vec<MissionItem>) {
        if self.cfg.confirm_uploads {
            self.awaiting
                .retain(|(f, k, _)| !(*f == from && *k == kind));
            self.awaiting.push((from, kind, items.clone()));
            self.events
                .push_back(ServerEvent::UploadReceived { kind, from, items });
        } else {
            self.commit(from, kind, items);
        }
    }

    /// Stores a complete upload (after the rules' whole-plan check) and acknowledges it.
    pub(super) fn commit(&mut self, from: Endpoint, kind: MissionKind, items: Vec<MissionItem>) {
        if let Some(Err(refusal)) = self.rules.plan_check.map(|c| c(kind, &items)) {
            self.refuse(from, kind, refusal);
            return;
        }
        let opaque_id = self.rules.plan_id(&items);
        let n = items.len();
        let stored = items.iter().map(|it| self.rules.store(kind, it)).collect();
        self.last_completed = Some((from, kind, n as u16));
        self.plans.insert(
            kind,
            Stored {
                items: stored,
                opaque_id,
            },
        );
        self.ack(
            from,
            kind.to_mav(),
            MavMissionResult::MAV_MISSION_ACCEPTED,
            opaque_id,
        );
        self.events.push_back(ServerEvent::PlanReplaced {
            kind,
            from,
            items: n,
        });
    }

    /// An item or a plan the rules refuse: the texts, then the result.
    fn refuse(&mut self, from: Endpoint, kind: MissionKind, refusal: Refusal) {
        for (severity, text) in refusal.texts {
            self.text(severity, text);
        }
        self.ack(from, kind.to_mav(), refusal.result, 0);
    }
}

/// When an upload's next request or its end is due.
fn next_deadline(timing: Timing, r: &Receiving) -> Instant {
    match timing {
        Timing::Retries(rc) => r.requested_at + rc.step_timeout,
        Timing::Silence { resend, give_up } => (r.requested_at + resend).min(r.heard_at + give_up),
    }
}
