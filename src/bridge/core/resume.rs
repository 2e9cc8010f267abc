//! Journalling the core's decisions, and resuming from a journal after a crash.
//!
//! `Bridge::resume` rebuilds the state the journal describes (the frame's origin, visited
//! targets with who and when, the operators' zones, area and targets, each vehicle's latest
//! mission and the targets it holds, lost vehicles) and enters `Phase::Resuming`: each vehicle
//! whose latest mission was started is downloaded once it is heard again (the ground-station
//! `Download` engine) and its MISSION_CURRENT taken. A vehicle that holds that mission, read back
//! by meaning (`readback::compare`), is *adopted*: its pipeline flies on without an upload or a
//! start, and every target item before its current item counts as reached by it (the journal
//! may have missed reports while the bridge was down; the vehicle flies its items in order, so
//! those were flown). A vehicle found holding an older mission the journal says it was started
//! on (the bridge died during a newer upload), or holding its latest but out of its mission's
//! mode with targets ahead (a GCS failsafe sent it home), is credited the same way for that
//! mission and replanned. Every other vehicle is replanned. When every such vehicle has been judged
//! and every configured vehicle is ready (or at `startup_timeout_s`), one plan covers the
//! targets no adopted vehicle holds, among the vehicles not adopted.

use std::time::{Duration, Instant};

use super::clock::Clock;
use super::jobs::AppliedPlan;
use super::progress::Held;
use super::{Bridge, Phase, VehicleState};
use crate::bridge::events::{EventKind, Trigger};
use crate::bridge::journal::{JournalRecord, PlanRecord, Recovered};
use crate::bridge::mission::BuiltMission;
use crate::bridge::pipeline::MissionRun;
use crate::fleet::FleetConfig;
use crate::geodesy::{LatLonAlt, LocalFrame};
use crate::geometry::Point;
use crate::mavlink::items::MissionItem;
use crate::mavlink::readback;
use crate::mavlink::transfer::{Download, Outcome, Transfer};
use crate::mavlink::{Endpoint, MissionKind, Msg, COMP_AUTOPILOT};

/// A journal that does not fit the fleet configuration it is resumed with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ResumeError {
    #[error("the journal names vehicle {vehicle}, which the fleet file does not configure")]
    UnknownVehicle { vehicle: String },
    #[error(
        "the journal names target {target}, which neither the fleet file nor an operator defined"
    )]
    UnknownTarget { target: String },
}

/// One vehicle's read-back after a restart.
#[derive(Debug)]
pub(super) struct Recovery {
    /// The journal's last word on it was that it was lost: the resume does not wait for it.
    lost: bool,
    /// The journal's latest mission for it was started.
    latest_started: bool,
    /// An older mission the journal says it accepted and was started on, when the latest was
    /// never accepted (the bridge stopped during its upload).
    older: Option<BuiltMission>,
    download: Option<Download>,
    read: Option<Vec<MissionItem>>,
    /// MISSION_CURRENT: (seq, total).
    current: Option<(u16, u16)>,
    /// The download failed: why.
    failed: Option<String>,
}

/// What a resumed bridge makes of a vehicle it read back.
enum Verdict {
    /// It flies the journal's latest mission, at (seq, total): kept on it.
    Adopt(u16, u16),
    /// It holds a journalled mission it was started on but is not kept on it: what it passed
    /// of that mission counts, then it is replanned.
    Credit {
        mission: BuiltMission,
        seq: u16,
        total: u16,
        reason: String,
    },
    Replan(String),
}

impl Recovery {
    pub(super) fn poll_timeout(&self) -> Option<Instant> {
        self.download.as_ref().and_then(|d| d.poll_timeout())
    }
}

