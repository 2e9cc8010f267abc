//! `mavfleet bench --bridge`, replanning tiers: on seeded random fleets, one change (a new
//! target, a vehicle lost, a zone across a route) replanned from the routes being flown by
//! each tier policy, timed from the request to the plan of the chosen routes, and judged by J
//! against full re-allocation of the same change. Pure planning, no sockets; allocation only
//! (trajectories off), as the numbers are about the tiers. As in the bridge, the vehicles have
//! moved since the interrupted plan and the replan reuses that plan's geometry where the zones
//! are the same.

use std::fmt::Write;
use std::rc::Rc;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::geometry::{Point, PointClass, Polygon};
use crate::plan::replan::{self, Change, ReplanConfig, Tier, TierPolicy};
use crate::plan::{self, CostMethod, GeometryCache, PlanOptions};
use crate::scenario::random::{open_config, random_scenario, RandomShape};
use crate::scenario::{Method, Scenario, Waypoint, Zone};

/// One fleet shape of the benchmark.
struct Case {
    name: &'static str,
    vehicles: usize,
    waypoints: usize,
    zones: usize,
    method: Method,
    /// Search iterations of the plan the change interrupts (a count, not a time limit, so the
    /// routes being flown are the same on a loaded machine).
    initial_iterations: u64,
}

const CASES: [Case; 2] = [
    Case {
        name: "6x12",
        vehicles: 6,
        waypoints: 12,
        zones: 3,
        method: Method::Auto,
        initial_iterations: 3000,
    },
    Case {
        name: "20x60",
        vehicles: 20,
        waypoints: 60,
        zones: 6,
        method: Method::Lns,
        initial_iterations: 3000,
    },
];

const POLICIES: [(&str, TierPolicy); 4] = [
    ("local", TierPolicy::Only(Tier::Local)),
    ("subteam", TierPolicy::Only(Tier::SubTeam)),
    ("full", TierPolicy::Only(Tier::Full)),
    ("auto", TierPolicy::Auto),
];

/// A change to replan: the new problem, the routes being flown in its indices, what changed.
struct Changed {
    name: &'static str,
    scenario: Scenario,
    current: Vec<Vec<usize>>,
    change: Change,
    /// The interrupted plan's geometry, which the replan reuses as the bridge does.
    cache: Rc<GeometryCache>,
}

/// One replan measured.
struct Sample {
    case: &'static str,
    change: &'static str,
    policy: &'static str,
    chosen: Option<Tier>,
    ms: f64,
    /// The parts of `ms`: the geometry, the tiers, the plan of the chosen routes.
    parts: [f64; 3],
    objective: f64,
    touched: usize,
}

/// The benchmark over `seeds` seeded fleets per case; the report as markdown tables.
pub fn run(seeds: usize) -> String {
    let mut samples = Vec::new();
    let mut notes = Vec::new();
    for case in &CASES {
        for seed in 1..=seeds as u64 {
            match changes(case, seed) {
                Ok(list) => {
                    for c in list {
                        samples.extend(replans(case, &c, &mut notes));
                    }
                }
                Err(e) => notes.push(format!("{} seed {seed}: {e}", case.name)),
            }
        }
    }
    report(&samples, &notes, seeds)
}

/// The initial plan of a seeded fleet and the three changes to it.
fn changes(case: &Case, seed: u64) -> Result<Vec<Changed>, plan::PlanError> {
    let mut planner = open_config(0.1);
    planner.method = case.method;
    planner.time_limit_s = 120.0;
    planner.search.iterations = Some(case.initial_iterations);
    planner.search.stall_iterations = None;
    planner.seed = seed;
    let shape = RandomShape {
        vehicles: case.vehicles,
        waypoints: case.waypoints,
        zones: case.zones,
        types: 0,
        size: 1000.0,
    };
    let initial = random_scenario(seed, shape, planner);
    let options = options(case);
    let geometry = plan::geometry(&initial, None)?;
    let flown: Vec<Vec<usize>> = plan::plan(&initial, plan::Request::new(options).on(&geometry))?
        .vehicles
        .into_iter()
        .map(|v| v.waypoints)
        .collect();
    let cache = Rc::new(geometry.into_cache());
    // The replans search by time, as the bridge's do, from where the vehicles are now.
    let mut s = moved(&initial, &flown);
    s.planner.search = open_config(0.1).search;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7165);
    let obstacles = plan::obstacles(&s);
    let mut target = s.clone();
    let pos = loop {
        let p = Point::new(rng.gen_range(0.0..1000.0), rng.gen_range(0.0..1000.0));
        if obstacles.classify(p) == PointClass::Free {
            break p;
        }
    };
    target.waypoints.push(Waypoint {
        id: "new".into(),
        pos,
        kind: None,
    });
    let mut lost = s.clone();
    lost.vehicles.remove(0);
    let mut out = vec![
        Changed {
            name: "new target",
            scenario: target,
            current: flown.clone(),
            change: Change::default(),
            cache: cache.clone(),
        },
        Changed {
            name: "vehicle lost",
            scenario: lost,
            current: flown[1..].to_vec(),
            change: Change::default(),
            cache: cache.clone(),
        },
    ];
    if let Some(fenced) = zone_across_a_route(&s, &flown) {
        out.push(Changed {
            name: "zone across a route",
            scenario: fenced,
            current: flown,
            change: Change {
                previous_zones: Some(s.zones.clone()),
                joined: Vec::new(),
            },
            cache,
        });
    }
    Ok(out)
}

