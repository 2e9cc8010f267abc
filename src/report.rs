//! Human-readable summaries printed by the CLI.

use std::fmt::Write;

use crate::plan::Plan;
use crate::scenario::Scenario;

/// A table: per vehicle its waypoints in order with arrival times (and any start delay or
/// wait), its finish time; then mission time, J, method and timings.
pub fn summary(scenario: &Scenario, plan: &Plan) -> String {
    let mut s = String::new();
    let id_w = scenario
        .vehicles
        .iter()
        .map(|v| v.id.len())
        .max()
        .unwrap_or(7)
        .max(7);
    let _ = writeln!(
        s,
        "{:<id_w$}  {:>8}  waypoints (arrival)",
        "vehicle", "finish"
    );
    for (v, vp) in scenario.vehicles.iter().zip(&plan.vehicles) {
        let wps: Vec<String> = vp
            .waypoints
            .iter()
            .zip(vp.arrivals.iter().zip(&vp.loiter))
            .map(|(&w, (t, l))| {
                let wait = if *l > 0.0 {
                    format!(", waits {l:.2}")
                } else {
                    String::new()
                };
                format!("{} ({t:.2}{wait})", scenario.waypoints[w].id)
            })
            .collect();
        let mut list = if wps.is_empty() {
            "-".to_owned()
        } else {
            wps.join(" -> ")
        };
        if vp.start_delay > 0.0 {
            list = format!("start +{:.2}: {list}", vp.start_delay);
        }
        let _ = writeln!(s, "{:<id_w$}  {:>8.2}  {list}", v.id, vp.finish_time);
    }
    let _ = writeln!(
        s,
        "mission time {:.2}   J {:.3}   method {} ({})   columns {}",
        plan.mission_time,
        plan.objective,
        plan.method.as_str(),
        plan.status.as_str(),
        plan.stats.columns
    );
    let gap = plan
        .stats
        .gap
        .map_or(String::new(), |g| format!("   gap {g:.2e}"));
    let _ = writeln!(
        s,
        "time: geometry {:.2} ms, costs {:.2} ms, solve {:.2} ms, total {:.2} ms{gap}",
        plan.stats.geometry_ms, plan.stats.cost_ms, plan.stats.solve_ms, plan.stats.total_ms
    );
    s
}
