//! The MILP allocation is the exact optimum of J over all assignments and orders (with n_max
//! at least the number of waypoints and no t_max), checked against plain enumeration on seeded
//! random instances with zones, capabilities, clearance margins and the optional constraints.

use mavfleet::io::scenario_file::{place, Placed, Source};
use mavfleet::plan::{self, CostMethod, Method, PlanError, PlanOptions};
use mavfleet::scenario::random::{open_config, random_scenario, RandomShape};
use mavfleet::scenario::{TimingConstraint, TimingFirst, WaitMode};

use crate::support::{check_plan, exhaustive_optimum};

const MILP: PlanOptions = PlanOptions {
    method: Method::Exact,
    costs: CostMethod::Dp,
};
const GREEDY: PlanOptions = PlanOptions {
    method: Method::Greedy,
    costs: CostMethod::Dp,
};

fn instance(seed: u64) -> mavfleet::scenario::Scenario {
    let shape = RandomShape {
        vehicles: 2 + (seed % 2) as usize,
        waypoints: 3 + (seed % 4) as usize,
        zones: 1 + (seed % 3) as usize,
        types: (seed % 3) as usize,
        size: 50.0,
    };
    let mut cfg = open_config([0.0, 0.1, 1.0][(seed % 3) as usize]);
    cfg.margin = if seed % 4 == 1 { 1.0 } else { 0.0 };
    cfg.return_to_start = seed % 5 == 2;
    cfg.every_vehicle_used = seed % 7 == 3;
    random_scenario(seed, shape, cfg)
}

/// Plans `s` with the MILP and holds it to the enumeration: the same optimum and every promise
/// of `check_plan` (timing included) when it plans; no allocation at all when it cannot.
fn against_exhaustive(
    seed: u64,
    s: &mavfleet::scenario::Scenario,
) -> Result<plan::Plan, PlanError> {
    let reference = exhaustive_optimum(s);
    match plan::plan(s, plan::Request::new(MILP)) {
        Ok(p) => {
            let best = reference.unwrap_or_else(|| {
                panic!("seed {seed}: MILP found a plan the enumeration did not")
            });
            assert!(
                (p.objective - best).abs() <= 1e-6 * best.max(1.0),
                "seed {seed}: milp {} vs exhaustive {best}",
                p.objective
            );
            check_plan(s, &p);
            Ok(p)
        }
        Err(
            e @ (PlanError::Infeasible { .. }
            | PlanError::Unreachable { .. }
            | PlanError::TimingInfeasible { .. }),
        ) => {
            assert!(
                reference.is_none(),
                "seed {seed}: MILP infeasible but enumeration found {reference:?}"
            );
            Err(e)
        }
        Err(e) => panic!("seed {seed}: {e}"),
    }
}

#[test]
fn milp_matches_exhaustive_search_on_random_instances() {
    let mut planned = 0;
    for seed in 0..40 {
        if against_exhaustive(seed, &instance(seed)).is_ok() {
            planned += 1;
        }
    }
    assert!(
        planned >= 30,
        "most random instances are feasible ({planned})"
    );
}

#[test]
fn brute_force_costs_give_the_same_optimum() {
    for seed in 0..15 {
        let s = instance(seed);
        let (Ok(dp), Ok(brute)) = (
            plan::plan(&s, plan::Request::new(MILP)),
            plan::plan(
                &s,
                plan::Request::new(PlanOptions {
                    method: Method::Exact,
                    costs: CostMethod::Brute,
                }),
            ),
        ) else {
            continue;
        };
        assert!((dp.objective - brute.objective).abs() < 1e-9, "seed {seed}");
        assert_eq!(dp.stats.columns, brute.stats.columns);
    }
}

#[test]
fn greedy_is_feasible_and_never_better_than_the_milp() {
    let mut strictly_worse = 0;
    for seed in 0..40 {
        let s = instance(seed);
        let (Ok(m), Ok(g)) = (
            plan::plan(&s, plan::Request::new(MILP)),
            plan::plan(&s, plan::Request::new(GREEDY)),
        ) else {
            continue;
        };
        check_plan(&s, &g);
        assert!(
            g.objective >= m.objective - 1e-9,
            "seed {seed}: greedy {} < milp {}",
            g.objective,
            m.objective
        );
        if g.objective > m.objective + 1e-6 {
            strictly_worse += 1;
        }
    }
    assert!(
        strictly_worse > 0,
        "the greedy baseline should lose somewhere"
    );
}

#[test]
fn n_max_and_t_max_limits_are_respected_and_optimal_within_them() {
    for seed in 0..20 {
        let mut s = instance(seed);
        s.planner.n_max = Some(2);
        s.planner.t_max = Some(60.0);
        let reference = exhaustive_optimum(&s);
        match plan::plan(&s, plan::Request::new(MILP)) {
            Ok(p) => {
                check_plan(&s, &p);
                assert!(p.vehicles.iter().all(|v| v.finish_time <= 60.0 + 1e-9));
                let best = reference.expect("enumeration agrees it is feasible");
                assert!(
                    (p.objective - best).abs() <= 1e-6 * best.max(1.0),
                    "seed {seed}"
                );
            }
            Err(PlanError::Infeasible { reason }) => {
                assert!(reference.is_none(), "seed {seed}");
                assert!(!reason.is_empty());
            }
            Err(e) => panic!("seed {seed}: {e}"),
        }
    }
}

