//! The harnesses: benchmarks behind `mavfleet bench` (numbers belong here, never in timed
//! tests), the main job `mavfleet demo`, and the fuzzer. They drive the domain modules as a
//! user would and are never imported by them.
//!
//! Owns the benchmark cases, the random scenarios' runner and the text of their reports. May
//! not touch files, sockets or stdout itself outside its edges (`demo.rs`, `bridge.rs`,
//! `soak.rs`), nor be named from below: no domain module names `crate::bench` (tidy). The
//! binary, the tests and an example use it, which is why it is public but hidden from the
//! documentation.

pub mod bridge;
pub mod demo;
pub mod fleet;
pub mod fuzz;
pub mod scale;
pub mod soak;
pub mod tiers;

use std::fmt::Write;
use std::time::Instant;

use crate::plan::{self, CostMethod, Method, PlanOptions};
use crate::scenario::random::{open_config, random_scenario, RandomShape};
use crate::scenario::Scenario;

fn time_ms<T>(f: impl FnOnce() -> T) -> (T, f64) {
    let t = Instant::now();
    let r = f();
    (r, t.elapsed().as_secs_f64() * 1e3)
}

/// Median of `runs` timings of `f` (ms).
fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut v: Vec<f64> = (0..runs).map(|_| time_ms(&mut f).1).collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs the planner benchmarks and returns the report text.
pub fn run(paper_6x12: &Scenario, quick: bool) -> String {
    let mut out = String::new();
    let runs = if quick { 3 } else { 11 };
    let milp = PlanOptions {
        method: Method::Exact,
        costs: CostMethod::Dp,
    };
    let greedy = PlanOptions {
        method: Method::Greedy,
        costs: CostMethod::Dp,
    };

    whole_plan(&mut out, paper_6x12, runs, &milp, &greedy);
    cost_estimation(&mut out, paper_6x12, runs, quick);
    milp_against_greedy(&mut out, quick, &milp, &greedy);
    out
}

/// The whole plan of the paper's scenario, with and without the detailed stage, and its J
/// against greedy's.
fn whole_plan(
    out: &mut String,
    paper_6x12: &Scenario,
    runs: usize,
    milp: &PlanOptions,
    greedy: &PlanOptions,
) {
    let _ = writeln!(out, "## whole plan, paper_6x12 (median of {runs})");
    let total = median_ms(runs, || {
        let _ = plan::plan(paper_6x12, plan::Request::new(*milp));
    });
    let mut allocation_only = paper_6x12.clone();
    allocation_only.planner.detail = None;
    let alloc_ms = median_ms(runs, || {
        let _ = plan::plan(&allocation_only, plan::Request::new(*milp));
    });
    let _ = writeln!(
        out,
        "milp plan: {total:.2} ms with the detailed stage, {alloc_ms:.2} ms without (trajectories = false)"
    );
    match (
        plan::plan(paper_6x12, plan::Request::new(*milp)),
        plan::plan(paper_6x12, plan::Request::new(*greedy)),
    ) {
        (Ok(m), Ok(g)) => {
            let _ = writeln!(
                out,
                "objective: milp {:.3}, greedy {:.3} (greedy {:+.1}%); mission time milp {:.2}, greedy {:.2}",
                m.objective,
                g.objective,
                100.0 * (g.objective - m.objective) / m.objective,
                m.mission_time,
                g.mission_time
            );
        }
        (m, g) => {
            let _ = writeln!(
                out,
                "paper_6x12 did not plan: milp {:?} greedy {:?}",
                m.err(),
                g.err()
            );
        }
    }
}

