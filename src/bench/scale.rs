//! `mavfleet bench --scale`: planning at real scale against OR-Tools' routing solver and the
//! mTSPLib best-known values, at equal wall time (numbers belong here, never in timed tests).
//!
//! Cases: the mTSPLib min-max instances (eil51, berlin52, eil76, rat99 at m = 2, 3, 5, 7:
//! closed tours from depot node 1, unrounded Euclidean lengths, alpha 0, every salesman used),
//! seeded random scenarios with zones and capabilities (10x30, 20x50, 20x100, 50x200, alpha
//! 0.1, open paths, no n_max), and the paper-scale 6x12 scenario (which must stay exact). Each
//! mavfleet run is a child process (`mavfleet bench-case`) so that its peak memory is its own;
//! OR-Tools runs in `scripts/ortools_peer.py` on the same shortest-path lengths. Both get the
//! same time limit, and both answers are scored by the same function ([`evaluate`]), so J is
//! comparable. This module is pure: the caller's [`Runner`] starts the processes.

use std::fmt::Write;

use crate::geometry::Point;
pub use crate::io::peer::{MavfleetRun, PeerProblem, PeerRun};
use crate::io::tsplib::{BestKnown, TspInstance};
use crate::plan;
use crate::scenario::random::{open_config, random_scenario, RandomShape};
use crate::scenario::{Scenario, Vehicle, Waypoint};

/// One benchmark case.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Case {
    /// The embedded paper-scale scenario, planned with `auto` (must stay exact).
    Paper,
    Mtsp {
        instance: String,
        salesmen: usize,
    },
    Random {
        vehicles: usize,
        waypoints: usize,
        seed: u64,
    },
}

impl Case {
    pub fn label(&self) -> String {
        match self {
            Case::Paper => "paper_6x12".into(),
            Case::Mtsp { instance, salesmen } => format!("{instance} m={salesmen}"),
            Case::Random {
                vehicles,
                waypoints,
                seed,
            } => format!("random {vehicles}x{waypoints} #{seed}"),
        }
    }

    /// The case as one command-line word (`paper`, `mtsp:eil51:3`, `random:20:100:1`).
    pub fn to_arg(&self) -> String {
        match self {
            Case::Paper => "paper".into(),
            Case::Mtsp { instance, salesmen } => format!("mtsp:{instance}:{salesmen}"),
            Case::Random {
                vehicles,
                waypoints,
                seed,
            } => format!("random:{vehicles}:{waypoints}:{seed}"),
        }
    }

    pub fn parse(arg: &str) -> Option<Case> {
        let parts: Vec<&str> = arg.split(':').collect();
        match parts[..] {
            ["paper"] => Some(Case::Paper),
            ["mtsp", instance, m] => Some(Case::Mtsp {
                instance: instance.to_owned(),
                salesmen: m.parse().ok()?,
            }),
            ["random", v, w, seed] => Some(Case::Random {
                vehicles: v.parse().ok()?,
                waypoints: w.parse().ok()?,
                seed: seed.parse().ok()?,
            }),
            _ => None,
        }
    }
}

/// The mTSPLib instances and salesmen counts benchmarked.
pub const MTSP_INSTANCES: [&str; 4] = ["eil51", "berlin52", "eil76", "rat99"];
pub const MTSP_SALESMEN: [usize; 4] = [2, 3, 5, 7];
/// The random shapes (vehicles, waypoints, zones).
pub const RANDOM_SHAPES: [(usize, usize, usize); 4] =
    [(10, 30, 6), (20, 50, 8), (20, 100, 12), (50, 200, 16)];

/// An mTSPLib instance as a scenario: m vehicles at node 1, the other nodes as waypoints.
pub fn mtsp_scenario(tsp: &TspInstance, salesmen: usize) -> Scenario {
    let point = |(x, y): (f64, f64)| Point::new(x, y);
    let mut planner = open_config(0.0);
    planner.return_to_start = true;
    planner.every_vehicle_used = true;
    let vehicles = (0..salesmen)
        .map(|k| Vehicle {
            id: format!("s{}", k + 1),
            start: point(tsp.nodes[0]),
            speed: 1.0,
            capabilities: None,
            dynamics: crate::scenario::Dynamics::default(),
            velocity: Point::new(0.0, 0.0),
        })
        .collect();
    let waypoints = tsp.nodes[1..]
        .iter()
        .enumerate()
        .map(|(i, &p)| Waypoint {
            id: format!("n{}", i + 2),
            pos: point(p),
            kind: None,
        })
        .collect();
    Scenario {
        planner,
        vehicles,
        waypoints,
        zones: Vec::new(),
        area: None,
        timing: Vec::new(),
    }
}