impl Bridge {
    /// A bridge that continues the run `recovered` describes, `elapsed` after that run began
    /// (mission times go on from there).
    pub fn resume(
        config: FleetConfig,
        recovered: Recovered,
        elapsed: Duration,
        now: Instant,
    ) -> Result<Self, ResumeError> {
        let mut b = Bridge::new(config, now);
        b.clock = Clock::resumed(now, elapsed, recovered.mission_began_s);
        b.outbox.enable_journal();
        if let Some((lat, lon, alt)) = recovered.origin {
            b.frame = Some(LocalFrame::new(LatLonAlt::new(lat, lon, alt)));
            b.journaled_origin = true;
        }
        b.airspace.set_operator_fence(
            recovered.operator_zones,
            recovered.area,
            recovered.cleared_configured,
        );
        for waypoint in recovered.added_targets {
            b.targets.add(waypoint);
        }
        for (target, vehicle, at) in &recovered.visited {
            let t = b.target_index(target)?;
            b.targets.visit(t, vehicle, *at);
        }
        for rv in &recovered.vehicles {
            let known = b.vehicles.iter().position(|v| v.id == rv.id);
            let i = match known.or_else(|| b.accept_as(&rv.id, rv.system)) {
                Some(i) if b.vehicles[i].id == rv.id => i,
                _ => {
                    return Err(ResumeError::UnknownVehicle {
                        vehicle: rv.id.clone(),
                    })
                }
            };
            let Some(plan) = &rv.plan else { continue };
            let built = b.built_from(plan)?;
            let older = match &rv.held {
                Some(h) if h.started && h.plan != *plan => Some(b.built_from(&h.plan)?),
                _ => None,
            };
            let v = &mut b.vehicles[i];
            v.home = Some(plan.home);
            v.standing.planned();
            v.tasking.recovered(built);
            if rv.started || older.is_some() {
                v.recovery = Some(Recovery {
                    lost: rv.lost,
                    latest_started: rv.started,
                    older,
                    download: None,
                    read: None,
                    current: None,
                    failed: None,
                });
            }
        }
        b.phase = Phase::Resuming {
            until: now + Duration::from_secs_f64(b.settings.startup_timeout_s),
            grace: Some(now + Duration::from_secs_f64(b.settings.heartbeat_timeout_s)),
        };
        let (records, visited) = (recovered.records, recovered.visited.len());
        b.emit(now, EventKind::Resuming { records, visited });
        Ok(b)
    }

    fn target_index(&self, id: &str) -> Result<usize, ResumeError> {
        self.targets
            .iter()
            .position(|t| t.waypoint.id == id)
            .ok_or_else(|| ResumeError::UnknownTarget { target: id.into() })
    }

    fn built_from(&self, plan: &PlanRecord) -> Result<BuiltMission, ResumeError> {
        let target_seqs = plan
            .target_seqs
            .iter()
            .map(|(id, seq)| Ok((self.target_index(id)?, *seq)))
            .collect::<Result<_, ResumeError>>()?;
        Ok(BuiltMission {
            items: plan.items.clone(),
            target_seqs,
            first_seq: plan.first_seq,
        })
    }

    /// Vehicle i's new mission goes to the journal (after the frame's origin, the first time).
    pub(super) fn journal_plan(&mut self, i: usize) {
        if !self.journaled_origin {
            if let Some(o) = self.frame.map(|f| f.origin()) {
                self.journaled_origin = true;
                self.record(JournalRecord::Origin {
                    lat_deg: o.lat_deg,
                    lon_deg: o.lon_deg,
                    alt_m: o.alt_m,
                });
            }
        }
        let v = &self.vehicles[i];
        let Some(m) = v.tasking.mission() else { return };
        let plan = PlanRecord {
            vehicle: v.id.clone(),
            system: v.key.system,
            home: v.home.unwrap_or(Point::new(0.0, 0.0)),
            items: m.items.clone(),
            target_seqs: m
                .target_seqs
                .iter()
                .map(|&(t, s)| (self.targets[t].waypoint.id.clone(), s))
                .collect(),
            first_seq: m.first_seq,
        };
        self.record(JournalRecord::Plan(plan));
    }

    /// The resume plan leaves out the adopted vehicles and the targets they still hold; every
    /// other plan takes the problem as it is.
    pub(super) fn resume_scope(
        &self,
        vehicles: Vec<usize>,
        targets: Vec<usize>,
    ) -> (Vec<usize>, Vec<usize>) {
        let Some(kept) = &self.scope else {
            return (vehicles, targets);
        };
        let held = |t: &usize| {
            kept.iter()
                .any(|&i| self.vehicles[i].tasking.assigned().contains(t))
        };
        (
            vehicles.into_iter().filter(|i| !kept.contains(i)).collect(),
            targets.into_iter().filter(|t| !held(t)).collect(),
        )
    }

