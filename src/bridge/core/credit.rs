//! Progress credited to the mission a vehicle holds (`progress`), and what it changes: a target
//! reached under an older mission, or by a vehicle the bridge had given up for lost, is dropped
//! from every mission that still holds it (a replan); a vehicle whose HEARTBEAT says it left its
//! mission (a GCS failsafe's RTL) is credited what its MISSION_CURRENT says it passed, then
//! re-planned; a lost vehicle heard again is credited the same way before anyone plans with it.

use std::time::{Duration, Instant};

use super::{Bridge, Phase};
use crate::bridge::events::{EventKind, Release, Trigger};
use crate::bridge::journal::JournalRecord;
use crate::bridge::pipeline::PipelineEvent;
use crate::mavlink::dialect::MavMissionType;
use crate::mavlink::{MissionKind, Msg};

impl Bridge {
    /// How long a vehicle that left its mission or came back is waited for, for the
    /// MISSION_CURRENT that says what it passed (it comes at 1 Hz).
    fn progress_wait(&self) -> Duration {
        Duration::from_secs_f64(self.settings.heartbeat_timeout_s)
    }

    /// A vehicle's own reports of its mission: its mode, items reached, its current item.
    pub(super) fn on_progress_message(&mut self, i: usize, msg: &Msg, now: Instant) {
        let how = self.vehicles[i].family.replacement();
        match msg {
            Msg::HEARTBEAT(h) => {
                let v = &mut self.vehicles[i];
                let in_mission = v.family.flies_mission(h.custom_mode);
                v.in_mission_mode = Some(in_mission);
                if !in_mission && v.pipeline.is_flying() {
                    self.left_mission(i, now);
                }
            }
            Msg::MISSION_ITEM_REACHED(r) => {
                if let Some(t) = self.vehicles[i].progress.reached(r.seq, how) {
                    self.credit(i, t, now);
                }
            }
            Msg::MISSION_CURRENT(c) => {
                let passed = self.vehicles[i].progress.current(c.seq, c.total, how);
                for t in passed {
                    self.credit(i, t, now);
                }
                if self.vehicles[i].awaiting.is_some() {
                    self.resolve_awaiting(i, now);
                }
            }
            _ => {}
        }
    }

    /// What a pipeline's upload and start tell about the mission the vehicle holds.
    pub(super) fn on_pipeline_progress(&mut self, i: usize, ev: &PipelineEvent) {
        let v = &mut self.vehicles[i];
        match ev {
            PipelineEvent::UploadStarted {
                kind: MissionKind::Mission,
                ..
            } => v.progress.upload_began(),
            PipelineEvent::Accepted {
                kind: MissionKind::Mission,
            } => {
                if let Some(m) = v.tasking.mission().cloned() {
                    v.progress
                        .accepted(v.tasking.mission_no(), m, v.family.replacement());
                }
            }
            PipelineEvent::Pointed { first_seq } => v.progress.pointed(*first_seq),
            PipelineEvent::MissionStarted { first_seq } => {
                v.progress.pointed(*first_seq);
                // Started: in its mission's mode until a HEARTBEAT says otherwise.
                v.in_mission_mode = Some(true);
            }
            _ => {}
        }
    }

    /// An item of a mission upload went out to vehicle i.
    pub(super) fn on_sent(&mut self, i: usize, msg: &Msg) {
        if let Msg::MISSION_ITEM_INT(it) = msg {
            if it.mission_type == MavMissionType::MAV_MISSION_TYPE_MISSION {
                self.vehicles[i].progress.item_sent(it.seq);
            }
        }
    }