/// A seeded random case with zones and three waypoint types.
pub fn random_case(vehicles: usize, waypoints: usize, seed: u64) -> Scenario {
    let zones = RANDOM_SHAPES
        .iter()
        .find(|s| s.0 == vehicles && s.1 == waypoints)
        .map_or(vehicles / 2, |s| s.2);
    let shape = RandomShape {
        vehicles,
        waypoints,
        zones,
        types: 3,
        size: 1000.0,
    };
    random_scenario(seed, shape, open_config(0.1))
}

/// The case's scenario, set up to use exactly `seconds` (no stall stop, no detailed stage).
pub fn scenario(
    case: &Case,
    paper: &Scenario,
    tsp: Option<&TspInstance>,
    seconds: f64,
) -> Result<Scenario, String> {
    let mut s = match case {
        Case::Paper => paper.clone(),
        Case::Mtsp { instance, salesmen } => {
            let t = tsp.ok_or_else(|| format!("no instance file for {instance}"))?;
            mtsp_scenario(t, *salesmen)
        }
        Case::Random {
            vehicles,
            waypoints,
            seed,
        } => random_case(*vehicles, *waypoints, *seed),
    };
    s.planner.detail = None;
    s.planner.time_limit_s = seconds;
    if *case != Case::Paper {
        s.planner.search.stall_iterations = None;
    }
    Ok(s)
}

/// J of routes (waypoint indices per vehicle) by the planner's own travel times, after checking
/// that they form a valid allocation; the same function scores mavfleet and OR-Tools.
pub fn evaluate(s: &Scenario, routes: &[Vec<usize>]) -> Result<f64, String> {
    let times = plan::geometry(s, None)
        .map(|g| g.times)
        .map_err(|e| e.to_string())?;
    if routes.len() != s.vehicles.len() {
        return Err(format!(
            "{} routes for {} vehicles",
            routes.len(),
            s.vehicles.len()
        ));
    }
    let mut seen = vec![0usize; s.waypoints.len()];
    let mut finish = Vec::with_capacity(routes.len());
    for (v, route) in routes.iter().enumerate() {
        for &w in route {
            if w >= seen.len() || !times.can_serve(v, w) {
                return Err(format!("vehicle {v} cannot serve waypoint {w}"));
            }
            seen[w] += 1;
        }
        if s.planner.n_max.is_some_and(|n| route.len() > n) {
            return Err(format!("vehicle {v} exceeds n_max"));
        }
        if s.planner.every_vehicle_used && route.is_empty() {
            return Err(format!("vehicle {v} is unused (every_vehicle_used)"));
        }
        let t = times.column(v, route).cost;
        if !t.is_finite() || s.planner.t_max.is_some_and(|m| t > m + 1e-9) {
            return Err(format!("vehicle {v}'s route is too long or unreachable"));
        }
        finish.push(t);
    }
    if let Some(w) = seen.iter().position(|&c| c != 1) {
        return Err(format!("waypoint {w} is visited {} times", seen[w]));
    }
    Ok(plan::objective(&finish, s.planner.alpha))
}

/// The peer's problem for scenario `s` with a time limit.
pub fn peer_problem(s: &Scenario, seconds: f64) -> Result<PeerProblem, String> {
    let times = plan::geometry(s, None)
        .map(|g| g.times)
        .map_err(|e| e.to_string())?;
    let (nv, nw) = (s.vehicles.len(), s.waypoints.len());
    let keys = nv + nw;
    let length: Vec<Vec<f64>> = (0..keys)
        .map(|a| (0..keys).map(|b| times.key_length(a, b)).collect())
        .collect();
    let speeds: Vec<f64> = s.vehicles.iter().map(|v| v.speed).collect();
    let allowed = (0..nw)
        .map(|w| {
            (0..nv)
                .filter(|&v| times.can_serve(v, w) && times.from_start(v, w).is_finite())
                .collect()
        })
        .collect();
    let longest = length
        .iter()
        .flatten()
        .copied()
        .filter(|l| l.is_finite())
        .fold(0.0, f64::max)
        / speeds.iter().copied().fold(f64::INFINITY, f64::min);
    let alpha = s.planner.alpha;
    Ok(PeerProblem {
        length,
        speeds,
        waypoints: nw,
        allowed,
        return_to_start: s.planner.return_to_start,
        n_max: s.planner.n_max,
        t_max: s.planner.t_max,
        every_vehicle_used: s.planner.every_vehicle_used,
        scale: 1e5 / longest.max(1e-9),
        span_coefficient: if alpha > 0.0 {
            (nv as f64 / alpha).round().max(1.0) as u64
        } else {
            100 * nv as u64
        },
        seconds,
    })
}

