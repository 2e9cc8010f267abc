//! The detailed stage of a plan: a dynamically feasible trajectory per vehicle (in parallel),
//! the timing constraints re-met with the detailed arrival times, the separation check between
//! every pair of timed trajectories (loop B) and its resolution by start delays or altitude
//! layers. `plan` runs it on the allocation and, for loop A, on the next best allocations.
//!
//! A vehicle's timeline: it waits at its start for its start delay, flies its trajectory, and
//! at a waypoint where it loiters it holds position (a multirotor comes to rest there; a
//! fixed-wing is modelled as holding at the waypoint, its orbit being within its turn radius).
//! It takes part in the separation check from time 0 to its finish.

use rayon::prelude::*;

use super::corridor::corridors;
use super::costs::Column;
use super::timing::{self, TimingRow};
use super::trajectory::{self, KeepOut, SearchSettings, Trajectory, TrajectoryInput};
use crate::geometry::{ObstacleSet, Point};
use crate::scenario::{Deconfliction, DetailConfig, Scenario, WaitMode};

/// One vehicle's detailed plan.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleDetail {
    /// The flown trajectory (travel only, from the vehicle's own start at time 0).
    pub trajectory: Trajectory,
    /// False when Clarabel found no feasible trajectory and `trajectory` is the straight-line
    /// path at cruise speed instead (reported, never hidden).
    pub feasible: bool,
    /// Why the trajectory is not feasible, when it is not.
    pub failure: Option<String>,
    /// Duration of the trajectory (no waiting).
    pub travel_time: f64,
    /// Absolute arrival at each waypoint, with delays and loiters.
    pub arrivals: Vec<f64>,
    pub start_delay: f64,
    pub loiter: Vec<f64>,
    pub finish_time: f64,
    /// Height above the mission altitude (altitude layers), metres.
    pub altitude_offset: f64,
}

/// Two vehicles closer than the separation.
#[derive(Debug, Clone, PartialEq)]
pub struct Conflict {
    pub vehicles: (usize, usize),
    /// First and last sampled time of the conflict.
    pub from: f64,
    pub until: f64,
    /// Where the two were closest (midpoint) and how close.
    pub position: Point,
    pub distance: f64,
}

/// What the detailed stage found and did.
#[derive(Debug, Clone, PartialEq)]
pub struct DetailReport {
    pub dt: f64,
    /// One entry per vehicle; `None` for a vehicle without waypoints.
    pub vehicles: Vec<Option<VehicleDetail>>,
    /// J and mission time with detailed times, after deconfliction.
    pub objective: f64,
    pub mission_time: f64,
    pub separation: Option<f64>,
    /// Conflicts of the timed trajectories before resolution.
    pub conflicts_found: Vec<Conflict>,
    /// Conflicts left after resolution (empty when resolved).
    pub conflicts: Vec<Conflict>,
    pub deconfliction: Deconfliction,
    /// J after resolution minus J before it.
    pub cost_increase: f64,
    /// Largest relative difference between detailed and estimated travel times.
    pub deviation: f64,
    pub loop_a: Option<LoopA>,
    pub trajectory_ms: f64,
    pub deconflict_ms: f64,
}

/// What loop A did.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopA {
    /// Allocations evaluated with detailed times (the first is the MILP's optimum).
    pub candidates: usize,
    /// Rank of the kept allocation among them (0 = the MILP's optimum).
    pub chosen: usize,
    /// Detailed J of the MILP's optimum minus detailed J of the kept allocation; `None` when
    /// the optimum's detailed times could not meet the timing constraints at all.
    pub improvement: Option<f64>,
}

/// A timing or trajectory problem the detailed stage could not get round.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DetailError {
    #[error("with detailed times, timing cannot be met: {}", constraints.join(", "))]
    Timing { constraints: Vec<String> },
}

/// A vehicle's trajectory, or the straight-line fallback and why.
#[derive(Debug, Clone)]
struct Flown {
    trajectory: Trajectory,
    failure: Option<String>,
    /// The program it solved (to re-plan it around another vehicle); `None` without one.
    problem: Option<Problem>,
}

/// One vehicle's trajectory program, owned.
#[derive(Debug, Clone)]
struct Problem {
    path: Vec<Point>,
    corridors: Vec<super::corridor::Corridor>,
    stops: Vec<usize>,
    hold: Vec<bool>,
    vehicle: crate::scenario::Vehicle,
}

