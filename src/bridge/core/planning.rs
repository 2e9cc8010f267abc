//! From the live fleet to a planning problem and back: the ready vehicles at their reported
//! positions, the unvisited targets, the zones and what is left of the timing constraints
//! become a `Scenario` in the local frame, handed out as a [`PlanJob`] to be solved off the
//! event loop; its [`PlanOutcome`] comes back through `Bridge::on_plan_result`, is reconciled
//! with what happened meanwhile, and becomes one mission per vehicle (with the waits re-timed in
//! the whole seconds an autopilot stores), and the uploads begin. A newer job supersedes an
//! older one still being solved: the older result is discarded when it arrives. The jobs
//! themselves, their stages and their solving are in `planning/job.rs`.
//!
//! Owns the translation between the fleet and a plan. May not touch the links or the clock:
//! what it sends goes to the outbox, and `now` is given (only a job's solving, off the loop,
//! reads the clock to time itself).

use std::time::Instant;

use nalgebra::Vector3;

mod job;

pub use job::{PlanJob, PlanOutcome};
pub(super) use job::{ReplanRequest, Stage};
use job::{Solution, Solved};

use super::jobs::AppliedPlan;
use super::{Bridge, MIN_CLEARANCE_M};
use crate::bridge::events::{EventKind, IncompleteAt, Trigger};
use crate::bridge::mission::{self, MissionSpec};
use crate::bridge::pipeline::MissionRun;
use crate::fleet::Coordinates;
use crate::geodesy::{LatLonAlt, LocalFrame};
use crate::geometry::{Point, PointClass, Polygon};
use crate::mavlink::autopilot::{Hold, Replacement};
use crate::mavlink::items::{fence_items, FenceRegion, MissionItem};
use crate::plan::replan::{Change, Replanned, Tier};
use crate::plan::schedule::timing;
use crate::plan::{self, Column, Plan};
use crate::scenario::{Scenario, TimingConstraint, TimingFirst, Vehicle, Waypoint, Zone};

/// A plan's problem: the scenario and which fleet vehicle and target each entry is.
#[derive(Debug, Clone)]
pub struct Problem {
    pub(super) scenario: Scenario,
    /// Fleet vehicle index of each scenario vehicle.
    pub(super) vehicles: Vec<usize>,
    /// Target index of each scenario waypoint.
    pub(super) targets: Vec<usize>,
    /// Fleet vehicles left out because they fly on with what they hold (a resume's kept
    /// vehicles): they keep their targets, and the applied plan counts them.
    pub(super) kept: Vec<usize>,
    frame: LocalFrame,
}

/// A vehicle whose mission could not be built with all its targets: its fleet index, the
/// targets (bridge indices) its mission would not fly, and why.
type Refused = (usize, Vec<usize>, String);

/// What applying a plan did: the assignment summary (vehicle id, target ids) for the event
/// log, the vehicles whose mission could not be built with all their targets, and the ids of
/// the vehicles a mission was actually sent to (uploaded, or held and restarted).
#[derive(Default)]
struct Assigned {
    summary: Vec<(String, Vec<String>)>,
    refused: Vec<Refused>,
    sent: Vec<String>,
}

/// What each vehicle flies of a plan: its start delay, its waits (whole seconds), its layer.
struct Flown {
    start_delay: f64,
    waits: Vec<f64>,
    layer: f64,
}

impl Bridge {
    /// Plans once every configured vehicle is ready (heard, with a position).
    pub(super) fn maybe_plan(&mut self, now: Instant) {
        let all_ready = (0..self.vehicles.len()).all(|i| self.ready(i));
        if !self.planned() && all_ready {
            self.plan_now(Trigger::Startup, now);
        }
    }

    /// Asks for a plan of the unvisited targets among the ready vehicles (a job for the runner
    /// to solve); a job still being solved is superseded.
    pub(super) fn plan_now(&mut self, trigger: Trigger, now: Instant) {
        self.phase.planning();
        let problem = match self.problem(now) {
            Ok(p) => p,
            Err(reason) => {
                self.emit(now, EventKind::PlanFailed { trigger, reason });
                return;
            }
        };
        // Included in a plan from now on, whatever becomes of it: a vehicle joins only once.
        for &i in &problem.vehicles {
            self.vehicles[i].standing.planned();
        }
        let (stage, then) = self.first_stage(&trigger, &problem);
        self.ask_job(trigger, problem, stage, then, now);
    }

