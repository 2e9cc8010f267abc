//! Loop B of the paper: the separation check between every pair of timed trajectories and
//! its resolution. A vehicle's [`Timeline`] is its position over absolute time (its start
//! delay, its trajectory, its loiters); [`find_conflicts`] samples every pair; a conflict is
//! resolved by delaying the later vehicle's start (`deconflict = "delay"`, the trajectory
//! redesigned behind the other), or by altitude layers.
//!
//! Owns nothing between calls. May not touch the trajectory programs' internals or anything
//! beyond the detailed stage.

use super::trajectory::{self, KeepOut, Trajectory};
use super::{Conflict, DetailInput, Flight, Flown, VehicleDetail};
use crate::geometry::Point;
use crate::plan::exact::costs::Column;
use crate::plan::schedule::timing;
use crate::scenario::Deconfliction;

impl Flight {
    /// Loop B: the conflicts found between the timed trajectories, and those left after the
    /// configured resolution (start delays, redesigned trajectories, altitude layers).
    pub(super) fn separate(
        &mut self,
        input: &DetailInput,
        sep: f64,
        step: f64,
    ) -> (Vec<Conflict>, Vec<Conflict>) {
        let found = self.conflicts(sep, step);
        let mut conflicts = found.clone();
        let vehicles = self.planned.len();
        let layer = input.config.altitude_step.unwrap_or(sep);
        match input.config.deconfliction {
            Deconfliction::None => {}
            Deconfliction::Altitude => {
                self.offsets = altitude_layers(vehicles, &conflicts, layer);
                conflicts = self.conflicts(sep, step);
            }
            Deconfliction::Delay | Deconfliction::Redesign => {
                let mut min_start = vec![0.0; vehicles];
                if input.config.deconfliction == Deconfliction::Redesign {
                    conflicts = self.redesign(input, conflicts, &min_start, sep, step);
                }
                // Each round separates one pair for good; a bound keeps a pathological case
                // from looping (what is left is reported).
                for _ in 0..4 * vehicles * vehicles {
                    let Some(first) = conflicts.first().cloned() else {
                        break;
                    };
                    let separated = separate_pair(
                        input,
                        &self.detailed,
                        &self.planned,
                        &first,
                        &min_start,
                        sep,
                        step,
                    );
                    let Some((m, s2)) = separated else { break };
                    min_start = m;
                    self.sched = s2;
                    conflicts = self.conflicts(sep, step);
                }
                // What delays could not separate (e.g. a path over another's waiting place)
                // gets altitude layers, so the resolved plan keeps the separation.
                if !conflicts.is_empty() {
                    self.offsets = altitude_layers(vehicles, &conflicts, layer);
                    conflicts = self.conflicts(sep, step);
                }
            }
        }
        (found, conflicts)
    }

    /// Re-plans one trajectory of a conflicting pair to yield to the other (the starts stay as
    /// planned), while that separates pairs; what cannot be re-planned is left for the delays.
    fn redesign(
        &mut self,
        input: &DetailInput,
        mut conflicts: Vec<Conflict>,
        min_start: &[f64],
        sep: f64,
        step: f64,
    ) -> Vec<Conflict> {
        let vehicles = self.planned.len();
        for _ in 0..4 * vehicles * vehicles {
            let Some(first) = conflicts.first().cloned() else {
                break;
            };
            let Some((x, flown, cols, s2)) = yield_to(
                input,
                &self.planned,
                &self.detailed,
                &self.sched,
                &first,
                min_start,
                sep,
                step,
            ) else {
                break;
            };
            self.planned[x] = Some(flown);
            self.detailed = cols;
            self.sched = s2;
            conflicts = self.conflicts(sep, step);
        }
        conflicts
    }
}

/// A vehicle's position over absolute time.
pub struct Timeline<'a> {
    trajectory: &'a Trajectory,
    start_delay: f64,
    /// Per stop: trajectory time of arrival and the loiter there.
    holds: Vec<(f64, f64)>,
    pub finish: f64,
    pub altitude: f64,
}

impl<'a> Timeline<'a> {
    pub fn new(t: &'a Trajectory, v: usize, sched: &timing::Schedule, altitude: f64) -> Self {
        Self::from_parts(
            t,
            sched.start_delay[v],
            &sched.loiter[v],
            sched.finish[v],
            altitude,
        )
    }

    /// The timeline of a vehicle's detailed plan.
    pub fn of(d: &'a VehicleDetail) -> Self {
        Self::from_parts(
            &d.trajectory,
            d.start_delay,
            &d.loiter,
            d.finish_time,
            d.altitude_offset,
        )
    }

    fn from_parts(
        t: &'a Trajectory,
        start_delay: f64,
        loiter: &[f64],
        finish: f64,
        altitude: f64,
    ) -> Self {
        let holds = loiter
            .iter()
            .zip(t.stop_times())
            .filter(|(&l, _)| l > 0.0)
            .map(|(&l, tau)| (tau, l))
            .collect();
        Self {
            trajectory: t,
            start_delay,
            holds,
            finish,
            altitude,
        }
    }