impl Problem {
    fn input<'a>(&'a self, dt: f64, keep_out: &'a [KeepOut]) -> TrajectoryInput<'a> {
        TrajectoryInput {
            path: &self.path,
            corridors: &self.corridors,
            stops: &self.stops,
            hold: &self.hold,
            start_velocity: self.vehicle.velocity,
            keep_out,
            speed: self.vehicle.speed,
            dynamics: self.vehicle.dynamics,
            dt,
            search: SearchSettings::default(),
        }
    }
}

/// The inputs the detailed stage shares with the allocation.
pub struct DetailInput<'a> {
    pub scenario: &'a Scenario,
    pub obstacles: &'a ObstacleSet,
    pub rows: &'a [TimingRow],
    pub config: &'a DetailConfig,
    pub dt: f64,
}

/// One vehicle's allocated route and flown polyline.
pub struct Route<'a> {
    pub column: &'a Column,
    pub path: &'a [Point],
}

/// The common time step: the configured one, or the longest estimate / 100.
pub fn time_step(config: &DetailConfig, estimates: &[f64]) -> f64 {
    config.dt.unwrap_or_else(|| {
        let longest = estimates.iter().copied().fold(0.0, f64::max);
        if longest > 0.0 {
            longest / 100.0
        } else {
            1.0
        }
    })
}

/// Trajectories, detailed timing and deconfliction for one allocation.
pub fn evaluate(input: &DetailInput, routes: &[Route]) -> Result<DetailReport, DetailError> {
    let started = std::time::Instant::now();
    let s = input.scenario;
    let planned: Vec<Option<Flown>> = routes
        .par_iter()
        .enumerate()
        .map(|(v, r)| fly(input, v, r, &[]))
        .collect();
    // The detailed arrival times, then the schedule they need.
    let mut detailed = detailed_columns(routes, &planned);
    let mut sched = timing::schedule(&detailed, input.rows, s.planner.wait, &[])
        .map_err(|u| timing_error(input.rows, &u.constraints))?;
    // A multirotor that loiters must stop at the waypoint: fly those again with holds.
    let mut planned = planned;
    if s.planner.wait == WaitMode::Loiter {
        let again: Vec<usize> = (0..routes.len())
            .filter(|&v| sched.loiter[v].iter().any(|&l| l > 0.0))
            .filter(|&v| s.vehicles[v].dynamics.min_turn_radius.is_none())
            .collect();
        if !again.is_empty() {
            let redone: Vec<(usize, Option<Flown>)> = again
                .par_iter()
                .map(|&v| {
                    let holds: Vec<usize> = routes[v]
                        .column
                        .waypoints
                        .iter()
                        .enumerate()
                        .filter(|&(k, _)| sched.loiter[v][k] > 0.0)
                        .map(|(k, _)| k)
                        .collect();
                    (v, fly(input, v, &routes[v], &holds))
                })
                .collect();
            for (v, t) in redone {
                planned[v] = t;
            }
            detailed = detailed_columns(routes, &planned);
            sched = timing::schedule(&detailed, input.rows, s.planner.wait, &[])
                .map_err(|u| timing_error(input.rows, &u.constraints))?;
        }
    }
    let trajectory_ms = ms(started);

    let deconflict_started = std::time::Instant::now();
    let deviation = routes
        .iter()
        .zip(&detailed)
        .filter(|(r, _)| r.column.cost > 0.0)
        .map(|(r, d)| (d.cost - r.column.cost).abs() / r.column.cost)
        .fold(0.0, f64::max);
    let mut offsets = vec![0.0; routes.len()];
    let alpha = s.planner.alpha;
    let before = super::objective(&sched.finish, alpha);
    let step = sample_step(input);
    let mut conflicts_found = Vec::new();
    let mut conflicts = Vec::new();
    if let Some(sep) = input.config.separation {
        conflicts_found = find_conflicts(&timelines(&planned, &sched, &offsets), sep, step);
        conflicts = conflicts_found.clone();
        match input.config.deconfliction {
            Deconfliction::None => {}
            Deconfliction::Altitude => {
                let layer = input.config.altitude_step.unwrap_or(sep);
                offsets = altitude_layers(routes.len(), &conflicts, layer);
                conflicts = find_conflicts(&timelines(&planned, &sched, &offsets), sep, step);
            }
            Deconfliction::Delay | Deconfliction::Redesign => {
                let mut min_start = vec![0.0; routes.len()];
                if input.config.deconfliction == Deconfliction::Redesign {
                    // Re-plan one trajectory of the pair to yield to the other (the starts stay
                    // as planned); what cannot be re-planned goes on to the delays below.
                    for _ in 0..4 * routes.len() * routes.len() {
                        let Some(first) = conflicts.first().cloned() else {
                            break;
                        };
                        let Some((x, flown, cols, s2)) = yield_to(
                            input, &planned, &detailed, &sched, &first, &min_start, sep, step,
                        ) else {
                            break;
                        };
                        planned[x] = Some(flown);
                        detailed = cols;
                        sched = s2;
                        conflicts =
                            find_conflicts(&timelines(&planned, &sched, &offsets), sep, step);
                    }
                }
                // Each round separates one pair for good; a bound keeps a pathological case
                // from looping (what is left is reported).
                for _ in 0..4 * routes.len() * routes.len() {
                    let Some(first) = conflicts.first().cloned() else {
                        break;
                    };
                    match separate_pair(input, &detailed, &planned, &first, &min_start, sep, step) {
                        Some((m, s2)) => {
                            min_start = m;
                            sched = s2;
                        }
                        None => break,
                    }
                    conflicts = find_conflicts(&timelines(&planned, &sched, &offsets), sep, step);
                }
                // What delays could not separate (e.g. a path over another's waiting place)
                // gets altitude layers, so the resolved plan keeps the separation.
                if !conflicts.is_empty() {
                    let layer = input.config.altitude_step.unwrap_or(sep);
                    offsets = altitude_layers(routes.len(), &conflicts, layer);
                    conflicts = find_conflicts(&timelines(&planned, &sched, &offsets), sep, step);
                }
            }
        }
    }
    let after = super::objective(&sched.finish, alpha);
    let vehicles = planned
        .into_iter()
        .enumerate()
        .map(|(v, p)| {
            p.map(
                |Flown {
                     trajectory,
                     failure,
                     ..
                 }| VehicleDetail {
                    travel_time: trajectory.duration(),
                    trajectory,
                    feasible: failure.is_none(),
                    failure,
                    arrivals: sched.arrivals[v].clone(),
                    start_delay: sched.start_delay[v],
                    loiter: sched.loiter[v].clone(),
                    finish_time: sched.finish[v],
                    altitude_offset: offsets[v],
                },
            )
        })
        .collect();
    Ok(DetailReport {
        dt: input.dt,
        vehicles,
        objective: after,
        mission_time: sched.finish.iter().copied().fold(0.0, f64::max),
        separation: input.config.separation,
        conflicts_found,
        conflicts,
        deconfliction: input.config.deconfliction,
        cost_increase: after - before,
        deviation,
        loop_a: None,
        trajectory_ms,
        deconflict_ms: ms(deconflict_started),
    })
}

