//! The bridge's lifecycle: waiting for the fleet until the start-up plan, flying while work is
//! left, done when every target is visited (until an operator adds more), and resuming after a
//! restart from a journal. Apart from the first phase (a new bridge waits for its fleet, a
//! resumed one resumes), its transitions are the methods below, each with its rule.
//!
//! Owns the phase. May not touch anything else: the core asks for a transition and acts on
//! what it says (e.g. reports `all_targets_visited` when [`Phase::all_visited`] is true).

use std::time::Instant;

/// Where the bridge is in its lifecycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Phase {
    /// Waiting for the configured vehicles, until the start-up plan at the latest.
    WaitingForFleet { until: Instant },
    /// Planned at least once (or tried to); work is left.
    Flying,
    /// Every target visited (until an operator adds more).
    Done,
    /// Restarted from a journal: reading back what the vehicles fly, until every vehicle heard
    /// has been judged (or the start-up wait ends). A vehicle the journal has flying a mission
    /// is waited for until `grace` (a heartbeat timeout after the restart; `None` once it has
    /// passed), then counts as lost.
    Resuming {
        until: Instant,
        grace: Option<Instant>,
    },
}

impl Phase {
    pub(super) fn is_resuming(self) -> bool {
        matches!(self, Phase::Resuming { .. })
    }

    /// A plan is asked for: the wait for the fleet is over.
    pub(super) fn planning(&mut self) {
        if let Phase::WaitingForFleet { .. } = self {
            *self = Phase::Flying;
        }
    }

    /// Every target is visited: true when that ends the flying (a resume ends first, and a
    /// bridge that is done already stays so).
    pub(super) fn all_visited(&mut self) -> bool {
        if *self == Phase::Done || self.is_resuming() {
            return false;
        }
        *self = Phase::Done;
        true
    }

    /// An operator added targets: a bridge that was done flies again.
    pub(super) fn work_added(&mut self) {
        if *self == Phase::Done {
            *self = Phase::Flying;
        }
    }

    /// Resuming, and still waiting at `now` for the vehicles the journal has flying (the
    /// grace ends once, at its deadline).
    pub(super) fn in_grace(&mut self, now: Instant) -> bool {
        let Phase::Resuming { grace, .. } = self else {
            return false;
        };
        if grace.is_some_and(|g| now >= g) {
            *grace = None;
        }
        grace.is_some()
    }

    /// The resume is over: what the vehicles fly is judged.
    pub(super) fn resumed(&mut self) {
        *self = Phase::Flying;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lifecycle_moves_only_by_its_rules() {
        let t = Instant::now();
        let mut p = Phase::WaitingForFleet { until: t };
        p.planning();
        assert_eq!(p, Phase::Flying);
        p.planning();
        assert_eq!(p, Phase::Flying, "planning again changes nothing");
        assert!(p.all_visited());
        assert!(!p.all_visited(), "reported once");
        p.work_added();
        assert_eq!(p, Phase::Flying);
        let mut r = Phase::Resuming {
            until: t,
            grace: Some(t),
        };
        assert!(r.in_grace(t - std::time::Duration::from_millis(1)));
        assert!(!r.in_grace(t));
        assert_eq!(
            r,
            Phase::Resuming {
                until: t,
                grace: None
            }
        );
        assert!(!r.all_visited(), "a resume ends before the bridge is done");
        r.planning();
        assert!(r.is_resuming(), "a resume's own plan does not end it");
        r.resumed();
        assert!(r.all_visited());
    }
}
