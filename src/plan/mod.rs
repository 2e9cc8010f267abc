//! The planning pipeline: obstacles and shortest paths, then one of three engines (the exact
//! subset columns + MILP, the large-scale search, or the greedy baseline; `auto` picks exact
//! when its columns fit the budget), and the flown polylines; then the detailed stage.
//! Pure and synchronous: `plan(&Scenario, &PlanOptions) -> Result<Plan, PlanError>`, bounded
//! by `[planner] time_limit_s` as a whole.

pub mod alloc;
mod allocate;
pub mod bound;
pub mod budget;
pub mod corridor;
pub mod costs;
pub mod detail;
mod diagnose;
mod engine;
pub mod estimate;
pub mod greedy;
pub mod lns;
pub mod matching;
pub mod replan;
pub mod timing;
pub mod trajectory;

use std::time::Instant;

use rayon::prelude::*;

use crate::geometry::{ObstacleSet, PathTable, Point, PointClass};
pub use crate::scenario::Method;
use crate::scenario::Scenario;
pub use alloc::SolveStatus;
use allocate::Context;
use budget::Budget;
pub use costs::{Column, CostLimits, CostMethod, VehicleTimes};
pub use estimate::ColumnEstimate;

/// The engine that allocated a plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Engine {
    Exact,
    Lns,
    Greedy,
    /// Routes given by the caller, only evaluated ([`from_routes`]).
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

/// Travel times between the scenario's key points for every vehicle, with capabilities.
pub struct Times<'a> {
    scenario: &'a Scenario,
    table: PathTable,
    pub return_to_start: bool,
}

impl<'a> Times<'a> {
    /// Keys are vehicle starts (0..N_V) then waypoints; `previous` (a table and the obstacles
    /// it was built over) is reused where the keys and the obstacles are the same.
    fn new(
        scenario: &'a Scenario,
        obstacles: &ObstacleSet,
        previous: Option<(&PathTable, &ObstacleSet)>,
    ) -> Self {
        let keys: Vec<Point> = scenario
            .vehicles
            .iter()
            .map(|v| v.start)
            .chain(scenario.waypoints.iter().map(|w| w.pos))
            .collect();
        let table = match previous {
            Some((table, was)) => PathTable::build_reusing(obstacles, &keys, table, was),
            None => PathTable::build(obstacles, &keys),
        };
        Self {
            scenario,
            table,
            return_to_start: scenario.planner.return_to_start,
        }
    }

    pub fn vehicles(&self) -> usize {
        self.scenario.vehicles.len()
    }

    pub fn waypoints(&self) -> usize {
        self.scenario.waypoints.len()
    }

    fn wkey(&self, w: usize) -> usize {
        self.vehicles() + w
    }

    fn speed(&self, v: usize) -> f64 {
        self.scenario.vehicles[v].speed
    }

    pub fn can_serve(&self, v: usize, w: usize) -> bool {
        self.scenario.vehicles[v].can_serve(&self.scenario.waypoints[w])
    }

    pub fn from_start(&self, v: usize, w: usize) -> f64 {
        self.table.length(v, self.wkey(w)) / self.speed(v)
    }

    pub fn between(&self, v: usize, a: usize, b: usize) -> f64 {
        self.table.length(self.wkey(a), self.wkey(b)) / self.speed(v)
    }

    pub fn back(&self, v: usize, w: usize) -> f64 {
        self.table.length(self.wkey(w), v) / self.speed(v)
    }

