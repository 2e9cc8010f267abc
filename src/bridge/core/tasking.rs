//! What one vehicle was last given: its newest mission (being uploaded, or accepted) with its
//! number, the targets of that mission in order, and whether the last one was refused for
//! lacking an assigned target. The planning, the resume and the refusal of incomplete missions
//! all change it, only through these methods.
//!
//! Owns a vehicle's tasking. May not touch the pipeline, the ledger or the progress credit:
//! they read the mission from here.

use crate::bridge::mission::BuiltMission;

/// A vehicle's newest mission and the targets it was given.
#[derive(Debug, Default)]
pub(super) struct Tasking {
    /// The newest mission built for it, numbered `mission_no`.
    mission: Option<BuiltMission>,
    mission_no: u64,
    /// Target indices of its newest mission, in order.
    assigned: Vec<usize>,
    /// Its last mission was refused for lacking an assigned target (`mission_incomplete`);
    /// a second refusal in a row gives it up.
    refused: bool,
}

impl Tasking {
    /// The newest mission, if it has one.
    pub(super) fn mission(&self) -> Option<&BuiltMission> {
        self.mission.as_ref()
    }

    /// The number of the newest mission (0 before any).
    pub(super) fn mission_no(&self) -> u64 {
        self.mission_no
    }

    /// The targets of the newest mission, in order.
    pub(super) fn assigned(&self) -> &[usize] {
        &self.assigned
    }

    /// A plan gave it `assigned`, flown by `mission` (the next number).
    pub(super) fn give(&mut self, assigned: Vec<usize>, mission: BuiltMission) {
        self.assigned = assigned;
        self.refused = false;
        self.mission = Some(mission);
        self.mission_no += 1;
    }

    /// After a restart: the mission the journal says it was flying, numbered 1.
    pub(super) fn recovered(&mut self, mission: BuiltMission) {
        self.assigned = mission.target_seqs.iter().map(|&(t, _)| t).collect();
        self.mission = Some(mission);
        self.mission_no = 1;
    }

    /// A plan gave its targets to others (its mission stays until a new one replaces it).
    pub(super) fn lose_targets(&mut self) {
        self.assigned.clear();
    }

    /// It keeps neither mission nor targets.
    pub(super) fn drop_mission(&mut self) {
        self.mission = None;
        self.assigned.clear();
    }

    /// Its mission was refused as incomplete: whether the one before was too.
    pub(super) fn refuse(&mut self) -> bool {
        std::mem::replace(&mut self.refused, true)
    }

    /// The mission now starts at item `seq` (its targets before it were reached).
    pub(super) fn start_later(&mut self, seq: u16) {
        if let Some(m) = self.mission.as_mut() {
            m.first_seq = seq;
        }
    }

    /// Test access: a gap in the targets, for the self-check's tests.
    #[cfg(test)]
    pub(super) fn assigned_mut(&mut self) -> &mut Vec<usize> {
        &mut self.assigned
    }
}
