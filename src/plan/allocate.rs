//! The allocation stage shared by the engines: the exact engine's MILP solves (with the
//! explanation of infeasibility in the user's terms), the greedy baseline, an allocation of
//! given routes (the large-scale search), their earliest schedules and the plan they make.
//! Loop A re-solves through it (`loop_a`).

use crate::plan::exact::costs::Column;
use crate::plan::exact::milp;
use crate::plan::schedule::budget::Budget;
use crate::plan::schedule::timing;
use crate::plan::{
    diagnose, greedy, objective, Engine, Plan, PlanError, PlanStats, PlanStatus, SolveStatus,
    Times, VehiclePlan,
};
use crate::scenario::{Method, Scenario};

/// What one allocation stage needs, shared by the first solve and the re-solves of loop A.
pub(super) struct Context<'a> {
    pub scenario: &'a Scenario,
    pub times: &'a Times<'a>,
    pub columns: &'a [Column],
    pub rows: &'a [timing::TimingRow],
    /// The deadline every MILP solve of this plan ends by.
    pub budget: Budget,
    /// The method the caller asked for (reported with the plan).
    pub requested: Method,
}

/// An allocation with its earliest schedule.
pub(super) struct Allocated {
    /// One route per vehicle (travel times without waiting); empty when unused.
    pub routes: Vec<Column>,
    /// Column index per vehicle (MILP only; `None` = empty option).
    pub choice: Vec<Option<usize>>,
    pub schedule: timing::Schedule,
    pub status: PlanStatus,
    pub gap: Option<f64>,
    /// The MILP's objective at termination (exact engine).
    pub milp_objective: Option<f64>,
}

impl Context<'_> {
    /// Allocates with the MILP (excluding `exclude`) or the greedy baseline, then schedules.
    pub fn allocate(
        &self,
        engine: Engine,
        exclude: &[Vec<Option<usize>>],
    ) -> Result<Allocated, PlanError> {
        let p = &self.scenario.planner;
        let nv = self.scenario.vehicles.len();
        match engine {
            Engine::Exact => {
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
                    milp_objective: Some(allocation.objective),
                })
            }
            // The search's and given routes come through `allocation_of`; asked here, greedy stands in.
            Engine::Greedy | Engine::Lns | Engine::Given => {
                let n_max = p.n_max.unwrap_or(self.scenario.waypoints.len());
                let routes =
                    greedy::allocate(self.times, n_max, p.t_max, p.alpha, p.every_vehicle_used)
                        .map_err(|left| {
                            let ids: Vec<&str> = left
                                .iter()
                                .map(|&w| self.scenario.waypoints[w].id.as_str())
                                .collect();
                            let also = if p.every_vehicle_used {
                                " while keeping a waypoint for every unused vehicle (every_vehicle_used)"
                            } else {
                                ""
                            };
                            PlanError::Infeasible {
                                reason: format!(
                                    "the greedy heuristic could not place waypoint(s) {} within the capabilities, n_max and t_max{also} (method = \"auto\" or \"exact\" may)",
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
                    milp_objective: None,
                })
            }
        }
    }

    /// The allocation of given orders (one per vehicle) with its earliest schedule.
    pub fn allocation_of(
        &self,
        orders: &[Vec<usize>],
        status: PlanStatus,
    ) -> Result<Allocated, PlanError> {
        let p = &self.scenario.planner;
        let routes: Vec<Column> = orders
            .iter()
            .enumerate()
            .map(|(v, o)| self.times.column(v, o))
            .collect();
        let schedule = timing::schedule(&routes, self.rows, p.wait, &[]).map_err(|u| {
            PlanError::TimingInfeasible {
                constraints: labels(self.rows, &u.constraints),
                reason: "these routes cannot meet them by waiting".into(),
            }
        })?;
        Ok(Allocated {
            choice: vec![None; routes.len()],
            routes,
            schedule,
            status,
            gap: None,
            milp_objective: None,
        })
    }

    /// One MILP solve with the given timing rows; infeasibility is explained in the user's terms.
    fn solve(
        &self,
        rows: &[timing::TimingRow],
        exclude: &[Vec<Option<usize>>],
    ) -> Result<milp::Allocation, PlanError> {
        let p = &self.scenario.planner;
        let model = milp::AllocationModel {
            columns: self.columns,
            vehicles: self.scenario.vehicles.len(),
            waypoints: self.scenario.waypoints.len(),
            alpha: p.alpha,
            every_vehicle_used: p.every_vehicle_used,
            mip_gap: p.mip_gap,
            time_limit_s: self.budget.solver_limit_s(),
            // Greedy's allocation is a valid start (and its J a valid pruning bound) unless it is
            // one of the excluded ones: then the next best is no worse than it.
            incumbent: self
                .greedy_incumbent(rows)
                .filter(|inc| !exclude.contains(&inc.choice)),
            timing: rows,
            wait: p.wait,
            min_start: &[],
            exclude,
            covering: false,
            tbar_floor: 0.0,
            max_nodes: None,
        };
        match milp::solve(&model) {
            Ok(a) => Ok(a),
            Err(milp::AllocError::Solver(s)) => Err(PlanError::Solver(s)),
            Err(milp::AllocError::Infeasible) if !exclude.is_empty() => {
                Err(PlanError::Infeasible {
                    reason: "no further allocation exists".into(),
                })
            }
            Err(milp::AllocError::Infeasible) if rows.is_empty() => Err(PlanError::Infeasible {
                reason: diagnose::why_infeasible(self.scenario, self.times, self.columns),
            }),
            Err(milp::AllocError::Infeasible) => Err(self.explain_timing(rows)),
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
    fn greedy_incumbent(&self, rows: &[timing::TimingRow]) -> Option<milp::Incumbent> {
        let p = &self.scenario.planner;
        let choice = greedy_incumbent(self.times, self.scenario, self.columns)?;
        let routes = self.routes_of(&choice);
        let schedule = timing::schedule(&routes, rows, p.wait, &[]).ok()?;
        Some(milp::Incumbent {
            objective: objective(&schedule.finish, p.alpha),
            choice,
            schedule,
        })
    }

    /// The plan of an allocation (statistics left empty for the caller).
    pub fn to_plan(&self, engine: Engine, a: &Allocated) -> Result<Plan, PlanError> {
        let s = &a.schedule;
        let vehicles: Vec<VehiclePlan> = a
            .routes
            .iter()
            .enumerate()
            .map(|(v, c)| {
                Ok(VehiclePlan {
                    waypoints: c.waypoints.clone(),
                    arrivals: s.arrivals[v].clone(),
                    finish_time: s.finish[v],
                    travel_time: c.cost,
                    start_delay: s.start_delay[v],
                    loiter: s.loiter[v].clone(),
                    path: self.times.polyline(v, &c.waypoints)?,
                })
            })
            .collect::<Result<_, PlanError>>()?;
        let finish: Vec<f64> = vehicles.iter().map(|v| v.finish_time).collect();
        Ok(Plan {
            detail: None,
            method: engine,
            requested: self.requested,
            engine_reason: None,
            status: a.status,
            objective: objective(&finish, self.scenario.planner.alpha),
            mission_time: finish.iter().copied().fold(0.0, f64::max),
            vehicles,
            stats: PlanStats {
                columns: self.columns.len(),
                gap: a.gap,
                ..PlanStats::default()
            },
        })
    }
}

/// The labels of constraints by index.
pub(super) fn labels(rows: &[timing::TimingRow], which: &[usize]) -> Vec<String> {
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