    /// A vehicle heard again while resuming: read back what it holds.
    pub(super) fn begin_recovery(&mut self, i: usize, now: Instant) {
        let (me, retry) = (self.me, self.retry);
        let v = &mut self.vehicles[i];
        let Some(r) = v.recovery.as_mut() else { return };
        if r.download.is_some() {
            return;
        }
        let target = Endpoint::new(v.key.system, COMP_AUTOPILOT);
        r.download = Some(Download::new(me, target, MissionKind::Mission, retry, now));
        self.flush_recovery(i, now);
    }

    pub(super) fn recovery_message(&mut self, i: usize, from: Endpoint, msg: &Msg, now: Instant) {
        let Some(r) = self.vehicles[i].recovery.as_mut() else {
            return;
        };
        if let Msg::MISSION_CURRENT(c) = msg {
            r.current = Some((c.seq, c.total));
        }
        if let Some(d) = r.download.as_mut() {
            d.handle_message(from, msg, now);
        }
        self.flush_recovery(i, now);
    }

    pub(super) fn recovery_timeout(&mut self, i: usize, now: Instant) {
        let Some(d) = self.vehicles[i]
            .recovery
            .as_mut()
            .and_then(|r| r.download.as_mut())
        else {
            return;
        };
        d.handle_timeout(now);
        self.flush_recovery(i, now);
    }

    /// Sends what the download wants sent, keeps its outcome, and judges the vehicle once both
    /// its mission and its current item are known.
    fn flush_recovery(&mut self, i: usize, now: Instant) {
        let (links, system) = (self.links_of(i), self.vehicles[i].key.system);
        let Some(r) = self.vehicles[i].recovery.as_mut() else {
            return;
        };
        if let Some(d) = r.download.as_mut() {
            while let Some(m) = d.poll_transmit() {
                self.outbox.send_on(links.clone(), system, m);
            }
            match d.outcome() {
                Some(Ok(Outcome::Items(items))) => r.read = Some(items.clone()),
                Some(Ok(Outcome::Accepted { .. })) => r.read = Some(Vec::new()),
                Some(Err(e)) => r.failed = Some(format!("its mission could not be read: {e}")),
                None => {}
            }
            if d.outcome().is_some() {
                r.download = None;
            }
        }
        if r.failed.is_some() || (r.read.is_some() && r.current.is_some()) {
            self.judge(i, now);
        }
    }

    /// Adopts vehicle i if it flies the mission the journal gave it; else, when it holds a
    /// journalled mission it was started on (the latest, which it no longer flies, or an older
    /// one), credits what its MISSION_CURRENT says it passed of that; either way every vehicle
    /// not adopted is left for the resume plan.
    fn judge(&mut self, i: usize, now: Instant) {
        let Some(r) = self.vehicles[i].recovery.take() else {
            return;
        };
        let verdict = self.verdict(i, r);
        match verdict {
            Verdict::Adopt(seq, total) => self.adopt(i, seq, total, now),
            Verdict::Credit {
                mission,
                seq,
                total,
                reason,
            } => {
                let counted = self.credit_held(i, mission, false, (seq, total), now);
                self.not_adopted(i, Some(seq), counted, reason, now);
            }
            Verdict::Replan(reason) => self.not_adopted(i, None, Vec::new(), reason, now),
        }
    }

