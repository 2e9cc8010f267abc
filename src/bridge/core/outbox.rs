//! Everything the core puts out, with one owner: journal records, frames, events and the
//! runner's work. Frames wait behind records: [`Outbox::poll_transmit`] yields nothing while a
//! record is queued, so whoever sends a step's frames has taken (and committed) its records
//! first: "records before frames" holds by construction (ARCHITECTURE.md).

use std::collections::VecDeque;
use std::ops::Range;

use super::Action;
use crate::bridge::events::Event;
use crate::bridge::journal::JournalRecord;
use crate::mavlink::{Address, Msg};

#[derive(Debug, Default)]
pub(super) struct Outbox {
    records: VecDeque<JournalRecord>,
    frames: VecDeque<(Address, Msg)>,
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

    /// A frame for the system at `to`.
    pub(super) fn send(&mut self, to: Address, msg: Msg) {
        self.frames.push_back((to, msg));
    }

    /// A frame for system `system` on each of `links` (a copy per link).
    pub(super) fn send_on(&mut self, links: Range<usize>, system: u8, msg: Msg) {
        let Some(last) = links.clone().last() else {
            return;
        };
        for link in links.start..last {
            self.frames
                .push_back((Address::new(link, system), msg.clone()));
        }
        self.frames.push_back((Address::new(last, system), msg));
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
    pub(super) fn poll_transmit(&mut self) -> Option<(Address, Msg)> {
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
        let to = Address::new(0, 1);
        o.send(to, beat.clone());
        assert!(
            o.poll_transmit().is_some(),
            "no journal: nothing is recorded"
        );
        o.enable_journal();
        o.send(to, beat.clone());
        o.record(JournalRecord::Origin {
            lat_deg: 1.0,
            lon_deg: 2.0,
            alt_m: 3.0,
        });
        assert!(o.poll_transmit().is_none(), "a record is waiting");
        assert!(o.poll_record().is_some());
        assert_eq!(o.poll_transmit().map(|(to, _)| to), Some(to));
        assert!(o.poll_transmit().is_none());
        o.send_on(0..3, 7, beat);
        let to: Vec<Address> = std::iter::from_fn(|| o.poll_transmit())
            .map(|f| f.0)
            .collect();
        assert_eq!(to, [0, 1, 2].map(|l| Address::new(l, 7)), "a copy per link");
    }
}