    /// Hands a job to the runner; one still being solved is superseded (and said so).
    pub(super) fn ask_job(
        &mut self,
        trigger: Trigger,
        problem: Problem,
        stage: Stage,
        then: Option<super::jobs::Improvement>,
        now: Instant,
    ) {
        let (id, superseded) = self.jobs.start(trigger.clone(), then, now);
        if let Some(old) = superseded {
            self.emit(
                now,
                EventKind::PlanSuperseded {
                    trigger: old.trigger,
                    by: trigger,
                },
            );
        }
        self.outbox
            .ask(super::Action::Plan(PlanJob { id, problem, stage }));
    }

    /// The routes being flown by the vehicles of `problem` (those the last applied plan gave
    /// work), and what changed since that plan: its zones if they differ, its newcomers.
    /// The next replan builds its geometry afresh instead of reusing the last plan's (after a
    /// defect of the reused geometry showed, or might have).
    pub(super) fn forget_geometry(&mut self) {
        self.jobs.forget_geometry();
    }

    pub(super) fn replan_request(&self, problem: &Problem, last: &AppliedPlan) -> ReplanRequest {
        let current = problem
            .vehicles
            .iter()
            .map(|i| {
                if !last.vehicles.contains(i) {
                    return Vec::new();
                }
                self.vehicles[*i]
                    .tasking
                    .assigned()
                    .iter()
                    .filter_map(|t| problem.targets.iter().position(|x| x == t))
                    .collect()
            })
            .collect();
        let change = Change {
            previous_zones: (last.zones != problem.scenario.zones).then(|| last.zones.clone()),
            joined: (0..problem.vehicles.len())
                .filter(|k| !last.vehicles.contains(&problem.vehicles[*k]))
                .collect(),
        };
        ReplanRequest {
            current,
            change,
            config: self.settings.replan,
            geometry: last.geometry.clone(),
        }
    }

    /// A solved job: discarded if a newer one superseded it, else reconciled with what happened
    /// while it was solved (targets visited meanwhile are left out of the missions) and flown.
    pub fn on_plan_result(&mut self, outcome: PlanOutcome, now: Instant) {
        let Some(job) = self.jobs.finish(outcome.id) else {
            return;
        };
        let latency_ms = (now - job.requested).as_secs_f64() * 1e3;
        let trigger = job.trigger;
        let Solved { plan: p, replan } = match outcome.result {
            Ok(Solution::Plan(solved)) => *solved,
            Ok(Solution::Routes { routes, tier }) => {
                self.on_improved(&outcome.problem, &routes, tier, now);
                return;
            }
            Ok(Solution::Kept(chosen)) => {
                self.emit_replan(trigger, Some(chosen), Vec::new(), latency_ms, 0.0, now);
                self.maybe_improve(now);
                return;
            }
            Err(e @ plan::PlanError::NoPath { .. }) if outcome.reused => {
                // A defect of the reused geometry (issue 20 was one): once more, built afresh.
                let reason = format!("{e}; planning again on geometry built afresh");
                self.emit(
                    now,
                    EventKind::PlanFailed {
                        trigger: trigger.clone(),
                        reason,
                    },
                );
                self.forget_geometry();
                self.replan_due.ask_unless_due(trigger, now);
                return;
            }
            Err(e) => {
                let reason = e.to_string();
                self.emit(now, EventKind::PlanFailed { trigger, reason });
                return;
            }
        };
        let problem = &outcome.problem;
        let keep = self.untouched(problem, replan.as_ref());
        let Assigned {
            summary,
            refused,
            sent,
        } = self.assign(problem, &p, &keep, now);
        for (i, v) in self.vehicles.iter_mut().enumerate() {
            if !problem.vehicles.contains(&i) && !problem.kept.contains(&i) {
                // Its targets went to others in this plan.
                v.tasking.lose_targets();
            }
        }
        let (mut vehicles, mut targets) = (problem.vehicles.clone(), problem.targets.clone());
        for &i in &problem.kept {
            vehicles.push(i);
            targets.extend(self.vehicles[i].tasking.assigned().iter().copied());
        }
        self.jobs.applied(AppliedPlan {
            vehicles,
            targets,
            zones: problem.scenario.zones.clone(),
            geometry: outcome.geometry.clone(),
        });
        self.emit(
            now,
            EventKind::Plan {
                trigger: trigger.clone(),
                vehicles: summary,
                mission_time: p.mission_time,
                objective: p.objective,
                solve_ms: p.stats.total_ms,
                geometry_ms: outcome.geometry_ms,
                latency_ms,
            },
        );
        if trigger != Trigger::Startup {
            // Only the vehicles sent a mission: those that keep theirs, or already hold the one
            // built for them, were not touched.
            self.emit_replan(trigger, replan, sent, latency_ms, p.objective, now);
        }
        for (i, assigned, reason) in refused {
            self.mission_incomplete(i, IncompleteAt::Build, &assigned, reason, now);
        }
        self.then_improve(job.then, &p, latency_ms);
        self.maybe_improve(now);
    }