    fn verdict(&self, i: usize, r: Recovery) -> Verdict {
        let v = &self.vehicles[i];
        if let Some(reason) = r.failed {
            return Verdict::Replan(reason);
        }
        let (Some(read), Some((seq, total)), Some(m)) = (r.read, r.current, v.tasking.mission())
        else {
            return Verdict::Replan("it was not heard while resuming".into());
        };
        let compare = |m: &BuiltMission| {
            readback::compare(v.family, MissionKind::Mission, &m.items, &read)
                .map_err(|e| format!("it holds another mission ({e})"))
                .and_then(|()| {
                    (usize::from(total) == m.items.len())
                        .then_some(())
                        .ok_or_else(|| {
                            format!(
                                "it reports {total} items, its mission has {}",
                                m.items.len()
                            )
                        })
                })
        };
        // Out of its mission's mode with targets ahead of it: a failsafe or a pilot stopped it
        // (a finished mission ends in a hold, a return or a landing).
        let stopped = v.in_mission_mode == Some(false) && m.target_seqs.iter().any(|t| t.1 >= seq);
        match (compare(m), r.latest_started, r.older) {
            (Ok(()), true, _) if !stopped => Verdict::Adopt(seq, total),
            (Ok(()), true, _) => Verdict::Credit {
                mission: m.clone(),
                seq,
                total,
                reason: "it no longer flies its mission".into(),
            },
            (Ok(()), false, _) => Verdict::Replan("its mission was never started".into()),
            (Err(_), _, Some(older)) if compare(&older).is_ok() => Verdict::Credit {
                mission: older,
                seq,
                total,
                reason: "it flies an older mission than the journal's latest".into(),
            },
            (Err(reason), _, _) => Verdict::Replan(reason),
        }
    }

    /// Vehicle i is replanned by the resume plan.
    fn not_adopted(
        &mut self,
        i: usize,
        current_seq: Option<u16>,
        counted: Vec<String>,
        reason: String,
        now: Instant,
    ) {
        self.forget_mission(i);
        let vehicle = self.vehicles[i].id.clone();
        self.emit(
            now,
            EventKind::VehicleResumed {
                vehicle,
                adopted: false,
                current_seq,
                counted,
                reason,
            },
        );
    }

    /// Vehicle i holds `mission` (started; the latest when `latest`) at `current` = (seq,
    /// total): what it passed is credited to it; returns the ids newly counted.
    fn credit_held(
        &mut self,
        i: usize,
        mission: BuiltMission,
        latest: bool,
        current: (u16, u16),
        now: Instant,
    ) -> Vec<String> {
        let v = &mut self.vehicles[i];
        let no = if latest { v.tasking.mission_no() } else { 0 };
        let held = Held {
            no,
            mission,
            started: true,
        };
        v.progress.hold(held, None);
        let how = v.family.replacement();
        let passed = v.progress.current(current.0, current.1, how);
        let before: Vec<bool> = self.targets.iter().map(|t| t.visited.is_some()).collect();
        for t in passed {
            self.credit(i, t, now);
        }
        (0..before.len())
            .filter(|&t| !before[t] && self.targets[t].visited.is_some())
            .map(|t| self.targets[t].waypoint.id.clone())
            .collect()
    }

    fn forget_mission(&mut self, i: usize) {
        let v: &mut VehicleState = &mut self.vehicles[i];
        v.recovery = None;
        v.tasking.drop_mission();
    }

    /// Vehicle i flies its journalled mission at item `seq` of `total`: kept on it, and every
    /// target before `seq` counts as reached by it.
    fn adopt(&mut self, i: usize, seq: u16, total: u16, now: Instant) {
        let v = &mut self.vehicles[i];
        let Some(m) = v.tasking.mission().cloned() else {
            return;
        };
        let run = MissionRun {
            family: v.family,
            items: m.items.clone(),
            fence: None,
            first_seq: m.first_seq,
            airborne: true,
            start: true,
            hold_first: None,
            required: Vec::new(),
        };
        v.pipeline.adopt(run);
        let counted = self.credit_held(i, m, true, (seq, total), now);
        let vehicle = self.vehicles[i].id.clone();
        self.emit(
            now,
            EventKind::VehicleResumed {
                vehicle,
                adopted: true,
                current_seq: Some(seq),
                counted,
                reason: String::new(),
            },
        );
    }

    /// Ends the resume as soon as what the fleet flies is known (`resume_settled`), or at the
    /// start-up deadline: the targets no adopted vehicle holds are planned among the others.
    /// Vehicles heard later join as late joiners do.
    pub(super) fn maybe_end_resume(&mut self, now: Instant) {
        let Phase::Resuming { until, .. } = self.phase else {
            return;
        };
        let grace = self.phase.in_grace(now);
        if now < until && !self.resume_settled(grace) {
            return;
        }
        for i in 0..self.vehicles.len() {
            if self.vehicles[i].recovery.is_some() {
                self.judge(i, now);
            }
            if !self.alive(i) {
                self.vehicles[i].standing.left_out();
            }
        }
        self.end_resume(now);
    }