fn ms(since: std::time::Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}

fn timing_error(rows: &[TimingRow], which: &[usize]) -> DetailError {
    DetailError::Timing {
        constraints: which.iter().map(|&i| rows[i].label.clone()).collect(),
    }
}

/// The routes with detailed arrival and completion times.
fn detailed_columns(routes: &[Route], planned: &[Option<Flown>]) -> Vec<Column> {
    routes
        .iter()
        .zip(planned)
        .map(|(r, p)| match p {
            Some(Flown { trajectory: t, .. }) => detailed_column(r.column, t),
            None => r.column.clone(),
        })
        .collect()
}

/// The path vertex of each waypoint, in order, and the final vertex.
fn stops(route: &Route, scenario: &Scenario) -> Vec<usize> {
    let mut out = Vec::new();
    let mut next = 0;
    for &w in &route.column.waypoints {
        let pos = scenario.waypoints[w].pos;
        while next < route.path.len() && route.path[next] != pos {
            next += 1;
        }
        out.push(next.min(route.path.len() - 1));
        next += 1;
    }
    let last = route.path.len() - 1;
    if out.last() != Some(&last) {
        out.push(last);
    }
    out
}

/// Vehicle v's trajectory (holding at the waypoints at positions `holds`), or the straight-line
/// path at cruise speed with the reason when none is feasible; `None` without waypoints.
fn fly(input: &DetailInput, v: usize, route: &Route, holds: &[usize]) -> Option<Flown> {
    if route.column.waypoints.is_empty() || route.path.len() < 2 {
        return None;
    }
    let vehicle = &input.scenario.vehicles[v];
    // Drop repeated points (a waypoint at the start): a leg needs a length.
    let mut path: Vec<Point> = Vec::with_capacity(route.path.len());
    let mut remap = Vec::with_capacity(route.path.len());
    for &p in route.path {
        if path.last() != Some(&p) {
            path.push(p);
        }
        remap.push(path.len() - 1);
    }
    let stop_list: Vec<usize> = stops(route, input.scenario)
        .into_iter()
        .map(|k| remap[k])
        .collect();
    let mut hold = vec![false; stop_list.len()];
    for &k in holds {
        hold[k] = true;
    }
    if path.len() < 2 {
        // Every waypoint is at the start: nothing to fly.
        let t = Trajectory {
            dt: input.dt,
            positions: vec![path[0]],
            velocities: vec![Point::new(0.0, 0.0)],
            stop_steps: vec![0; stop_list.len()],
            scale: 1.0,
        };
        return Some(Flown {
            trajectory: t,
            failure: None,
            problem: None,
        });
    }
    let width = corridor_width(vehicle.speed, &vehicle.dynamics);
    let problem = Problem {
        corridors: corridors(&path, input.obstacles, width),
        path,
        stops: stop_list,
        hold,
        vehicle: vehicle.clone(),
    };
    match trajectory::fastest(&problem.input(input.dt, &[])) {
        Ok(t) => Some(Flown {
            trajectory: t,
            failure: None,
            problem: Some(problem),
        }),
        Err(e) => Some(Flown {
            trajectory: straight(&problem.path, &problem.stops, vehicle.speed, input.dt),
            failure: Some(e.to_string()),
            problem: None,
        }),
    }
}