    /// Target t counts as reached by vehicle i; a mission that still holds it is re-planned.
    pub(super) fn credit(&mut self, i: usize, t: usize, now: Instant) {
        let vehicle = self.vehicles[i].id.clone();
        let at = self.clock.run_s(now);
        if !self.targets.visit(t, &vehicle, at) {
            return;
        }
        let target = self.targets[t].waypoint.id.clone();
        self.record(JournalRecord::TargetReached {
            target: target.clone(),
            vehicle: vehicle.clone(),
            at_s: at,
        });
        self.emit(now, EventKind::TargetReached { vehicle, target });
        self.start_after_reached(i, now);
        // A resume that learns of the last visits ends itself, and says so (`end_resume`).
        if self.targets.iter().all(|t| t.visited.is_some()) && self.phase.all_visited() {
            let mission_time = self.clock.mission_s(now);
            self.emit(now, EventKind::AllTargetsVisited { mission_time });
        }
        let stale: Vec<usize> = (0..self.vehicles.len())
            .filter(|&j| self.alive(j) && self.vehicles[j].tasking.assigned().contains(&t))
            .filter(|&j| self.mission_stale(j))
            .collect();
        if self.phase == Phase::Done {
            // Nothing left to plan: a stale mission is stopped (after `on_finish`).
            for j in stale {
                self.stop_stale(j, now);
            }
            return;
        }
        // A plan being solved leaves visited targets out of the missions it builds.
        if !self.replanning_pays() || self.replan_due.is_pending() || self.jobs.solving() {
            return;
        }
        if let Some(&j) = stale.first() {
            let trigger = Trigger::StaleMission(self.vehicles[j].id.clone());
            self.replan_due.ask(trigger, now);
        }
    }

    /// Vehicle i reached the first targets of the mission it is being given before that
    /// mission is started (it flew on into the new items while they were uploaded): the
    /// start moves past the last of them, so that they are not flown again. Only past
    /// targets i reached itself: the items after one begin where it stands, so no leg of the
    /// path is cut short across a zone.
    fn start_after_reached(&mut self, i: usize, now: Instant) {
        let v = &mut self.vehicles[i];
        let Some(m) = v.tasking.mission() else {
            return;
        };
        let mut after = None;
        for &(t, seq) in &m.target_seqs {
            match &self.targets[t].visited {
                Some((by, _)) if *by == v.id => after = Some(seq + 1),
                _ => break,
            }
        }
        if let Some(seq) = after {
            if v.pipeline.start_later(seq, now) {
                v.tasking.start_later(seq);
            }
        }
    }

    /// Vehicle j's mission holds only visited targets and no plan is coming: a flying vehicle
    /// holds (after `on_finish`), one on the ground is not started.
    fn stop_stale(&mut self, j: usize, now: Instant) {
        let hold = super::finish_hold(self.settings.on_finish);
        let v = &mut self.vehicles[j];
        if v.airborne {
            v.pipeline.hold(v.family, hold, now);
        } else {
            v.pipeline.stop();
        }
        self.after_pipeline(j, now);
    }

    /// Vehicle j's newest mission holds a target visited by someone else, or by itself under
    /// another mission than this one flown in order: flying it would fly that target again.
    pub(super) fn mission_stale(&self, j: usize) -> bool {
        let v = &self.vehicles[j];
        let flies_it = v
            .progress
            .held()
            .is_some_and(|h| h.no == v.tasking.mission_no() && h.started);
        v.tasking
            .assigned()
            .iter()
            .any(|&t| match &self.targets[t].visited {
                None => false,
                Some((by, _)) => !(flies_it && *by == v.id),
            })
    }

    /// Vehicle i's HEARTBEAT says it no longer flies its mission. With targets of it left, its
    /// pipeline stops (it is started again by the next plan) and, once its MISSION_CURRENT says
    /// what it passed, it is re-planned.
    fn left_mission(&mut self, i: usize, now: Instant) {
        let unvisited = self.unvisited_of(i);
        if unvisited.is_empty() {
            // A finished mission: its last item is a hold, a return or a landing.
            return;
        }
        let wait = self.progress_wait();
        let v = &mut self.vehicles[i];
        v.pipeline.stop();
        let vehicle = v.id.clone();
        v.awaiting = Some((Trigger::LeftMission(vehicle.clone()), now + wait));
        self.emit(now, EventKind::VehicleLeftMission { vehicle, unvisited });
    }