    /// Position at absolute time `t` (at the start before it departs, at the end after).
    pub fn at(&self, t: f64) -> Point {
        let mut tau = t - self.start_delay;
        for &(arrive, wait) in &self.holds {
            if tau <= arrive {
                break;
            }
            tau = (tau - wait).max(arrive);
        }
        let tr = self.trajectory;
        let x = (tau.max(0.0) / tr.dt).min((tr.positions.len() - 1) as f64);
        let k = (x.floor() as usize).min(tr.positions.len().saturating_sub(2));
        if tr.positions.len() == 1 {
            return tr.positions[0];
        }
        tr.positions[k].lerp(tr.positions[k + 1], (x - k as f64).clamp(0.0, 1.0))
    }
}

/// A route with the arrival and completion times of trajectory `t`.
pub(super) fn detailed_column(route: &Column, t: &Trajectory) -> Column {
    let times = t.stop_times();
    Column {
        vehicle: route.vehicle,
        waypoints: route.waypoints.clone(),
        arrivals: times[..route.waypoints.len()].to_vec(),
        cost: t.duration(),
    }
}

/// The timelines of every vehicle that flies.
pub(super) fn timelines<'a>(
    planned: &'a [Option<Flown>],
    sched: &timing::Schedule,
    offsets: &[f64],
) -> Vec<Option<Timeline<'a>>> {
    planned
        .iter()
        .enumerate()
        .map(|(v, p)| {
            p.as_ref()
                .map(|f| Timeline::new(&f.trajectory, v, sched, offsets[v]))
        })
        .collect()
}

/// Re-plans one vehicle x of a conflicting pair so that it yields to the other, y, whose
/// trajectory stays: while y is on x's way (see `behind`) x stays a separation short of it
/// along x's own heading, a half-plane per sample, so the side is the same all the way through
/// (a first-order "stay away from y" flips sides as the two cross and made the program
/// infeasible). Yielding needs time, so the time scale is raised step by step (up to 75%), the
/// encounter recomputed, and the timing re-met. Returns x, its trajectory, the detailed routes and the schedule when the pair
/// is separated.
#[allow(clippy::too_many_arguments)]
pub(super) fn yield_to(
    input: &DetailInput,
    planned: &[Option<Flown>],
    detailed: &[Column],
    sched: &timing::Schedule,
    conflict: &Conflict,
    min_start: &[f64],
    sep: f64,
    step: f64,
) -> Option<(usize, Flown, Vec<Column>, timing::Schedule)> {
    const SLACK: [f64; 7] = [1.0, 1.05, 1.1, 1.2, 1.35, 1.5, 1.75];
    let (a, b) = conflict.vehicles;
    let wait = input.scenario.planner.wait;
    for (x, y) in [(a, b), (b, a)] {
        let (Some(fx), Some(fy)) = (&planned[x], &planned[y]) else {
            continue;
        };
        let Some(problem) = &fx.problem else {
            continue;
        };
        for factor in SLACK {
            let scale = fx.trajectory.scale * factor;
            let mut trajectory = fx.trajectory.clone();
            let mut new_sched = sched.clone();
            let mut cols = detailed.to_vec();
            let mut solved = false;
            for _ in 0..3 {
                let other = Timeline::new(&fy.trajectory, y, &new_sched, 0.0);
                let keep = behind(&trajectory, &other, &new_sched, x, sep);
                let Some(t) = trajectory::at_scale(&problem.input(input.dt, &keep), scale) else {
                    break;
                };
                trajectory = t;
                cols[x] = detailed_column(&detailed[x], &trajectory);
                let Ok(s2) = timing::schedule(&cols, input.rows, wait, min_start) else {
                    break;
                };
                new_sched = s2;
                let pair = [
                    Some(Timeline::new(&trajectory, x, &new_sched, 0.0)),
                    Some(Timeline::new(&fy.trajectory, y, &new_sched, 0.0)),
                ];
                if find_conflicts(&pair, sep, step).is_empty() {
                    solved = true;
                    break;
                }
            }
            if solved {
                let flown = Flown {
                    trajectory,
                    failure: None,
                    problem: Some(problem.clone()),
                };
                return Some((x, flown, cols, new_sched));
            }
        }
    }
    None
}

/// For every movable sample of x while `other` is on x's way (within 1.2 separations of the
/// line x is flying along, and not yet behind x): stay a separation (plus 2%) before it along
/// x's own heading, i.e. wait for it to clear.
pub(super) fn behind(
    t: &Trajectory,
    other: &Timeline,
    sched: &timing::Schedule,
    x: usize,
    sep: f64,
) -> Vec<KeepOut> {
    (1..t.positions.len())
        // The stops are fixed points: they cannot move away.
        .filter(|k| !t.stop_steps.contains(k))
        .filter_map(|k| {
            let at = absolute_time(t, k, sched, x);
            if at > other.finish {
                return None;
            }
            let q = other.at(at);
            let v = t.velocities[k];
            if v.norm() < 1e-9 {
                return None;
            }
            let heading = v * (1.0 / v.norm());
            let rel = q - t.positions[k];
            if heading.cross(rel).abs() >= 1.2 * sep || heading.dot(rel) < -sep {
                return None;
            }
            let normal = heading * -1.0;
            Some(KeepOut {
                step: k,
                normal,
                offset: normal.dot(q) + 1.02 * sep,
            })
        })
        .collect()
}