/// How far a corridor may reach from its leg: the turn radius at full speed (v² / a), and for
/// a fixed-wing at least two turn radii.
pub fn corridor_width(speed: f64, d: &crate::scenario::Dynamics) -> f64 {
    let turn = speed * speed / d.max_accel;
    match d.min_turn_radius {
        Some(r) => turn.max(2.0 * r),
        None => turn,
    }
}

/// The polyline flown at constant speed, sampled at dt (the fallback of an infeasible case).
fn straight(path: &[Point], stop_list: &[usize], speed: f64, dt: f64) -> Trajectory {
    let mut times = vec![0.0];
    for leg in path.windows(2) {
        let last = times[times.len() - 1];
        times.push(last + leg[0].dist(leg[1]) / speed);
    }
    let total = times[times.len() - 1];
    let n = (total / dt).ceil() as usize;
    let at = |t: f64| {
        let k = times.partition_point(|&x| x <= t).clamp(1, path.len() - 1);
        let span = times[k] - times[k - 1];
        let f = if span > 0.0 {
            ((t - times[k - 1]) / span).clamp(0.0, 1.0)
        } else {
            1.0
        };
        (
            path[k - 1].lerp(path[k], f),
            (path[k] - path[k - 1]) * (speed / span.max(1e-12)),
        )
    };
    let samples: Vec<(Point, Point)> = (0..=n).map(|k| at((k as f64 * dt).min(total))).collect();
    Trajectory {
        dt,
        positions: samples.iter().map(|s| s.0).collect(),
        velocities: samples.iter().map(|s| s.1).collect(),
        stop_steps: stop_list
            .iter()
            .map(|&s| ((times[s] / dt).round() as usize).min(n))
            .collect(),
        scale: 1.0,
    }
}

/// The sampling step of the separation check: fine enough that two vehicles closing at twice
/// the top speed move at most a quarter of the separation between samples.
fn sample_step(input: &DetailInput) -> f64 {
    let vmax = input
        .scenario
        .vehicles
        .iter()
        .map(|v| v.speed)
        .fold(0.0, f64::max);
    match input.config.separation {
        Some(sep) if vmax > 0.0 => input.dt.min(sep / (8.0 * vmax)),
        _ => input.dt,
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
fn detailed_column(route: &Column, t: &Trajectory) -> Column {
    let times = t.stop_times();
    Column {
        vehicle: route.vehicle,
        waypoints: route.waypoints.clone(),
        arrivals: times[..route.waypoints.len()].to_vec(),
        cost: t.duration(),
    }
}

/// The timelines of every vehicle that flies.
fn timelines<'a>(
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
fn yield_to(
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
fn behind(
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
fn absolute_time(t: &Trajectory, k: usize, sched: &timing::Schedule, x: usize) -> f64 {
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
fn altitude_layers(vehicles: usize, conflicts: &[Conflict], step: f64) -> Vec<f64> {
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
fn separate_pair(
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
                let j = super::objective(&s.finish, input.scenario.planner.alpha);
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