    /// The `replan` event of an applied plan: its tiers, and the vehicles it touched.
    pub(super) fn emit_replan(
        &mut self,
        trigger: Trigger,
        replan: Option<Replanned>,
        touched: Vec<String>,
        latency_ms: f64,
        objective: f64,
        now: Instant,
    ) {
        let kind = match replan {
            Some(r) => EventKind::Replan {
                trigger,
                tier: r.tier,
                latency_ms,
                objective_before: Some(r.objective_before),
                objective_after: r.objective,
                touched,
                tried: r
                    .attempts
                    .iter()
                    .map(|a| (a.tier, a.outcome.as_ref().ok().copied(), a.ms))
                    .collect(),
            },
            None => EventKind::Replan {
                trigger,
                tier: Tier::Full,
                latency_ms,
                objective_before: None,
                objective_after: objective,
                touched,
                tried: Vec::new(),
            },
        };
        self.emit(now, kind);
    }

    /// Which planned vehicles keep the mission they fly (by scenario index): those a replan
    /// left untouched that the last plan gave a mission still being worked on, unless timing
    /// constraints are open (a new schedule may move anyone's waits).
    fn untouched(&self, problem: &Problem, replan: Option<&Replanned>) -> Vec<bool> {
        let n = problem.vehicles.len();
        let (Some(r), Some(last)) = (replan, self.jobs.last()) else {
            return vec![false; n];
        };
        if !problem.scenario.timing.is_empty() {
            return vec![false; n];
        }
        (0..n)
            .map(|k| {
                let i = problem.vehicles[k];
                // A vehicle lost meanwhile had its pipeline stopped: it starts again; one whose
                // mission holds a target reached meanwhile, or one this problem left out (a new
                // zone covers it), is re-uploaded without it.
                let v = &self.vehicles[i];
                let left_out =
                    v.tasking.assigned().iter().any(|t| {
                        self.targets[*t].visited.is_none() && !problem.targets.contains(t)
                    });
                !r.touched.contains(&k)
                    && last.vehicles.contains(&i)
                    && v.tasking.mission().is_some()
                    && v.pipeline.is_active()
                    && !left_out
                    && !self.mission_stale(i)
            })
            .collect()
    }

    /// The planning problem of the live fleet, or why there is none. Targets a new fence put
    /// inside a zone, and vehicles it encloses, are reported and left out.
    pub(super) fn problem(&mut self, now: Instant) -> Result<Problem, String> {
        self.problem_reporting(now, true)
    }

    /// The same problem for a stage that follows a plan (`anytime`): what that plan found
    /// blocked was reported then and is not reported again.
    pub(super) fn following_problem(&mut self, now: Instant) -> Result<Problem, String> {
        self.problem_reporting(now, false)
    }

