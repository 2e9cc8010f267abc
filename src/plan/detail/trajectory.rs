//! Dynamically feasible trajectories on Clarabel: for one vehicle's path (start, zone corners,
//! waypoints), states p_k, v_k at a fixed dt with piecewise-constant acceleration a_k, such that
//!
//! - p_{k+1} = p_k + dt v_k + dt²/2 a_k and v_{k+1} = v_k + dt a_k (exact for constant a_k);
//! - ‖v_k‖ <= speed and ‖a_k‖ <= max_accel (second-order cones);
//! - every waypoint is hit at its step, and the samples of each leg stay in that leg's convex
//!   corridor (see `corridor`), so no chord between samples enters a zone's margin;
//! - a fixed-wing vehicle (min_turn_radius R) keeps a forward speed v·u_k >= v_min along a
//!   reference heading u_k that turns through each corner, and ‖a_k‖ <= v_min² / R, so the
//!   curvature |v × a| / |v|³ <= ‖a‖ / ‖v‖² never exceeds 1 / R: every turn is at least R wide.
//!
//! Minimum time is not convex, so the fastest trajectory is found by bisection on a time scale:
//! each leg gets λ times an estimate of its duration (length / speed plus the time to turn or
//! stop), and the smallest λ whose convex program is feasible wins. Among the feasible
//! trajectories at that λ, Clarabel returns the one with the least Σ dt ‖a_k‖² (the smoothest).
//!
//! This is the only module that names the `clarabel` crate.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::geometry::Point;
use crate::plan::detail::corridor::Corridor;
use crate::scenario::Dynamics;

/// One vehicle's trajectory problem.
#[derive(Debug, Clone)]
pub struct TrajectoryInput<'a> {
    /// The flown polyline, first point = start.
    pub path: &'a [Point],
    /// One corridor per leg of `path`.
    pub corridors: &'a [Corridor],
    /// Vertices of `path` that must be hit (waypoints, and the end), increasing.
    pub stops: &'a [usize],
    /// Per stop: the vehicle must be at rest there (it loiters).
    pub hold: &'a [bool],
    /// Velocity at the start (limited to `speed`); zero = at rest.
    pub start_velocity: Point,
    pub speed: f64,
    pub dynamics: Dynamics,
    pub dt: f64,
    /// Settings of the search and of the solver.
    pub search: SearchSettings,
    /// Half-planes some samples must stay in (to keep clear of another vehicle).
    pub keep_out: &'a [KeepOut],
}

/// "Sample `step` satisfies normal · p >= offset": a half-plane that keeps the sample clear of
/// another vehicle's position at that moment (linear, so the program stays a SOCP).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeepOut {
    pub step: usize,
    pub normal: Point,
    pub offset: f64,
}

/// The bisection and the solver's limits; defaults documented in ARCHITECTURE.md.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchSettings {
    /// Largest time scale tried before the trajectory is declared infeasible.
    pub max_scale: f64,
    /// Bisection stops when the bracket is narrower than this (relative).
    pub scale_tolerance: f64,
    /// Fixed-wing: the slowest forward speed, as a fraction of the cruise speed.
    pub min_speed_fraction: f64,
    /// Interior-point iterations per solve.
    pub max_iterations: u32,
}

impl Default for SearchSettings {
    fn default() -> Self {
        Self {
            max_scale: 16.0,
            scale_tolerance: 0.02,
            min_speed_fraction: 0.7,
            max_iterations: 200,
        }
    }
}

/// A time-parameterised trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    pub dt: f64,
    pub positions: Vec<Point>,
    pub velocities: Vec<Point>,
    /// Step at which each stop is reached.
    pub stop_steps: Vec<usize>,
    /// The time scale λ of the bisection that produced it.
    pub scale: f64,
}

impl Trajectory {
    /// Time from the first to the last sample.
    pub fn duration(&self) -> f64 {
        (self.positions.len().saturating_sub(1)) as f64 * self.dt
    }

    /// Arrival time at each stop.
    pub fn stop_times(&self) -> Vec<f64> {
        self.stop_steps
            .iter()
            .map(|&k| k as f64 * self.dt)
            .collect()
    }
}

/// Why no trajectory came back.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    #[error("no dynamically feasible trajectory within {max_scale} times the estimated duration (corridors too narrow for the turns)")]
    Infeasible { max_scale: f64 },
    #[error("the path has no leg")]
    Empty,
}