/// Cost estimation by DP against brute force, on the paper's scenario and a random one.
fn cost_estimation(out: &mut String, paper_6x12: &Scenario, runs: usize, quick: bool) {
    let _ = writeln!(
        out,
        "\n## cost estimation, DP vs brute force (median of {runs})"
    );
    let _ = writeln!(
        out,
        "| scenario | n_max | columns | dp ms | brute ms | speed-up |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|");
    let mut cases: Vec<(String, Scenario)> = Vec::new();
    cases.push(("paper_6x12".into(), paper_6x12.clone()));
    let shape = RandomShape {
        vehicles: 6,
        waypoints: if quick { 12 } else { 16 },
        zones: 6,
        types: 0,
        size: 100.0,
    };
    cases.push((
        format!("random {}x{}", shape.vehicles, shape.waypoints),
        random_scenario(1, shape, open_config(0.1)),
    ));
    let max_n = if quick { 5 } else { 7 };
    for (name, base) in &cases {
        for n_max in 3..=max_n {
            let mut s = base.clone();
            s.planner.n_max = Some(n_max);
            let Ok(times) = plan::geometry(&s, None).map(|g| g.times) else {
                continue;
            };
            let (cols, _) =
                time_ms(|| plan::exact::columns(&times, &s, CostMethod::Dp, usize::MAX));
            let columns = cols.map(|c| c.len()).unwrap_or(0);
            let dp = median_ms(runs, || {
                let _ = plan::exact::columns(&times, &s, CostMethod::Dp, usize::MAX);
            });
            let brute_runs = if n_max >= 7 { 1 } else { runs.min(3) };
            let brute = median_ms(brute_runs, || {
                let _ = plan::exact::columns(&times, &s, CostMethod::Brute, usize::MAX);
            });
            let _ = writeln!(
                out,
                "| {name} | {n_max} | {columns} | {dp:.2} | {brute:.2} | {:.1}x |",
                brute / dp
            );
        }
    }
}

/// The MILP's J against greedy's on random scenarios of growing size.
fn milp_against_greedy(out: &mut String, quick: bool, milp: &PlanOptions, greedy: &PlanOptions) {
    let _ = writeln!(
        out,
        "\n## MILP vs greedy on random scenarios (objective J, alpha 0.1)"
    );
    let _ = writeln!(
        out,
        "| scenario | milp J | greedy J | greedy worse by | milp plan ms |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|");
    let sizes: &[(usize, usize, usize)] = if quick {
        &[(3, 6, 2), (6, 12, 5)]
    } else {
        &[(3, 6, 2), (6, 12, 5), (8, 16, 6), (10, 20, 8)]
    };
    for &(nv, nw, nz) in sizes {
        let mut worse = Vec::new();
        let mut rows = Vec::new();
        for seed in 0..5 {
            let mut cfg = open_config(0.1);
            cfg.n_max = Some(4);
            let s = random_scenario(
                100 + seed,
                RandomShape {
                    vehicles: nv,
                    waypoints: nw,
                    zones: nz,
                    types: 3,
                    size: 100.0,
                },
                cfg,
            );
            let (m, ms) = time_ms(|| plan::plan(&s, plan::Request::new(*milp)));
            let g = plan::plan(&s, plan::Request::new(*greedy));
            if let (Ok(m), Ok(g)) = (m, g) {
                worse.push(100.0 * (g.objective - m.objective) / m.objective);
                rows.push((m.objective, g.objective, ms));
            }
        }
        for (i, (m, g, ms)) in rows.iter().enumerate() {
            let _ = writeln!(
                out,
                "| random {nv}x{nw} #{i} | {m:.2} | {g:.2} | {:+.1}% | {ms:.1} |",
                worse[i]
            );
        }
    }
}

