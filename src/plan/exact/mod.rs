//! The exact engine, stages 1 and 2 of the paper: per vehicle every combination of up to
//! `n_max` waypoints it may serve, with its best order and time ([`costs`], Algorithm 1), how
//! many there would be before enumerating any ([`estimate`]), and the allocation MILP that
//! picks one column per vehicle on HiGHS ([`milp`]).
//!
//! Owns the columns and the MILP model. May not touch the clock (the plan's
//! [`Budget`](crate::plan::schedule::budget::Budget) says how long a solve may take), the
//! search (`plan::lns`, which uses the MILP only for its pooled polish) or anything beyond
//! `plan`. Only `milp` names HiGHS; the search reaches it through `milp` for its pooled polish.

pub mod costs;
pub mod estimate;
pub mod milp;

use rayon::prelude::*;

use crate::plan::{PlanError, Times};
use crate::scenario::Scenario;
use costs::{Column, CostLimits, CostMethod};

/// Every feasible column of every vehicle, or [`PlanError::TooManyColumns`] as soon as the
/// enumeration passes `max_columns` subsets (so its memory stays bounded by the budget;
/// `usize::MAX` for no budget).
pub fn columns(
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