/// The fastest trajectory, by bisection on the time scale.
pub fn fastest(input: &TrajectoryInput) -> Result<Trajectory, TrajectoryError> {
    if input.path.len() < 2 || input.stops.is_empty() {
        return Err(TrajectoryError::Empty);
    }
    let base = leg_durations(input);
    let s = input.search;
    let mut lo = 0.0;
    let mut scale = 1.0;
    let mut best = loop {
        if let Some(t) = solve_at(input, &base, scale) {
            break t;
        }
        lo = scale;
        // Fine steps where the answer usually is, coarse ones beyond (an infeasible case must
        // not cost many large solves).
        scale *= if scale < 2.0 { 1.25 } else { 2.0 };
        if scale > s.max_scale {
            return Err(TrajectoryError::Infeasible {
                max_scale: s.max_scale,
            });
        }
    };
    let mut hi = scale;
    while lo > 0.0 && (hi - lo) > s.scale_tolerance * hi {
        let mid = 0.5 * (lo + hi);
        match solve_at(input, &base, mid) {
            Some(t) => {
                hi = mid;
                best = t;
            }
            None => lo = mid,
        }
    }
    Ok(best)
}

/// The trajectory at a given time scale, e.g. with keep-outs; `None` when infeasible.
pub fn at_scale(input: &TrajectoryInput, scale: f64) -> Option<Trajectory> {
    if input.path.len() < 2 || input.stops.is_empty() {
        return None;
    }
    solve_at(input, &leg_durations(input), scale)
}

/// Estimated duration of each leg: length / speed, plus half the time to turn at each end,
/// to start from rest, and to stop where the vehicle loiters.
fn leg_durations(input: &TrajectoryInput) -> Vec<f64> {
    let (v, path) = (input.speed, input.path);
    let a = effective_accel(input);
    let mut out: Vec<f64> = path.windows(2).map(|l| l[0].dist(l[1]) / v).collect();
    // Reaching full speed along the first leg from the initial velocity.
    let along = initial_velocity(input).dot(unit(path[1] - path[0]));
    out[0] += (v - along).max(0.0).powi(2) / (2.0 * a * v);
    for k in 1..path.len() - 1 {
        let (d0, d1) = (unit(path[k] - path[k - 1]), unit(path[k + 1] - path[k]));
        let turn = d0.cross(d1).atan2(d0.dot(d1)).abs();
        let extra = match input.dynamics.min_turn_radius {
            Some(r) => r * turn / (v * input.search.min_speed_fraction),
            None => v / a * (turn / 2.0).sin(),
        };
        out[k - 1] += extra / 2.0;
        out[k] += extra / 2.0;
    }
    for (&stop, &hold) in input.stops.iter().zip(input.hold) {
        if hold && stop > 0 && stop < path.len() - 1 {
            out[stop - 1] += v / (2.0 * a);
            out[stop] += v / (2.0 * a);
        }
    }
    out
}

fn unit(p: Point) -> Point {
    let n = p.norm();
    if n > 0.0 {
        p * (1.0 / n)
    } else {
        Point::new(1.0, 0.0)
    }
}

/// The start velocity used: its component along the first leg, between 0 (and v_min for a
/// fixed-wing) and the top speed. The sideways and backward parts are dropped: the first leg's
/// corridor may have no room for them (a leg along a zone edge has none), and a vehicle that
/// must turn first would make every time scale infeasible.
fn initial_velocity(input: &TrajectoryInput) -> Point {
    let d = unit(input.path[1] - input.path[0]);
    let floor = match input.dynamics.min_turn_radius {
        Some(_) => input.speed * input.search.min_speed_fraction,
        None => 0.0,
    };
    d * input.start_velocity.dot(d).clamp(floor, input.speed)
}

/// The acceleration bound: max_accel, and for fixed-wing v_min² / R as well.
fn effective_accel(input: &TrajectoryInput) -> f64 {
    let a = input.dynamics.max_accel;
    match input.dynamics.min_turn_radius {
        Some(r) => {
            let v_min = input.speed * input.search.min_speed_fraction;
            a.min(v_min * v_min / r)
        }
        None => a,
    }
}

/// The step at which each vertex of the path is passed, for legs of `scale` × `base` seconds.
fn vertex_steps(base: &[f64], scale: f64, dt: f64) -> Vec<usize> {
    let mut steps = vec![0usize];
    let mut t = 0.0;
    for &d in base {
        t += d * scale;
        let prev = steps[steps.len() - 1];
        steps.push(((t / dt).round() as usize).max(prev + 1));
    }
    steps
}

