//! Which engine allocates a plan (`auto`'s choice by the column estimate and the bitmask
//! limit), and the large-scale search run as an allocation.

use crate::plan::allocate::{Allocated, Context};
use crate::plan::{
    costs, estimate, fmt_count, lns, objective, Column, Engine, Method, PlanError, PlanOptions,
    PlanStatus, Progress, SearchStats, Times,
};
use crate::scenario::Scenario;

/// The engine that will allocate, why, and the exact engine's columns when it is the one.
pub(super) struct EngineChoice {
    pub engine: Engine,
    pub reason: Option<String>,
    pub estimate: Option<f64>,
    pub columns: Vec<Column>,
}

impl EngineChoice {
    /// An engine that needs no columns, with the reason the plan reports.
    pub fn given(engine: Engine, reason: &str) -> Self {
        Self {
            engine,
            reason: Some(reason.to_owned()),
            estimate: None,
            columns: Vec::new(),
        }
    }
}

/// `auto`: exact when its columns fit `max_columns` and every vehicle has at most 64
/// candidates (the bitmask limit), else the large-scale search. `exact` refuses what does not
/// fit instead of running out of memory.
pub(super) fn choose_engine(
    times: &Times,
    scenario: &Scenario,
    options: &PlanOptions,
) -> Result<EngineChoice, PlanError> {
    let p = &scenario.planner;
    let simple = |engine| EngineChoice {
        engine,
        reason: None,
        estimate: None,
        columns: Vec::new(),
    };
    match options.method {
        Method::Greedy => return Ok(simple(Engine::Greedy)),
        Method::Lns => return Ok(simple(Engine::Lns)),
        Method::Exact | Method::Auto => {}
    }
    let auto = options.method == Method::Auto;
    let n_max = p.n_max.unwrap_or(scenario.waypoints.len());
    let est = estimate::estimate(times, n_max, p.t_max);
    let switch = |reason: String| EngineChoice {
        engine: Engine::Lns,
        reason: Some(reason),
        estimate: Some(est.total),
        columns: Vec::new(),
    };
    let (widest, k) = est.widest();
    if auto && k > costs::MAX_CANDIDATES {
        return Ok(switch(format!(
            "auto chose lns: vehicle '{}' has {k} candidate waypoints, more than the exact engine's bitmask limit of {}",
            scenario.vehicles[widest].id,
            costs::MAX_CANDIDATES
        )));
    }
    // Without t_max the estimate is the exact count: refuse before enumerating anything.
    if p.t_max.is_none() && est.total > p.max_columns as f64 {
        if !auto {
            return Err(PlanError::TooManyColumns {
                estimate: est.total,
                max: p.max_columns,
            });
        }
        return Ok(switch(format!(
            "auto chose lns: the exact engine would need {} columns (about {} MB), more than max_columns = {}",
            fmt_count(est.total),
            (est.bytes() / 1e6).round(),
            p.max_columns
        )));
    }
    match crate::plan::exact::columns(times, scenario, options.costs, p.max_columns) {
        Ok(columns) => Ok(EngineChoice {
            engine: Engine::Exact,
            reason: auto.then(|| {
                format!(
                    "auto chose exact: {} columns fit max_columns = {}",
                    columns.len(),
                    p.max_columns
                )
            }),
            estimate: Some(est.total),
            columns,
        }),
        Err(PlanError::TooManyColumns { .. }) if auto => Ok(switch(format!(
            "auto chose lns: more than max_columns = {} columns remain within t_max (estimated at most {})",
            p.max_columns,
            fmt_count(est.total)
        ))),
        Err(e) => Err(e),
    }
}

/// The large-scale search within the context's budget, as an allocation.
pub(super) fn run_search(
    ctx: &Context,
    lower_bound: f64,
    start: Option<&[Vec<usize>]>,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(Allocated, Option<SearchStats>), PlanError> {
    let input = lns::SearchInput {
        times: ctx.times,
        rows: ctx.rows,
        planner: &ctx.scenario.planner,
        budget: ctx.budget,
        lower_bound,
        settings: lns::Settings::default(),
        start,
    };
    let outcome = lns::search(&input, &mut |best, iterations| {
        progress(&Progress {
            engine: Engine::Lns,
            best: Some(best),
            iterations,
        })
    })
    .map_err(|e| match e {
        lns::SearchError::Infeasible(reason) => PlanError::Infeasible { reason },
    })?;
    let mut allocated = ctx.allocation_of(&outcome.routes, PlanStatus::Heuristic)?;
    // Meeting a valid lower bound proves optimality.
    let j = objective(&allocated.schedule.finish, ctx.scenario.planner.alpha);
    if j <= lower_bound * (1.0 + 1e-9) {
        allocated.status = PlanStatus::Optimal;
    }
    let stats = SearchStats {
        iterations: outcome.iterations,
        pool_columns: outcome.pool_columns,
        polishes: outcome.polishes,
        polish_gain: outcome.polish_gain,
        stop: outcome.stop,
    };
    Ok((allocated, Some(stats)))
}

/// Checks routes given to [`Start::Repair`](crate::plan::Start::Repair) or
/// [`Start::Given`](crate::plan::Start::Given): one per vehicle, each
/// waypoint at most once and only on a vehicle that can serve and reach it, within n_max and
/// t_max; `complete` (an evaluation) also asks for every waypoint and, with
/// every_vehicle_used, every vehicle.
pub(super) fn check_routes(
    scenario: &Scenario,
    times: &Times,
    routes: &[Vec<usize>],
    complete: bool,
) -> Result<(), PlanError> {
    let bad = |reason: String| -> Result<(), PlanError> { Err(PlanError::GivenRoutes { reason }) };
    let (nv, nw) = (scenario.vehicles.len(), scenario.waypoints.len());
    if routes.len() != nv {
        return bad(format!("{} routes for {nv} vehicles", routes.len()));
    }
    let p = &scenario.planner;
    let mut seen = vec![false; nw];
    for (v, route) in routes.iter().enumerate() {
        let vid = &scenario.vehicles[v].id;
        if route.len() > p.n_max.unwrap_or(nw) {
            return bad(format!(
                "vehicle '{vid}' has {} waypoints, more than n_max",
                route.len()
            ));
        }
        for &w in route {
            if w >= nw {
                return bad(format!(
                    "vehicle '{vid}': waypoint index {w} out of range (0..{nw})"
                ));
            }
            let wid = &scenario.waypoints[w].id;
            if std::mem::replace(&mut seen[w], true) {
                return bad(format!("waypoint '{wid}' is in more than one place"));
            }
            if !times.can_serve(v, w) || !times.from_start(v, w).is_finite() {
                return bad(format!(
                    "vehicle '{vid}' cannot serve or reach waypoint '{wid}'"
                ));
            }
        }
        let travel = times.column(v, route).cost;
        if p.t_max.is_some_and(|t| travel > t) {
            return bad(format!(
                "vehicle '{vid}' needs {travel:.3} s, more than t_max"
            ));
        }
    }
    if complete {
        if let Some(w) = seen.iter().position(|&s| !s) {
            let wid = &scenario.waypoints[w].id;
            return bad(format!("waypoint '{wid}' is in no route"));
        }
        if p.every_vehicle_used {
            if let Some(v) = routes.iter().position(Vec::is_empty) {
                let vid = &scenario.vehicles[v].id;
                return bad(format!(
                    "vehicle '{vid}' has no waypoint (every_vehicle_used)"
                ));
            }
        }
    }
    Ok(())
}
