//! Issue 10: the engine choice (auto picks exact where its columns fit, and the large-scale
//! search where they do not), the large-scale search against plain enumeration on small
//! cases, the memory and time guards, determinism, and the mTSPLib data the scale benchmark
//! reads. Searches are bounded by iterations, never by time, so results do not depend on the
//! machine's speed (the one time-limited plan asserts validity only).

use std::path::Path;

use mavfleet::io::scenario_file::{place, Placed, Source};
use mavfleet::plan::{self, CostMethod, Engine, Method, PlanError, PlanOptions, PlanStatus};
use mavfleet::scenario::random::{open_config, random_scenario, RandomShape};
use mavfleet::scenario::{Scenario, TimingConstraint, TimingFirst};

use crate::support::{check_plan, exhaustive_optimum};

fn options(method: Method) -> PlanOptions {
    PlanOptions {
        method,
        costs: CostMethod::Dp,
    }
}

/// Small random instances (2 to 4 vehicles, 5 to 8 waypoints, zones, capabilities, the
/// optional constraints), with an iteration-bounded search.
fn small(seed: u64) -> Scenario {
    let shape = RandomShape {
        vehicles: 2 + (seed % 3) as usize,
        waypoints: 5 + (seed % 4) as usize,
        zones: 1 + (seed % 3) as usize,
        types: (seed % 3) as usize,
        size: 50.0,
    };
    let mut cfg = open_config([0.0, 0.1, 1.0][(seed % 3) as usize]);
    cfg.return_to_start = seed % 5 == 2;
    cfg.every_vehicle_used = seed % 7 == 3;
    cfg.search.iterations = Some(150);
    cfg.search.stall_iterations = None;
    cfg.seed = seed;
    random_scenario(500 + seed, shape, cfg)
}

/// Plans `s` with the search and holds it to the enumeration; true when it is optimal.
/// With timing constraints the enumeration keeps the fastest order of each set (the exact
/// engine's columns), while the search may pick a slower order that waits less: there it is
/// held to validity only.
fn search_against_exhaustive(seed: u64, s: &Scenario) -> Option<bool> {
    if !s.timing.is_empty() {
        return match plan::plan(s, plan::Request::new(options(Method::Lns))) {
            Ok(p) => {
                check_plan(s, &p);
                Some(true)
            }
            Err(e) => {
                assert!(
                    exhaustive_optimum(s).is_none(),
                    "seed {seed}: {e} but the enumeration has a plan"
                );
                None
            }
        };
    }
    let reference = exhaustive_optimum(s);
    match plan::plan(s, plan::Request::new(options(Method::Lns))) {
        Ok(p) => {
            assert_eq!(p.method, Engine::Lns);
            check_plan(s, &p);
            let best =
                reference.unwrap_or_else(|| panic!("seed {seed}: enumeration found nothing"));
            let tol = 1e-6 * best.max(1.0);
            assert!(p.objective >= best - tol, "seed {seed}: below the optimum");
            let lb = p
                .stats
                .lower_bound
                .expect("a lower bound is always reported");
            assert!(
                lb <= best + tol,
                "seed {seed}: bound {lb} above the optimum {best}"
            );
            let search = p.stats.search.as_ref().expect("search statistics");
            assert!(search.iterations <= 150 && search.pool_columns > 0);
            Some(p.objective <= best + tol)
        }
        Err(e) => {
            assert!(
                reference.is_none(),
                "seed {seed}: {e} but the optimum is {reference:?}"
            );
            None
        }
    }
}

#[test]
fn the_search_reaches_the_exhaustive_optimum_on_small_cases() {
    let results: Vec<bool> = (0..30)
        .filter_map(|seed| search_against_exhaustive(seed, &small(seed)))
        .collect();
    let optimal = results.iter().filter(|&&o| o).count();
    assert!(
        results.len() >= 25,
        "most cases are feasible ({})",
        results.len()
    );
    assert!(
        optimal * 10 >= results.len() * 9,
        "{optimal} of {} optimal",
        results.len()
    );
}

#[test]
fn the_search_respects_n_max_t_max_and_timing_constraints() {
    use rand::{Rng, SeedableRng};
    let mut planned = 0;
    for seed in 0..20 {
        let mut s = small(seed);
        if seed % 2 == 0 {
            s.planner.n_max = Some(3);
            s.planner.t_max = Some(80.0);
        } else {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let nw = s.waypoints.len();
            let a = rng.gen_range(0..nw);
            let b = (a + 1 + rng.gen_range(0..nw - 1)) % nw;
            s.timing.push(TimingConstraint {
                label: "timing 1".into(),
                first: TimingFirst::Waypoint(s.waypoints[a].id.clone()),
                then: s.waypoints[b].id.clone(),
                gap: rng.gen_range(0.0..30.0),
                max_gap: None,
            });
        }
        if search_against_exhaustive(seed, &s).is_some() {
            planned += 1;
        }
    }
    assert!(
        planned >= 12,
        "most constrained cases are feasible ({planned})"
    );
}

