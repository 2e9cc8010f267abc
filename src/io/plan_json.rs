//! The plan JSON format written by `mavfleet plan --json` (a contract other tools rely on).

use serde::Serialize;

use crate::plan::Plan;
use crate::scenario::Scenario;

#[derive(Serialize)]
struct PlanDoc<'a> {
    method: &'a str,
    status: &'a str,
    objective: f64,
    mission_time: f64,
    vehicles: Vec<VehicleDoc<'a>>,
    stats: StatsDoc,
}

#[derive(Serialize)]
struct VehicleDoc<'a> {
    id: &'a str,
    waypoints: Vec<&'a str>,
    finish_time: f64,
    /// Straight-line travel time without waiting.
    travel_time: f64,
    start_delay: f64,
    /// Waypoint id -> seconds waited there (only waypoints with a wait).
    loiter: serde_json::Map<String, serde_json::Value>,
    arrivals: serde_json::Map<String, serde_json::Value>,
    path: Vec<[f64; 2]>,
}

#[derive(Serialize)]
struct StatsDoc {
    columns: usize,
    geometry_ms: f64,
    cost_ms: f64,
    solve_ms: f64,
    total_ms: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    gap: Option<f64>,
}

/// The plan as pretty-printed JSON, with scenario ids in place of indices.
pub fn to_json(scenario: &Scenario, plan: &Plan) -> String {
    let vehicles = plan
        .vehicles
        .iter()
        .zip(&scenario.vehicles)
        .map(|(vp, v)| VehicleDoc {
            id: &v.id,
            waypoints: vp
                .waypoints
                .iter()
                .map(|&w| scenario.waypoints[w].id.as_str())
                .collect(),
            finish_time: vp.finish_time,
            travel_time: vp.travel_time,
            start_delay: vp.start_delay,
            loiter: vp
                .waypoints
                .iter()
                .zip(&vp.loiter)
                .filter(|(_, &l)| l > 0.0)
                .map(|(&w, &l)| (scenario.waypoints[w].id.clone(), serde_json::Value::from(l)))
                .collect(),
            arrivals: vp
                .waypoints
                .iter()
                .zip(&vp.arrivals)
                .map(|(&w, &t)| (scenario.waypoints[w].id.clone(), serde_json::Value::from(t)))
                .collect(),
            path: vp.path.iter().map(|p| [p.x, p.y]).collect(),
        })
        .collect();
    let doc = PlanDoc {
        method: plan.method.as_str(),
        status: plan.status.as_str(),
        objective: plan.objective,
        mission_time: plan.mission_time,
        vehicles,
        stats: StatsDoc {
            columns: plan.stats.columns,
            geometry_ms: plan.stats.geometry_ms,
            cost_ms: plan.stats.cost_ms,
            solve_ms: plan.stats.solve_ms,
            total_ms: plan.stats.total_ms,
            gap: plan.stats.gap,
        },
    };
    // Serialising plain structs of numbers and strings cannot fail.
    serde_json::to_string_pretty(&doc).unwrap_or_default()
}
