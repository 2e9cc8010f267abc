//! The targets a lost vehicle may still reach unheard. A vehicle the bridge stops hearing does
//! not stop flying: it goes on with its mission until its own GCS failsafe sends it home
//! (`[bridge] unheard_flight_s`, ArduCopter's `FS_GCS_TIMEOUT`). What it reaches meanwhile is
//! reported to nobody, so a replan that handed those targets on at once would fly them twice.
//! They are *withheld*: kept out of replans until the vehicle is heard again and its
//! MISSION_CURRENT has said which of them it passed (those are credited, the rest are planned),
//! or until `[bridge] withhold_s` has passed without it (then they are planned: a vehicle that
//! never comes back may have flown them, but a target is never dropped). With
//! `withhold_until = "flown_past"` (the default) they go back sooner: once its speed times the
//! time since it was last heard covers the path to the farthest of them, a vehicle still
//! flying has passed them all and one that is gone never will, so waiting longer only makes a
//! dead vehicle's targets late (a vehicle that flew on unheard may then have one flown twice).
//! The rest of its targets are handed on at once.
//!
//! Which targets: those of the mission it holds, started, from the item it was flying, whose
//! distance along the mission from its last reported position is within its speed times
//! `unheard_flight_s`.

use std::time::{Duration, Instant};

use super::planning::local;
use super::{Bridge, Phase};
use crate::bridge::events::{EventKind, Release, Trigger};
use crate::bridge::mission::BuiltMission;
use crate::fleet::WithholdUntil;
use crate::geodesy::{e7_to_deg, LatLonAlt, LocalFrame};
use crate::geometry::Point;

/// Targets kept out of replans while their vehicle is unheard.
#[derive(Debug, Clone)]
pub(super) struct Withheld {
    pub targets: Vec<usize>,
    /// `withhold_s` after the loss.
    pub until: Instant,
    /// When it would have flown past the farthest of them (`withhold_until = "flown_past"`).
    pub passed: Option<Instant>,
}

impl Withheld {
    /// The next moment they go back, and why then.
    fn due(&self) -> (Instant, Release) {
        match self.passed {
            Some(p) if p < self.until => (p, Release::FlownPast),
            _ => (self.until, Release::Expired),
        }
    }

    pub(super) fn deadline(&self) -> Instant {
        self.due().0
    }
}

impl Bridge {
    /// Vehicle i was lost: withholds the unvisited targets it may reach unheard; their ids.
    pub(super) fn withhold_reach(&mut self, i: usize, now: Instant) -> Vec<String> {
        self.vehicles[i].withheld = None;
        if self.settings.withhold_s <= 0.0 {
            return Vec::new();
        }
        let reach = self.unheard_reach(i);
        let Some(farthest_m) = reach.iter().map(|&(_, m)| m).reduce(f64::max) else {
            return Vec::new();
        };
        let until = now + Duration::from_secs_f64(self.settings.withhold_s);
        // It is lost when its silence reached the timeout: it was last heard that long ago.
        let heard = now
            .checked_sub(Duration::from_secs_f64(self.settings.heartbeat_timeout_s))
            .unwrap_or(now);
        let speed = self.vehicles[i].spec.speed;
        let passed = (self.settings.withhold_until == WithholdUntil::FlownPast && speed > 0.0)
            .then(|| heard + Duration::from_secs_f64(farthest_m / speed));
        let targets: Vec<usize> = reach.into_iter().map(|(t, _)| t).collect();
        let ids = targets
            .iter()
            .map(|&t| self.targets[t].waypoint.id.clone())
            .collect();
        self.vehicles[i].withheld = Some(Withheld {
            targets,
            until,
            passed,
        });
        ids
    }

    /// The unvisited targets vehicle i may reach, by its held mission, within
    /// `unheard_flight_s` of flight from where it last said it was, with the path to each
    /// (metres). None when its last HEARTBEAT said it was out of its mission's mode (holding,
    /// returning): it flies none.
    fn unheard_reach(&self, i: usize) -> Vec<(usize, f64)> {
        let v = &self.vehicles[i];
        if v.in_mission_mode == Some(false) {
            return Vec::new();
        }
        let (Some(held), Some(seq), Some(pos), Some(frame)) = (
            v.progress.held().filter(|h| h.started),
            v.progress.flying_seq(),
            v.position,
            self.frame.as_ref(),
        ) else {
            return Vec::new();
        };
        let reach_m = v.spec.speed * self.settings.unheard_flight_s;
        let start = local(frame, pos);
        reachable(&held.mission, seq, start, frame, reach_m)
            .into_iter()
            .filter(|&(t, _)| self.targets[t].visited.is_none())
            .collect()
    }

    /// The targets open to plans: not visited, and not waiting for a lost vehicle to be heard
    /// again. One pass over the withholds and one over the targets (a fleet of 1000 with 2000
    /// targets asks this at every plan).
    pub(super) fn plannable(&self) -> Vec<usize> {
        let mut withheld = vec![false; self.targets.len()];
        for w in self.vehicles.iter().filter_map(|v| v.withheld.as_ref()) {
            for &t in &w.targets {
                withheld[t] = true;
            }
        }
        (0..self.targets.len())
            .filter(|&t| self.targets[t].visited.is_none() && !withheld[t])
            .collect()
    }

