//! The planning pipeline, in the order its folders are drawn in ARCHITECTURE.md:
//! [`travel`] (obstacles and shortest-path times), one of three engines ([`exact`]: subset
//! columns and the MILP; [`lns`]: the large-scale search with its pooled MILP; [`greedy`]: the
//! baseline; `auto` picks exact when its columns fit the budget), [`schedule`] (timing
//! constraints, the time budget, the lower bound), the flown polylines, then [`detail`]
//! (trajectories, deconfliction and loop A). [`replan`] holds the replanning tiers.
//!
//! One entry point, [`plan`]: pure and synchronous, bounded by `[planner] time_limit_s` (or the
//! request's own limit) as a whole. The [`Request`] says what the plan starts from (a method,
//! given routes to repair, or given routes to evaluate), the geometry it may reuse, when it was
//! asked for and who hears its progress. What has already started (vehicles in flight, targets
//! already visited) is in the scenario: its vehicles start where they are, with the targets
//! left.
//!
//! This module owns the plan's types and the order of its stages. It may not touch sockets,
//! files, MAVLink or the bridge; its only clock readings are the plan's own timings and
//! budget.

mod allocate;
pub mod detail;
mod diagnose;
mod engine;
pub mod exact;
pub mod greedy;
pub mod lns;
mod loop_a;
pub mod matching;
pub mod replan;
pub mod schedule;

use exact::{costs, estimate, milp};
use schedule::{bound, budget, timing};

pub mod travel;

use crate::geometry::Point;
use std::time::Instant;

pub use crate::scenario::Method;
use crate::scenario::Scenario;
use allocate::Context;
use budget::Budget;
pub use costs::{Column, CostLimits, CostMethod, VehicleTimes};
pub use estimate::ColumnEstimate;
pub use milp::SolveStatus;
pub use travel::{geometry, obstacles, obstacles_of, path_through, shortest_path};
pub use travel::{Geometry, GeometryCache, Times};

/// The engine that allocated a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    Exact,
    Lns,
    Greedy,
    /// Routes given by the caller, only evaluated ([`Start::Given`]).
    Given,
}

impl Engine {
    pub fn as_str(self) -> &'static str {
        match self {
            Engine::Exact => "exact",
            Engine::Lns => "lns",
            Engine::Greedy => "greedy",
            Engine::Given => "given",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanOptions {
    pub method: Method,
    pub costs: CostMethod,
}

/// What a running plan reports to a caller that shows progress (the CLI's spinner).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    pub engine: Engine,
    /// Best J so far (the search's; `None` before any).
    pub best: Option<f64>,
    pub iterations: u64,
}

/// How the allocation ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanStatus {
    Optimal,
    TimeLimit,
    /// The greedy baseline: feasible, no optimality claim.
    Heuristic,
}

impl PlanStatus {
    pub fn as_str(self) -> &'static str {
        match self {
            PlanStatus::Optimal => "optimal",
            PlanStatus::TimeLimit => "time_limit",
            PlanStatus::Heuristic => "heuristic",
        }
    }
}

