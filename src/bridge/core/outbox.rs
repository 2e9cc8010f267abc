//! Everything the core puts out, with one owner: journal records, frames, events and the
//! runner's work. Frames wait behind records: [`Outbox::poll_transmit`] yields nothing while a
//! record is queued, so whoever sends a step's frames has taken (and committed) its records
//! first: "records before frames" holds by construction (ARCHITECTURE.md).

use std::collections::VecDeque;

use super::Action;
use crate::bridge::events::Event;
use crate::bridge::journal::JournalRecord;
use crate::mavlink::Msg;

#[derive(Debug, Default)]
pub(super) struct Outbox {
    records: VecDeque<JournalRecord>,
    frames: VecDeque<(u8, Msg)>,
    events: VecDeque<Event>,
    actions: VecDeque<Action>,
    /// Decisions are queued for the journal (a bridge without one queues none).
    journal: bool,
}

impl Outbox {
    pub(super) fn enable_journal(&mut self) {
        self.journal = true;
    }

    /// A decision for the journal, if there is one.
    pub(super) fn record(&mut self, r: JournalRecord) {
        if self.journal {
            self.records.push_back(r);
        }
    }

    /// A frame for system `to`.
    pub(super) fn send(&mut self, to: u8, msg: Msg) {
        self.frames.push_back((to, msg));
    }

    pub(super) fn emit(&mut self, e: Event) {
        self.events.push_back(e);
    }

    pub(super) fn ask(&mut self, a: Action) {
        self.actions.push_back(a);
    }

    pub(super) fn poll_record(&mut self) -> Option<JournalRecord> {
        self.records.pop_front()
    }

    /// The next frame, once no record is waiting to be committed.
    pub(super) fn poll_transmit(&mut self) -> Option<(u8, Msg)> {
        if !self.records.is_empty() {
            return None;
        }
        self.frames.pop_front()
    }

    pub(super) fn poll_event(&mut self) -> Option<Event> {
        self.events.pop_front()
    }

    pub(super) fn poll_action(&mut self) -> Option<Action> {
        self.actions.pop_front()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::dialect;

    #[test]
    fn frames_wait_until_the_records_of_their_step_are_taken() {
        let mut o = Outbox::default();
        let beat = Msg::HEARTBEAT(dialect::HEARTBEAT_DATA::default());
        o.record(JournalRecord::Origin {
            lat_deg: 1.0,
            lon_deg: 2.0,
            alt_m: 3.0,
        });
        o.send(1, beat.clone());
        assert!(
            o.poll_transmit().is_some(),
            "no journal: nothing is recorded"
        );
        o.enable_journal();
        o.send(1, beat.clone());
        o.record(JournalRecord::Origin {
            lat_deg: 1.0,
            lon_deg: 2.0,
            alt_m: 3.0,
        });
        assert!(o.poll_transmit().is_none(), "a record is waiting");
        assert!(o.poll_record().is_some());
        assert_eq!(o.poll_transmit().map(|(to, _)| to), Some(1));
        assert!(o.poll_transmit().is_none());
    }
}