    /// The fastest capable vehicle's time from its start to waypoint w (and back with
    /// return_to_start); infinite when no capable vehicle reaches it.
    pub fn fastest_trip(&self, w: usize) -> f64 {
        (0..self.vehicles())
            .filter(|&v| self.can_serve(v, w))
            .map(|v| {
                let go = self.from_start(v, w);
                if self.return_to_start {
                    go + self.back(v, w)
                } else {
                    go
                }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Shortest path length between key points: vehicle starts 0..N_V, then waypoints.
    pub fn key_length(&self, a: usize, b: usize) -> f64 {
        self.table.length(a, b)
    }

    /// Waypoints vehicle v can serve and reach.
    fn candidates(&self, v: usize) -> Vec<usize> {
        (0..self.waypoints())
            .filter(|&w| self.can_serve(v, w) && self.from_start(v, w).is_finite())
            .collect()
    }

    /// The travel-time tables for vehicle v over `candidates`.
    pub fn vehicle_times<'c>(&self, v: usize, candidates: &'c [usize]) -> VehicleTimes<'c> {
        let m = candidates.len();
        let mut between = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                between[i * m + j] = self.between(v, candidates[i], candidates[j]);
            }
        }
        VehicleTimes {
            vehicle: v,
            candidates,
            from_start: candidates.iter().map(|&w| self.from_start(v, w)).collect(),
            between,
            to_start: self
                .return_to_start
                .then(|| candidates.iter().map(|&w| self.back(v, w)).collect()),
        }
    }

    /// The column for vehicle v flying `order` (waypoint indices).
    pub fn column(&self, v: usize, order: &[usize]) -> Column {
        let positions: Vec<usize> = (0..order.len()).collect();
        self.vehicle_times(v, order).column(&positions)
    }

    /// The flown polyline for vehicle v visiting `order`: every leg's shortest path, or
    /// [`PlanError::NoPath`] for a leg whose table has a length but no polyline (a defect of
    /// the table: a leg is never left out, or its target would be missing from the mission).
    fn polyline(&self, v: usize, order: &[usize]) -> Result<Vec<Point>, PlanError> {
        if order.is_empty() {
            return Ok(Vec::new());
        }
        let mut keys = vec![v];
        keys.extend(order.iter().map(|&w| self.wkey(w)));
        if self.return_to_start {
            keys.push(v);
        }
        let mut points = vec![self.table.nodes_point(v)];
        for leg in keys.windows(2) {
            let p = self.table.path(leg[0], leg[1]).ok_or_else(|| {
                let name = |key: usize| match key.checked_sub(self.vehicles()) {
                    Some(w) => self.scenario.waypoints[w].id.clone(),
                    None => format!("the start of {}", self.scenario.vehicles[key].id),
                };
                PlanError::NoPath {
                    vehicle: self.scenario.vehicles[v].id.clone(),
                    from: name(leg[0]),
                    to: name(leg[1]),
                }
            })?;
            points.extend_from_slice(&p.points[1..]);
        }
        Ok(points)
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

/// Checks that every start and waypoint is outside the no-fly region.
fn check_positions(scenario: &Scenario, obstacles: &ObstacleSet) -> Result<(), PlanError> {
    let zone = |i: usize| scenario.zones[i].id.clone();
    let margin = scenario.planner.margin;
    for v in &scenario.vehicles {
        match obstacles.classify(v.start) {
            PointClass::Free => {}
            PointClass::InZone(z) => {
                return Err(PlanError::StartInZone {
                    vehicle: v.id.clone(),
                    zone: zone(z),
                })
            }
            PointClass::InMargin(z) => {
                return Err(PlanError::StartInMargin {
                    vehicle: v.id.clone(),
                    zone: zone(z),
                    margin,
                })
            }
        }
    }
    for w in &scenario.waypoints {
        match obstacles.classify(w.pos) {
            PointClass::Free => {}
            PointClass::InZone(z) => {
                return Err(PlanError::WaypointInZone {
                    waypoint: w.id.clone(),
                    zone: zone(z),
                })
            }
            PointClass::InMargin(z) => {
                return Err(PlanError::WaypointInMargin {
                    waypoint: w.id.clone(),
                    zone: zone(z),
                    margin,
                })
            }
        }
    }
    Ok(())
}

/// The shortest legal polyline from `a` to `b` around the scenario's zones (with its margin),
/// or `None` when one of them is enclosed.
pub fn shortest_path(scenario: &Scenario, a: Point, b: Point) -> Option<Vec<Point>> {
    let table = PathTable::build(&obstacles(scenario), &[a, b]);
    table.path(0, 1).map(|p| p.points)
}

/// The shortest path visiting `points` in order (the first point once, each leg around the
/// zones), or `None` when a leg has no path.
pub fn path_through(scenario: &Scenario, points: &[Point]) -> Option<Vec<Point>> {
    let table = PathTable::build(&obstacles(scenario), points);
    let mut path = points.first().copied().into_iter().collect::<Vec<_>>();
    for k in 1..points.len() {
        let leg = table.path(k - 1, k)?.points;
        path.extend(leg.into_iter().skip(1));
    }
    Some(path)
}

/// The obstacle set a scenario's paths avoid (its zones inflated by the margin).
pub fn obstacles(scenario: &Scenario) -> ObstacleSet {
    obstacles_of(scenario, &scenario.zones)
}

/// The obstacle set of `zones` with the scenario's margin, arc step and operating area.
pub fn obstacles_of(scenario: &Scenario, zones: &[crate::scenario::Zone]) -> ObstacleSet {
    ObstacleSet::new(
        zones.iter().map(|z| z.polygon.clone()).collect(),
        scenario.planner.margin,
        scenario.planner.arc_step_deg.to_radians(),
    )
    .with_area(scenario.area.clone())
}

/// Every feasible column of every vehicle.
pub fn estimate_costs(
    times: &Times,
    scenario: &Scenario,
    method: CostMethod,
) -> Result<Vec<Column>, PlanError> {
    estimate_costs_within(times, scenario, method, usize::MAX)
}

/// Every feasible column of every vehicle, or [`PlanError::TooManyColumns`] as soon as the
/// enumeration passes `max_columns` subsets (so its memory stays bounded by the budget).
pub fn estimate_costs_within(
    times: &Times,
    scenario: &Scenario,
    method: CostMethod,
    max_columns: usize,
) -> Result<Vec<Column>, PlanError> {
    let nv = scenario.vehicles.len();
    let candidates: Vec<Vec<usize>> = (0..nv).map(|v| times.candidates(v)).collect();
    for (v, c) in candidates.iter().enumerate() {
        if c.len() > costs::MAX_CANDIDATES {
            return Err(PlanError::TooManyCandidates {
                vehicle: scenario.vehicles[v].id.clone(),
                count: c.len(),
                max: costs::MAX_CANDIDATES,
            });
        }
    }
    let limits = CostLimits {
        n_max: scenario.planner.n_max.unwrap_or(scenario.waypoints.len()),
        t_max: scenario.planner.t_max,
    };
    let budget = costs::StateBudget::new(max_columns);
    let per_vehicle: Result<Vec<Vec<Column>>, costs::BudgetExceeded> = (0..nv)
        .into_par_iter()
        .map(|v| {
            costs::estimate_within(
                &times.vehicle_times(v, &candidates[v]),
                limits,
                method,
                &budget,
            )
        })
        .collect();
    match per_vehicle {
        Ok(columns) => Ok(columns.into_iter().flatten().collect()),
        Err(costs::BudgetExceeded) => Err(PlanError::TooManyColumns {
            estimate: estimate::estimate(times, limits.n_max, limits.t_max).total,
            max: max_columns,
        }),
    }
}

/// Obstacles, position checks and the travel-time tables of a scenario (for benchmarks that
/// time the cost estimation alone).
pub fn cost_tables(scenario: &Scenario) -> Result<Times<'_>, PlanError> {
    geometry(scenario).map(|g| g.times)
}