/// Rows of the conic program in Clarabel's form A x + s = b, s in the cones, in cone order.
struct Rows {
    triplets: (Vec<usize>, Vec<usize>, Vec<f64>),
    b: Vec<f64>,
}

impl Rows {
    fn row(&mut self, terms: &[(usize, f64)], rhs: f64) {
        let r = self.b.len();
        for &(c, v) in terms {
            self.triplets.0.push(r);
            self.triplets.1.push(c);
            self.triplets.2.push(v);
        }
        self.b.push(rhs);
    }
}

/// The trajectory for legs of `scale` × `base` seconds, or `None` when none is feasible.
fn solve_at(input: &TrajectoryInput, base: &[f64], scale: f64) -> Option<Trajectory> {
    let dt = input.dt;
    let vsteps = vertex_steps(base, scale, dt);
    let n = vsteps[input.stops[input.stops.len() - 1]];
    let (p, v, a) = (
        |k: usize, c: usize| 2 * k + c,
        |k: usize, c: usize| 2 * (n + 1) + 2 * k + c,
        |k: usize, c: usize| 4 * (n + 1) + 2 * k + c,
    );
    let vars = 4 * (n + 1) + 2 * n;
    let fixed_wing = input.dynamics.min_turn_radius.is_some();
    let v_min = input.speed * input.search.min_speed_fraction;
    let mut rows = Rows {
        triplets: (Vec::new(), Vec::new(), Vec::new()),
        b: Vec::new(),
    };

    // Equalities (zero cone).
    let start = input.path[0];
    let v0 = initial_velocity(input);
    for (c, (pc, vc)) in [(start.x, v0.x), (start.y, v0.y)].into_iter().enumerate() {
        rows.row(&[(p(0, c), 1.0)], pc);
        rows.row(&[(v(0, c), 1.0)], vc);
    }
    for k in 0..n {
        for c in 0..2 {
            rows.row(
                &[
                    (p(k + 1, c), 1.0),
                    (p(k, c), -1.0),
                    (v(k, c), -dt),
                    (a(k, c), -0.5 * dt * dt),
                ],
                0.0,
            );
            rows.row(&[(v(k + 1, c), 1.0), (v(k, c), -1.0), (a(k, c), -dt)], 0.0);
        }
    }
    for (&stop, &hold) in input.stops.iter().zip(input.hold) {
        let k = vsteps[stop];
        let q = input.path[stop];
        rows.row(&[(p(k, 0), 1.0)], q.x);
        rows.row(&[(p(k, 1), 1.0)], q.y);
        if hold && !fixed_wing {
            rows.row(&[(v(k, 0), 1.0)], 0.0);
            rows.row(&[(v(k, 1), 1.0)], 0.0);
        }
    }
    let zero_rows = rows.b.len();

    // Corridors and the fixed-wing forward speed (nonnegative cone).
    for (leg, corridor) in input.corridors.iter().enumerate() {
        for k in vsteps[leg]..=vsteps[leg + 1].min(n) {
            for (normal, c) in corridor.halfplanes() {
                rows.row(&[(p(k, 0), normal.x), (p(k, 1), normal.y)], c);
            }
        }
    }
    if fixed_wing {
        for k in 1..=n {
            let u = reference_heading(input, &vsteps, k);
            rows.row(&[(v(k, 0), -u.x), (v(k, 1), -u.y)], -v_min);
        }
    }
    for k in input.keep_out.iter().filter(|k| k.step <= n) {
        rows.row(
            &[(p(k.step, 0), -k.normal.x), (p(k.step, 1), -k.normal.y)],
            -k.offset,
        );
    }
    let nonneg_rows = rows.b.len() - zero_rows;

    // Speed and acceleration bounds (second-order cones of dimension 3).
    let accel = effective_accel(input);
    let mut cones: Vec<SupportedConeT<f64>> = vec![
        SupportedConeT::ZeroConeT(zero_rows),
        SupportedConeT::NonnegativeConeT(nonneg_rows),
    ];
    for k in 0..=n {
        rows.row(&[], input.speed);
        rows.row(&[(v(k, 0), -1.0)], 0.0);
        rows.row(&[(v(k, 1), -1.0)], 0.0);
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }
    for k in 0..n {
        rows.row(&[], accel);
        rows.row(&[(a(k, 0), -1.0)], 0.0);
        rows.row(&[(a(k, 1), -1.0)], 0.0);
        cones.push(SupportedConeT::SecondOrderConeT(3));
    }

    // Objective: ½ Σ dt ‖a_k‖² (P is upper triangular; diagonal here).
    let diag: Vec<usize> = (0..n).flat_map(|k| [a(k, 0), a(k, 1)]).collect();
    let pmat = CscMatrix::new_from_triplets(vars, vars, diag.clone(), diag, vec![dt; 2 * n]);
    let q = vec![0.0; vars];
    let (ri, ci, vi) = rows.triplets;
    let amat = CscMatrix::new_from_triplets(rows.b.len(), vars, ri, ci, vi);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(input.search.max_iterations)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&pmat, &q, &amat, &rows.b, &cones, settings).ok()?;
    solver.solve();
    if !matches!(
        solver.solution.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return None;
    }
    let x = &solver.solution.x;
    let mut positions: Vec<Point> = (0..=n)
        .map(|k| Point::new(x[p(k, 0)], x[p(k, 1)]))
        .collect();
    // Equality-constrained points come back within the solver's tolerance (~1e-13 here); give
    // them their exact values so that "starts at its start" and "hits its waypoint" hold as ==.
    positions[0] = start;
    for &stop in input.stops {
        positions[vsteps[stop]] = input.path[stop];
    }
    let mut velocities: Vec<Point> = (0..=n)
        .map(|k| Point::new(x[v(k, 0)], x[v(k, 1)]))
        .collect();
    velocities[0] = v0;
    // "Almost solved" may sit slightly outside a corridor; only accept what is inside to 1e-6.
    let inside = input.corridors.iter().enumerate().all(|(leg, c)| {
        (vsteps[leg]..=vsteps[leg + 1].min(n)).all(|k| c.contains(positions[k], 1e-6))
    });
    inside.then(|| Trajectory {
        dt,
        positions,
        velocities,
        stop_steps: input.stops.iter().map(|&s| vsteps[s]).collect(),
        scale,
    })
}