/// The scenario with every vehicle that has a route moved 10 m towards its first waypoint (the
/// replan starts from where the vehicles are, so their paths must be searched again).
fn moved(s: &Scenario, flown: &[Vec<usize>]) -> Scenario {
    let obstacles = plan::obstacles(s);
    let mut out = s.clone();
    for (v, route) in out.vehicles.iter_mut().zip(flown) {
        if let Some(&w) = route.first() {
            let target = s.waypoints[w].pos;
            let d = v.start.dist(target);
            let next = v.start.lerp(target, 10.0 / d.max(10.0));
            if obstacles.classify(next) == PointClass::Free {
                v.start = next;
            }
        }
    }
    out
}

fn options(case: &Case) -> PlanOptions {
    PlanOptions {
        method: case.method,
        costs: CostMethod::Dp,
    }
}

/// The scenario with a 20 m square zone on the middle of the first leg of the first route
/// that has two waypoints, when it leaves every start and waypoint free.
fn zone_across_a_route(s: &Scenario, flown: &[Vec<usize>]) -> Option<Scenario> {
    flown.iter().filter(|r| r.len() >= 2).find_map(|r| {
        let (a, b) = (s.waypoints[r[0]].pos, s.waypoints[r[1]].pos);
        let m = Point::new((a.x + b.x) / 2.0, (a.y + b.y) / 2.0);
        let mut fenced = s.clone();
        fenced.zones.push(Zone {
            id: "new".into(),
            polygon: Polygon::rect(m.x - 10.0, m.y - 10.0, m.x + 10.0, m.y + 10.0).ok()?,
        });
        plan::geometry(&fenced, None).map(|g| g.times).ok()?;
        Some(fenced)
    })
}

/// The change replanned by every policy.
fn replans(case: &Case, c: &Changed, notes: &mut Vec<String>) -> Vec<Sample> {
    let options = options(case);
    POLICIES
        .iter()
        .filter_map(|&(policy_name, policy)| {
            let config = ReplanConfig {
                policy,
                ..ReplanConfig::default()
            };
            let started = Instant::now();
            let s = &c.scenario;
            let mut marks = [started; 3];
            let result = plan::geometry(s, Some(&c.cache)).and_then(|g| {
                marks[0] = Instant::now();
                let r = replan::replan(s, &g, &c.current, &c.change, &config, &options)?;
                marks[1] = Instant::now();
                let p = plan::plan(s, plan::Request::given(&r.routes).on(&g))?;
                marks[2] = Instant::now();
                Ok((r, p))
            });
            let ms = started.elapsed().as_secs_f64() * 1e3;
            let since = |a: Instant, b: Instant| b.saturating_duration_since(a).as_secs_f64() * 1e3;
            let parts = [
                since(started, marks[0]),
                since(marks[0], marks[1]),
                since(marks[1], marks[2]),
            ];
            match result {
                Ok((r, p)) => Some(Sample {
                    parts,
                    case: case.name,
                    change: c.name,
                    policy: policy_name,
                    chosen: Some(r.tier),
                    ms,
                    objective: p.objective,
                    touched: r.touched.len(),
                }),
                Err(e) => {
                    notes.push(format!("{} {} {policy_name}: {e}", case.name, c.name));
                    None
                }
            }
        })
        .collect()
}

fn report(samples: &[Sample], notes: &[String], seeds: usize) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "## replanning tiers ({seeds} seeded fleets per case, allocation only, budget {} s)",
        ReplanConfig::default().budget_s
    );
    let _ = writeln!(
        out,
        "| fleet | change | tier | latency ms, median (max) | geometry + tiers + plan of routes ms, median | J / J(full), mean (worst) | vehicles re-uploaded, mean | tier chosen |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
    let mut keys: Vec<(&str, &str)> = Vec::new();
    for s in samples {
        if !keys.contains(&(s.case, s.change)) {
            keys.push((s.case, s.change));
        }
    }
    for (case, change) in keys {
        for (policy, _) in POLICIES {
            let mine: Vec<&Sample> = samples
                .iter()
                .filter(|s| s.case == case && s.change == change && s.policy == policy)
                .collect();
            if mine.is_empty() {
                continue;
            }
            let mut ms: Vec<f64> = mine.iter().map(|s| s.ms).collect();
            ms.sort_by(f64::total_cmp);
            let part = |i: usize| {
                let mut p: Vec<f64> = mine.iter().map(|s| s.parts[i]).collect();
                p.sort_by(f64::total_cmp);
                p[p.len() / 2]
            };
            // J of full re-allocation of the same change, seed by seed (samples are in order).
            let full: Vec<f64> = samples
                .iter()
                .filter(|s| s.case == case && s.change == change && s.policy == "full")
                .map(|s| s.objective)
                .collect();
            let ratios: Vec<f64> = mine
                .iter()
                .zip(&full)
                .map(|(s, f)| s.objective / f)
                .collect();
            let mean = ratios.iter().sum::<f64>() / ratios.len().max(1) as f64;
            let worst = ratios.iter().copied().fold(f64::NAN, f64::max);
            let touched = mine.iter().map(|s| s.touched).sum::<usize>() as f64 / mine.len() as f64;
            // A named tier falls through to a larger one when it cannot place every target.
            let chose: Vec<&str> = mine
                .iter()
                .filter_map(|s| s.chosen.map(Tier::as_str))
                .collect();
            let _ = writeln!(
                out,
                "| {case} | {change} | {policy} | {:.1} ({:.1}) | {:.1} + {:.1} + {:.1} | {mean:.3} ({worst:.3}) | {touched:.1} | {} |",
                ms[ms.len() / 2],
                ms[ms.len() - 1],
                part(0),
                part(1),
                part(2),
                chose.join(",")
            );
        }
    }
    for n in notes {
        let _ = writeln!(out, "- {n}");
    }
    out
}