    /// Ids of vehicle i's targets not known to be visited.
    fn unvisited_of(&self, i: usize) -> Vec<String> {
        self.vehicles[i]
            .tasking
            .assigned()
            .iter()
            .filter(|&&t| self.targets[t].visited.is_none())
            .map(|&t| self.targets[t].waypoint.id.clone())
            .collect()
    }

    /// The wait for vehicle i's progress is over (its MISSION_CURRENT came, or the wait ended):
    /// replan for what is still open.
    pub(super) fn resolve_awaiting(&mut self, i: usize, now: Instant) {
        let Some((trigger, _)) = self.vehicles[i].awaiting.take() else {
            return;
        };
        if matches!(trigger, Trigger::VehicleReturned(_)) {
            // What it passed unheard is credited now: the rest of what it withheld is planned.
            self.release_withheld(i, Release::Heard, now);
        }
        if !self.replanning_pays() || self.replan_due.is_pending() {
            return;
        }
        let due = match trigger {
            Trigger::LeftMission(_) => !self.unvisited_of(i).is_empty(),
            // Re-admitted at the next replan; at once when some open target has no live
            // vehicle (e.g. every vehicle seemed lost at the same time).
            _ => self.orphaned(),
        };
        if due {
            self.replan_due.ask(trigger, now);
        }
    }

    /// Ends the waits whose time is up.
    pub(super) fn awaiting_timeouts(&mut self, now: Instant) {
        for i in 0..self.vehicles.len() {
            if self.vehicles[i]
                .awaiting
                .as_ref()
                .is_some_and(|(_, at)| now >= *at)
            {
                self.resolve_awaiting(i, now);
            }
        }
    }

    pub(super) fn on_lost(&mut self, i: usize, now: Instant) {
        let v = &mut self.vehicles[i];
        v.pipeline.stop();
        v.awaiting = None;
        let unvisited = self.unvisited_of(i);
        let withheld = self.withhold_reach(i, now);
        let vehicle = self.vehicles[i].id.clone();
        let v = vehicle.clone();
        self.record(JournalRecord::VehicleLost { vehicle: v });
        self.emit(
            now,
            EventKind::VehicleLost {
                vehicle: vehicle.clone(),
                unvisited,
                withheld,
            },
        );
        if self.replanning_pays() {
            self.replan_due.ask(Trigger::VehicleLost(vehicle), now);
        }
    }

    /// A lost vehicle heard again: what it passed while silent is credited from its
    /// MISSION_CURRENT (its held mission says which targets those are) before it is planned
    /// with; a vehicle that was given up joins afresh (`check_join`).
    pub(super) fn on_returned(&mut self, i: usize, now: Instant) {
        let wait = self.progress_wait();
        let v = &mut self.vehicles[i];
        v.standing.returned();
        let vehicle = v.id.clone();
        v.awaiting = Some((Trigger::VehicleReturned(vehicle.clone()), now + wait));
        let v = vehicle.clone();
        self.record(JournalRecord::VehicleReturned { vehicle: v });
        self.emit(now, EventKind::VehicleReturned { vehicle });
    }

    /// True when an unvisited target is assigned to no live vehicle other than the returned
    /// ones (a vehicle that returns keeps nothing: its old assignment may have been handed on),
    /// and does not wait for a lost vehicle (`withhold`).
    pub(super) fn orphaned(&self) -> bool {
        let mut held = vec![false; self.targets.len()];
        for (i, v) in self.vehicles.iter().enumerate() {
            if self.alive(i) && !v.standing.is_given_up() && v.pipeline.is_active() {
                for &t in v.tasking.assigned() {
                    held[t] = true;
                }
            }
        }
        self.plannable().into_iter().any(|t| !held[t])
    }
}