/// One vehicle's share of the plan.
#[derive(Debug, Clone, PartialEq)]
pub struct VehiclePlan {
    /// Waypoint indices in visiting order.
    pub waypoints: Vec<usize>,
    /// Arrival time at each waypoint, from the mission start, with delays and loiters.
    pub arrivals: Vec<f64>,
    /// Completion time from the mission start: start delay + travel + loiters.
    pub finish_time: f64,
    /// Length of `path` divided by the speed (the straight-line estimate, no waiting).
    pub travel_time: f64,
    /// Time the vehicle waits before it starts (timing constraints).
    pub start_delay: f64,
    /// Time waited at each waypoint after arriving, in visiting order.
    pub loiter: Vec<f64>,
    /// The flown polyline: start, zone corners, waypoints (and back to start if asked); empty
    /// when the vehicle has no waypoint.
    pub path: Vec<Point>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlanStats {
    /// Columns enumerated (exact engine).
    pub columns: usize,
    pub geometry_ms: f64,
    pub cost_ms: f64,
    pub solve_ms: f64,
    pub total_ms: f64,
    /// Relative MIP gap at termination (MILP only).
    pub gap: Option<f64>,
    /// A valid lower bound of J (see `bound`; the exact MILP's own bound when it ran).
    pub lower_bound: Option<f64>,
    /// The exact engine's column-count estimate (when the engine choice needed it).
    pub estimated_columns: Option<f64>,
    /// How the large-scale search went (when it ran).
    pub search: Option<SearchStats>,
}

/// Statistics of the large-scale search.
#[derive(Debug, Clone, PartialEq)]
pub struct SearchStats {
    pub iterations: u64,
    /// Distinct routes in the pool at the end.
    pub pool_columns: usize,
    /// Set-partitioning solves over the pool, and how much they lowered J in all.
    pub polishes: usize,
    pub polish_gain: f64,
    pub stop: lns::Stop,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The engine that allocated.
    pub method: Engine,
    /// The method asked for.
    pub requested: Method,
    /// Why `auto` chose `method` (or why a requested engine was replaced).
    pub engine_reason: Option<String>,
    pub status: PlanStatus,
    /// J = max finish + alpha / N_V * sum of finish times.
    pub objective: f64,
    /// The largest finish time.
    pub mission_time: f64,
    /// One entry per scenario vehicle, in scenario order.
    pub vehicles: Vec<VehiclePlan>,
    pub stats: PlanStats,
    /// Trajectories, detailed times, conflicts and loop A (when `[planner]` asks for them).
    pub detail: Option<detail::DetailReport>,
}

/// Why a scenario cannot be planned. Entries are named by their scenario ids.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    #[error("vehicle '{vehicle}': start lies inside no-fly zone '{zone}'")]
    StartInZone { vehicle: String, zone: String },
    #[error("vehicle '{vehicle}': start lies within the clearance margin ({margin} m) of no-fly zone '{zone}'")]
    StartInMargin {
        vehicle: String,
        zone: String,
        margin: f64,
    },
    #[error("waypoint '{waypoint}': lies inside no-fly zone '{zone}'")]
    WaypointInZone { waypoint: String, zone: String },
    #[error("waypoint '{waypoint}': lies within the clearance margin ({margin} m) of no-fly zone '{zone}'")]
    WaypointInMargin {
        waypoint: String,
        zone: String,
        margin: f64,
    },
    #[error("waypoint '{waypoint}': no vehicle is capable of serving it")]
    NoCapableVehicle { waypoint: String },
    #[error(
        "waypoint '{waypoint}': unreachable from every capable vehicle (enclosed by no-fly zones)"
    )]
    Unreachable { waypoint: String },
    #[error("vehicle '{vehicle}': {count} candidate waypoints, more than the {max} the exact engine supports (use method = \"auto\" or \"lns\")")]
    TooManyCandidates {
        vehicle: String,
        count: usize,
        max: usize,
    },
    #[error("the exact engine would need {} columns, more than max_columns = {max} (about {} MB at most): use method = \"auto\" or \"lns\", a smaller n_max or a t_max, or raise max_columns", fmt_count(*estimate), (*estimate * estimate::BYTES_PER_COLUMN / 1e6).round())]
    TooManyColumns { estimate: f64, max: usize },
    #[error("no feasible allocation: {reason}")]
    Infeasible { reason: String },
    #[error("{constraint}: '{waypoint}' is not a waypoint of the scenario")]
    TimingUnknownWaypoint {
        constraint: String,
        waypoint: String,
    },
    #[error("timing cannot be met: {}; {reason}", constraints.join(", "))]
    TimingInfeasible {
        /// Labels of the constraints involved (a minimal set that is infeasible together).
        constraints: Vec<String>,
        reason: String,
    },
    #[error("given routes: {reason}")]
    GivenRoutes { reason: String },
    #[error("time limit must be a positive number of seconds, got {0}")]
    BadTimeLimit(f64),
    #[error("MILP solver failed: {0}")]
    Solver(String),
    /// A defect, never an input error: a leg of a chosen route has a length but its polyline
    /// cannot be followed in the shortest-path table.
    #[error("vehicle '{vehicle}': no path from {from} to {to} in the shortest-path table (a defect: please report it)")]
    NoPath {
        vehicle: String,
        from: String,
        to: String,
    },
}