/// The fixed-wing reference heading at step k: the leg's direction, turning linearly through
/// each corner over the steps a turn of radius R at v_min takes, starting at the corner (the
/// aircraft turns after passing it, away from the zone it bends around).
fn reference_heading(input: &TrajectoryInput, vsteps: &[usize], k: usize) -> Point {
    let path = input.path;
    let legs = path.len() - 1;
    let leg = (0..legs).find(|&l| k <= vsteps[l + 1]).unwrap_or(legs - 1);
    let dir = |l: usize| unit(path[l + 1] - path[l]);
    if leg == 0 {
        return dir(0);
    }
    let (d0, d1) = (dir(leg - 1), dir(leg));
    let turn = d0.cross(d1).atan2(d0.dot(d1));
    let r = input.dynamics.min_turn_radius.unwrap_or(0.0);
    let v_min = input.speed * input.search.min_speed_fraction;
    let window = (r * turn.abs() / (v_min * input.dt)).ceil().max(1.0);
    let into = (k - vsteps[leg]) as f64;
    let f = (into / window).min(1.0);
    let angle = d0.y.atan2(d0.x) + turn * f;
    Point::new(angle.cos(), angle.sin())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{ObstacleSet, Polygon};
    use crate::plan::detail::corridor::corridors;

    fn input<'a>(
        path: &'a [Point],
        corridors: &'a [Corridor],
        stops: &'a [usize],
        hold: &'a [bool],
        dynamics: Dynamics,
    ) -> TrajectoryInput<'a> {
        TrajectoryInput {
            path,
            corridors,
            stops,
            hold,
            start_velocity: Point::new(0.0, 0.0),
            keep_out: &[],
            speed: 2.0,
            dynamics,
            dt: 0.25,
            search: SearchSettings::default(),
        }
    }

    fn check_dynamics(t: &Trajectory, speed: f64, accel: f64) {
        for w in t.velocities.windows(2) {
            assert!((w[1] - w[0]).norm() / t.dt <= accel * (1.0 + 1e-6) + 1e-9);
        }
        for v in &t.velocities {
            assert!(v.norm() <= speed * (1.0 + 1e-6));
        }
    }

    #[test]
    fn a_straight_leg_takes_about_length_over_speed_plus_the_acceleration() {
        let path = [Point::new(0.0, 0.0), Point::new(20.0, 0.0)];
        let obstacles = ObstacleSet::new(Vec::new(), 0.0, 0.3);
        let cs = corridors(&path, &obstacles, 2.0);
        let d = Dynamics {
            max_accel: 1.0,
            min_turn_radius: None,
        };
        let t = fastest(&input(&path, &cs, &[1], &[false], d)).unwrap();
        // From rest at 1 m/s², 20 m at up to 2 m/s: 2 s to accelerate (2 m), then 9 s: 11 s.
        assert!(
            (t.duration() - 11.0).abs() < 0.6,
            "duration {}",
            t.duration()
        );
        check_dynamics(&t, 2.0, 1.0);
        assert!(t.positions.last().unwrap().dist(path[1]) < 1e-6);
    }

    #[test]
    fn a_corner_around_a_zone_is_flown_outside_the_zone() {
        // Around the corner (10, 10) of a zone below-right: east, then south.
        let zone = Polygon::rect(10.0, 0.0, 20.0, 10.0).unwrap();
        let obstacles = ObstacleSet::new(vec![zone.clone()], 0.0, 0.3);
        let path = [
            Point::new(0.0, 10.0),
            Point::new(10.0, 10.0),
            Point::new(10.0, 0.0),
        ];
        let cs = corridors(&path, &obstacles, 4.0);
        for d in [
            Dynamics {
                max_accel: 1.0,
                min_turn_radius: None,
            },
            Dynamics {
                max_accel: 1.0,
                min_turn_radius: Some(1.5),
            },
        ] {
            let t = fastest(&input(&path, &cs, &[2], &[false], d)).unwrap();
            assert!(t.duration() >= 10.0, "at least length / speed");
            for w in t.positions.windows(2) {
                assert!(
                    obstacles.segment_is_free(w[0], w[1])
                        || corridor_holds(&cs, w[0]) && corridor_holds(&cs, w[1]),
                    "{:?}",
                    w
                );
                for q in [w[0], w[1]] {
                    assert!(
                        !(q.x > 10.0 + 1e-6 && q.y < 10.0 - 1e-6),
                        "sample {q:?} inside the zone"
                    );
                }
            }
            check_dynamics(&t, 2.0, 1.0);
            if let Some(r) = d.min_turn_radius {
                // Curvature |v x a| / |v|^3 at most 1 / R wherever the aircraft flies.
                for k in 0..t.velocities.len() - 1 {
                    let v = t.velocities[k];
                    let acc = (t.velocities[k + 1] - v) * (1.0 / t.dt);
                    assert!(v.norm() >= 2.0 * 0.7 - 1e-6);
                    let curvature = v.cross(acc).abs() / v.norm().powi(3);
                    assert!(curvature <= 1.0 / r + 1e-6, "curvature {curvature}");
                }
            }
        }
    }

    fn corridor_holds(cs: &[Corridor], p: Point) -> bool {
        cs.iter().any(|c| c.contains(p, 1e-6))
    }

    #[test]
    fn a_loiter_stop_brings_a_multirotor_to_rest() {
        let path = [
            Point::new(0.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(10.0, 10.0),
        ];
        let obstacles = ObstacleSet::new(Vec::new(), 0.0, 0.3);
        let cs = corridors(&path, &obstacles, 2.0);
        let d = Dynamics {
            max_accel: 1.0,
            min_turn_radius: None,
        };
        let t = fastest(&input(&path, &cs, &[1, 2], &[true, false], d)).unwrap();
        let k = t.stop_steps[0];
        assert!(t.velocities[k].norm() < 1e-6);
        assert!(t.positions[k].dist(path[1]) < 1e-6);
    }

    #[test]
    fn a_vehicle_already_moving_keeps_its_velocity_at_the_start() {
        let path = [Point::new(0.0, 0.0), Point::new(20.0, 0.0)];
        let obstacles = ObstacleSet::new(Vec::new(), 0.0, 0.3);
        let cs = corridors(&path, &obstacles, 2.0);
        let d = Dynamics {
            max_accel: 1.0,
            min_turn_radius: None,
        };
        let stops = [1];
        let hold = [false];
        let at_rest = fastest(&input(&path, &cs, &stops, &hold, d)).unwrap();
        let mut moving = input(&path, &cs, &stops, &hold, d);
        moving.start_velocity = Point::new(2.0, 0.5);
        let t = fastest(&moving).unwrap();
        assert_eq!(
            t.velocities[0],
            Point::new(2.0, 0.0),
            "along the leg, at most the top speed"
        );
        // Already at full speed: about 10 s instead of 11.
        assert!(
            t.duration() < at_rest.duration() - 0.5,
            "{} vs {}",
            t.duration(),
            at_rest.duration()
        );
        check_dynamics(&t, 2.0, 1.0);
    }
}
