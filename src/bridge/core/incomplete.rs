//! Missions that would not fly every target their plan gave them (issue 20): where an upload
//! must fly each assigned target, and what the bridge does when a mission is refused at build
//! or an upload misses one (`mission_incomplete`).

use std::time::Instant;

use super::Bridge;
use crate::bridge::events::{EventKind, IncompleteAt, Trigger};
use crate::bridge::mission;
use crate::geodesy::LocalFrame;
use crate::mavlink::autopilot::Hold;

impl Bridge {
    /// Where the bridge's own target list puts targets `assigned` (not the plan's copy of
    /// them): what an upload is checked against once read back.
    pub(super) fn required(
        &self,
        frame: &LocalFrame,
        assigned: &[usize],
    ) -> Vec<mission::Required> {
        let coords = self.doc.coordinates;
        assigned
            .iter()
            .map(|&t| {
                let raw = self.targets[t].waypoint.pos;
                mission::Required::at(frame, t, coords.to_local(Some(frame), raw))
            })
            .collect()
    }

    /// Vehicle i's mission would not fly targets `missing` of its assignment, caught at `at`:
    /// it is not flown. An airborne vehicle holds (a refused build: told here; an incomplete
    /// upload: by its pipeline), it keeps no targets, and the open work is planned again on
    /// geometry built afresh (a reused table was the cause once: issue 20). A vehicle whose
    /// mission is incomplete twice running is given up, so the fleet never loops on it.
    pub(super) fn mission_incomplete(
        &mut self,
        i: usize,
        at: IncompleteAt,
        missing: &[usize],
        reason: String,
        now: Instant,
    ) {
        let v = &mut self.vehicles[i];
        let again = v.tasking.refuse();
        if at == IncompleteAt::Build {
            if v.airborne {
                v.pipeline.hold(v.family, Hold::Loiter, now);
            } else {
                v.pipeline.stop();
            }
            self.after_pipeline(i, now);
        }
        let v = &mut self.vehicles[i];
        v.tasking.drop_mission();
        let vehicle = v.id.clone();
        self.forget_geometry();
        let missing = missing
            .iter()
            .map(|&t| self.targets[t].waypoint.id.clone())
            .collect();
        self.emit(
            now,
            EventKind::MissionIncomplete {
                vehicle: vehicle.clone(),
                missing,
                at,
                reason,
            },
        );
        if again {
            self.give_up(i, now);
        } else {
            self.replan_due
                .ask(Trigger::MissionIncomplete(vehicle), now);
        }
    }
}
