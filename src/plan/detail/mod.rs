//! The detailed stage of a plan: a dynamically feasible trajectory per vehicle (in parallel),
//! the timing constraints re-met with the detailed arrival times, the separation check between
//! every pair of timed trajectories (loop B) and its resolution by start delays or altitude
//! layers. `plan` runs it on the allocation and, for loop A, on the next best allocations.
//!
//! A vehicle's timeline: it waits at its start for its start delay, flies its trajectory, and
//! at a waypoint where it loiters it holds position (a multirotor comes to rest there; a
//! fixed-wing is modelled as holding at the waypoint, its orbit being within its turn radius).
//! It takes part in the separation check from time 0 to its finish.
//!
//! Owns the detailed evaluation of one allocation. May not touch the engines or the allocation
//! (loop A, `plan::loop_a`, calls it; it does not call back) or the clock beyond its own timings.

pub mod corridor;
mod deconflict;
pub mod trajectory;

use deconflict::{detailed_column, timelines};
pub use deconflict::{find_conflicts, Timeline};

use rayon::prelude::*;

use crate::geometry::{ObstacleSet, Point};
use crate::plan::exact::costs::Column;
use crate::plan::schedule::timing::{self, TimingRow};
use crate::scenario::{Deconfliction, DetailConfig, Scenario, WaitMode};
use corridor::corridors;
use trajectory::{KeepOut, SearchSettings, Trajectory, TrajectoryInput};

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
    corridors: Vec<corridor::Corridor>,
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
    let mut flight = Flight::fly(input, routes)?;
    let trajectory_ms = ms(started);

    let deconflict_started = std::time::Instant::now();
    let deviation = routes
        .iter()
        .zip(&flight.detailed)
        .filter(|(r, _)| r.column.cost > 0.0)
        .map(|(r, d)| (d.cost - r.column.cost).abs() / r.column.cost)
        .fold(0.0, f64::max);
    let alpha = input.scenario.planner.alpha;
    let before = crate::plan::objective(&flight.sched.finish, alpha);
    let (conflicts_found, conflicts) = match input.config.separation {
        Some(sep) => flight.separate(input, sep, sample_step(input)),
        None => (Vec::new(), Vec::new()),
    };
    let after = crate::plan::objective(&flight.sched.finish, alpha);
    let mission_time = flight.sched.finish.iter().copied().fold(0.0, f64::max);
    Ok(DetailReport {
        dt: input.dt,
        vehicles: flight.into_vehicles(),
        objective: after,
        mission_time,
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

/// The detailed flight of every vehicle as it stands: trajectories, the columns with their
/// detailed times, the schedule those need, and each vehicle's altitude offset. Loop B
/// (`deconflict.rs`) changes it until the pairs are separated.
struct Flight {
    planned: Vec<Option<Flown>>,
    detailed: Vec<Column>,
    sched: timing::Schedule,
    offsets: Vec<f64>,
}

impl Flight {
    /// Every route's trajectory (in parallel) and the schedule of their detailed times; a
    /// multirotor that loiters must stop at the waypoint, so those are flown again with holds.
    fn fly(input: &DetailInput, routes: &[Route]) -> Result<Flight, DetailError> {
        let s = input.scenario;
        let mut planned: Vec<Option<Flown>> = routes
            .par_iter()
            .enumerate()
            .map(|(v, r)| fly(input, v, r, &[]))
            .collect();
        let schedule = |detailed: &[Column]| {
            timing::schedule(detailed, input.rows, s.planner.wait, &[])
                .map_err(|u| timing_error(input.rows, &u.constraints))
        };
        let mut detailed = detailed_columns(routes, &planned);
        let mut sched = schedule(&detailed)?;
        if s.planner.wait == WaitMode::Loiter {
            let again: Vec<usize> = (0..routes.len())
                .filter(|&v| sched.loiter[v].iter().any(|&l| l > 0.0))
                .filter(|&v| s.vehicles[v].dynamics.min_turn_radius.is_none())
                .collect();
            if !again.is_empty() {
                let redone: Vec<(usize, Option<Flown>)> = again
                    .par_iter()
                    .map(|&v| {
                        let holds: Vec<usize> = (0..routes[v].column.waypoints.len())
                            .filter(|&k| sched.loiter[v][k] > 0.0)
                            .collect();
                        (v, fly(input, v, &routes[v], &holds))
                    })
                    .collect();
                for (v, t) in redone {
                    planned[v] = t;
                }
                detailed = detailed_columns(routes, &planned);
                sched = schedule(&detailed)?;
            }
        }
        Ok(Flight {
            offsets: vec![0.0; routes.len()],
            planned,
            detailed,
            sched,
        })
    }

    /// The conflicts between the vehicles' timelines now.
    fn conflicts(&self, sep: f64, step: f64) -> Vec<Conflict> {
        find_conflicts(
            &timelines(&self.planned, &self.sched, &self.offsets),
            sep,
            step,
        )
    }

    /// Each vehicle's detailed plan.
    fn into_vehicles(self) -> Vec<Option<VehicleDetail>> {
        let Flight {
            planned,
            sched,
            offsets,
            ..
        } = self;
        planned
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
            .collect()
    }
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