/// Absolute time of sample k of vehicle x: its start delay, k steps, and the waits at the
/// stops it has passed.
pub(super) fn absolute_time(t: &Trajectory, k: usize, sched: &timing::Schedule, x: usize) -> f64 {
    let waits: f64 = t
        .stop_steps
        .iter()
        .zip(&sched.loiter[x])
        .filter(|(&s, _)| s < k)
        .map(|(_, &l)| l)
        .sum();
    sched.start_delay[x] + k as f64 * t.dt + waits
}

/// Every pair of timelines closer than `sep` at some sampled time, one entry per interval.
pub fn find_conflicts(lines: &[Option<Timeline>], sep: f64, step: f64) -> Vec<Conflict> {
    let mut out = Vec::new();
    for a in 0..lines.len() {
        for b in a + 1..lines.len() {
            let (Some(la), Some(lb)) = (&lines[a], &lines[b]) else {
                continue;
            };
            let end = la.finish.min(lb.finish);
            let dz = la.altitude - lb.altitude;
            let mut open: Option<Conflict> = None;
            let samples = (end / step).ceil() as usize;
            for k in 0..=samples {
                let t = (k as f64 * step).min(end);
                let (pa, pb) = (la.at(t), lb.at(t));
                let d = (pa.dist(pb).powi(2) + dz * dz).sqrt();
                if d < sep {
                    let c = open.get_or_insert(Conflict {
                        vehicles: (a, b),
                        from: t,
                        until: t,
                        position: pa.lerp(pb, 0.5),
                        distance: d,
                    });
                    c.until = t;
                    if d < c.distance {
                        c.distance = d;
                        c.position = pa.lerp(pb, 0.5);
                    }
                } else if let Some(c) = open.take() {
                    out.push(c);
                }
            }
            out.extend(open);
        }
    }
    out.sort_by(|x, y| x.from.total_cmp(&y.from));
    out
}

/// Altitude layers by greedy colouring of the conflict graph: each vehicle takes the lowest
/// layer none of its conflicting partners has.
pub(super) fn altitude_layers(vehicles: usize, conflicts: &[Conflict], step: f64) -> Vec<f64> {
    let mut layer: Vec<Option<usize>> = vec![None; vehicles];
    for v in 0..vehicles {
        let taken: Vec<usize> = conflicts
            .iter()
            .filter_map(|c| match c.vehicles {
                (a, b) if a == v => layer[b],
                (a, b) if b == v => layer[a],
                _ => None,
            })
            .collect();
        layer[v] = Some((0..).find(|l| !taken.contains(l)).unwrap_or(0));
    }
    layer.iter().map(|l| l.unwrap_or(0) as f64 * step).collect()
}

/// Delays one vehicle of a conflicting pair (the choice that costs less J) by the least
/// multiple of dt that separates the pair, keeping every timing constraint. Returns the new
/// minimum starts and schedule, or `None` when no delay up to the mission time helps.
pub(super) fn separate_pair(
    input: &DetailInput,
    detailed: &[Column],
    planned: &[Option<Flown>],
    conflict: &Conflict,
    min_start: &[f64],
    sep: f64,
    step: f64,
) -> Option<(Vec<f64>, timing::Schedule)> {
    let (a, b) = conflict.vehicles;
    let wait = input.scenario.planner.wait;
    let horizon = detailed.iter().map(|c| c.cost).sum::<f64>() + conflict.until;
    let mut best: Option<(f64, Vec<f64>, timing::Schedule)> = None;
    let current = timing::schedule(detailed, input.rows, wait, min_start).ok()?;
    for x in [a, b] {
        let mut delay = input.dt;
        while delay <= horizon {
            let mut m = min_start.to_vec();
            m[x] = current.start_delay[x] + delay;
            let Ok(s) = timing::schedule(detailed, input.rows, wait, &m) else {
                break;
            };
            let line = |v: usize| {
                planned[v]
                    .as_ref()
                    .map(|f| Timeline::new(&f.trajectory, v, &s, 0.0))
            };
            let pair = [line(a), line(b)];
            if find_conflicts(&pair, sep, step).is_empty() {
                let j = crate::plan::objective(&s.finish, input.scenario.planner.alpha);
                if best.as_ref().is_none_or(|(bj, _, _)| j < *bj) {
                    best = Some((j, m, s));
                }
                break;
            }
            delay += input.dt;
        }
    }
    best.map(|(_, m, s)| (m, s))
}