/// What every plan of a scenario starts from: its obstacles (the zones inflated by the margin)
/// and the shortest-path tables between its key points, with the positions checked. Built once
/// and shared by a replan's tiers and the plan of the routes they choose.
pub struct Geometry<'a> {
    pub obstacles: ObstacleSet,
    pub times: Times<'a>,
}

pub fn geometry(scenario: &Scenario) -> Result<Geometry<'_>, PlanError> {
    geometry_reusing(scenario, None)
}

/// What a later plan may reuse of a geometry: its obstacles and shortest-path table, owned
/// (a replan keeps the last plan's; [`geometry_reusing`]).
#[derive(Debug, Clone)]
pub struct GeometryCache {
    obstacles: ObstacleSet,
    table: PathTable,
}

impl Geometry<'_> {
    pub fn into_cache(self) -> GeometryCache {
        GeometryCache {
            obstacles: self.obstacles,
            table: self.times.table,
        }
    }
}

/// [`geometry`], reusing `cache` (`PathTable::build_reusing`): the visibility between points
/// both problems hold, away from any zone that changed, and with the same zones the paths
/// between them, are not searched again (a replan where the vehicles moved, a few targets
/// came or went or a zone changed costs what changed, not the whole table).
pub fn geometry_reusing<'a>(
    scenario: &'a Scenario,
    cache: Option<&GeometryCache>,
) -> Result<Geometry<'a>, PlanError> {
    let obstacles = obstacles(scenario);
    check_positions(scenario, &obstacles)?;
    let previous = cache.map(|c| (&c.table, &c.obstacles));
    let times = Times::new(scenario, &obstacles, previous);
    Ok(Geometry { obstacles, times })
}

/// Plans a scenario: shortest paths, the engine (exact columns + MILP, the large-scale search
/// or greedy), timing, polylines, and (when `[planner]` asks for them) detailed trajectories,
/// deconfliction and loop A.
///
/// ```
/// use std::path::Path;
/// use mavfleet::io::scenario_file;
/// use mavfleet::plan::{plan, CostMethod, Method, PlanOptions};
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
/// let p = plan(&scenario, &options).unwrap();
/// // Each vehicle flies the target in front of it: 100 m at 10 m/s.
/// assert_eq!(p.vehicles[0].waypoints, vec![0]);
/// assert_eq!(p.vehicles[1].waypoints, vec![1]);
/// assert!((p.mission_time - 10.0).abs() < 1e-6);
/// ```
pub fn plan(scenario: &Scenario, options: &PlanOptions) -> Result<Plan, PlanError> {
    plan_with_progress(scenario, options, &mut |_| {})
}