#[test]
fn auto_picks_exact_where_it_fits_with_the_same_optimum() {
    for seed in 0..12 {
        let s = small(seed);
        let (Ok(auto), Ok(exact)) = (
            plan::plan(&s, plan::Request::new(options(Method::Auto))),
            plan::plan(&s, plan::Request::new(options(Method::Exact))),
        ) else {
            continue;
        };
        assert_eq!(auto.method, Engine::Exact, "seed {seed}");
        assert_eq!(auto.requested, Method::Auto);
        assert!(auto
            .engine_reason
            .as_deref()
            .is_some_and(|r| r.contains("auto chose exact")));
        assert_eq!(auto.objective, exact.objective, "seed {seed}");
        assert_eq!(auto.status, PlanStatus::Optimal);
    }
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper_6x12.toml"),
    )
    .unwrap();
    let mut s = place::<Placed>(Source::text(&text, Path::new("paper_6x12.toml")))
        .map(|p| p.scenario)
        .unwrap();
    s.planner.detail = None;
    let p = plan::plan(&s, plan::Request::new(options(Method::Auto))).unwrap();
    assert_eq!(p.method, Engine::Exact);
    assert_eq!(p.status, PlanStatus::Optimal);
    assert!((p.objective - 39.896).abs() < 1e-3, "{}", p.objective);
    let lb = p.stats.lower_bound.unwrap();
    assert!(
        lb <= p.objective && lb >= p.objective * (1.0 - 1e-5),
        "the MILP proves it: {lb}"
    );
}

/// 10 vehicles, 30 waypoints with zones and no n_max: the exact engine would need about ten
/// billion columns (the out-of-memory case). Auto must switch before enumerating.
#[test]
fn a_scenario_needing_billions_of_columns_is_switched_not_enumerated() {
    let shape = RandomShape {
        vehicles: 10,
        waypoints: 30,
        zones: 6,
        types: 0,
        size: 1000.0,
    };
    let mut cfg = open_config(0.1);
    cfg.search.iterations = Some(50);
    let s = random_scenario(3, shape, cfg);
    let p = plan::plan(&s, plan::Request::new(options(Method::Auto))).unwrap();
    check_plan(&s, &p);
    assert_eq!(p.method, Engine::Lns);
    assert_eq!(p.stats.columns, 0, "nothing was enumerated");
    let estimate = p.stats.estimated_columns.unwrap();
    assert!(
        (estimate - 10.0 * (2f64.powi(30) - 1.0)).abs() < 1e3,
        "{estimate}"
    );
    let reason = p.engine_reason.unwrap();
    assert!(reason.contains("max_columns"), "{reason}");
    match plan::plan(&s, plan::Request::new(options(Method::Exact))) {
        Err(PlanError::TooManyColumns { estimate, max }) => {
            assert!(estimate > 1e10 && max == s.planner.max_columns);
        }
        other => panic!("exact must refuse: {other:?}"),
    }
}

/// With t_max the estimate is only an upper bound, so the enumeration itself is capped: it
/// stops at max_columns subsets and auto switches.
#[test]
fn the_enumeration_stops_at_the_column_budget_under_t_max() {
    let shape = RandomShape {
        vehicles: 3,
        waypoints: 11,
        zones: 2,
        types: 0,
        size: 100.0,
    };
    let mut cfg = open_config(0.1);
    cfg.t_max = Some(1e6);
    cfg.max_columns = 2000;
    cfg.search.iterations = Some(50);
    let s = random_scenario(4, shape, cfg);
    let p = plan::plan(&s, plan::Request::new(options(Method::Auto))).unwrap();
    assert_eq!(p.method, Engine::Lns);
    assert!(p.engine_reason.unwrap().contains("within t_max"));
    assert!(matches!(
        plan::plan(&s, plan::Request::new(options(Method::Exact))),
        Err(PlanError::TooManyColumns { max: 2000, .. })
    ));
    let mut roomy = s.clone();
    roomy.planner.max_columns = 10_000;
    let exact = plan::plan(&roomy, plan::Request::new(options(Method::Auto))).unwrap();
    assert_eq!(exact.method, Engine::Exact);
    assert_eq!(exact.stats.columns, 3 * ((1 << 11) - 1));
}

