//! A self-check of the bridge's ledger, for tests and the fuzzer (the bridge never relies on
//! it): every open target a vehicle is assigned is a waypoint of the mission built for it, at
//! the position the bridge's own target list gives it; and, right after a plan is applied,
//! every open target that plan covered is assigned to a vehicle that can fly it, unless a
//! replan is already due for the gap (a refusal, or a loss while the plan was solved).

use std::fmt;

use super::Bridge;
use crate::bridge::mission;

/// A break of the ledger's promise that no assigned target is dropped.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AssignmentGap {
    /// Assigned to `vehicle`, open, and not a waypoint of its newest mission.
    NotInMission { vehicle: String, target: String },
    /// Assigned to `vehicle`, which has no mission at all.
    NoMission { vehicle: String, target: String },
    /// Covered by the last plan, open and plannable, and assigned to no vehicle that can fly
    /// it, with no replan due or being solved.
    Unassigned { target: String },
}

impl fmt::Display for AssignmentGap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotInMission { vehicle, target } => {
                write!(f, "{target} assigned to {vehicle} is not in its mission")
            }
            Self::NoMission { vehicle, target } => {
                write!(f, "{target} assigned to {vehicle}, which has no mission")
            }
            Self::Unassigned { target } => {
                write!(
                    f,
                    "{target} of the last plan is assigned to no vehicle that can fly it"
                )
            }
        }
    }
}

impl Bridge {
    /// What breaks the ledger now. The missions' part holds at every moment; the plan's part
    /// (`after_plan`) only right after a plan is applied, before losses open new gaps.
    pub fn assignment_gaps(&self, after_plan: bool) -> Vec<AssignmentGap> {
        let mut gaps = Vec::new();
        let id = |t: usize| self.targets[t].waypoint.id.clone();
        for v in &self.vehicles {
            let open: Vec<usize> = v
                .tasking
                .assigned()
                .iter()
                .copied()
                .filter(|&t| self.targets[t].visited.is_none())
                .collect();
            let (Some(frame), Some(m)) = (self.frame.as_ref(), v.tasking.mission()) else {
                gaps.extend(open.iter().map(|&t| AssignmentGap::NoMission {
                    vehicle: v.id.clone(),
                    target: id(t),
                }));
                continue;
            };
            let required = self.required(frame, &open);
            for t in mission::uncovered(&m.items, &required) {
                gaps.push(AssignmentGap::NotInMission {
                    vehicle: v.id.clone(),
                    target: id(t),
                });
            }
        }
        let pending = self.replan_due.is_pending() || self.jobs.solving();
        if after_plan && !pending {
            let flown = |t: usize| {
                (0..self.vehicles.len())
                    .any(|i| self.ready(i) && self.vehicles[i].tasking.assigned().contains(&t))
            };
            let mut open = vec![false; self.targets.len()];
            for t in self.plannable() {
                open[t] = true;
            }
            let covered = self
                .jobs
                .last()
                .into_iter()
                .flat_map(|p| p.targets.iter().copied());
            gaps.extend(
                covered
                    .filter(|&t| open[t] && !flown(t))
                    .map(|t| AssignmentGap::Unassigned { target: id(t) }),
            );
        }
        gaps
    }
}