/// Runs the contestants (the caller's processes).
pub trait Runner {
    fn mavfleet(&mut self, case: &Case, seconds: f64) -> Result<MavfleetRun, String>;
    /// `Err` also when the peer is not installed; the report then says so.
    fn ortools(&mut self, problem: &PeerProblem) -> Result<PeerRun, String>;
}

/// Inputs of the whole benchmark.
pub struct Setup<'a> {
    pub paper: &'a Scenario,
    /// Parsed mTSPLib instances by name.
    pub instances: &'a [TspInstance],
    pub best_known: &'a [BestKnown],
    pub seconds: &'a [f64],
    pub random_seeds: &'a [u64],
    /// Keep only cases whose label contains one of these (all when empty).
    pub only: &'a [String],
}

/// The cases of a run: mTSPLib (those whose files were found), random shapes, paper.
pub fn cases(setup: &Setup, quick: bool) -> Vec<Case> {
    let mut out = Vec::new();
    for t in setup.instances {
        for &m in &MTSP_SALESMEN {
            if !quick || m == 3 {
                out.push(Case::Mtsp {
                    instance: t.name.clone(),
                    salesmen: m,
                });
            }
        }
    }
    for &(v, w, _) in &RANDOM_SHAPES {
        for &seed in setup.random_seeds {
            if !quick || w <= 100 {
                out.push(Case::Random {
                    vehicles: v,
                    waypoints: w,
                    seed,
                });
            }
        }
    }
    out.retain(|c| {
        setup.only.is_empty() || setup.only.iter().any(|o| c.label().contains(o.as_str()))
    });
    out
}

fn pct(a: f64, b: f64) -> String {
    format!("{:+.2}%", 100.0 * (a - b) / b)
}

/// Plans of the paper case in its process: the first pays for the thread pool and HiGHS's
/// first call, so the median is reported.
pub const PAPER_RUNS: usize = 7;

/// Runs every case at every time limit and returns the README's tables.
pub fn run(setup: &Setup, runner: &mut dyn Runner, quick: bool) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "## planning at scale: mavfleet (auto) vs OR-Tools (GLS) at equal time"
    );
    let _ = writeln!(
        out,
        "| case | time limit s | mavfleet J | engine | iterations | mavfleet s | mavfleet peak MB | OR-Tools J | mavfleet vs OR-Tools | OR-Tools s | OR-Tools peak MB | best known | mavfleet above best | OR-Tools above best |"
    );
    let _ = writeln!(
        out,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for case in cases(setup, quick) {
        for &seconds in setup.seconds {
            let _ = writeln!(out, "{}", row(setup, runner, &case, seconds));
        }
    }
    let _ = writeln!(out, "\n## paper scale with auto (must stay exact)");
    for &seconds in &setup.seconds[..1] {
        let line = match runner.mavfleet(&Case::Paper, seconds) {
            Ok(r) => {
                let j = evaluate(setup.paper, &r.routes).map_or_else(|e| e, |j| format!("{j:.3}"));
                format!(
                    "paper_6x12: engine {} ({}), J {j}, whole plan {:.1} ms (median of {PAPER_RUNS} in one process, no detailed stage), peak {:.0} MB",
                    r.engine,
                    r.status,
                    r.total_ms,
                    r.peak_kb as f64 / 1024.0
                )
            }
            Err(e) => format!("paper_6x12: {e}"),
        };
        let _ = writeln!(out, "{line}");
    }
    out
}

