//! Loop A of the paper: the detailed stage on the allocation and, when a detailed time is off
//! by more than `replan_tolerance` from its estimate (or the detailed times cannot meet the
//! timing constraints), the next best allocations by estimate (the MILP re-solved with the
//! chosen ones excluded, up to `replan_candidates`), judged by their detailed J.
//!
//! Owns nothing between plans. May not touch the engines' internals: it asks the allocation
//! stage ([`Context`]) for the next allocation and the detailed stage to evaluate it.

use crate::plan::allocate::{Allocated, Context};
use crate::plan::{detail, Engine, Plan, PlanError};

/// The detailed stage on the allocation, and loop A: when a detailed time is off by more than
/// the tolerance, or when the allocation's detailed times cannot meet the timing constraints,
/// the next best allocations by estimate are judged by their detailed J and the best is kept.
pub(super) fn run(
    ctx: &Context,
    input: &detail::DetailInput,
    engine: Engine,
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
    if needed && engine == Engine::Exact {
        let mut excluded = vec![allocated.choice.clone()];
        while candidates
            < config
                .replan_candidates
                .max(if best.is_none() { 2 } else { 1 })
        {
            let Ok(next) = ctx.allocate(Engine::Exact, &excluded) else {
                break;
            };
            excluded.push(next.choice.clone());
            candidates += 1;
            let next_plan = ctx.to_plan(Engine::Exact, &next)?;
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

/// The allocation's routes with their flown polylines, for the detailed stage.
pub(super) fn plan_routes<'a>(a: &'a Allocated, plan: &'a Plan) -> Vec<detail::Route<'a>> {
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