/// The 100-target case under a 2 s limit: a valid plan comes back (the elapsed time
/// is the benchmark's business, not this test's).
#[test]
fn a_hundred_targets_under_a_two_second_limit_get_a_valid_plan() {
    let shape = RandomShape {
        vehicles: 20,
        waypoints: 100,
        zones: 10,
        types: 3,
        size: 1000.0,
    };
    let mut cfg = open_config(0.1);
    cfg.time_limit_s = 2.0;
    let s = random_scenario(9, shape, cfg);
    let p = plan::plan(&s, plan::Request::new(options(Method::Auto))).unwrap();
    check_plan(&s, &p);
    assert_eq!(p.method, Engine::Lns);
    let reason = p.engine_reason.unwrap();
    assert!(
        reason.contains("64") || reason.contains("max_columns"),
        "{reason}"
    );
    assert!(p.stats.lower_bound.unwrap() <= p.objective);
}

#[test]
fn the_search_is_deterministic_for_a_seed() {
    let run = |seed: u64| {
        let mut s = small(11);
        s.planner.seed = seed;
        s.planner.search.polish = seed.is_multiple_of(2);
        plan::plan(&s, plan::Request::new(options(Method::Lns))).unwrap()
    };
    for seed in [1, 2] {
        let (a, b) = (run(seed), run(seed));
        let routes = |p: &plan::Plan| {
            p.vehicles
                .iter()
                .map(|v| v.waypoints.clone())
                .collect::<Vec<_>>()
        };
        assert_eq!(routes(&a), routes(&b));
        assert_eq!(a.objective, b.objective);
        assert_eq!(a.stats.search, b.stats.search);
    }
}

/// The mTSPLib data of the scale benchmark: the parser reads eil51, and an LKH-3 tour
/// (min-max 159.573 for m = 3) scores the same under the benchmark's J.
#[test]
fn mtsplib_instances_parse_and_known_tours_score_their_published_value() {
    // A copy of the shared data (eil51, one LKH-3 tour, the summary) in the repository: CI
    // clones the repository alone.
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/mtsp");
    let tsp = mavfleet::io::tsplib::load(&data.join("tsplib/eil51.tsp"))
        .unwrap_or_else(|e| panic!("tests/data/mtsp: {e}"));
    assert_eq!(tsp.nodes.len(), 51);
    assert_eq!(tsp.nodes[0], (37.0, 52.0));
    let tour =
        std::fs::read_to_string(data.join("lkh3_tours/MINMAX_EXACT/eil51.3.159573_473639.tour"))
            .unwrap();
    // TOUR_SECTION lists nodes 1..=53; ids above 51 are copies of the depot (node 1).
    let ids: Vec<usize> = tour
        .lines()
        .skip_while(|l| !l.starts_with("TOUR_SECTION"))
        .skip(1)
        .map_while(|l| l.trim().parse::<i64>().ok())
        .filter(|&x| x > 0)
        .map(|x| x as usize)
        .collect();
    assert_eq!(ids.len(), 53);
    let mut routes: Vec<Vec<usize>> = vec![Vec::new()];
    for &id in &ids[1..] {
        if id == 1 || id > 51 {
            routes.push(Vec::new());
        } else {
            routes.last_mut().unwrap().push(id - 2);
        }
    }
    routes.retain(|r| !r.is_empty());
    assert_eq!(routes.len(), 3);
    let s = mavfleet::bench::scale::mtsp_scenario(&tsp, 3);
    let j = mavfleet::bench::scale::evaluate(&s, &routes).unwrap();
    let best =
        mavfleet::io::tsplib::load_best_known(&data.join("mtsplib_minmax_summary.csv")).unwrap();
    assert_eq!(best.len(), 16);
    let known = best
        .iter()
        .find(|b| b.instance == "eil51" && b.salesmen == 3)
        .unwrap();
    // The csv rounds to three decimals; LKH's file name to thousandths, upwards.
    assert!((j - known.value).abs() < 1e-3, "{j} vs {}", known.value);
}