impl PlanError {
    /// True when the scenario itself is at fault (as opposed to the solver).
    pub fn is_input_error(&self) -> bool {
        !matches!(self, PlanError::Solver(_) | PlanError::NoPath { .. })
    }
}

/// J = max_p t_p + alpha / N_V * sum_p t_p.
pub fn objective(finish_times: &[f64], alpha: f64) -> f64 {
    if finish_times.is_empty() {
        return 0.0;
    }
    let max = finish_times.iter().copied().fold(0.0, f64::max);
    max + alpha / finish_times.len() as f64 * finish_times.iter().sum::<f64>()
}

/// Share of `time_limit_s` the engines may use when the detailed stage follows (it gets the
/// rest; its trajectory solves are not interrupted).
pub const ENGINE_SHARE_WITH_DETAIL: f64 = 0.8;

/// What a plan starts from.
#[derive(Debug, Clone, Copy)]
pub enum Start<'r> {
    /// The engine the options' method picks (`auto`: exact when its columns fit the budget).
    Method(PlanOptions),
    /// Repairs an existing allocation (for replanning): starts from the routes (waypoint
    /// indices in visiting order, one route per scenario vehicle; waypoints in no route are
    /// the open ones), inserts the open waypoints by regret-2 insertion, then runs the
    /// large-scale search and its pooled set-partitioning polish (`[planner] seed`,
    /// `iterations`, `stall_iterations`, `pool_size` and `polish` apply; with
    /// `iterations = Some(0)` and `polish = false` it only inserts and improves each route
    /// locally). The result may move any waypoint: the given routes are the start, not a
    /// constraint. They must be valid for the scenario (see [`PlanError::GivenRoutes`]).
    Repair(&'r [Vec<usize>]),
    /// Given routes (one per scenario vehicle, every waypoint exactly once, within the
    /// capabilities, n_max, t_max and every_vehicle_used), only evaluated: their earliest
    /// schedule under the timing constraints, polylines, statistics and (when `[planner]`
    /// asks) the detailed stage. The plan's engine is [`Engine::Given`], its status
    /// `heuristic`.
    Given(&'r [Vec<usize>]),
}

/// A request for [`plan`]: what it starts from and, when the caller has them, the geometry
/// already built for the scenario, when the plan was asked for (its time limit counts from
/// then; default: when [`plan`] is called), its own time limit (default `[planner]
/// time_limit_s`) and a listener for its progress.
pub struct Request<'r> {
    start: Start<'r>,
    geometry: Option<&'r Geometry<'r>>,
    asked_at: Option<Instant>,
    time_limit_s: Option<f64>,
    progress: Option<&'r mut dyn FnMut(&Progress)>,
}

impl<'r> Request<'r> {
    /// A plan by the engine `options.method` picks.
    pub fn new(options: PlanOptions) -> Self {
        Self::from_start(Start::Method(options))
    }

    /// A repair of `routes` ([`Start::Repair`]).
    pub fn repair(routes: &'r [Vec<usize>]) -> Self {
        Self::from_start(Start::Repair(routes))
    }

    /// The plan of `routes` as given ([`Start::Given`]).
    pub fn given(routes: &'r [Vec<usize>]) -> Self {
        Self::from_start(Start::Given(routes))
    }

    fn from_start(start: Start<'r>) -> Self {
        Request {
            start,
            geometry: None,
            asked_at: None,
            time_limit_s: None,
            progress: None,
        }
    }

    /// Plans on `geometry`, already built for the same scenario ([`geometry`]).
    pub fn on(mut self, geometry: &'r Geometry<'r>) -> Self {
        self.geometry = Some(geometry);
        self
    }

    /// The plan was asked for at `at`: its time limit counts from then.
    pub fn asked_at(mut self, at: Instant) -> Self {
        self.asked_at = Some(at);
        self
    }

