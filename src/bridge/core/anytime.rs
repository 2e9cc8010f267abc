//! Anytime planning: a quick plan goes out at once, and a longer search that starts from it
//! replaces missions later only where it pays.
//!
//! - The start-up plan is solved within `[bridge] startup_plan_s` (by default 2 s plus 3 ms
//!   per vehicle, never more than `[planner] time_limit_s`). If it stopped at that limit, the
//!   search goes on from its routes for the rest of `time_limit_s` while the fleet flies
//!   (`Stage::Improve`, full tier; the search's stall rule, `stall_iterations`, ends it early
//!   when it stops improving).
//! - A replan under `replan = "auto"` runs local repair alone (`Stage::Replan`; it escalates
//!   only when it cannot place every target), and its missions go out at once; the sub-team
//!   and full tiers then run from those routes within `replan_budget_s`.
//! - An improvement's routes are not flown as they are: the vehicles have flown on while it
//!   ran. They are judged against what is flown by then, on the problem as it is then
//!   (`Stage::Adopt`): only if they lower J by more than `replan_min_gain` do they replace it,
//!   and only the vehicles whose routes change are sent a mission (event `replan` with
//!   trigger `improved`; `vehicles_touched` empty when the routes being flown stand).
//!
//! Owns nothing: the stages are in `planning`, the improvement waiting to be asked for in
//! `jobs`. May not touch the vehicles' missions except through `planning`'s apply path.

use std::time::Instant;

use super::jobs::Improvement;
use super::planning::{Problem, Stage};
use super::Bridge;
use crate::bridge::events::Trigger;
use crate::plan::replan::{Tier, TierPolicy};
use crate::plan::{Plan, PlanStatus};

/// `startup_plan_s` when the fleet file does not set it: seconds for `vehicles`.
pub(super) fn default_startup_plan_s(vehicles: usize) -> f64 {
    2.0 + 0.003 * vehicles as f64
}

impl Bridge {
    /// The stage a plan asked for `trigger` starts with, and the improvement that follows it.
    pub(super) fn first_stage(
        &self,
        trigger: &Trigger,
        problem: &Problem,
    ) -> (Stage, Option<Improvement>) {
        let time_limit_s = problem.scenario.planner.time_limit_s;
        let last = match (trigger, self.jobs.last()) {
            (Trigger::Startup, _) | (_, None) => None,
            (_, Some(last)) => Some(last),
        };
        let Some(last) = last else {
            // A resume's plan (of the vehicles it did not keep) is not quick: an improvement
            // from it would see the kept vehicles as routeless and move their targets.
            if *trigger != Trigger::Startup {
                return (
                    Stage::Fresh {
                        limit_s: time_limit_s,
                    },
                    None,
                );
            }
            let quick = self
                .settings
                .startup_plan_s
                .unwrap_or_else(|| default_startup_plan_s(problem.vehicles.len()))
                .min(time_limit_s);
            let then = (time_limit_s > quick).then_some(Improvement {
                policy: TierPolicy::Only(Tier::Full),
                budget_s: time_limit_s - quick,
            });
            return (Stage::Fresh { limit_s: quick }, then);
        };
        let mut request = self.replan_request(problem, last);
        if request.config.policy != TierPolicy::Auto {
            return (Stage::Replan(request), None);
        }
        request.config.policy = TierPolicy::Only(Tier::Local);
        let then = Improvement {
            policy: TierPolicy::Upgrade,
            budget_s: request.config.budget_s,
        };
        (Stage::Replan(request), Some(then))
    }

    /// A quick plan `p` was applied `latency_ms` after it was asked for: its improvement is
    /// kept for later, if there is time left for one and the plan could be bettered (one
    /// proved optimal, or a local repair that had to escalate, is final).
    pub(super) fn then_improve(&mut self, then: Option<Improvement>, p: &Plan, latency_ms: f64) {
        let Some(mut then) = then else { return };
        let worth = match then.policy {
            TierPolicy::Upgrade => {
                then.budget_s -= latency_ms / 1e3;
                true
            }
            _ => p.status == PlanStatus::TimeLimit,
        };
        if worth && then.budget_s > 0.0 {
            self.jobs.improve_later(then);
        }
    }

    /// Asks for the waiting improvement once nothing else is being solved or due.
    pub(super) fn maybe_improve(&mut self, now: Instant) {
        if self.jobs.solving() || self.replan_due.is_pending() || !self.replanning_pays() {
            return;
        }
        let (Some(then), Some(last)) = (self.jobs.take_improvement(), self.jobs.last().cloned())
        else {
            return;
        };
        let Ok(problem) = self.following_problem(now) else {
            return;
        };
        let mut request = self.replan_request(&problem, &last);
        request.config.policy = then.policy;
        request.config.budget_s = then.budget_s;
        self.ask_job(
            Trigger::Improved,
            problem,
            Stage::Improve(request),
            None,
            now,
        );
    }

    /// An improvement's routes (on the problem it was solved for): judged against what is
    /// flown now, on the problem as it is now.
    pub(super) fn on_improved(
        &mut self,
        solved_for: &Problem,
        routes: &[Vec<usize>],
        tier: Tier,
        now: Instant,
    ) {
        let Some(last) = self.jobs.last().cloned() else {
            return;
        };
        let Ok(problem) = self.following_problem(now) else {
            return;
        };
        // By fleet vehicle, in bridge target indices, then in the new problem's.
        let candidate = problem
            .vehicles
            .iter()
            .map(|i| {
                let Some(k) = solved_for.vehicles.iter().position(|v| v == i) else {
                    return Vec::new();
                };
                routes[k]
                    .iter()
                    .filter_map(|&w| {
                        let t = solved_for.targets[w];
                        problem.targets.iter().position(|&x| x == t)
                    })
                    .collect()
            })
            .collect();
        let request = self.replan_request(&problem, &last);
        let stage = Stage::Adopt {
            request,
            candidate,
            tier,
        };
        self.ask_job(Trigger::Improved, problem, stage, None, now);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_start_up_plan_is_quick_and_grows_with_the_fleet() {
        assert_eq!(default_startup_plan_s(0), 2.0);
        assert!((default_startup_plan_s(1000) - 5.0).abs() < 1e-12);
    }
}