/// Timing constraints (one to three, some with a window, both wait modes): the search finds a
/// plan meeting them wherever the enumeration does, on almost every instance.
#[test]
fn the_search_meets_timing_constraints_where_a_plan_exists() {
    use mavfleet::scenario::WaitMode;
    use rand::{Rng, SeedableRng};
    let (mut planned, mut missed) = (0, 0);
    for seed in 0..40 {
        let mut s = small(seed);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2000 + seed);
        s.planner.wait = if seed % 2 == 0 {
            WaitMode::Loiter
        } else {
            WaitMode::StartDelay
        };
        let nw = s.waypoints.len();
        for k in 0..1 + (seed % 3) as usize {
            let a = rng.gen_range(0..nw);
            let b = (a + 1 + rng.gen_range(0..nw - 1)) % nw;
            let gap = rng.gen_range(0.0..30.0);
            s.timing.push(TimingConstraint {
                label: format!("timing {}", k + 1),
                first: TimingFirst::Waypoint(s.waypoints[a].id.clone()),
                then: s.waypoints[b].id.clone(),
                gap,
                max_gap: rng.gen_bool(0.3).then(|| gap + rng.gen_range(0.0..10.0)),
            });
        }
        match plan::plan(&s, plan::Request::new(options(Method::Lns))) {
            Ok(p) => {
                check_plan(&s, &p);
                planned += 1;
            }
            Err(_) if exhaustive_optimum(&s).is_some() => {
                eprintln!("seed {seed}: the search missed a timed plan");
                missed += 1;
            }
            Err(_) => {}
        }
    }
    assert!(planned >= 25, "most timed instances plan ({planned})");
    assert!(
        missed * 20 <= planned,
        "missed {missed} of {}",
        planned + missed
    );
}

/// A 4-vehicle, 20-waypoint case with zones and capabilities for the replanning entry points.
fn replanning_case() -> Scenario {
    let shape = RandomShape {
        vehicles: 4,
        waypoints: 20,
        zones: 2,
        types: 2,
        size: 100.0,
    };
    let mut cfg = open_config(0.1);
    cfg.search.iterations = Some(300);
    cfg.search.stall_iterations = None;
    cfg.seed = 7;
    random_scenario(77, shape, cfg)
}

fn routes_of(p: &plan::Plan) -> Vec<Vec<usize>> {
    p.vehicles.iter().map(|v| v.waypoints.clone()).collect()
}

#[test]
fn given_routes_are_evaluated_and_checked() {
    let s = replanning_case();
    let searched =
        plan::plan(&s, plan::Request::new(options(Method::Lns))).expect("the search plans it");
    let routes = routes_of(&searched);
    let given = plan::plan(&s, plan::Request::given(&routes)).expect("its own routes are valid");
    assert_eq!(given.method, Engine::Given);
    assert_eq!(given.status, PlanStatus::Heuristic);
    assert!((given.objective - searched.objective).abs() <= 1e-9 * searched.objective);
    assert_eq!(routes_of(&given), routes);
    check_plan(&s, &given);

    let mut twice = routes.clone();
    let w = twice[0][0];
    twice[1].push(w);
    let mut missing = routes.clone();
    missing[0].remove(0);
    let mut out_of_range = routes.clone();
    out_of_range[0].push(99);
    for (bad, needle) in [
        (twice, "more than one place"),
        (missing, "in no route"),
        (out_of_range, "out of range"),
        (routes[..3].to_vec(), "3 routes for 4 vehicles"),
    ] {
        match plan::plan(&s, plan::Request::given(&bad)) {
            Err(PlanError::GivenRoutes { reason }) => {
                assert!(reason.contains(needle), "{reason}")
            }
            other => panic!("expected GivenRoutes({needle}), got {other:?}"),
        }
    }
    assert!(matches!(
        plan::plan(&s, plan::Request::repair(&routes).within(0.0)),
        Err(PlanError::BadTimeLimit(_))
    ));
}

#[test]
fn repair_inserts_open_waypoints_and_the_search_only_improves_it() {
    let s = replanning_case();
    let searched =
        plan::plan(&s, plan::Request::new(options(Method::Lns))).expect("the search plans it");
    // Half the waypoints open again (every other one of each route), as after a loss.
    let kept: Vec<Vec<usize>> = routes_of(&searched)
        .iter()
        .map(|r| r.iter().copied().step_by(2).collect())
        .collect();
    let mut insert_only = s.clone();
    insert_only.planner.search.iterations = Some(0);
    insert_only.planner.search.polish = false;
    let inserted = plan::plan(&insert_only, plan::Request::repair(&kept).within(60.0))
        .expect("insertion places them all");
    check_plan(&s, &inserted);
    assert_eq!(inserted.method, Engine::Lns);
    assert_eq!(
        inserted.stats.search.as_ref().map(|x| x.iterations),
        Some(0)
    );
    let repaired =
        plan::plan(&s, plan::Request::repair(&kept).within(60.0)).expect("the repair plans it");
    check_plan(&s, &repaired);
    assert!(repaired.objective <= inserted.objective + 1e-9);
    // A plan the exact engine proved optimal comes back unchanged in J.
    let small = small(4);
    let exact =
        plan::plan(&small, plan::Request::new(options(Method::Exact))).expect("exact plans it");
    let again = plan::plan(
        &small,
        plan::Request::repair(&routes_of(&exact)).within(60.0),
    )
    .expect("repair keeps it");
    assert!((again.objective - exact.objective).abs() <= 1e-6 * exact.objective.max(1.0));
}
