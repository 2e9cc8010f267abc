//! The bridge's plan jobs: the one being solved by the runner (a newer request supersedes it),
//! the numbering that tells a stale result from the current one, and the last plan applied
//! (what a replan starts from, and the geometry it may reuse).
//!
//! Owns the job numbers, the plan in flight and the last applied plan. May not touch the
//! vehicles, the targets or the outbox: the planning module asks it to start and finish jobs
//! and emits what follows.

use std::sync::Arc;
use std::time::Instant;

use crate::bridge::events::Trigger;
use crate::plan::replan::TierPolicy;
use crate::plan::GeometryCache;
use crate::scenario::Zone;

/// The longer search to run once a quick plan is flown: its tiers and its time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Improvement {
    pub(super) policy: TierPolicy,
    pub(super) budget_s: f64,
}

/// The plan in flight and the last one applied.
#[derive(Debug, Default)]
pub(super) struct Jobs {
    next_id: u64,
    in_flight: Option<InFlight>,
    last: Option<AppliedPlan>,
    /// The improvement of the last plan applied, not asked for yet.
    improvement: Option<Improvement>,
}

impl Jobs {
    /// Starts a job for `trigger`: its id, and the job it supersedes, if one was in flight.
    /// `then` is the improvement to run once its plan is applied. Any improvement not asked
    /// for yet is dropped: the new job's plan starts from newer facts.
    pub(super) fn start(
        &mut self,
        trigger: Trigger,
        then: Option<Improvement>,
        now: Instant,
    ) -> (u64, Option<InFlight>) {
        self.next_id += 1;
        self.improvement = None;
        let superseded = self.in_flight.replace(InFlight {
            id: self.next_id,
            trigger,
            requested: now,
            then,
        });
        (self.next_id, superseded)
    }

    /// The improvement to ask for next, once a plan was applied.
    pub(super) fn improve_later(&mut self, improvement: Improvement) {
        self.improvement = Some(improvement);
    }

    /// The improvement to ask for now, taken (nothing is being solved).
    pub(super) fn take_improvement(&mut self) -> Option<Improvement> {
        if self.in_flight.is_some() {
            return None;
        }
        self.improvement.take()
    }

    /// The job a result with `id` answers, unless a newer one superseded it.
    pub(super) fn finish(&mut self, id: u64) -> Option<InFlight> {
        self.in_flight.take_if(|j| j.id == id)
    }

    /// A plan is being solved.
    pub(super) fn solving(&self) -> bool {
        self.in_flight.is_some()
    }

    /// The last plan applied.
    pub(super) fn last(&self) -> Option<&AppliedPlan> {
        self.last.as_ref()
    }

    /// A plan was applied: replans start from it.
    pub(super) fn applied(&mut self, plan: AppliedPlan) {
        self.last = Some(plan);
    }

    /// The next replan builds its geometry afresh instead of reusing the last plan's (after a
    /// defect of the reused geometry showed, or might have).
    pub(super) fn forget_geometry(&mut self) {
        if let Some(last) = self.last.as_mut() {
            last.geometry = None;
        }
    }
}

/// What the last plan flown was made for: its vehicles (fleet indices) and zones (local
/// frame). A replan starts from it.
#[derive(Debug, Clone)]
pub(super) struct AppliedPlan {
    pub(super) vehicles: Vec<usize>,
    /// The targets it was asked to cover (bridge indices; blocked ones were left out).
    pub(super) targets: Vec<usize>,
    pub(super) zones: Vec<Zone>,
    /// What the next replan may reuse of its geometry (`None`: build it afresh).
    pub(super) geometry: Option<Arc<GeometryCache>>,
}

/// The job being solved: its id, why, and when it was asked for.
#[derive(Debug, Clone)]
pub(super) struct InFlight {
    pub(super) id: u64,
    pub(super) trigger: Trigger,
    pub(super) requested: Instant,
    /// The improvement to run once its plan is applied (a quick plan's).
    pub(super) then: Option<Improvement>,
}
