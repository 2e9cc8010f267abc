//! The plan JSON format written by `mavfleet plan --json` (a contract other tools rely on).

use serde::Serialize;

use crate::plan::Plan;
use crate::scenario::Scenario;

#[derive(Serialize)]
struct PlanDoc<'a> {
    /// The engine that allocated: exact, lns or greedy.
    method: &'a str,
    /// The method asked for: auto, exact, lns or greedy.
    requested_method: &'a str,
    status: &'a str,
    objective: f64,
    mission_time: f64,
    vehicles: Vec<VehicleDoc<'a>>,
    stats: StatsDoc<'a>,
    #[serde(skip_serializing_if = "Option::is_none")]
    detail: Option<DetailDoc<'a>>,
}

/// The detailed stage: trajectories, detailed times, conflicts, loop A.
#[derive(Serialize)]
struct DetailDoc<'a> {
    dt: f64,
    objective: f64,
    mission_time: f64,
    /// Largest relative difference between detailed and estimated travel times.
    deviation: f64,
    separation: Option<f64>,
    deconfliction: &'a str,
    conflicts_found: Vec<ConflictDoc<'a>>,
    /// Conflicts left after resolution.
    conflicts: Vec<ConflictDoc<'a>>,
    cost_increase: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    loop_a: Option<LoopADoc>,
    trajectory_ms: f64,
    deconflict_ms: f64,
    vehicles: Vec<VehicleDetailDoc<'a>>,
}

#[derive(Serialize)]
struct ConflictDoc<'a> {
    vehicles: [&'a str; 2],
    from: f64,
    until: f64,
    position: [f64; 2],
    distance: f64,
}

#[derive(Serialize)]
struct LoopADoc {
    candidates: usize,
    chosen: usize,
    /// null when the estimate's optimum had no detailed plan (timing not met).
    improvement: Option<f64>,
}

#[derive(Serialize)]
struct VehicleDetailDoc<'a> {
    id: &'a str,
    feasible: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    failure: Option<&'a str>,
    travel_time: f64,
    start_delay: f64,
    loiter: serde_json::Map<String, serde_json::Value>,
    arrivals: serde_json::Map<String, serde_json::Value>,
    finish_time: f64,
    altitude_offset: f64,
    /// Samples every dt from the vehicle's departure: [x, y, vx, vy].
    states: Vec<[f64; 4]>,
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
struct StatsDoc<'a> {
    engine: &'a str,
    /// Why auto chose the engine.
    #[serde(skip_serializing_if = "Option::is_none")]
    engine_reason: Option<&'a str>,
    columns: usize,
    /// The exact engine's column estimate (when the engine choice computed it).
    #[serde(skip_serializing_if = "Option::is_none")]
    estimated_columns: Option<f64>,
    /// A valid lower bound of the objective.
    lower_bound: Option<f64>,
    /// Large-scale search only.
    #[serde(skip_serializing_if = "Option::is_none")]
    iterations: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pool_columns: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    polishes: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    stop: Option<&'a str>,
    geometry_ms: f64,
    cost_ms: f64,
    solve_ms: f64,
    total_ms: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    gap: Option<f64>,
}

/// Waypoint id -> value, for the waypoints where `keep` holds.
fn by_waypoint(
    scenario: &Scenario,
    waypoints: &[usize],
    values: &[f64],
    keep: impl Fn(f64) -> bool,
) -> serde_json::Map<String, serde_json::Value> {
    waypoints
        .iter()
        .zip(values)
        .filter(|(_, &x)| keep(x))
        .map(|(&w, &x)| (scenario.waypoints[w].id.clone(), serde_json::Value::from(x)))
        .collect()
}

fn detail_doc<'a>(scenario: &'a Scenario, plan: &'a Plan) -> Option<DetailDoc<'a>> {
    let d = plan.detail.as_ref()?;
    let name = |v: usize| scenario.vehicles[v].id.as_str();
    let conflicts = |cs: &'a [crate::plan::detail::Conflict]| {
        cs.iter()
            .map(|c| ConflictDoc {
                vehicles: [name(c.vehicles.0), name(c.vehicles.1)],
                from: c.from,
                until: c.until,
                position: [c.position.x, c.position.y],
                distance: c.distance,
            })
            .collect()
    };
    let vehicles = d
        .vehicles
        .iter()
        .enumerate()
        .filter_map(|(v, vd)| {
            let vd = vd.as_ref()?;
            let wps = &plan.vehicles[v].waypoints;
            let t = &vd.trajectory;
            Some(VehicleDetailDoc {
                id: name(v),
                feasible: vd.feasible,
                failure: vd.failure.as_deref(),
                travel_time: vd.travel_time,
                start_delay: vd.start_delay,
                loiter: by_waypoint(scenario, wps, &vd.loiter, |l| l > 0.0),
                arrivals: by_waypoint(scenario, wps, &vd.arrivals, |_| true),
                finish_time: vd.finish_time,
                altitude_offset: vd.altitude_offset,
                states: t
                    .positions
                    .iter()
                    .zip(&t.velocities)
                    .map(|(p, v)| [p.x, p.y, v.x, v.y])
                    .collect(),
            })
        })
        .collect();
    Some(DetailDoc {
        dt: d.dt,
        objective: d.objective,
        mission_time: d.mission_time,
        deviation: d.deviation,
        separation: d.separation,
        deconfliction: d.deconfliction.as_str(),
        conflicts_found: conflicts(&d.conflicts_found),
        conflicts: conflicts(&d.conflicts),
        cost_increase: d.cost_increase,
        loop_a: d.loop_a.as_ref().map(|a| LoopADoc {
            candidates: a.candidates,
            chosen: a.chosen,
            improvement: a.improvement,
        }),
        trajectory_ms: d.trajectory_ms,
        deconflict_ms: d.deconflict_ms,
        vehicles,
    })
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
            loiter: by_waypoint(scenario, &vp.waypoints, &vp.loiter, |l| l > 0.0),
            arrivals: by_waypoint(scenario, &vp.waypoints, &vp.arrivals, |_| true),
            path: vp.path.iter().map(|p| [p.x, p.y]).collect(),
        })
        .collect();
    let st = &plan.stats;
    let doc = PlanDoc {
        method: plan.method.as_str(),
        requested_method: plan.requested.as_str(),
        status: plan.status.as_str(),
        objective: plan.objective,
        mission_time: plan.mission_time,
        vehicles,
        stats: StatsDoc {
            engine: plan.method.as_str(),
            engine_reason: plan.engine_reason.as_deref(),
            estimated_columns: st.estimated_columns.filter(|x| x.is_finite()),
            lower_bound: st.lower_bound,
            iterations: st.search.as_ref().map(|x| x.iterations),
            pool_columns: st.search.as_ref().map(|x| x.pool_columns),
            polishes: st.search.as_ref().map(|x| x.polishes),
            stop: st.search.as_ref().map(|x| x.stop.as_str()),
            columns: plan.stats.columns,
            geometry_ms: plan.stats.geometry_ms,
            cost_ms: plan.stats.cost_ms,
            solve_ms: plan.stats.solve_ms,
            total_ms: plan.stats.total_ms,
            gap: plan.stats.gap,
        },
        detail: detail_doc(scenario, plan),
    };
    // Serialising plain structs of numbers and strings cannot fail.
    serde_json::to_string_pretty(&doc).unwrap_or_default()
}