    fn problem_reporting(&mut self, now: Instant, report: bool) -> Result<Problem, String> {
        if self.frame.is_none() {
            self.frame = self
                .vehicles
                .iter()
                .find_map(|v| v.position)
                .map(|p| LocalFrame::new(LatLonAlt::new(p.lat_deg, p.lon_deg, 0.0)));
        }
        let frame = self.frame.ok_or("no vehicle reported a position")?;
        let coords = self.doc.coordinates;
        let zones = self.airspace.zones_for_plan(coords, &frame);
        let raw_to_local = |p: Point| coords.to_local(Some(&frame), p);
        let vehicles: Vec<usize> = (0..self.vehicles.len())
            .filter(|&i| self.ready(i))
            .collect();
        let targets = self.plannable();
        let (vehicles, targets) = self.resume_scope(vehicles, targets);
        let mut planner = self.doc.planner.clone();
        planner.margin = planner.margin.max(MIN_CLEARANCE_M);
        let scenario = Scenario {
            planner,
            vehicles: vehicles
                .iter()
                .map(|&i| {
                    let v = &self.vehicles[i];
                    let fv = &v.spec;
                    Vehicle {
                        id: fv.id.clone(),
                        start: v
                            .position
                            .map_or(Point::new(0.0, 0.0), |p| local(&frame, p)),
                        speed: fv.speed,
                        capabilities: fv.capabilities.clone(),
                        dynamics: fv.dynamics,
                        velocity: v.velocity,
                    }
                })
                .collect(),
            waypoints: targets
                .iter()
                .map(|&t| {
                    let w = &self.targets[t].waypoint;
                    Waypoint {
                        id: w.id.clone(),
                        pos: raw_to_local(w.pos),
                        kind: w.kind.clone(),
                    }
                })
                .collect(),
            zones: zones
                .iter()
                .map(|z| {
                    let vs: Vec<Point> = z
                        .polygon
                        .vertices()
                        .iter()
                        .map(|&p| raw_to_local(p))
                        .collect();
                    Zone {
                        id: z.id.clone(),
                        polygon: Polygon::new(vs).unwrap_or_else(|_| z.polygon.clone()),
                    }
                })
                .collect(),
            timing: self.open_timing(&targets, now),
            // The operators' inclusion fence, else the configured operating area.
            area: self.airspace.area_or(self.doc.area.as_ref()).map(|a| {
                let vs: Vec<Point> = a.vertices().iter().map(|&p| raw_to_local(p)).collect();
                Polygon::new(vs).unwrap_or_else(|_| a.clone())
            }),
        };
        let kept = self.scope.clone().unwrap_or_default();
        let mut problem = Problem {
            scenario,
            vehicles,
            targets,
            kept,
            frame,
        };
        self.leave_out_blocked(&mut problem, now, report);
        if problem.scenario.vehicles.is_empty() {
            return Err("no live vehicle with a position".into());
        }
        Ok(problem)
    }

    /// Targets inside a zone (after a new fence) are reported and kept for a later plan, with
    /// the timing constraints that name them; vehicles inside a zone cannot be planned for.
    /// Reported when `report`.
    fn leave_out_blocked(&mut self, problem: &mut Problem, now: Instant, report: bool) {
        let mut blocked = Vec::new();
        let obstacles = plan::obstacles(&problem.scenario);
        let free = |p: Point| obstacles.classify(p) == PointClass::Free;
        let s = &mut problem.scenario;
        for k in (0..s.waypoints.len()).rev() {
            if free(s.waypoints[k].pos) {
                continue;
            }
            let w = s.waypoints.remove(k);
            problem.targets.remove(k);
            blocked.push(EventKind::TargetBlocked {
                target: w.id,
                reason: "inside a no-fly zone or its margin".into(),
            });
        }
        let planned_ids: Vec<String> = s.waypoints.iter().map(|w| w.id.clone()).collect();
        s.timing.retain(|c| {
            let named = |id: &String| planned_ids.contains(id);
            named(&c.then)
                && match &c.first {
                    TimingFirst::Waypoint(id) => named(id),
                    TimingFirst::At(_) => true,
                }
        });
        for k in (0..s.vehicles.len()).rev() {
            if free(s.vehicles[k].start) {
                continue;
            }
            let v = s.vehicles.remove(k);
            problem.vehicles.remove(k);
            blocked.push(EventKind::VehicleBlocked {
                vehicle: v.id,
                reason: "inside a no-fly zone or its margin".into(),
            });
        }
        for kind in blocked.into_iter().filter(|_| report) {
            self.emit(now, kind);
        }
    }

