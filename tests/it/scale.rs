//! Issue 10: the engine choice (auto picks exact where its columns fit, and the large-scale
//! search where they do not), the large-scale search against plain enumeration on small
//! cases, the memory and time guards, and determinism. Searches are bounded by iterations,
//! never by time, so results do not depend on the machine's speed.

use mavfleet::bench::{open_config, random_scenario, RandomShape};
use mavfleet::plan::{self, CostMethod, Engine, Method, PlanError, PlanOptions, PlanStatus};
use mavfleet::scenario::Scenario;

use crate::support::{check_plan, exhaustive_optimum};

fn options(method: Method) -> PlanOptions {
    PlanOptions {
        method,
        costs: CostMethod::Dp,
    }
}

/// Small instances in the shape of the exhaustive tests, with an iteration-bounded search.
fn small(seed: u64) -> Scenario {
    let shape = RandomShape {
        vehicles: 2 + (seed % 3) as usize,
        waypoints: 4 + (seed % 4) as usize,
        zones: 1 + (seed % 3) as usize,
        types: (seed % 3) as usize,
        size: 50.0,
    };
    let mut cfg = open_config([0.0, 0.1, 1.0][(seed % 3) as usize]);
    cfg.return_to_start = seed % 5 == 2;
    cfg.every_vehicle_used = seed % 7 == 3;
    cfg.search.iterations = Some(300);
    cfg.search.stall_iterations = None;
    cfg.seed = seed;
    random_scenario(500 + seed, shape, cfg)
}

#[test]
fn the_search_reaches_the_exhaustive_optimum_on_small_cases() {
    let (mut compared, mut optimal) = (0, 0);
    for seed in 0..30 {
        let s = small(seed);
        let reference = exhaustive_optimum(&s);
        match plan::plan(&s, &options(Method::Lns)) {
            Ok(p) => {
                assert_eq!(p.method, Engine::Lns);
                check_plan(&s, &p);
                let best = reference.unwrap_or_else(|| panic!("seed {seed}: enumeration found nothing"));
                assert!(p.objective >= best - 1e-6 * best.max(1.0), "seed {seed}: below the optimum");
                compared += 1;
                if p.objective <= best + 1e-6 * best.max(1.0) {
                    optimal += 1;
                } else {
                    eprintln!("seed {seed}: lns {} vs optimum {best}", p.objective);
                }
            }
            Err(e) => assert!(reference.is_none(), "seed {seed}: {e} but the optimum is {reference:?}"),
        }
    }
    assert!(compared >= 25, "most cases are feasible ({compared})");
    assert!(optimal * 10 >= compared * 9, "{optimal} of {compared} optimal");
}