    /// Vehicle i's withheld targets go back to the plans (their ids, still unvisited).
    pub(super) fn release_withheld(&mut self, i: usize, reason: Release, now: Instant) {
        let Some(w) = self.vehicles[i].withheld.take() else {
            return;
        };
        let targets: Vec<String> = w
            .targets
            .iter()
            .filter(|&&t| self.targets[t].visited.is_none())
            .map(|&t| self.targets[t].waypoint.id.clone())
            .collect();
        let vehicle = self.vehicles[i].id.clone();
        self.emit(
            now,
            EventKind::WithheldReleased {
                vehicle,
                targets,
                reason,
            },
        );
    }

    /// Ends the withholds whose time is up; a replan plans their targets.
    pub(super) fn withhold_timeouts(&mut self, now: Instant) {
        for i in 0..self.vehicles.len() {
            let Some((at, reason)) = self.vehicles[i].withheld.as_ref().map(Withheld::due) else {
                continue;
            };
            if now < at {
                continue;
            }
            self.release_withheld(i, reason, now);
            let resuming = matches!(self.phase, Phase::Resuming { .. });
            if self.replanning_pays() && !self.replan_due.is_pending() && !resuming {
                let trigger = Trigger::WithholdExpired(self.vehicles[i].id.clone());
                self.replan_due.ask(trigger, now);
            }
        }
    }
}

/// The targets of `mission` within `reach_m` along it, flying from `start` to item `from_seq`
/// and on in order (items without a position, such as a take-off or a speed change, are
/// passed over), each with its distance along that path.
fn reachable(
    mission: &BuiltMission,
    from_seq: u16,
    start: Point,
    frame: &LocalFrame,
    reach_m: f64,
) -> Vec<(usize, f64)> {
    let mut at = start;
    let mut flown = 0.0;
    let mut out = Vec::new();
    for item in mission.items.iter().filter(|it| it.seq >= from_seq) {
        if item.x == 0 && item.y == 0 {
            continue;
        }
        let p = local(
            frame,
            LatLonAlt::new(e7_to_deg(item.x), e7_to_deg(item.y), 0.0),
        );
        flown += (p - at).norm();
        if flown > reach_m {
            break;
        }
        at = p;
        let target = mission.target_seqs.iter().find(|(_, s)| *s == item.seq);
        out.extend(target.map(|&(t, _)| (t, flown)));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bridge::mission::{build, MissionSpec};

    fn frame() -> LocalFrame {
        LocalFrame::new(LatLonAlt::new(47.0, 8.0, 0.0))
    }

    /// A mission through three targets 100 m apart on the x axis, from the origin.
    fn line_mission(frame: &LocalFrame) -> BuiltMission {
        let path: Vec<Point> = (0..4).map(|k| Point::new(100.0 * k as f64, 0.0)).collect();
        let targets: Vec<(usize, Point, f32)> = (1..4).map(|k| (k - 1, path[k], 0.0)).collect();
        let spec = MissionSpec {
            altitude_m: 30.0,
            on_finish: crate::fleet::OnFinish::Loiter,
            home_slot: false,
            takeoff: false,
            start_delay_s: 0.0,
            speed_m_s: None,
        };
        build(frame, &path, &targets, None, spec).unwrap()
    }

    fn seq_of(m: &BuiltMission, t: usize) -> u16 {
        m.target_seqs
            .iter()
            .find(|(x, _)| *x == t)
            .map(|&(_, s)| s)
            .unwrap()
    }

    #[test]
    fn only_the_targets_within_reach_along_the_mission_are_reachable() {
        let f = frame();
        let m = line_mission(&f);
        let first = seq_of(&m, 0);
        let at = |r| -> Vec<usize> {
            let reach = reachable(&m, first, Point::new(0.0, 0.0), &f, r);
            reach.into_iter().map(|(t, _)| t).collect()
        };
        assert_eq!(at(50.0), Vec::<usize>::new());
        assert_eq!(at(101.0), vec![0]);
        assert_eq!(at(250.0), vec![0, 1]);
        assert_eq!(at(1e6), vec![0, 1, 2]);
    }

    #[test]
    fn reach_is_counted_from_the_item_being_flown_and_the_last_position() {
        let f = frame();
        let m = line_mission(&f);
        // Flying to the second target, 20 m short of it: the first was passed already.
        let from = seq_of(&m, 1);
        // Distances are along the mission's stored (rounded) positions: to a few millimetres.
        let near = |r: Vec<(usize, f64)>, want: &[(usize, f64)]| {
            r.len() == want.len()
                && r.iter()
                    .zip(want)
                    .all(|(a, b)| a.0 == b.0 && (a.1 - b.1).abs() < 0.01)
        };
        let r = reachable(&m, from, Point::new(180.0, 0.0), &f, 30.0);
        assert!(near(r.clone(), &[(1, 20.0)]), "{r:?}");
        let r = reachable(&m, from, Point::new(180.0, 0.0), &f, 130.0);
        assert!(near(r.clone(), &[(1, 20.0), (2, 120.0)]), "{r:?}");
    }
}