    /// The plan's time limit in seconds, instead of `[planner] time_limit_s` (must be
    /// positive: [`PlanError::BadTimeLimit`]).
    pub fn within(mut self, time_limit_s: f64) -> Self {
        self.time_limit_s = Some(time_limit_s);
        self
    }

    /// `progress` hears what the engine is doing now and then.
    pub fn progress(mut self, progress: &'r mut dyn FnMut(&Progress)) -> Self {
        self.progress = Some(progress);
        self
    }
}

/// Plans a scenario: shortest paths (or the request's geometry), the engine the request
/// starts from, timing, polylines, and (when `[planner]` asks for them) detailed
/// trajectories, deconfliction and loop A.
///
/// ```
/// use std::path::Path;
/// use mavfleet::io::scenario_file;
/// use mavfleet::plan::{plan, CostMethod, Method, PlanOptions, Request};
///
/// let text = r#"
/// [planner]
/// alpha = 0.1
/// trajectories = false
/// [[vehicle]]
/// id = "uav1"
/// start = [0.0, 0.0]
/// speed = 10.0
/// [[vehicle]]
/// id = "uav2"
/// start = [0.0, 100.0]
/// speed = 10.0
/// [[waypoint]]
/// id = "a"
/// pos = [100.0, 0.0]
/// [[waypoint]]
/// id = "b"
/// pos = [100.0, 100.0]
/// "#;
/// let scenario = scenario_file::place::<scenario_file::Placed>(scenario_file::Source::text(text, Path::new("two.toml"))).unwrap().scenario;
/// let options = PlanOptions { method: Method::Exact, costs: CostMethod::Dp };
/// let p = plan(&scenario, Request::new(options)).unwrap();
/// // Each vehicle flies the target in front of it: 100 m at 10 m/s.
/// assert_eq!(p.vehicles[0].waypoints, vec![0]);
/// assert_eq!(p.vehicles[1].waypoints, vec![1]);
/// assert!((p.mission_time - 10.0).abs() < 1e-6);
/// ```
pub fn plan(scenario: &Scenario, request: Request) -> Result<Plan, PlanError> {
    let asked_at = request.asked_at.unwrap_or_else(Instant::now);
    let limit_s = request
        .time_limit_s
        .unwrap_or(scenario.planner.time_limit_s);
    if limit_s.is_nan() || limit_s <= 0.0 {
        return Err(PlanError::BadTimeLimit(limit_s));
    }
    let mut quiet = |_: &Progress| {};
    let progress = request.progress.unwrap_or(&mut quiet);
    match request.geometry {
        Some(g) => run(scenario, g, asked_at, request.start, limit_s, progress),
        None => {
            let g = geometry(scenario, None)?;
            run(scenario, &g, asked_at, request.start, limit_s, progress)
        }
    }
}