/// One table row: both contestants on one case at one time limit.
fn row(setup: &Setup, runner: &mut dyn Runner, case: &Case, seconds: f64) -> String {
    let tsp = match case {
        Case::Mtsp { instance, .. } => setup.instances.iter().find(|t| &t.name == instance),
        _ => None,
    };
    let s = match scenario(case, setup.paper, tsp, seconds) {
        Ok(s) => s,
        Err(e) => return format!("| {} | {seconds} | {e} |", case.label()),
    };
    let best = match case {
        Case::Mtsp { instance, salesmen } => setup
            .best_known
            .iter()
            .find(|b| &b.instance == instance && b.salesmen == *salesmen)
            .map(|b| b.value),
        _ => None,
    };
    let mav = runner
        .mavfleet(case, seconds)
        .and_then(|r| evaluate(&s, &r.routes).map(|j| (j, r)));
    let ort = peer_problem(&s, seconds)
        .and_then(|p| runner.ortools(&p))
        .and_then(|r| match &r.routes {
            Some(routes) => evaluate(&s, routes).map(|j| (j, r)),
            None => Err("no solution in time".into()),
        });
    let mb = |kb: u64| format!("{:.0}", kb as f64 / 1024.0);
    let (mj, engine, iters, msecs, mpeak) = match &mav {
        Ok((j, r)) => (
            format!("{j:.3}"),
            format!("{} ({})", r.engine, r.status),
            r.iterations.map_or("-".into(), |n| n.to_string()),
            format!("{:.2}", r.total_ms / 1e3),
            mb(r.peak_kb),
        ),
        Err(e) => (
            format!("failed: {e}"),
            "-".into(),
            "-".into(),
            "-".into(),
            "-".into(),
        ),
    };
    let (oj, vs, osecs, opeak) = match (&ort, &mav) {
        (Ok((oj, r)), Ok((j, _))) => (
            format!("{oj:.3}"),
            pct(*j, *oj),
            format!("{:.2}", r.solve_s),
            mb(r.peak_kb),
        ),
        (Ok((oj, r)), Err(_)) => (
            format!("{oj:.3}"),
            "-".into(),
            format!("{:.2}", r.solve_s),
            mb(r.peak_kb),
        ),
        (Err(e), _) => (format!("n/a ({e})"), "-".into(), "-".into(), "-".into()),
    };
    let above = |j: Option<f64>| match (j, best) {
        (Some(j), Some(b)) => pct(j, b),
        _ => "-".into(),
    };
    format!(
        "| {} | {seconds} | {mj} | {engine} | {iters} | {msecs} | {mpeak} | {oj} | {vs} | {osecs} | {opeak} | {} | {} | {} |",
        case.label(),
        best.map_or("-".into(), |b| format!("{b:.3}")),
        above(mav.as_ref().ok().map(|m| m.0)),
        above(ort.as_ref().ok().map(|o| o.0))
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cases_round_trip_through_their_argument() {
        for c in [
            Case::Paper,
            Case::Mtsp {
                instance: "eil51".into(),
                salesmen: 3,
            },
            Case::Random {
                vehicles: 20,
                waypoints: 100,
                seed: 2,
            },
        ] {
            assert_eq!(Case::parse(&c.to_arg()), Some(c));
        }
        assert_eq!(Case::parse("mtsp:eil51"), None);
    }

    #[test]
    fn evaluation_checks_the_allocation_and_scores_closed_tours() {
        let tsp = TspInstance {
            name: "square".into(),
            nodes: vec![(0.0, 0.0), (3.0, 0.0), (0.0, 4.0), (3.0, 4.0)],
        };
        let s = mtsp_scenario(&tsp, 2);
        assert_eq!(s.waypoints.len(), 3);
        // Tour 1: depot -> (3,0) -> (3,4) -> depot = 3 + 4 + 5; tour 2: there and back, 8.
        let j = evaluate(&s, &[vec![0, 2], vec![1]]).unwrap();
        assert!((j - 12.0).abs() < 1e-9);
        assert!(
            evaluate(&s, &[vec![0, 1, 2], vec![]]).is_err(),
            "every salesman is used"
        );
        assert!(evaluate(&s, &[vec![0, 0], vec![1, 2]]).is_err());
        let p = peer_problem(&s, 1.0).unwrap();
        assert_eq!(p.length.len(), 5);
        assert_eq!(p.span_coefficient, 200);
    }
}
