//! The plan jobs the bridge hands out and what comes back: a [`PlanJob`] is one [`Stage`]
//! (fresh, replan, improve or adopt) of a [`Problem`], solved away from the event loop (pure,
//! may take seconds), and its [`PlanOutcome`] is fed back with `Bridge::on_plan_result`.
//!
//! Owns the stages' solving. May not touch the bridge: it sees only the problem it was given.

use std::sync::Arc;
use std::time::Instant;

use super::Problem;
use crate::plan::replan::{self, Change, ReplanConfig, Replanned, Tier};
use crate::plan::{self, CostMethod, GeometryCache, Plan, PlanOptions};
use crate::scenario::Scenario;

/// A plan the bridge needs, solved away from the event loop (`solve` is pure and may take
/// seconds).
#[derive(Debug, Clone)]
pub struct PlanJob {
    pub(in crate::bridge::core) id: u64,
    pub(in crate::bridge::core) problem: Problem,
    pub(in crate::bridge::core) stage: Stage,
}

/// What a job solves (see `anytime` for how the stages follow each other).
#[derive(Debug, Clone)]
pub(in crate::bridge::core) enum Stage {
    /// The whole problem afresh within `limit_s` (the start-up plan).
    Fresh { limit_s: f64 },
    /// A replan from the routes being flown: its plan is flown.
    Replan(ReplanRequest),
    /// The same, but only its routes come back, to be judged against what is flown by the
    /// time it ends (`Adopt`): the longer search that follows a quick plan.
    Improve(ReplanRequest),
    /// Routes of an improvement (one per scenario vehicle, by `tier`), flown only where they
    /// lower J of what is flown now by more than `replan_min_gain`.
    Adopt {
        request: ReplanRequest,
        candidate: Vec<Vec<usize>>,
        tier: Tier,
    },
}

impl Stage {
    fn request(&self) -> Option<&ReplanRequest> {
        match self {
            Stage::Fresh { .. } => None,
            Stage::Replan(r) | Stage::Improve(r) | Stage::Adopt { request: r, .. } => Some(r),
        }
    }
}

/// What a replan starts from: each planned vehicle's remaining route (scenario indices), what
/// changed since, and the tiers it may use.
#[derive(Debug, Clone)]
pub(in crate::bridge::core) struct ReplanRequest {
    pub(in crate::bridge::core) current: Vec<Vec<usize>>,
    pub(in crate::bridge::core) change: Change,
    pub(in crate::bridge::core) config: ReplanConfig,
    /// The last plan's geometry, reused where its zones and points are the same.
    pub(in crate::bridge::core) geometry: Option<Arc<GeometryCache>>,
}

/// A solved job, to be fed back with `Bridge::on_plan_result`.
#[derive(Debug)]
pub struct PlanOutcome {
    pub(in crate::bridge::core) id: u64,
    pub(in crate::bridge::core) problem: Problem,
    pub(in crate::bridge::core) result: Result<Solution, plan::PlanError>,
    /// The geometry the plan was made on, for the next replan to reuse.
    pub(in crate::bridge::core) geometry: Option<Arc<GeometryCache>>,
    /// It was made on the last plan's geometry (reused, not built afresh).
    pub(in crate::bridge::core) reused: bool,
    /// Milliseconds building (or reusing) the geometry.
    pub(in crate::bridge::core) geometry_ms: f64,
}

#[cfg(test)]
impl PlanOutcome {
    /// The first target (bridge index) the plan gives vehicle `i`, if any.
    pub(in crate::bridge::core) fn first_target_of(&self, i: usize) -> Option<usize> {
        let k = self.problem.vehicles.iter().position(|&v| v == i)?;
        let Ok(Solution::Plan(solved)) = self.result.as_ref() else {
            return None;
        };
        let w = *solved.plan.vehicles[k].waypoints.first()?;
        Some(self.problem.targets[w])
    }

    /// A start-up plan is replaced by `routes` (one per scenario vehicle), planned as given
    /// and marked as stopped at its time limit: a quick plan a longer search can better.
    /// Whether it was a start-up plan.
    pub(in crate::bridge::core) fn replace_startup_plan(&mut self, routes: &[Vec<usize>]) -> bool {
        let Ok(Solution::Plan(solved)) = self.result.as_mut() else {
            return false;
        };
        if solved.replan.is_some() {
            return false;
        }
        let s = &self.problem.scenario;
        let mut plan = plan::plan(s, plan::Request::given(routes)).expect("the routes plan");
        plan.status = plan::PlanStatus::TimeLimit;
        solved.plan = plan;
        true
    }

    /// A replan on reused geometry fails as a defect of that geometry would
    /// ([`plan::PlanError::NoPath`]); a plan built afresh is left alone. Whether it failed it.
    pub(in crate::bridge::core) fn fail_with_no_path_if_reused(&mut self) -> bool {
        if !self.reused {
            return false;
        }
        self.result = Err(plan::PlanError::NoPath {
            vehicle: "uav1".into(),
            from: "its start".into(),
            to: "t1".into(),
        });
        true
    }