/// The stages of [`plan`] on built geometry; `started` is when the plan was asked for.
fn run(
    scenario: &Scenario,
    g: &Geometry,
    started: Instant,
    request: Start,
    limit_s: f64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Plan, PlanError> {
    let p = &scenario.planner;
    let budget = Budget::new(started, limit_s);
    let (obstacles, times) = (&g.obstacles, &g.times);
    check_servable(scenario, times)?;
    let rows = timing::rows(scenario)?;
    if let Some(cycle) = timing::contradictions(&rows, scenario.waypoints.len()) {
        return Err(PlanError::TimingInfeasible {
            constraints: allocate::labels(&rows, &cycle),
            reason: "they contradict each other whatever the allocation (their gaps form a cycle that cannot hold)".into(),
        });
    }
    let geometry_ms = ms(started);
    let engine_budget = match p.detail {
        Some(_) => budget.share(ENGINE_SHARE_WITH_DETAIL),
        None => budget,
    };

    let cost_started = Instant::now();
    let (choice, requested, given) = start_of(scenario, times, request)?;
    let cost_ms = ms(cost_started);
    progress(&Progress {
        engine: choice.engine,
        best: None,
        iterations: 0,
    });

    let solve_started = Instant::now();
    let mut ctx = Context {
        scenario,
        times,
        columns: &choice.columns,
        rows: &rows,
        budget: engine_budget,
        requested,
    };
    let lower = bound::lower_bound(times, p.alpha);
    let (allocated, search) = match (choice.engine, given) {
        (Engine::Given, Some(routes)) => (ctx.allocation_of(routes, PlanStatus::Heuristic)?, None),
        (Engine::Lns, start) => engine::run_search(&ctx, lower, start, progress)?,
        (engine, _) => (ctx.allocate(engine, &[])?, None),
    };
    let solve_ms = ms(solve_started);
    let mut plan = ctx.to_plan(choice.engine, &allocated)?;
    if let Some(config) = &p.detail {
        let estimates: Vec<f64> = allocated.routes.iter().map(|c| c.cost).collect();
        let input = detail::DetailInput {
            scenario,
            obstacles,
            rows: &rows,
            config,
            dt: detail::time_step(config, &estimates),
        };
        // Loop A's re-solves may use what is left of the whole budget.
        ctx.budget = budget;
        plan = loop_a::run(&ctx, &input, choice.engine, &allocated, plan)?;
    }
    plan.engine_reason = choice.reason;
    let proven = match (allocated.gap, allocated.milp_objective) {
        // The MILP's own bound (its optimum within the gap) is valid when every column of the
        // problem was in it: columns keep one order per set, which is exact without timing.
        (Some(gap), Some(obj)) if rows.is_empty() => Some(obj - gap * obj.abs().max(1.0)),
        _ => None,
    };
    plan.stats = PlanStats {
        columns: choice.columns.len(),
        geometry_ms,
        cost_ms,
        solve_ms,
        total_ms: ms(started),
        gap: allocated.gap,
        lower_bound: Some(proven.map_or(lower, |b| b.max(lower))),
        estimated_columns: choice.estimate,
        search,
    };
    Ok(plan)
}

/// The engine a request runs, the method it reports as asked for, and the routes it starts
/// from (checked against the scenario).
type Chosen<'r> = (engine::EngineChoice, Method, Option<&'r [Vec<usize>]>);

/// [`Chosen`] of a request's start.
fn start_of<'r>(
    scenario: &Scenario,
    times: &Times,
    request: Start<'r>,
) -> Result<Chosen<'r>, PlanError> {
    Ok(match request {
        Start::Method(options) => (
            engine::choose_engine(times, scenario, &options)?,
            options.method,
            None,
        ),
        Start::Repair(routes) => {
            engine::check_routes(scenario, times, routes, false)?;
            let why =
                "repair: the given routes, open waypoints inserted by regret, then the search";
            (
                engine::EngineChoice::given(Engine::Lns, why),
                Method::Lns,
                Some(routes),
            )
        }
        Start::Given(routes) => {
            engine::check_routes(scenario, times, routes, true)?;
            let why = "the given routes, evaluated";
            (
                engine::EngineChoice::given(Engine::Given, why),
                scenario.planner.method,
                Some(routes),
            )
        }
    })
}

/// Every waypoint has a capable vehicle that can reach it.
fn check_servable(scenario: &Scenario, times: &Times) -> Result<(), PlanError> {
    let nv = scenario.vehicles.len();
    for (w, wp) in scenario.waypoints.iter().enumerate() {
        let capable: Vec<usize> = (0..nv).filter(|&v| times.can_serve(v, w)).collect();
        if capable.is_empty() {
            return Err(PlanError::NoCapableVehicle {
                waypoint: wp.id.clone(),
            });
        }
        if !capable.iter().any(|&v| times.from_start(v, w).is_finite()) {
            return Err(PlanError::Unreachable {
                waypoint: wp.id.clone(),
            });
        }
    }
    Ok(())
}

/// A count for messages: exact below a million, else in scientific notation.
pub(crate) fn fmt_count(x: f64) -> String {
    if !x.is_finite() {
        "more than 1e308".to_owned()
    } else if x < 1e6 {
        format!("{x:.0}")
    } else {
        format!("{x:.2e}")
    }
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}
