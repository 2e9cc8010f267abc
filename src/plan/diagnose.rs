//! Explains an infeasible allocation in the user's terms (n_max, t_max, every_vehicle_used,
//! capabilities) instead of "the MILP is infeasible".

use crate::plan::exact::costs::Column;
use crate::plan::Times;
use crate::scenario::{PlannerConfig, Scenario};

/// The first reason found, from the most specific check to the most general.
pub fn why_infeasible(scenario: &Scenario, times: &Times, columns: &[Column]) -> String {
    let nv = scenario.vehicles.len();
    let nw = scenario.waypoints.len();
    let p = &scenario.planner;
    if p.every_vehicle_used && nv > nw {
        return format!("every_vehicle_used needs at least one waypoint per vehicle, but there are {nv} vehicles and {nw} waypoints");
    }
    for (w, wp) in scenario.waypoints.iter().enumerate() {
        if !columns.iter().any(|c| c.waypoints.contains(&w)) {
            let fastest = times.fastest_trip(w);
            return match p.t_max {
                Some(t) => format!(
                    "no sequence within t_max = {t} visits waypoint '{}' (the fastest capable vehicle needs {fastest:.2})",
                    wp.id
                ),
                None => format!("no vehicle has a sequence visiting waypoint '{}'", wp.id),
            };
        }
    }
    if let Some(n) = p.n_max {
        if nv * n < nw {
            return format!(
                "n_max = {n} is too small: {nv} vehicles x {n} waypoints < {nw} waypoints"
            );
        }
        // Per type: the vehicles able to serve a type must have room for all its waypoints.
        let mut kinds: Vec<&str> = scenario
            .waypoints
            .iter()
            .filter_map(|w| w.kind.as_deref())
            .collect();
        kinds.sort_unstable();
        kinds.dedup();
        for kind in kinds {
            let need = scenario
                .waypoints
                .iter()
                .filter(|w| w.kind.as_deref() == Some(kind))
                .count();
            let able = scenario
                .vehicles
                .iter()
                .filter(|v| {
                    v.capabilities
                        .as_ref()
                        .is_none_or(|c| c.iter().any(|k| k == kind))
                })
                .count();
            if able * n < need {
                return format!(
                    "n_max = {n} is too small: {need} waypoints of type '{kind}' but only {able} capable vehicle(s) x {n}"
                );
            }
        }
    }
    format!(
        "no combination of sequences visits every waypoint exactly once under {}",
        limits(p, false)
    )
}

/// The limits in force, for messages: "n_max = 3, t_max = 60, every_vehicle_used" (with
/// `timing`, also "the timing constraints"), or "the capabilities" when none is.
pub(super) fn limits(p: &PlannerConfig, timing: bool) -> String {
    let mut limits = Vec::new();
    if let Some(n) = p.n_max {
        limits.push(format!("n_max = {n}"));
    }
    if let Some(t) = p.t_max {
        limits.push(format!("t_max = {t}"));
    }
    if p.every_vehicle_used {
        limits.push("every_vehicle_used".to_owned());
    }
    if timing {
        limits.push("the timing constraints".to_owned());
    }
    if limits.is_empty() {
        "the capabilities".to_owned()
    } else {
        limits.join(", ")
    }
}