/// The README's results table: per shipped scenario, MILP against greedy (J and the
/// percentage), estimated and detailed mission times, and conflicts found / left.
pub fn scenarios_table(scenarios: &[(String, Scenario)]) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "## shipped scenarios (alpha as in each file)");
    let _ = writeln!(
        out,
        "| scenario | milp J | greedy J | greedy worse by | mission time (estimate) | mission time (detailed) | greedy detailed | conflicts found / left |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|");
    for (name, s) in scenarios {
        let opts = |method| PlanOptions {
            method,
            costs: CostMethod::Dp,
        };
        match (
            plan::plan(s, plan::Request::new(opts(Method::Exact))),
            plan::plan(s, plan::Request::new(opts(Method::Greedy))),
        ) {
            (Ok(m), Ok(g)) => {
                let detailed = |p: &plan::Plan| {
                    p.detail
                        .as_ref()
                        .map_or("-".to_owned(), |d| format!("{:.2}", d.mission_time))
                };
                let conflicts = m.detail.as_ref().map_or("-".to_owned(), conflict_summary);
                let _ = writeln!(
                    out,
                    "| {name} | {:.3} | {:.3} | {:+.1}% | {:.2} | {} | {} | {conflicts} |",
                    m.objective,
                    g.objective,
                    100.0 * (g.objective - m.objective) / m.objective,
                    m.mission_time,
                    detailed(&m),
                    detailed(&g),
                );
            }
            (m, g) => {
                let _ = writeln!(out, "| {name} | {:?} | {:?} | | | | | |", m.err(), g.err());
            }
        }
    }
    out.push('\n');
    out
}

/// Time of the detailed stage (trajectories, then separation check and resolution) per
/// vehicle, on the shipped scenarios and on random ones with a separation to keep.
pub fn detail_bench(scenarios: &[(String, Scenario)], quick: bool) -> String {
    let mut out = String::new();
    let runs = if quick { 3 } else { 7 };
    let _ = writeln!(
        out,
        "\n## detailed stage: trajectories and deconfliction (median of {runs})"
    );
    let _ = writeln!(
        out,
        "| scenario | vehicles flying | trajectories ms | per vehicle ms | deconfliction ms | per vehicle ms | conflicts found / left |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|");
    let mut cases: Vec<(String, Scenario)> = scenarios.to_vec();
    let sizes: &[(usize, usize)] = if quick {
        &[(6, 12)]
    } else {
        &[(6, 12), (8, 16), (12, 24)]
    };
    for &(nv, nw) in sizes {
        let mut cfg = open_config(0.1);
        cfg.n_max = Some(3);
        cfg.detail = Some(crate::scenario::DetailConfig {
            dt: None,
            separation: Some(3.0),
            deconfliction: crate::scenario::Deconfliction::Delay,
            altitude_step: None,
            replan_tolerance: crate::io::scenario_file::DEFAULT_REPLAN_TOLERANCE,
            replan_candidates: 1,
        });
        let shape = RandomShape {
            vehicles: nv,
            waypoints: nw,
            zones: nv / 2,
            types: 0,
            size: 100.0,
        };
        cases.push((format!("random {nv}x{nw}"), random_scenario(7, shape, cfg)));
    }
    let milp = PlanOptions {
        method: Method::Exact,
        costs: CostMethod::Dp,
    };
    for (name, s) in &cases {
        let mut samples = Vec::new();
        for _ in 0..runs {
            if let Ok(p) = plan::plan(s, plan::Request::new(milp)) {
                if let Some(d) = p.detail {
                    samples.push(d);
                }
            }
        }
        if samples.is_empty() {
            continue;
        }
        let median = |f: &dyn Fn(&crate::plan::detail::DetailReport) -> f64| {
            let mut v: Vec<f64> = samples.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let d = &samples[0];
        let flying = d.vehicles.iter().filter(|v| v.is_some()).count().max(1) as f64;
        let traj = median(&|d| d.trajectory_ms);
        let dec = median(&|d| d.deconflict_ms);
        let conflicts = conflict_summary(d);
        let _ = writeln!(
            out,
            "| {name} | {flying} | {traj:.1} | {:.1} | {dec:.2} | {:.3} | {conflicts} |",
            traj / flying,
            dec / flying
        );
    }
    out
}

/// "found / left", or "not checked" without a separation.
fn conflict_summary(d: &crate::plan::detail::DetailReport) -> String {
    match d.separation {
        Some(_) => format!("{} / {}", d.conflicts_found.len(), d.conflicts.len()),
        None => "not checked".to_owned(),
    }
}