    /// Builds every planned vehicle's mission from the plan and starts its upload, unless it
    /// keeps or already holds it. A vehicle whose mission could not be built with all its
    /// targets (vehicle, targets, why) is given nothing (its summary is empty).
    fn assign(&mut self, problem: &Problem, p: &Plan, keep: &[bool], now: Instant) -> Assigned {
        let s = &problem.scenario;
        let flown = flown_schedule(s, p);
        let Assigned {
            mut summary,
            mut refused,
            mut sent,
        } = Assigned::default();
        for (k, &i) in problem.vehicles.iter().enumerate() {
            if !self.ready(i) {
                // Lost or given up while the plan was solved: that trigger asked for a new plan.
                continue;
            }
            let vp = &p.vehicles[k];
            let ids = || {
                vp.waypoints
                    .iter()
                    .map(|&w| s.waypoints[w].id.clone())
                    .collect()
            };
            if keep[k] {
                // Untouched by the replan: it flies on, not even re-uploaded.
                summary.push((self.vehicles[i].id.clone(), ids()));
                continue;
            }
            let start = s.vehicles[k].start;
            // A target visited while the plan was solved leaves the mission, and its point
            // the path: flying over it again would be a second flight for nothing.
            let targets: Vec<(usize, Point, f32)> = vp
                .waypoints
                .iter()
                .zip(&flown[k].waits)
                .map(|(&w, &wait)| (problem.targets[w], s.waypoints[w].pos, wait as f32))
                .filter(|&(t, _, _)| self.targets[t].visited.is_none())
                .collect();
            let planned = if vp.path.is_empty() {
                vec![start]
            } else {
                vp.path.clone()
            };
            let path = if targets.len() < vp.waypoints.len() {
                let points: Vec<Point> = std::iter::once(start)
                    .chain(targets.iter().map(|&(_, p, _)| p))
                    .collect();
                // No leg without the visited point cannot be: the planned path is kept then.
                plan::path_through(s, &points).unwrap_or(planned)
            } else {
                planned
            };
            let v = &mut self.vehicles[i];
            let home = *v.home.get_or_insert(start);
            let last = *path.last().unwrap_or(&start);
            let way_home = plan::shortest_path(s, last, home);
            // A grounded vehicle without targets gets only its finish: no takeoff, no start.
            let takeoff = !v.airborne && !vp.waypoints.is_empty();
            let spec = MissionSpec {
                altitude_m: (self.settings.altitude_m + flown[k].layer) as f32,
                start_delay_s: flown[k].start_delay as f32,
                on_finish: self.settings.on_finish,
                home_slot: v.family.home_slot(),
                takeoff,
                // The speed the plan's times assume, for everything that flies.
                speed_m_s: (takeoff || v.airborne).then_some(s.vehicles[k].speed as f32),
            };
            let assigned: Vec<usize> = targets.iter().map(|(t, _, _)| *t).collect();
            let built =
                match mission::build(&problem.frame, &path, &targets, way_home.as_deref(), spec) {
                    Ok(built) => built,
                    Err(e) => {
                        // Never uploaded: reported and planned again once the plan is applied.
                        summary.push((v.id.clone(), Vec::new()));
                        let missing = match e {
                            mission::MissionError::TargetOffPath { target } => vec![target],
                            mission::MissionError::EmptyPath => assigned,
                        };
                        refused.push((i, missing, e.to_string()));
                        continue;
                    }
                };
            summary.push((v.id.clone(), ids()));
            if self.holds_already(i, &built, &assigned, &problem.scenario.zones) {
                // Nothing it would be sent differs from what it holds: no upload, no record.
                continue;
            }
            let hold_first = self.holds_first(i, &assigned).then_some(Hold::Loiter);
            let required = self.required(&problem.frame, &assigned);
            let v = &mut self.vehicles[i];
            let run = MissionRun {
                family: v.family,
                items: built.items.clone(),
                fence: self.airspace.fence().filter(|_| self.settings.upload_fence),
                first_seq: built.first_seq,
                airborne: v.airborne,
                start: self.settings.start && (v.airborne || !assigned.is_empty()),
                hold_first,
                required,
            };
            v.tasking.give(assigned, built);
            v.pipeline.run(run, now);
            sent.push(v.id.clone());
            self.after_pipeline(i, now);
            self.journal_plan(i);
        }
        Assigned {
            summary,
            refused,
            sent,
        }
    }

