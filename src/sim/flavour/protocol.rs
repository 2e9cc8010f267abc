//! Each flavour's mission server: the [`Rules`] its autopilot's mission protocol follows.
//!
//! - ArduCopter (`MissionItemProtocol`, StorageManager's copter layout for boards of 16 KiB
//!   and more): missions of up to 650 items (15 bytes each in 2422 + 2132 + 5204 bytes after a
//!   4-byte header), fences of 70 points, 46 rally points; items re-requested every second and
//!   the upload cancelled 8 s after the last item; no opaque ids; fence items checked as they
//!   arrive and the fence validated whole (`sim/fence.rs`); missions stored in AP_Mission's form.
//! - PX4 (`mavlink_mission.cpp`, `dataman.h`): missions of up to 500 items (the generic
//!   CONFIG_NUM_MISSION_ITMES_SUPPORTED), 64 fence points, 32 rally points; items re-requested
//!   every 250 ms, the upload dropped 5 s after the last item; CRC32 plan ids; a polygon vertex
//!   with a count below 3 and a fence item in a mission refused with ERROR as they arrive;
//!   fence vertices stored as GLOBAL_INT, autocontinue 0, the first one `current`.
//! - Generic: the spec's server (1.5 s, 5 retries), no limit, hashed plan ids.

use super::Flavour;
use crate::mavlink::dialect::MavMissionResult;
use crate::mavlink::items::{self, MissionItem};
use crate::mavlink::server::{PlanIds, Protocol, Refusal, Rules, Timing};
use crate::mavlink::{MissionKind, RetryConfig};
use crate::sim::fence;

impl Flavour {
    /// The rules of this flavour's mission server.
    pub fn server_rules(self) -> Rules {
        match self {
            Flavour::Generic => Rules::spec(u16::MAX, RetryConfig::GROUND_STATION),
            Flavour::ArduPilot => Rules {
                protocol: Protocol::ArduPilot,
                capacity: [650, fence::ARDUPILOT_FENCE_ITEMS, 46],
                timing: Timing::ARDUPILOT,
                ids: PlanIds::Zero,
                item_check: Some(fence::ardupilot_item_check),
                plan_check: Some(fence::ardupilot_plan_check),
                stored_form: Some(|kind, it| Flavour::ArduPilot.stored(kind, it)),
            },
            Flavour::Px4 => Rules {
                protocol: Protocol::Px4,
                capacity: [500, 64, 32],
                timing: Timing::PX4,
                ids: PlanIds::Crc32,
                item_check: Some(px4_item_check),
                plan_check: None,
                stored_form: Some(px4_stored),
            },
        }
    }
}

fn is_fence_command(c: u16) -> bool {
    (items::CMD_NAV_FENCE_RETURN_POINT..=items::CMD_FENCE_CIRCLE_EXCLUSION).contains(&c)
}

/// PX4's `handle_mission_item_both` checks: a fence command in a mission ("hardening against
/// wrong client implementations"), a fence polygon vertex whose count (`param1 + 0.5`) is below
/// 3 ("Fence: too few vertices"): MAV_MISSION_ERROR, the upload ends.
fn px4_item_check(kind: MissionKind, it: &MissionItem) -> Result<(), Refusal> {
    let refused = match kind {
        MissionKind::Mission => is_fence_command(it.command),
        MissionKind::Fence => {
            matches!(
                it.command,
                items::CMD_FENCE_POLYGON_VERTEX_INCLUSION
                    | items::CMD_FENCE_POLYGON_VERTEX_EXCLUSION
            ) && ((it.param1 + 0.5) as u16) < 3
        }
        MissionKind::Rally => false,
    };
    if refused {
        Err(Refusal::new(MavMissionResult::MAV_MISSION_ERROR))
    } else {
        Ok(())
    }
}

/// PX4 stores a fence vertex without its frame, reporting GLOBAL_INT, autocontinue 0, and
/// `current` on seq 0 (research 9.2).
fn px4_stored(kind: MissionKind, it: &MissionItem) -> MissionItem {
    let mut s = Flavour::Px4.stored(kind, it);
    if kind == MissionKind::Fence {
        s.current = u8::from(it.seq == 0);
    }
    s
}
