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
    engine_summary(&mut s, plan);
    if let Some(d) = &plan.detail {
        detail_summary(&mut s, scenario, plan, d, id_w);
    }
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

/// Which engine ran and why, the lower bound, and how the large-scale search went.
fn engine_summary(s: &mut String, plan: &Plan) {
    if let Some(reason) = &plan.engine_reason {
        let _ = writeln!(s, "engine: {reason}");
    }
    if let Some(lb) = plan.stats.lower_bound {
        let above = if lb > 0.0 {
            format!(
                " (J is at most {:.2}% above it)",
                100.0 * (plan.objective - lb) / lb
            )
        } else {
            String::new()
        };
        let _ = writeln!(s, "lower bound {lb:.3}{above}");
    }
    if let Some(search) = &plan.stats.search {
        let _ = writeln!(
            s,
            "search: {} iterations, {} routes in the pool, {} polish(es) gaining {:.3}, stopped by {}",
            search.iterations,
            search.pool_columns,
            search.polishes,
            search.polish_gain,
            search.stop.as_str()
        );
    }
}

/// The detailed stage: per vehicle the trajectory's time against the estimate, then conflicts,
/// their resolution and loop A.
fn detail_summary(
    s: &mut String,
    scenario: &Scenario,
    plan: &Plan,
    d: &crate::plan::detail::DetailReport,
    id_w: usize,
) {
    let _ = writeln!(
        s,
        "detailed trajectories (dt {:.3}):\n{:<id_w$}  {:>8}  {:>8}  {:>8}  notes",
        d.dt, "vehicle", "estimate", "detailed", "finish"
    );
    for ((v, vp), vd) in scenario
        .vehicles
        .iter()
        .zip(&plan.vehicles)
        .zip(&d.vehicles)
    {
        let Some(vd) = vd else { continue };
        let mut notes = Vec::new();
        if vd.start_delay > 0.0 {
            notes.push(format!("start +{:.2}", vd.start_delay));
        }
        let waits: f64 = vd.loiter.iter().sum();
        if waits > 0.0 {
            notes.push(format!("waits {waits:.2}"));
        }
        if vd.altitude_offset > 0.0 {
            notes.push(format!("altitude +{:.1} m", vd.altitude_offset));
        }
        if let Some(f) = &vd.failure {
            notes.push(format!("NOT FEASIBLE ({f}); straight-line timing used"));
        }
        let _ = writeln!(
            s,
            "{:<id_w$}  {:>8.2}  {:>8.2}  {:>8.2}  {}",
            v.id,
            vp.travel_time,
            vd.travel_time,
            vd.finish_time,
            notes.join(", ")
        );
    }
    let _ = writeln!(
        s,
        "detailed mission time {:.2}   J {:.3}   largest deviation from the estimate {:.1}%",
        d.mission_time,
        d.objective,
        d.deviation * 100.0
    );
    if let Some(sep) = d.separation {
        let name = |v: usize| scenario.vehicles[v].id.as_str();
        let _ = writeln!(
            s,
            "separation {sep:.2}: {} conflict(s) found, {} left after {} (J {:+.3})",
            d.conflicts_found.len(),
            d.conflicts.len(),
            d.deconfliction.as_str(),
            d.cost_increase
        );
        for c in &d.conflicts {
            let _ = writeln!(
                s,
                "  conflict {} / {}: {:.2} apart at ({:.1}, {:.1}), t {:.2}..{:.2}",
                name(c.vehicles.0),
                name(c.vehicles.1),
                c.distance,
                c.position.x,
                c.position.y,
                c.from,
                c.until
            );
        }
    }
    if let Some(a) = &d.loop_a {
        let gain = match a.improvement {
            Some(g) => format!("J {g:.3} better than the estimate's optimum"),
            None => "the estimate's optimum could not meet the timing in detail".to_owned(),
        };
        let _ = writeln!(
            s,
            "loop A: {} allocations judged by detailed J, kept #{} ({gain})",
            a.candidates,
            a.chosen + 1
        );
    }
}