/// The greedy heuristic as the paper describes it, on a case small enough to follow by hand:
/// A at 0 and B at 10 on a line, waypoints at 1, 2 and 9, alpha 0. Greedy gives w1 to A
/// (+1, ties broken by vehicle order), then w3 to B (+0), then w2 to A (+1).
#[test]
fn greedy_follows_the_papers_rule() {
    let text = r#"
[planner]
alpha = 0.0
[[vehicle]]
id = "A"
start = [0.0, 0.0]
speed = 1.0
[[vehicle]]
id = "B"
start = [10.0, 0.0]
speed = 1.0
[[waypoint]]
id = "w1"
pos = [1.0, 0.0]
[[waypoint]]
id = "w2"
pos = [2.0, 0.0]
[[waypoint]]
id = "w3"
pos = [9.0, 0.0]
"#;
    let s = place::<Placed>(Source::text(text, std::path::Path::new("line.toml")))
        .map(|p| p.scenario)
        .unwrap();
    let g = plan::plan(&s, plan::Request::new(GREEDY)).unwrap();
    assert_eq!(g.vehicles[0].waypoints, vec![0, 1]);
    assert_eq!(g.vehicles[1].waypoints, vec![2]);
    assert_eq!(g.vehicles[0].arrivals, vec![1.0, 2.0]);
    assert_eq!(g.objective, 2.0);
}

/// A random instance with one to three timing constraints (some with a window, some chained).
fn timed_instance(seed: u64) -> mavfleet::scenario::Scenario {
    use rand::{Rng, SeedableRng};
    let mut s = instance(seed);
    // Each combination keeps one best order (the paper's columns). Returning to the start makes
    // an order and its reverse cost the same, and which of the two the planner keeps would
    // decide the timing; without the return, ties have probability zero.
    s.planner.return_to_start = false;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1000 + seed);
    s.planner.wait = if seed.is_multiple_of(2) {
        WaitMode::Loiter
    } else {
        WaitMode::StartDelay
    };
    let nw = s.waypoints.len();
    for k in 0..1 + (seed % 3) as usize {
        let a = rng.gen_range(0..nw);
        let b = (a + 1 + rng.gen_range(0..nw - 1)) % nw;
        let gap = rng.gen_range(0.0..30.0);
        let max_gap = rng.gen_bool(0.3).then(|| gap + rng.gen_range(0.0..10.0));
        s.timing.push(TimingConstraint {
            label: format!("timing {}", k + 1),
            first: TimingFirst::Waypoint(s.waypoints[a].id.clone()),
            then: s.waypoints[b].id.clone(),
            gap,
            max_gap,
        });
    }
    s
}

#[test]
fn timed_milp_matches_exhaustive_search_and_meets_every_constraint() {
    let (mut planned, mut infeasible, mut delayed) = (0, 0, 0);
    for seed in 0..40 {
        match against_exhaustive(seed, &timed_instance(seed)) {
            Ok(p) => {
                if p.vehicles
                    .iter()
                    .any(|v| v.start_delay > 0.0 || v.loiter.iter().any(|&l| l > 0.0))
                {
                    delayed += 1;
                }
                planned += 1;
            }
            Err(PlanError::TimingInfeasible { constraints, .. }) => {
                assert!(!constraints.is_empty());
                infeasible += 1;
            }
            Err(_) => {}
        }
    }
    assert!(
        planned >= 25,
        "most timed instances are feasible ({planned})"
    );
    assert!(
        delayed >= 10,
        "the constraints make vehicles wait ({delayed})"
    );
    assert!(
        infeasible >= 1,
        "some instances are infeasible ({infeasible})"
    );
}

/// Issue 10's greedy bug: with every_vehicle_used, a vehicle that serves only one type must
/// get a waypoint of that type even when another vehicle would take it more cheaply.
#[test]
fn greedy_keeps_every_vehicle_used_feasible_with_a_specialised_vehicle() {
    let text = r#"
[planner]
alpha = 0.1
every_vehicle_used = true
[[vehicle]]
id = "A"
start = [0.0, 0.0]
speed = 1.0
capabilities = ["x", "y"]
[[vehicle]]
id = "B"
start = [100.0, 0.0]
speed = 1.0
capabilities = ["x", "y"]
[[vehicle]]
id = "C"
start = [50.0, 100.0]
speed = 1.0
capabilities = ["y"]
[[waypoint]]
id = "y1"
pos = [1.0, 0.0]
type = "y"
[[waypoint]]
id = "x1"
pos = [0.0, 5.0]
type = "x"
[[waypoint]]
id = "x2"
pos = [2.0, 5.0]
type = "x"
[[waypoint]]
id = "x3"
pos = [100.0, 5.0]
type = "x"
[[waypoint]]
id = "x4"
pos = [98.0, 5.0]
type = "x"
[[waypoint]]
id = "x5"
pos = [50.0, 50.0]
type = "x"
"#;
    let mut s = place::<Placed>(Source::text(text, std::path::Path::new("special.toml")))
        .map(|p| p.scenario)
        .unwrap();
    s.planner.detail = None;
    let g = plan::plan(&s, plan::Request::new(GREEDY))
        .expect("a feasible allocation exists: C takes y1");
    check_plan(&s, &g);
    assert_eq!(
        g.vehicles[2].waypoints,
        vec![0],
        "C serves the only y waypoint"
    );
    assert!(g.vehicles.iter().all(|v| !v.waypoints.is_empty()));
    let m = plan::plan(&s, plan::Request::new(MILP)).unwrap();
    assert!(g.objective >= m.objective - 1e-9);
}
