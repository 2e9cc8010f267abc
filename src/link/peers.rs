//! Which peer of a link each system speaks from, and whether a frame that claims a system comes
//! from there. Pure, with `now` passed in: the link tasks own the clock.
//!
//! A system is learned from the first peer it is heard from. A frame that claims it from
//! another peer is *suspect* (the owner decides what to do with it; replies keep going to the
//! known peer) until the known peer has been silent for `relearn_after`: then the system has
//! really moved (a vehicle whose link re-opened on a new port) and the new peer is learned.
//! Without signing this cannot tell who spoke first; the first peer is trusted.

use std::collections::HashMap;
use std::time::{Duration, Instant};

/// What a frame's claimed system says about its sender.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict<K> {
    /// From the system's known peer.
    Known,
    /// The first frame of this system: its peer is learned.
    Learned,
    /// The known peer was silent long enough; this new one is learned instead.
    Moved { from: K },
    /// Another peer claims a system whose known peer is still speaking.
    Suspect { known: K },
}

#[derive(Debug, Clone, Copy)]
struct Peer<K> {
    key: K,
    last_heard: Instant,
}

/// The system -> peer table of one link (`K`: a socket address, a TCP client number).
#[derive(Debug, Clone)]
pub struct PeerTable<K> {
    relearn_after: Duration,
    by_system: HashMap<u8, Peer<K>>,
}

impl<K: Copy + Eq> PeerTable<K> {
    pub fn new(relearn_after: Duration) -> Self {
        Self {
            relearn_after,
            by_system: HashMap::new(),
        }
    }

    /// Judges a frame claiming `system` from `peer`, and learns from it.
    pub fn on_frame(&mut self, system: u8, peer: K, now: Instant) -> Verdict<K> {
        let Some(known) = self.by_system.get_mut(&system) else {
            self.by_system.insert(
                system,
                Peer {
                    key: peer,
                    last_heard: now,
                },
            );
            return Verdict::Learned;
        };
        if known.key == peer {
            known.last_heard = now;
            return Verdict::Known;
        }
        if now.saturating_duration_since(known.last_heard) >= self.relearn_after {
            let from = known.key;
            *known = Peer {
                key: peer,
                last_heard: now,
            };
            return Verdict::Moved { from };
        }
        Verdict::Suspect { known: known.key }
    }

    /// Where replies to `system` go.
    pub fn peer_of(&self, system: u8) -> Option<K> {
        self.by_system.get(&system).map(|p| p.key)
    }

    /// Forgets a peer that is gone (a closed TCP client): its systems are learned afresh.
    pub fn forget_peer(&mut self, peer: K) {
        self.by_system.retain(|_, p| p.key != peer);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RELEARN: Duration = Duration::from_secs(3);

    #[test]
    fn a_second_peer_is_suspect_while_the_first_speaks_and_learned_after_its_silence() {
        let t0 = Instant::now();
        let at = |s: f64| t0 + Duration::from_secs_f64(s);
        let mut t = PeerTable::new(RELEARN);
        assert_eq!(t.on_frame(1, 'a', at(0.0)), Verdict::Learned);
        assert_eq!(t.on_frame(1, 'a', at(1.0)), Verdict::Known);
        assert_eq!(
            t.on_frame(2, 'b', at(1.0)),
            Verdict::Learned,
            "systems are separate"
        );
        // A spoofer at 20 Hz while the vehicle keeps speaking: suspect every time, and it
        // never takes the route.
        for k in 0..100 {
            let now = at(1.0 + f64::from(k) * 0.05);
            assert_eq!(t.on_frame(1, 'x', now), Verdict::Suspect { known: 'a' });
            if k % 20 == 0 {
                assert_eq!(t.on_frame(1, 'a', now), Verdict::Known);
            }
        }
        assert_eq!(t.peer_of(1), Some('a'));
        // The vehicle's old peer goes silent (last heard at 5.0 s): just before the relearn
        // time the new peer is still suspect, from then on it is the vehicle.
        assert_eq!(t.on_frame(1, 'c', at(7.9)), Verdict::Suspect { known: 'a' });
        assert_eq!(t.on_frame(1, 'c', at(8.05)), Verdict::Moved { from: 'a' });
        assert_eq!(t.peer_of(1), Some('c'));
        assert_eq!(t.on_frame(1, 'a', at(8.1)), Verdict::Suspect { known: 'c' });
    }

    #[test]
    fn a_forgotten_peer_frees_its_systems() {
        let t0 = Instant::now();
        let mut t = PeerTable::new(RELEARN);
        t.on_frame(1, 7usize, t0);
        t.on_frame(2, 7usize, t0);
        t.forget_peer(7);
        assert_eq!(t.on_frame(1, 8, t0), Verdict::Learned);
        assert_eq!(t.peer_of(2), None);
    }
}
