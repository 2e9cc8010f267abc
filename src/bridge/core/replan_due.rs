//! When the next replan is due and why: the one owner of that decision. A trigger asks for a
//! replan (`ask`: the newest reason is the one reported) or only if none is pending
//! (`ask_unless_due`: an earlier reason stands); the timeout takes it once it is due.
//!
//! A replan is due `[bridge] replan_settle_s` after the first event that asked for it, and
//! later events within that window join it: vehicles lost at once (their silences end
//! together) make one replan, not a chain of plans each superseded by the next loss.

use std::time::{Duration, Instant};

use crate::bridge::events::Trigger;

#[derive(Debug)]
pub(super) struct ReplanDue {
    pending: Option<(Trigger, Instant)>,
    settle: Duration,
}

impl ReplanDue {
    pub(super) fn new(settle: Duration) -> Self {
        Self {
            pending: None,
            settle,
        }
    }

    /// A replan for `trigger`: due a settle window from `now`, or with the one pending (whose
    /// trigger it replaces).
    pub(super) fn ask(&mut self, trigger: Trigger, now: Instant) {
        let at = self.deadline().unwrap_or(now + self.settle);
        self.pending = Some((trigger, at));
    }

    /// A replan for `trigger`, due a settle window from `now`, unless one is already pending.
    pub(super) fn ask_unless_due(&mut self, trigger: Trigger, now: Instant) {
        let at = now + self.settle;
        self.pending.get_or_insert((trigger, at));
    }

    pub(super) fn is_pending(&self) -> bool {
        self.pending.is_some()
    }

    /// When the pending replan is due.
    pub(super) fn deadline(&self) -> Option<Instant> {
        self.pending.as_ref().map(|(_, at)| *at)
    }

    /// The pending trigger, taken, once it is due at `now`.
    pub(super) fn take_due(&mut self, now: Instant) -> Option<Trigger> {
        match &self.pending {
            Some((_, at)) if now >= *at => self.pending.take().map(|(t, _)| t),
            _ => None,
        }
    }

    /// Nothing is pending any more (a plan that covers it was asked for).
    pub(super) fn clear(&mut self) {
        self.pending = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_within_the_settle_window_make_one_replan_with_the_newest_reason() {
        let t0 = Instant::now();
        let ms = |n| t0 + Duration::from_millis(n);
        let mut due = ReplanDue::new(Duration::from_millis(300));
        due.ask(Trigger::VehicleLost("uav1".into()), t0);
        due.ask(Trigger::VehicleLost("uav2".into()), ms(40));
        due.ask_unless_due(Trigger::FenceReceived, ms(100));
        assert_eq!(due.deadline(), Some(ms(300)));
        assert_eq!(due.take_due(ms(299)), None);
        assert_eq!(
            due.take_due(ms(300)),
            Some(Trigger::VehicleLost("uav2".into()))
        );
        assert!(!due.is_pending());
        // The next event opens a window of its own.
        due.ask_unless_due(Trigger::FenceReceived, ms(500));
        assert_eq!(due.deadline(), Some(ms(800)));
    }
}