    /// Vehicle i is on the ground with no target, holds `built` exactly (its last accepted
    /// upload, which is also its newest mission), its pipeline is idle, and the fence it would
    /// get is the one it was sent with that mission (the zones are the last plan's). Sending it
    /// again would change nothing on the vehicle and cost a transfer per idle vehicle (on a
    /// radio link, minutes for a large fleet).
    fn holds_already(
        &self,
        i: usize,
        built: &mission::BuiltMission,
        assigned: &[usize],
        zones: &[Zone],
    ) -> bool {
        let v = &self.vehicles[i];
        let fence_unchanged =
            !self.settings.upload_fence || self.jobs.last().is_some_and(|l| l.zones == zones);
        !v.airborne
            && assigned.is_empty()
            && fence_unchanged
            && !v.pipeline.is_active()
            && v.progress.held().is_some_and(|h| h.mission == *built)
            && v.tasking.mission() == Some(built)
    }

    /// Vehicle i flies a mission it was started on with unvisited targets ahead of it, and
    /// either its new mission (`assigned`) drops one of them (the new plan gave it to another
    /// vehicle, or it was visited meanwhile: flying on until the new mission is started would
    /// fly it again), or its family writes a new mission in place as it arrives (ArduPilot:
    /// flying on, it would go from the item it finishes into half-written ones, and what it
    /// reaches there cannot be told apart, so the start would fly it again). Such a vehicle
    /// holds first.
    fn holds_first(&self, i: usize, assigned: &[usize]) -> bool {
        let v = &self.vehicles[i];
        let Some(held) = v.progress.held().filter(|h| h.started) else {
            return false;
        };
        let from = v.progress.flying_seq().unwrap_or(0);
        let in_place = v.family.replacement() == Replacement::InPlace;
        // Started and not seen leaving it (a HEARTBEAT may not have said AUTO yet).
        (v.pipeline.is_flying() || v.in_mission_mode == Some(true))
            && held.mission.target_seqs.iter().any(|&(t, s)| {
                s >= from
                    && self.targets[t].visited.is_none()
                    && (in_place || !assigned.contains(&t))
            })
    }

    /// The document's timing constraints for a plan of the `open` targets made at `now`, whose
    /// time 0 is `now`: a constraint whose later end was visited is met and dropped; one whose
    /// earlier end was visited becomes "not before that visit + gap" (a fixed time, negative
    /// once it lies in the past); one naming a target that is not open (blocked by a fence) is
    /// left out with that target. Visit times are the bridge's clock (wall time): against a
    /// simulator running faster than real time the fixed times are conservative.
    fn open_timing(&self, open: &[usize], now: Instant) -> Vec<TimingConstraint> {
        let elapsed = self.clock.run_s(now);
        let find = |id: &str| self.targets.iter().position(|t| t.waypoint.id == id);
        let is_open = |t: usize| open.contains(&t);
        self.doc
            .timing
            .iter()
            .filter_map(|c| {
                let then = find(&c.then)?;
                if !is_open(then) {
                    return None;
                }
                let first = match &c.first {
                    TimingFirst::Waypoint(id) => {
                        let a = find(id)?;
                        match &self.targets[a].visited {
                            Some((_, at)) => TimingFirst::At(at - elapsed),
                            None if is_open(a) => TimingFirst::Waypoint(id.clone()),
                            None => return None,
                        }
                    }
                    TimingFirst::At(t) => TimingFirst::At(t - elapsed),
                };
                Some(TimingConstraint { first, ..c.clone() })
            })
            .collect()
    }
}