/// [`plan`] on geometry already built for `scenario` (by [`geometry`] or
/// [`geometry_reusing`]); `started` is when the plan was asked for (its time limit counts
/// from then).
pub fn plan_in(
    scenario: &Scenario,
    geometry: &Geometry,
    options: &PlanOptions,
    started: Instant,
) -> Result<Plan, PlanError> {
    let limit = scenario.planner.time_limit_s;
    run_in(
        scenario,
        geometry,
        started,
        Request::Engine(options),
        limit,
        &mut |_| {},
    )
}

/// Share of `time_limit_s` the engines may use when the detailed stage follows (it gets the
/// rest; its trajectory solves are not interrupted).
pub const ENGINE_SHARE_WITH_DETAIL: f64 = 0.8;

/// [`plan`], telling `progress` what the engine is doing now and then.
pub fn plan_with_progress(
    scenario: &Scenario,
    options: &PlanOptions,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Plan, PlanError> {
    let limit = scenario.planner.time_limit_s;
    run(scenario, Request::Engine(options), limit, progress)
}

/// Repairs an existing allocation within `time_limit_s` (for replanning): starts from
/// `routes` (waypoint indices in visiting order, one route per scenario vehicle; waypoints
/// in no route are the open ones), inserts the open waypoints by regret-2 insertion, then
/// runs the large-scale search and its pooled set-partitioning polish as `plan` does
/// (`[planner] seed`, `iterations`, `stall_iterations`, `pool_size` and `polish` apply; with
/// `iterations = Some(0)` and `polish = false` it only inserts and improves each route
/// locally). The result may move any waypoint: the given routes are the start, not a
/// constraint. Given routes must be valid for the scenario (see [`PlanError::GivenRoutes`]).
pub fn repair(
    scenario: &Scenario,
    routes: &[Vec<usize>],
    time_limit_s: f64,
) -> Result<Plan, PlanError> {
    if time_limit_s.is_nan() || time_limit_s <= 0.0 {
        return Err(PlanError::BadTimeLimit(time_limit_s));
    }
    run(scenario, Request::Repair(routes), time_limit_s, &mut |_| {})
}

/// The plan of given routes (one per scenario vehicle, every waypoint exactly once, within
/// the capabilities, n_max, t_max and every_vehicle_used): their earliest schedule under the
/// timing constraints, polylines, statistics and (when `[planner]` asks) the detailed stage.
/// Its engine is [`Engine::Given`] and its status `heuristic`.
pub fn from_routes(scenario: &Scenario, routes: &[Vec<usize>]) -> Result<Plan, PlanError> {
    let limit = scenario.planner.time_limit_s;
    run(scenario, Request::Given(routes), limit, &mut |_| {})
}

/// [`from_routes`] on geometry already built for `scenario` (by [`geometry`]).
pub fn from_routes_in(
    scenario: &Scenario,
    geometry: &Geometry,
    routes: &[Vec<usize>],
) -> Result<Plan, PlanError> {
    let limit = scenario.planner.time_limit_s;
    let started = Instant::now();
    run_in(
        scenario,
        geometry,
        started,
        Request::Given(routes),
        limit,
        &mut |_| {},
    )
}

/// What a plan starts from.
#[derive(Clone, Copy)]
enum Request<'r> {
    /// The engine the options' method picks.
    Engine(&'r PlanOptions),
    /// Given routes, repaired and improved by the search.
    Repair(&'r [Vec<usize>]),
    /// Given routes, only evaluated.
    Given(&'r [Vec<usize>]),
}

/// The pipeline behind [`plan_with_progress`], [`repair`] and [`from_routes`].
fn run(
    scenario: &Scenario,
    request: Request,
    limit_s: f64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Plan, PlanError> {
    let started = Instant::now();
    let g = geometry(scenario)?;
    run_in(scenario, &g, started, request, limit_s, progress)
}

/// [`run`] on built geometry; `started` is when the plan was asked for.
fn run_in(
    scenario: &Scenario,
    g: &Geometry,
    started: Instant,
    request: Request,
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
        plan = allocate::loop_a(&ctx, &input, choice.engine, &allocated, plan)?;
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
type Start<'r> = (engine::EngineChoice, Method, Option<&'r [Vec<usize>]>);

/// [`Start`] of a request.
fn start_of<'r>(
    scenario: &Scenario,
    times: &Times,
    request: Request<'r>,
) -> Result<Start<'r>, PlanError> {
    Ok(match request {
        Request::Engine(options) => (
            engine::choose_engine(times, scenario, options)?,
            options.method,
            None,
        ),
        Request::Repair(routes) => {
            engine::check_routes(scenario, times, routes, false)?;
            let why =
                "repair: the given routes, open waypoints inserted by regret, then the search";
            (
                engine::EngineChoice::given(Engine::Lns, why),
                Method::Lns,
                Some(routes),
            )
        }
        Request::Given(routes) => {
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
pub fn fmt_count(x: f64) -> String {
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
