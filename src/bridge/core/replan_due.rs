//! When the next replan is due and why: the one owner of that decision. A trigger asks for a
//! replan now (`ask`: the newest reason is the one reported) or only if none is pending
//! (`ask_unless_due`: an earlier reason stands); the timeout takes it once it is due.

use std::time::Instant;

use crate::bridge::events::Trigger;

#[derive(Debug, Default)]
pub(super) struct ReplanDue(Option<(Trigger, Instant)>);

impl ReplanDue {
    /// A replan for `trigger` from `now`, replacing any pending one.
    pub(super) fn ask(&mut self, trigger: Trigger, now: Instant) {
        self.0 = Some((trigger, now));
    }

    /// A replan for `trigger` from `now`, unless one is already pending.
    pub(super) fn ask_unless_due(&mut self, trigger: Trigger, now: Instant) {
        self.0.get_or_insert((trigger, now));
    }

    pub(super) fn is_pending(&self) -> bool {
        self.0.is_some()
    }

    /// When the pending replan is due.
    pub(super) fn deadline(&self) -> Option<Instant> {
        self.0.as_ref().map(|(_, at)| *at)
    }

    /// The pending trigger, taken, once it is due at `now`.
    pub(super) fn take_due(&mut self, now: Instant) -> Option<Trigger> {
        match &self.0 {
            Some((_, at)) if now >= *at => self.0.take().map(|(t, _)| t),
            _ => None,
        }
    }

    /// Nothing is pending any more (a plan that covers it was asked for).
    pub(super) fn clear(&mut self) {
        self.0 = None;
    }
}