    /// Issue 20's fault, made on purpose: the first target the plan gives vehicle `i` is cut
    /// from the path it flies (the plan still assigns it). The target's bridge index, if any.
    pub(in crate::bridge::core) fn cut_first_target_from_path(
        &mut self,
        i: usize,
    ) -> Option<usize> {
        let k = self.problem.vehicles.iter().position(|&v| v == i)?;
        let Ok(Solution::Plan(solved)) = self.result.as_mut() else {
            return None;
        };
        let vp = &mut solved.plan.vehicles[k];
        let w = *vp.waypoints.first()?;
        let p = self.problem.scenario.waypoints[w].pos;
        vp.path.retain(|q| *q != p);
        Some(self.problem.targets[w])
    }

    /// The plan's copy of vehicle `i`'s first target is `dx` metres east of where the bridge's
    /// own target list has it, path included: a mission that agrees with the plan and misses
    /// the target. The target's bridge index, if any.
    pub(in crate::bridge::core) fn shift_first_target(
        &mut self,
        i: usize,
        dx: f64,
    ) -> Option<usize> {
        let k = self.problem.vehicles.iter().position(|&v| v == i)?;
        let Ok(Solution::Plan(solved)) = self.result.as_mut() else {
            return None;
        };
        let vp = &mut solved.plan.vehicles[k];
        let w = *vp.waypoints.first()?;
        let p = self.problem.scenario.waypoints[w].pos;
        let moved = crate::geometry::Point::new(p.x + dx, p.y);
        for q in vp.path.iter_mut().filter(|q| **q == p) {
            *q = moved;
        }
        self.problem.scenario.waypoints[w].pos = moved;
        Some(self.problem.targets[w])
    }
}

/// A plan and, for a replan, how its tiers chose it.
#[derive(Debug)]
pub(in crate::bridge::core) struct Solved {
    pub(in crate::bridge::core) plan: Plan,
    pub(in crate::bridge::core) replan: Option<Replanned>,
}

/// What a job gives back.
#[derive(Debug)]
pub(in crate::bridge::core) enum Solution {
    /// A plan to fly (boxed: the other answers are a few words).
    Plan(Box<Solved>),
    /// An improvement's routes (one per scenario vehicle) and the tier that found them.
    Routes { routes: Vec<Vec<usize>>, tier: Tier },
    /// A candidate that did not pay: the routes being flown stand.
    Kept(Replanned),
}

impl PlanJob {
    pub fn id(&self) -> u64 {
        self.id
    }

    /// The job carries the last plan's geometry to reuse.
    #[cfg(test)]
    pub fn reuses_geometry(&self) -> bool {
        self.stage.request().is_some_and(|r| r.geometry.is_some())
    }

    pub fn solve(self) -> PlanOutcome {
        let options = PlanOptions {
            method: self.problem.scenario.planner.method,
            costs: CostMethod::Dp,
        };
        let s = &self.problem.scenario;
        let started = Instant::now();
        let cache = self.stage.request().and_then(|r| r.geometry.as_deref());
        let built = plan::geometry(s, cache);
        let geometry_ms = started.elapsed().as_secs_f64() * 1e3;
        let (result, geometry) = match built {
            Err(e) => (Err(e), None),
            Ok(g) => {
                let result = solve_stage(s, &g, &self.stage, options, started);
                (result, Some(Arc::new(g.into_cache())))
            }
        };
        PlanOutcome {
            id: self.id,
            reused: cache.is_some(),
            geometry_ms,
            problem: self.problem,
            result,
            geometry,
        }
    }
}

/// Solves one stage on its geometry (see [`Stage`]).
fn solve_stage(
    s: &Scenario,
    g: &plan::Geometry,
    stage: &Stage,
    options: PlanOptions,
    started: Instant,
) -> Result<Solution, plan::PlanError> {
    let flown = |chosen: Replanned| -> Result<Solution, plan::PlanError> {
        let plan = plan::plan(s, plan::Request::given(&chosen.routes).on(g))?;
        Ok(Solution::Plan(Box::new(Solved {
            plan,
            replan: Some(chosen),
        })))
    };
    match stage {
        Stage::Fresh { limit_s } => {
            let request = plan::Request::new(options).on(g).asked_at(started);
            let plan = plan::plan(s, request.within(*limit_s))?;
            Ok(Solution::Plan(Box::new(Solved { plan, replan: None })))
        }
        Stage::Replan(r) => flown(replan::replan(
            s, g, &r.current, &r.change, &r.config, &options,
        )?),
        Stage::Improve(r) => {
            let chosen = replan::replan(s, g, &r.current, &r.change, &r.config, &options)?;
            Ok(Solution::Routes {
                routes: chosen.routes,
                tier: chosen.tier,
            })
        }
        Stage::Adopt {
            request: r,
            candidate,
            tier,
        } => {
            let chosen = replan::adopt(s, g, &r.current, candidate, *tier, r.config.min_gain)?;
            if chosen.touched.is_empty() {
                Ok(Solution::Kept(chosen))
            } else {
                flown(chosen)
            }
        }
    }
}