/// A geodetic position in the local frame (horizontal).
pub(super) fn local(frame: &LocalFrame, p: LatLonAlt) -> Point {
    let e = frame.to_enu(LatLonAlt::new(p.lat_deg, p.lon_deg, frame.origin().alt_m));
    Point::new(e.x, e.y)
}

/// Each vehicle's waits as it will fly them. The detailed stage's values when it ran, else the
/// allocation's; with timing constraints the schedule is solved again with whole-second
/// loiters (what NAV_LOITER_TIME stores: ArduPilot truncates a fraction away), keeping every
/// start delay at least as long as planned (deconfliction's delays), so every constraint still
/// holds as flown. Without such a schedule (a window whole seconds overshoot) the plan's waits
/// are kept and the mission builder rounds each up.
fn flown_schedule(s: &Scenario, p: &Plan) -> Vec<Flown> {
    let planned: Vec<(Flown, &[f64], f64)> = p
        .vehicles
        .iter()
        .enumerate()
        .map(
            |(k, vp)| match p.detail.as_ref().and_then(|d| d.vehicles[k].as_ref()) {
                Some(d) => (
                    Flown {
                        start_delay: d.start_delay,
                        waits: d.loiter.clone(),
                        layer: d.altitude_offset,
                    },
                    d.arrivals.as_slice(),
                    d.finish_time,
                ),
                None => (
                    Flown {
                        start_delay: vp.start_delay,
                        waits: vp.loiter.clone(),
                        layer: 0.0,
                    },
                    vp.arrivals.as_slice(),
                    vp.finish_time,
                ),
            },
        )
        .collect();
    let whole = |w: &f64| *w == mission::whole_seconds(*w as f32) as f64;
    if planned.iter().all(|(f, _, _)| f.waits.iter().all(whole)) {
        return planned.into_iter().map(|(f, _, _)| f).collect();
    }
    // Travel-only columns: the planned arrivals without the waits before them.
    let columns: Vec<Column> = planned
        .iter()
        .zip(&p.vehicles)
        .enumerate()
        .map(|(k, ((f, arrivals, finish), vp))| {
            let mut waited = f.start_delay;
            let travel = arrivals
                .iter()
                .zip(&f.waits)
                .map(|(a, w)| {
                    let t = a - waited;
                    waited += w;
                    t
                })
                .collect();
            Column {
                vehicle: k,
                waypoints: vp.waypoints.clone(),
                arrivals: travel,
                cost: if vp.waypoints.is_empty() {
                    0.0
                } else {
                    finish - waited
                },
            }
        })
        .collect();
    let min_start: Vec<f64> = planned.iter().map(|(f, _, _)| f.start_delay).collect();
    let retimed = timing::rows(s).ok().and_then(|rows| {
        timing::schedule_in_whole_seconds(&columns, &rows, s.planner.wait, &min_start)
    });
    planned
        .into_iter()
        .enumerate()
        .map(|(k, (f, _, _))| match &retimed {
            Some(r) => Flown {
                start_delay: r.start_delay[k],
                waits: r.loiter[k].clone(),
                layer: f.layer,
            },
            None => f,
        })
        .collect()
}

/// The zones of a document as exclusion fence items (geodetic).
pub fn zones_as_fence(coords: Coordinates, frame: &LocalFrame, zones: &[Zone]) -> Vec<MissionItem> {
    let regions: Vec<FenceRegion> = zones
        .iter()
        .map(|z| FenceRegion::Polygon {
            vertices: z
                .polygon
                .vertices()
                .iter()
                .map(|&p| {
                    let (lat, lon) = match coords {
                        Coordinates::Wgs84 => (p.y, p.x),
                        Coordinates::Local => {
                            let g = frame.to_geodetic(Vector3::new(p.x, p.y, 0.0));
                            (g.lat_deg, g.lon_deg)
                        }
                    };
                    (
                        crate::geodesy::deg_to_e7(lat),
                        crate::geodesy::deg_to_e7(lon),
                    )
                })
                .collect(),
            inclusion: false,
        })
        .collect();
    fence_items(&regions)
}
