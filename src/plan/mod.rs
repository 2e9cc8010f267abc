//! The planning pipeline: obstacles and shortest paths, cost estimation per vehicle (in
//! parallel), then allocation by the MILP or by the greedy baseline, and the flown polylines.
//! Pure and synchronous: `plan(&Scenario, &PlanOptions) -> Result<Plan, PlanError>`.

pub mod alloc;
pub mod corridor;
pub mod costs;
pub mod detail;
mod diagnose;
pub mod greedy;
pub mod timing;
pub mod trajectory;

use std::time::Instant;

use rayon::prelude::*;

use crate::geometry::{ObstacleSet, PathTable, Point, PointClass};
use crate::scenario::Scenario;
pub use alloc::SolveStatus;
pub use costs::{Column, CostLimits, CostMethod, VehicleTimes};

/// Which allocator chooses the sequences.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    Milp,
    Greedy,
}

impl Method {
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Milp => "milp",
            Method::Greedy => "greedy",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlanOptions {
    pub method: Method,
    pub costs: CostMethod,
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

#[derive(Debug, Clone, PartialEq)]
pub struct PlanStats {
    pub columns: usize,
    pub geometry_ms: f64,
    pub cost_ms: f64,
    pub solve_ms: f64,
    pub total_ms: f64,
    /// Relative MIP gap at termination (MILP only).
    pub gap: Option<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub method: Method,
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
    #[error("vehicle '{vehicle}': {count} candidate waypoints, more than the {max} one vehicle's cost estimation supports")]
    TooManyCandidates {
        vehicle: String,
        count: usize,
        max: usize,
    },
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
    #[error("MILP solver failed: {0}")]
    Solver(String),
}

impl PlanError {
    /// True when the scenario itself is at fault (as opposed to the solver).
    pub fn is_input_error(&self) -> bool {
        !matches!(self, PlanError::Solver(_))
    }
}

/// Travel times between the scenario's key points for every vehicle, with capabilities.
pub struct Times<'a> {
    scenario: &'a Scenario,
    table: PathTable,
    pub return_to_start: bool,
}

impl<'a> Times<'a> {
    /// Keys are vehicle starts (0..N_V) then waypoints.
    fn new(scenario: &'a Scenario, obstacles: &ObstacleSet) -> Self {
        let keys: Vec<Point> = scenario
            .vehicles
            .iter()
            .map(|v| v.start)
            .chain(scenario.waypoints.iter().map(|w| w.pos))
            .collect();
        Self {
            scenario,
            table: PathTable::build(obstacles, &keys),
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

    /// The flown polyline for vehicle v visiting `order`.
    fn polyline(&self, v: usize, order: &[usize]) -> Vec<Point> {
        if order.is_empty() {
            return Vec::new();
        }
        let mut keys = vec![v];
        keys.extend(order.iter().map(|&w| self.wkey(w)));
        if self.return_to_start {
            keys.push(v);
        }
        let mut points = vec![self.table.nodes_point(v)];
        for leg in keys.windows(2) {
            // Every leg of a chosen order has a finite length, so a path exists.
            if let Some(p) = self.table.path(leg[0], leg[1]) {
                points.extend_from_slice(&p.points[1..]);
            }
        }
        points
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

/// The obstacle set a scenario's paths avoid (its zones inflated by the margin).
pub fn obstacles(scenario: &Scenario) -> ObstacleSet {
    ObstacleSet::new(
        scenario.zones.iter().map(|z| z.polygon.clone()).collect(),
        scenario.planner.margin,
        scenario.planner.arc_step_deg.to_radians(),
    )
    .with_area(scenario.area.clone())
}

/// Every feasible column of every vehicle, and the time it took.
pub fn estimate_costs(
    times: &Times,
    scenario: &Scenario,
    method: CostMethod,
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
    let per_vehicle: Vec<Vec<Column>> = (0..nv)
        .into_par_iter()
        .map(|v| costs::estimate(&times.vehicle_times(v, &candidates[v]), limits, method))
        .collect();
    Ok(per_vehicle.into_iter().flatten().collect())
}

/// Obstacles, position checks and the travel-time tables of a scenario (for benchmarks that
/// time the cost estimation alone).
pub fn cost_tables(scenario: &Scenario) -> Result<Times<'_>, PlanError> {
    let obstacles = obstacles(scenario);
    check_positions(scenario, &obstacles)?;
    Ok(Times::new(scenario, &obstacles))
}

/// Plans a scenario: shortest paths, cost estimation, allocation with timing, polylines, and
/// (when `[planner]` asks for them) detailed trajectories, deconfliction and loop A.
pub fn plan(scenario: &Scenario, options: &PlanOptions) -> Result<Plan, PlanError> {
    let started = Instant::now();
    let obstacles = obstacles(scenario);
    check_positions(scenario, &obstacles)?;
    let times = Times::new(scenario, &obstacles);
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
    let rows = timing::rows(scenario)?;
    if let Some(cycle) = timing::contradictions(&rows, scenario.waypoints.len()) {
        return Err(PlanError::TimingInfeasible {
            constraints: labels(&rows, &cycle),
            reason: "they contradict each other whatever the allocation (their gaps form a cycle that cannot hold)".into(),
        });
    }
    let geometry_ms = ms(started);

    let cost_started = Instant::now();
    let columns = if options.method == Method::Milp {
        estimate_costs(&times, scenario, options.costs)?
    } else {
        Vec::new()
    };
    let cost_ms = ms(cost_started);

    let solve_started = Instant::now();
    let ctx = Context {
        scenario,
        times: &times,
        columns: &columns,
        rows: &rows,
    };
    let allocated = ctx.allocate(options.method, &[])?;
    let solve_ms = ms(solve_started);
    let mut plan = ctx.to_plan(options.method, &allocated);
    if let Some(config) = &scenario.planner.detail {
        let estimates: Vec<f64> = allocated.routes.iter().map(|c| c.cost).collect();
        let input = detail::DetailInput {
            scenario,
            obstacles: &obstacles,
            rows: &rows,
            config,
            dt: detail::time_step(config, &estimates),
        };
        plan = loop_a(&ctx, &input, options.method, &allocated, plan)?;
    }
    plan.stats = PlanStats {
        columns: columns.len(),
        geometry_ms,
        cost_ms,
        solve_ms,
        total_ms: ms(started),
        gap: allocated.gap,
    };
    Ok(plan)
}

/// The detailed stage on the allocation, and loop A: when a detailed time is off by more than
/// the tolerance, or when the allocation's detailed times cannot meet the timing constraints,
/// the next best allocations by estimate are judged by their detailed J and the best is kept.
fn loop_a(
    ctx: &Context,
    input: &detail::DetailInput,
    method: Method,
    allocated: &Allocated,
    plan: Plan,
) -> Result<Plan, PlanError> {
    let config = input.config;
    let first = detail::evaluate(input, &plan_routes(allocated, &plan));
    let first_objective = first.as_ref().map_or(f64::INFINITY, |d| d.objective);
    let needed = match &first {
        Ok(d) => d.deviation > config.replan_tolerance,
        Err(_) => true,
    };
    let mut failure = None;
    let mut best = match first {
        Ok(d) => Some((d.objective, plan, d, 0usize)),
        Err(e) => {
            failure = Some(detail_error(e));
            None
        }
    };
    let mut candidates = 1;
    if needed && method == Method::Milp {
        let mut excluded = vec![allocated.choice.clone()];
        while candidates
            < config
                .replan_candidates
                .max(if best.is_none() { 2 } else { 1 })
        {
            let Ok(next) = ctx.allocate(Method::Milp, &excluded) else {
                break;
            };
            excluded.push(next.choice.clone());
            candidates += 1;
            let next_plan = ctx.to_plan(Method::Milp, &next);
            let Ok(d) = detail::evaluate(input, &plan_routes(&next, &next_plan)) else {
                continue;
            };
            if best.as_ref().is_none_or(|b| d.objective < b.0 - 1e-9) {
                best = Some((d.objective, next_plan, d, candidates - 1));
            }
        }
    }
    let Some((kept_objective, mut chosen, mut report, rank)) = best else {
        return Err(failure.unwrap_or_else(|| PlanError::Infeasible {
            reason: "no allocation has a detailed plan".into(),
        }));
    };
    if candidates > 1 {
        report.loop_a = Some(detail::LoopA {
            candidates,
            chosen: rank,
            improvement: first_objective
                .is_finite()
                .then_some(first_objective - kept_objective),
        });
    }
    chosen.detail = Some(report);
    Ok(chosen)
}

/// What one allocation stage needs, shared by the first solve and the re-solves of loop A.
struct Context<'a> {
    scenario: &'a Scenario,
    times: &'a Times<'a>,
    columns: &'a [Column],
    rows: &'a [timing::TimingRow],
}

/// An allocation with its earliest schedule.
struct Allocated {
    /// One route per vehicle (travel times without waiting); empty when unused.
    routes: Vec<Column>,
    /// Column index per vehicle (MILP only; `None` = empty option).
    choice: Vec<Option<usize>>,
    schedule: timing::Schedule,
    status: PlanStatus,
    gap: Option<f64>,
}

impl Context<'_> {
    /// Allocates with the MILP (excluding `exclude`) or the greedy baseline, then schedules.
    fn allocate(
        &self,
        method: Method,
        exclude: &[Vec<Option<usize>>],
    ) -> Result<Allocated, PlanError> {
        let p = &self.scenario.planner;
        let nv = self.scenario.vehicles.len();
        match method {
            Method::Milp => {
                let allocation = self.solve(self.rows, exclude)?;
                let routes = self.routes_of(&allocation.chosen);
                // The MILP met every constraint, so its allocation has a schedule; the exact one
                // is recomputed here, free of the big-M rows' round-off.
                let schedule = timing::schedule(&routes, self.rows, p.wait, &[]).map_err(|u| {
                    PlanError::Solver(format!(
                        "the MILP's allocation violates {}",
                        labels(self.rows, &u.constraints).join(", ")
                    ))
                })?;
                let status = match allocation.status {
                    SolveStatus::Optimal => PlanStatus::Optimal,
                    SolveStatus::TimeLimit => PlanStatus::TimeLimit,
                };
                Ok(Allocated {
                    routes,
                    choice: allocation.chosen,
                    schedule,
                    status,
                    gap: Some(allocation.gap),
                })
            }
            Method::Greedy => {
                let n_max = p.n_max.unwrap_or(self.scenario.waypoints.len());
                let routes =
                    greedy::allocate(self.times, n_max, p.t_max, p.alpha, p.every_vehicle_used)
                        .map_err(|left| {
                            let ids: Vec<&str> = left
                                .iter()
                                .map(|&w| self.scenario.waypoints[w].id.as_str())
                                .collect();
                            PlanError::Infeasible {
                                reason: format!(
                        "the greedy heuristic could not place waypoint(s) {} within n_max/t_max",
                        ids.join(", ")
                    ),
                            }
                        })?;
                if p.every_vehicle_used && routes.iter().any(|c| c.waypoints.is_empty()) {
                    return Err(PlanError::Infeasible {
                        reason: "the greedy heuristic left a vehicle without waypoints (every_vehicle_used)".into(),
                    });
                }
                let schedule = timing::schedule(&routes, self.rows, p.wait, &[]).map_err(|u| {
                    PlanError::TimingInfeasible {
                        constraints: labels(self.rows, &u.constraints),
                        reason: "the greedy allocation cannot meet them by waiting (the MILP may)"
                            .into(),
                    }
                })?;
                Ok(Allocated {
                    routes,
                    choice: vec![None; nv],
                    schedule,
                    status: PlanStatus::Heuristic,
                    gap: None,
                })
            }
        }
    }

    /// One MILP solve with the given timing rows; infeasibility is explained in the user's terms.
    fn solve(
        &self,
        rows: &[timing::TimingRow],
        exclude: &[Vec<Option<usize>>],
    ) -> Result<alloc::Allocation, PlanError> {
        let p = &self.scenario.planner;
        let model = alloc::AllocationModel {
            columns: self.columns,
            vehicles: self.scenario.vehicles.len(),
            waypoints: self.scenario.waypoints.len(),
            alpha: p.alpha,
            every_vehicle_used: p.every_vehicle_used,
            mip_gap: p.mip_gap,
            time_limit_s: p.time_limit_s,
            // Greedy's allocation is a valid start (and its J a valid pruning bound) unless it is
            // one of the excluded ones: then the next best is no worse than it.
            incumbent: self
                .greedy_incumbent(rows)
                .filter(|inc| !exclude.contains(&inc.choice)),
            timing: rows,
            wait: p.wait,
            min_start: &[],
            exclude,
        };
        match alloc::solve(&model) {
            Ok(a) => Ok(a),
            Err(alloc::AllocError::Solver(s)) => Err(PlanError::Solver(s)),
            Err(alloc::AllocError::Infeasible) if !exclude.is_empty() => {
                Err(PlanError::Infeasible {
                    reason: "no further allocation exists".into(),
                })
            }
            Err(alloc::AllocError::Infeasible) if rows.is_empty() => Err(PlanError::Infeasible {
                reason: diagnose::why_infeasible(self.scenario, self.times, self.columns),
            }),
            Err(alloc::AllocError::Infeasible) => Err(self.explain_timing(rows)),
        }
    }

    /// Names a minimal set of timing constraints that no allocation meets together (a deletion
    /// filter: drop each constraint whose removal keeps the model infeasible).
    fn explain_timing(&self, rows: &[timing::TimingRow]) -> PlanError {
        if let Err(e) = self.solve(&[], &[]) {
            return e;
        }
        let mut needed: Vec<usize> = (0..rows.len()).collect();
        let mut k = 0;
        while k < needed.len() {
            let trial: Vec<timing::TimingRow> = needed
                .iter()
                .enumerate()
                .filter(|&(i, _)| i != k)
                .map(|(_, &r)| rows[r].clone())
                .collect();
            if matches!(
                self.solve(&trial, &[]),
                Err(PlanError::TimingInfeasible { .. })
            ) {
                needed.remove(k);
            } else {
                k += 1;
            }
        }
        let hint = match self.scenario.planner.wait {
            crate::scenario::WaitMode::StartDelay => {
                " (with wait = \"start_delay\" a vehicle cannot wait between its waypoints; wait = \"loiter\" allows it)"
            }
            crate::scenario::WaitMode::Loiter => "",
        };
        PlanError::TimingInfeasible {
            constraints: labels(rows, &needed),
            reason: format!(
                "no allocation within the capabilities, n_max and t_max meets them together{hint}"
            ),
        }
    }

    /// One route per vehicle for a choice of columns (`None` = the empty route).
    fn routes_of(&self, choice: &[Option<usize>]) -> Vec<Column> {
        choice
            .iter()
            .enumerate()
            .map(|(v, c)| match c {
                Some(j) => self.columns[*j].clone(),
                None => self.times.column(v, &[]),
            })
            .collect()
    }

    /// The greedy allocation as a MILP start, when it meets every constraint.
    fn greedy_incumbent(&self, rows: &[timing::TimingRow]) -> Option<alloc::Incumbent> {
        let p = &self.scenario.planner;
        let choice = greedy_incumbent(self.times, self.scenario, self.columns)?;
        let routes = self.routes_of(&choice);
        let schedule = timing::schedule(&routes, rows, p.wait, &[]).ok()?;
        Some(alloc::Incumbent {
            objective: objective(&schedule.finish, p.alpha),
            choice,
            schedule,
        })
    }

    /// The plan of an allocation (statistics left empty for the caller).
    fn to_plan(&self, method: Method, a: &Allocated) -> Plan {
        let s = &a.schedule;
        let vehicles: Vec<VehiclePlan> = a
            .routes
            .iter()
            .enumerate()
            .map(|(v, c)| VehiclePlan {
                waypoints: c.waypoints.clone(),
                arrivals: s.arrivals[v].clone(),
                finish_time: s.finish[v],
                travel_time: c.cost,
                start_delay: s.start_delay[v],
                loiter: s.loiter[v].clone(),
                path: self.times.polyline(v, &c.waypoints),
            })
            .collect();
        let finish: Vec<f64> = vehicles.iter().map(|v| v.finish_time).collect();
        Plan {
            detail: None,
            method,
            status: a.status,
            objective: objective(&finish, self.scenario.planner.alpha),
            mission_time: finish.iter().copied().fold(0.0, f64::max),
            vehicles,
            stats: PlanStats {
                columns: self.columns.len(),
                geometry_ms: 0.0,
                cost_ms: 0.0,
                solve_ms: 0.0,
                total_ms: 0.0,
                gap: a.gap,
            },
        }
    }
}

/// The allocation's routes with their flown polylines, for the detailed stage.
fn plan_routes<'a>(a: &'a Allocated, plan: &'a Plan) -> Vec<detail::Route<'a>> {
    a.routes
        .iter()
        .zip(&plan.vehicles)
        .map(|(column, vp)| detail::Route {
            column,
            path: &vp.path,
        })
        .collect()
}

fn detail_error(e: detail::DetailError) -> PlanError {
    match e {
        detail::DetailError::Timing { constraints } => PlanError::TimingInfeasible {
            constraints,
            reason: "the detailed trajectories' arrival times cannot meet them by waiting".into(),
        },
    }
}

/// The labels of constraints by index.
fn labels(rows: &[timing::TimingRow], which: &[usize]) -> Vec<String> {
    which.iter().map(|&i| rows[i].label.clone()).collect()
}

/// The greedy allocation expressed as columns (each greedy set with its best order), when
/// greedy finds one that satisfies every constraint.
fn greedy_incumbent(
    times: &Times,
    scenario: &Scenario,
    columns: &[Column],
) -> Option<Vec<Option<usize>>> {
    let p = &scenario.planner;
    let n_max = p.n_max.unwrap_or(scenario.waypoints.len());
    let orders = greedy::allocate(times, n_max, p.t_max, p.alpha, p.every_vehicle_used).ok()?;
    let key = |v: usize, wps: &[usize]| {
        let mut w = wps.to_vec();
        w.sort_unstable();
        (v, w)
    };
    let index: std::collections::HashMap<(usize, Vec<usize>), usize> = columns
        .iter()
        .enumerate()
        .map(|(j, c)| (key(c.vehicle, &c.waypoints), j))
        .collect();
    orders
        .iter()
        .enumerate()
        .map(|(v, o)| {
            if o.waypoints.is_empty() {
                (!p.every_vehicle_used).then_some(None)
            } else {
                index.get(&key(v, &o.waypoints)).map(|&j| Some(j))
            }
        })
        .collect()
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1e3
}
