//! Which mission a vehicle's progress reports are about, as plain data fed with what the bridge
//! saw: the mission the vehicle *holds* (the last one whose upload it acknowledged, or the one
//! read back after a restart) is kept apart from the newest plan the bridge is uploading, and a
//! MISSION_ITEM_REACHED or MISSION_CURRENT is credited to the mission it belongs to.
//!
//! - Held and started (pointed at its first item since it was accepted): the vehicle flies its
//!   items in order from there, so item `s` reached is that mission's item, and MISSION_CURRENT
//!   `seq` (with that mission's item count) says every item before `seq` was passed.
//! - While a newer mission is being uploaded: an autopilot that replaces its mission at the
//!   final ACK (PX4) still flies the held one, whose reports all count. One that writes items in
//!   place as they arrive (ArduPilot, and the generic family) may already fly a new item at an
//!   index the upload has sent, so only item indices that cannot have been overwritten are
//!   credited to the held mission: those up to the item it flew when the upload began (finished
//!   from memory) and those the upload has not sent yet.
//! - Accepted, not started yet: the PX4 kind flies the new mission from item 0, so it counts
//!   as started there. The in-place kind finishes the item it was flying (credited to the old
//!   mission), then goes on in the new mission's storage order: new items after that index are
//!   the new mission's. When the vehicle moved on during the upload, which version of its
//!   current item it loaded is unknown, and nothing is credited until it is started.
//!
//! Reports the rules cannot attribute are ignored: a target may then be flown twice, never
//! marked visited without being flown.
//!
//! Owns which mission a vehicle holds and what its reports credit. May not touch the ledger or
//! the events: the core credits the targets it returns.

use crate::bridge::mission::BuiltMission;
use crate::mavlink::autopilot::Replacement;

/// A mission a vehicle holds.
#[derive(Debug, Clone)]
pub(super) struct Held {
    /// The bridge's number of the mission (`VehicleState::mission_no`).
    pub no: u64,
    pub mission: BuiltMission,
    /// Pointed at its first item since it was accepted: flown in order from there.
    pub started: bool,
}

impl Held {
    fn target_at(&self, seq: u16) -> Option<usize> {
        target_at(&self.mission, seq)
    }
}

fn target_at(m: &BuiltMission, seq: u16) -> Option<usize> {
    m.target_seqs
        .iter()
        .find(|(_, s)| *s == seq)
        .map(|&(t, _)| t)
}

/// A newer mission's upload under way.
#[derive(Debug, Clone, Copy)]
struct Upload {
    /// The held mission's item the vehicle flew when the upload began, if known.
    active: Option<u16>,
    /// Items 0..sent may have been written (the most any attempt sent).
    sent: u16,
}

/// What the bridge knows of the mission on one vehicle.
#[derive(Debug, Clone, Default)]
pub(super) struct Progress {
    held: Option<Held>,
    /// The held mission's item the vehicle flies, as it last said.
    current: Option<u16>,
    upload: Option<Upload>,
    /// Accepted, not started, in-place kind: the mission it replaced and that mission's item
    /// the vehicle is finishing.
    replaced: Option<(BuiltMission, u16)>,
}

impl Progress {
    pub fn held(&self) -> Option<&Held> {
        self.held.as_ref()
    }

    /// The held mission's item the vehicle flies, as it last said.
    pub fn flying_seq(&self) -> Option<u16> {
        self.current
    }

    /// The vehicle holds `held`, flying item `current` (after a restart: read back).
    pub fn hold(&mut self, held: Held, current: Option<u16>) {
        *self = Progress {
            held: Some(held),
            current,
            ..Progress::default()
        };
    }

    /// The upload of a newer mission begins (again).
    pub fn upload_began(&mut self) {
        let active = self.current;
        let sent = self.upload.map_or(0, |u| u.sent);
        self.upload = Some(Upload { active, sent });
    }

    /// The upload sent item `seq`.
    pub fn item_sent(&mut self, seq: u16) {
        if let Some(u) = self.upload.as_mut() {
            u.sent = u.sent.max(seq.saturating_add(1));
        }
    }

    /// The vehicle acknowledged the whole of `mission` (numbered `no`).
    pub fn accepted(&mut self, no: u64, mission: BuiltMission, how: Replacement) {
        let upload = self.upload.take();
        let old = self.held.take();
        self.replaced = None;
        let started = match how {
            Replacement::AtFinalAck => {
                self.current = Some(0);
                true
            }
            Replacement::InPlace => {
                // Still on the item it flew when the upload began: that item is finished
                // from memory, as it was.
                let still = upload.is_some_and(|u| u.active.is_some() && u.active == self.current);
                if let (Some(h), Some(c), true) = (old, self.current, still) {
                    if h.started {
                        self.replaced = Some((h.mission, c));
                    }
                }
                false
            }
        };
        self.held = Some(Held {
            no,
            mission,
            started,
        });
    }

    /// The vehicle was pointed at item `first` of the held mission (or started there).
    pub fn pointed(&mut self, first: u16) {
        if let Some(h) = self.held.as_mut() {
            h.started = true;
        }
        self.replaced = None;
        self.current = Some(first);
    }

    /// Whether item `seq` of the held mission cannot have been overwritten by the upload.
    fn unwritten(&self, seq: u16, how: Replacement) -> bool {
        match (self.upload, how) {
            (None, _) | (_, Replacement::AtFinalAck) => true,
            (Some(u), Replacement::InPlace) => u.active.is_some_and(|a| seq <= a) || seq >= u.sent,
        }
    }

    /// MISSION_ITEM_REACHED `seq`: the target it reached, if the report can be attributed.
    pub fn reached(&mut self, seq: u16, how: Replacement) -> Option<usize> {
        // It flies on from there, whichever mission the item was of.
        self.current = Some(self.current.unwrap_or(0).max(seq.saturating_add(1)));
        if let Some((old, active)) = &self.replaced {
            if seq <= *active {
                return target_at(old, seq);
            }
            let t = self.held.as_ref().and_then(|h| h.target_at(seq));
            return t.filter(|_| self.unwritten(seq, how));
        }
        let t = self.held.as_ref().filter(|h| h.started)?.target_at(seq);
        t.filter(|_| self.unwritten(seq, how))
    }

    /// MISSION_CURRENT `seq` of `total` items: the targets it has passed.
    pub fn current(&mut self, seq: u16, total: u16, how: Replacement) -> Vec<usize> {
        let Some(held) = self.held.as_ref() else {
            return Vec::new();
        };
        if usize::from(total) != held.mission.items.len() {
            return Vec::new();
        }
        let (from, finished) = match &self.replaced {
            Some((_, active)) if seq <= *active => return Vec::new(),
            Some((old, active)) => (Some(*active), target_at(old, *active)),
            None if !held.started => return Vec::new(),
            None => (None, None),
        };
        let passed: Vec<usize> = held
            .mission
            .target_seqs
            .iter()
            .filter(|&&(_, s)| s < seq && from.is_none_or(|a| s > a))
            .filter(|&&(_, s)| self.unwritten(s, how))
            .map(|&(t, _)| t)
            .collect();
        self.current = Some(seq);
        finished.into_iter().chain(passed).collect()
    }
}

#[cfg(test)]
mod tests;
