//! Every shipped scenario parses and plans, and the plans keep their promises.

use std::path::Path;

use mavfleet::io::scenario_file::{self, Placed, Source};
use mavfleet::plan::{self, CostMethod, Method, PlanOptions, PlanStatus};

use crate::support::{check_plan, exhaustive_optimum};

fn configs() -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("configs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_shipped_scenario_plans_with_milp_and_greedy() {
    let files = configs();
    assert!(files.len() >= 3);
    for f in files {
        let s = scenario_file::place::<Placed>(Source::file(&f))
            .map(|p| p.scenario)
            .unwrap_or_else(|e| panic!("{e}"));
        let m = plan::plan(
            &s,
            plan::Request::new(PlanOptions {
                method: Method::Exact,
                costs: CostMethod::Dp,
            }),
        )
        .unwrap();
        assert_eq!(m.status, PlanStatus::Optimal, "{}", f.display());
        check_plan(&s, &m);
        let g = plan::plan(
            &s,
            plan::Request::new(PlanOptions {
                method: Method::Greedy,
                costs: CostMethod::Dp,
            }),
        )
        .unwrap();
        check_plan(&s, &g);
        assert!(g.objective >= m.objective - 1e-9);
    }
}

#[test]
fn small_paper_cases_are_globally_optimal() {
    for name in ["basic_3x4.toml", "heterogeneous_3x4.toml"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("configs")
            .join(name);
        let s = scenario_file::place::<Placed>(Source::file(&path))
            .map(|p| p.scenario)
            .unwrap();
        let m = plan::plan(
            &s,
            plan::Request::new(PlanOptions {
                method: Method::Exact,
                costs: CostMethod::Dp,
            }),
        )
        .unwrap();
        let best = exhaustive_optimum(&s).unwrap();
        assert!((m.objective - best).abs() < 1e-9, "{name}");
    }
}

#[test]
fn heterogeneous_case_respects_the_capability_table() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/heterogeneous_3x4.toml");
    let s = scenario_file::place::<Placed>(Source::file(&path))
        .map(|p| p.scenario)
        .unwrap();
    let m = plan::plan(
        &s,
        plan::Request::new(PlanOptions {
            method: Method::Exact,
            costs: CostMethod::Dp,
        }),
    )
    .unwrap();
    // Vehicle 1 serves waypoints 1, 2, 4; vehicle 3 serves 2, 3 (0-based indices below).
    assert!(m.vehicles[0]
        .waypoints
        .iter()
        .all(|w| [0, 1, 3].contains(w)));
    assert!(m.vehicles[2].waypoints.iter().all(|w| [1, 2].contains(w)));
}