    /// What the fleet flies is known: every vehicle heard since the restart has been judged
    /// (its mission read back, or it had none started) and reports a position, one at least
    /// was heard, and no other vehicle is still waited for. A vehicle is waited for a
    /// heartbeat timeout after the restart (`grace`), unless the journal's last word on its
    /// started mission is that it was lost: one not heard by then counts as lost, as it would
    /// in flight, and joins when it is heard.
    fn resume_settled(&self, grace: bool) -> bool {
        let mut heard = false;
        for (i, v) in self.vehicles.iter().enumerate() {
            if self.alive(i) {
                let known = v.recovery.is_none() && v.position.is_some();
                if !known && !v.standing.is_given_up() {
                    return false;
                }
                heard = true;
            } else if grace && !v.recovery.as_ref().is_some_and(|r| r.lost) {
                return false;
            }
        }
        heard
    }

    fn end_resume(&mut self, now: Instant) {
        self.phase.resumed();
        self.replan_due.clear();
        let kept: Vec<usize> = (0..self.vehicles.len())
            .filter(|&i| self.vehicles[i].pipeline.is_flying())
            .collect();
        let open: Vec<usize> = (0..self.targets.len())
            .filter(|&t| self.targets[t].visited.is_none())
            .filter(|t| {
                !kept
                    .iter()
                    .any(|&i| self.vehicles[i].tasking.assigned().contains(t))
            })
            .collect();
        let adopted = kept.iter().map(|&i| self.vehicles[i].id.clone()).collect();
        let open_ids = open
            .iter()
            .map(|&t| self.targets[t].waypoint.id.clone())
            .collect();
        self.emit(
            now,
            EventKind::Resumed {
                adopted,
                open: open_ids,
            },
        );
        let others = (0..self.vehicles.len()).any(|i| self.ready(i) && !kept.contains(&i));
        if self.targets.iter().all(|t| t.visited.is_some()) && self.phase.all_visited() {
            let mission_time = self.clock.mission_s(now);
            self.emit(now, EventKind::AllTargetsVisited { mission_time });
        } else if !open.is_empty() {
            // Without another vehicle the adopted ones are replanned too: no target is dropped.
            self.scope = others.then(|| kept.clone());
            self.plan_now(Trigger::Resumed, now);
            self.scope = None;
        }
        // Vehicles flying a mission the journal does not know and given nothing new stop it.
        if open.is_empty() {
            self.hold_strays(now);
            self.kept_as_applied(&kept, now);
        }
    }

    /// A resume that plans nothing leaves the kept vehicles' routes as the plan being flown,
    /// so a later replan starts from them (its tiers leave them alone) instead of planning
    /// every vehicle afresh and re-uploading them all.
    fn kept_as_applied(&mut self, kept: &[usize], now: Instant) {
        if kept.is_empty() || self.jobs.last().is_some() {
            return;
        }
        let Ok(problem) = self.following_problem(now) else {
            return;
        };
        let targets = kept
            .iter()
            .flat_map(|&i| self.vehicles[i].tasking.assigned().iter().copied())
            .collect();
        self.jobs.applied(AppliedPlan {
            vehicles: kept.to_vec(),
            targets,
            zones: problem.scenario.zones,
            geometry: None,
        });
    }

    /// Airborne ready vehicles that were not adopted and have no new mission are told to hold
    /// (after `on_finish`), so a mission older than the journal's is never flown on.
    fn hold_strays(&mut self, now: Instant) {
        for i in 0..self.vehicles.len() {
            let v = &self.vehicles[i];
            if !self.ready(i) || !v.airborne || v.pipeline.is_active() {
                continue;
            }
            let hold = super::finish_hold(self.settings.on_finish);
            let v = &mut self.vehicles[i];
            v.pipeline.hold(v.family, hold, now);
            self.after_pipeline(i, now);
        }
    }
}
