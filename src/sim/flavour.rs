//! What makes a simulated vehicle an ArduCopter or a PX4: everything the real autopilots did on
//! the wire (research notes 9, 9.1 and 9.2), as one table of pure functions the vehicle model
//! asks. The generic flavour is the common dialect's reading with ArduCopter's mode numbers.
//!
//! ArduPilot (ArduCopter master, mid 2025): no position stream until SET_MESSAGE_INTERVAL, zero
//! latitude/longitude and NO_SPACE for uploads until the GPS is ready, items requested with
//! MISSION_REQUEST, seq 0 is home, items stored in its own form (frame 6 as 3, no-position items
//! with frame 0, whole-second loiter times with param3 = 1: `AP_Mission::mission_cmd_to_mavlink_int`),
//! arming refused with FAILED and a STATUSTEXT reason for seconds after boot, MISSION_START
//! refused unless param1 = param2 = 0, and a start that resumes at the stored index.
//!
//! PX4 (v1.15 SIH): no position for about 30 s after boot and arming TEMPORARILY_REJECTED until
//! shortly after, a vehicle armed on the ground disarming itself after 10 s, seq 0 requested with
//! the legacy MISSION_REQUEST, its own mode encoding, a mission whose first position is more than
//! 900 m away rejected (a takeoff at 0, 0), DO_SET_MISSION_CURRENT unsupported, its active item
//! and every fence vertex reported in its own form, its cruise speed unless told, and the last
//! reached item repeated.
//!
//! Owns the simulator's autopilot-specific behaviour: which modes a flavour reports and
//! accepts, what it refuses when, and its mission server's
//! [`Rules`](crate::mavlink::server::Rules) (`protocol.rs`). May not touch a vehicle's state
//! (the vehicle model asks this table and keeps its own) or the clock, nor define mode numbers:
//! it takes them from `mavlink::autopilot`, the table the bridge uses, so the two cannot
//! disagree.

use std::time::Duration;

use crate::mavlink::autopilot::{ardupilot_mode, px4_mode};
use crate::mavlink::dialect::{MavAutopilot, MavResult};
use crate::mavlink::items::{self, MissionItem};
use crate::mavlink::readback::has_position;
use crate::mavlink::server::ItemRequests;
use crate::mavlink::MissionKind;

/// Which autopilot a simulated vehicle behaves like.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flavour {
    Generic,
    ArduPilot,
    Px4,
}

/// The flight modes the model knows, whatever their numbers on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// ArduCopter's STABILIZE at boot (not armable for missions, but armable).
    Manual,
    Guided,
    /// Holding position (ArduCopter LOITER, PX4 AUTO/LOITER).
    Hold,
    /// Flying the mission (ArduCopter AUTO, PX4 AUTO/MISSION).
    Mission,
    Rtl,
    Land,
}

/// PX4's MIS_DIST_1WP default: the first waypoint may be at most this far away.
pub const PX4_FIRST_WAYPOINT_MAX_M: f64 = 900.0;
/// PX4's COM_DISARM_PRFLT: an armed vehicle that does not take off disarms after this.
pub const PX4_PREFLIGHT_DISARM: Duration = Duration::from_secs(10);
/// PX4 SITL instance 0's ground-station link port (`px4-rc.mavlink`: 18570 + instance).
pub const PX4_GCS_BASE_PORT: u16 = 18570;
/// When the ArduPilot flavour's GPS reports its first position.
pub const ARDUPILOT_GPS_READY: Duration = Duration::from_secs(2);

impl Flavour {
    pub fn autopilot(self) -> MavAutopilot {
        match self {
            Flavour::Generic => MavAutopilot::MAV_AUTOPILOT_GENERIC,
            Flavour::ArduPilot => MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            Flavour::Px4 => MavAutopilot::MAV_AUTOPILOT_PX4,
        }
    }

    pub fn requests(self) -> ItemRequests {
        match self {
            Flavour::Generic => ItemRequests::Int,
            Flavour::ArduPilot => ItemRequests::Legacy,
            Flavour::Px4 => ItemRequests::LegacyFirst,
        }
    }

    /// The port the vehicle with system id 1 sends from, the others counting up; `None` = an
    /// ephemeral port each. PX4 SITL instance i (system id i + 1) sends its ground-station
    /// link from 18570 + i (`px4-rc.mavlink`, research §7 and 9.2); ArduPilot's `udpclient`
    /// from an ephemeral port (research 9).
    pub fn default_base_port(self) -> Option<u16> {
        match self {
            Flavour::Px4 => Some(PX4_GCS_BASE_PORT),
            Flavour::Generic | Flavour::ArduPilot => None,
        }
    }

    /// Takes a key from SETUP_SIGNING (ArduPilot's `GCS_Signing.cpp`; the generic vehicle
    /// follows ArduPilot; the research notes record no signing of PX4's).
    pub fn takes_setup_signing(self) -> bool {
        self != Flavour::Px4
    }

    pub fn home_slot(self) -> bool {
        self == Flavour::ArduPilot
    }

    /// The autopilot's own cruise speed (WPNAV_SPEED 10 m/s, MPC_XY_CRUISE 5 m/s).
    pub fn default_cruise_m_s(self) -> f64 {
        match self {
            Flavour::Generic | Flavour::ArduPilot => 10.0,
            Flavour::Px4 => 5.0,
        }
    }

    /// Default time after boot during which arming is refused (measured: 4.8 s for one
    /// ArduCopter; PX4 about 2 s after its first position).
    pub fn default_arm_after(self, position_after: Duration) -> Duration {
        match self {
            Flavour::Generic => Duration::ZERO,
            Flavour::ArduPilot => Duration::from_millis(4800),
            Flavour::Px4 => position_after + Duration::from_secs(2),
        }
    }

    /// Streams GLOBAL_POSITION_INT without SET_MESSAGE_INTERVAL.
    pub fn streams_position_unasked(self) -> bool {
        self != Flavour::ArduPilot
    }

    pub fn boot_mode(self) -> Mode {
        match self {
            Flavour::ArduPilot => Mode::Manual,
            Flavour::Generic | Flavour::Px4 => Mode::Hold,
        }
    }

    /// HEARTBEAT.custom_mode of a mode.
    pub fn custom_mode(self, mode: Mode) -> u32 {
        match self {
            Flavour::Generic | Flavour::ArduPilot => match mode {
                Mode::Manual => 0,
                Mode::Guided => ardupilot_mode::GUIDED,
                Mode::Hold => ardupilot_mode::LOITER,
                Mode::Mission => ardupilot_mode::AUTO,
                Mode::Rtl => ardupilot_mode::RTL,
                Mode::Land => ardupilot_mode::LAND,
            },
            Flavour::Px4 => {
                use px4_mode::*;
                match mode {
                    Mode::Manual | Mode::Guided => custom_mode(MAIN_POSCTL, 0),
                    Mode::Hold => custom_mode(MAIN_AUTO, SUB_LOITER),
                    Mode::Mission => custom_mode(MAIN_AUTO, SUB_MISSION),
                    Mode::Rtl => custom_mode(MAIN_AUTO, SUB_RTL),
                    Mode::Land => custom_mode(MAIN_AUTO, SUB_LAND),
                }
            }
        }
    }

    /// The mode DO_SET_MODE(param1 = custom, param2, param3) asks for; `None` = unsupported.
    pub fn requested_mode(self, param2: f32, param3: f32) -> Option<Mode> {
        let (main, sub) = (param2 as u32, param3 as u32);
        match self {
            Flavour::Generic | Flavour::ArduPilot => match main {
                ardupilot_mode::AUTO => Some(Mode::Mission),
                ardupilot_mode::GUIDED => Some(Mode::Guided),
                ardupilot_mode::LOITER => Some(Mode::Hold),
                ardupilot_mode::RTL => Some(Mode::Rtl),
                ardupilot_mode::LAND => Some(Mode::Land),
                _ => None,
            },
            Flavour::Px4 => match (main, sub) {
                (px4_mode::MAIN_POSCTL, _) => Some(Mode::Hold),
                // AUTO without a sub mode (ArduCopter's GUIDED numbers) means AUTO/MISSION.
                (px4_mode::MAIN_AUTO, 0 | px4_mode::SUB_MISSION) => Some(Mode::Mission),
                (px4_mode::MAIN_AUTO, px4_mode::SUB_LOITER) => Some(Mode::Hold),
                (px4_mode::MAIN_AUTO, px4_mode::SUB_RTL) => Some(Mode::Rtl),
                (px4_mode::MAIN_AUTO, px4_mode::SUB_LAND) => Some(Mode::Land),
                _ => None,
            },
        }
    }

    /// Why arming is refused `since_boot` after boot (`arm_after` the end of the refusals):
    /// the result and the STATUSTEXT (severity, text), or `None` when arming is possible.
    pub fn arming_refusal(
        self,
        since_boot: Duration,
        arm_after: Duration,
    ) -> Option<(MavResult, &'static str)> {
        if since_boot >= arm_after {
            return None;
        }
        let f = since_boot.as_secs_f64() / arm_after.as_secs_f64().max(1e-9);
        match self {
            Flavour::Generic => None,
            // The measured boot: not initialised, then accelerometers, then gyros.
            Flavour::ArduPilot => Some((
                MavResult::MAV_RESULT_FAILED,
                if f < 0.25 {
                    "Arm: System not initialised"
                } else if f < 0.6 {
                    "Arm: Accels inconsistent"
                } else {
                    "Arm: Gyros inconsistent"
                },
            )),
            Flavour::Px4 => Some((
                MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                "Arming denied: Resolve system health failures first",
            )),
        }
    }

    /// The item as the autopilot stores it (and reports it, and flies it).
    pub fn stored(self, kind: MissionKind, item: &MissionItem) -> MissionItem {
        match (self, kind) {
            (Flavour::ArduPilot, MissionKind::Mission) => ardupilot_stored(item),
            (Flavour::Px4, MissionKind::Fence) => MissionItem {
                frame: 5,
                autocontinue: 0,
                ..*item
            },
            _ => *item,
        }
    }
}

/// ArduPilot's storage of a mission item (`AP_Mission::mavlink_int_to_mission_cmd` and back):
/// frames without the `_INT`, no location on items that have none, centimetre altitudes, and
/// each command's own parameter fields.
fn ardupilot_stored(item: &MissionItem) -> MissionItem {
    let positional = has_position(MissionKind::Mission, item.command);
    let mut s = MissionItem {
        current: 0,
        autocontinue: 1,
        ..*item
    };
    if positional {
        s.frame = match item.frame {
            5 => 0,
            6 => 3,
            11 => 10,
            f => f,
        };
        s.z = (item.z * 100.0).round() / 100.0;
    } else {
        (s.frame, s.x, s.y, s.z) = (0, 0, 0, 0.0);
    }
    let p = [item.param1, item.param2, item.param3, item.param4];
    let out = match item.command {
        items::CMD_NAV_WAYPOINT => [p[0].trunc(), 0.0, 0.0, 0.0],
        items::CMD_NAV_LOITER_UNLIM => [0.0, 0.0, p[2], 0.0],
        items::CMD_NAV_LOITER_TIME => [p[0].trunc(), 0.0, if p[2] < 0.0 { -1.0 } else { 1.0 }, 0.0],
        items::CMD_NAV_RETURN_TO_LAUNCH => [0.0; 4],
        items::CMD_NAV_LAND => [p[0], 0.0, 0.0, 1.0],
        items::CMD_NAV_TAKEOFF => [p[0], 0.0, 0.0, 0.0],
        items::CMD_DO_CHANGE_SPEED => [p[0].trunc(), p[1], p[2], 0.0],
        _ => p,
    };
    (s.param1, s.param2, s.param3, s.param4) = (out[0], out[1], out[2], out[3]);
    s
}

mod protocol;

/// Great-circle distance between two (lat, lon) in degrees on a sphere of the mean Earth
/// radius, metres (PX4's `get_distance_to_next_waypoint`).
pub fn great_circle_m(a: (f64, f64), b: (f64, f64)) -> f64 {
    const R: f64 = 6_371_000.0;
    let (la, lb) = (a.0.to_radians(), b.0.to_radians());
    let dlat = lb - la;
    let dlon = (b.1 - a.1).to_radians();
    let h = (dlat / 2.0).sin().powi(2) + la.cos() * lb.cos() * (dlon / 2.0).sin().powi(2);
    2.0 * R * h.sqrt().min(1.0).asin()
}

/// The first item of a mission with a position (PX4 checks its distance before flying).
pub fn first_position(mission: &[MissionItem]) -> Option<&MissionItem> {
    mission
        .iter()
        .find(|it| has_position(MissionKind::Mission, it.command))
}

/// The port vehicle `system_id` sends from when the one with system id 1 sends from `base`
/// (PX4 SITL: instance = system id - 1); `None` past 65535 (or for system id 0).
pub fn instance_port(base: u16, system_id: u8) -> Option<u16> {
    let offset = u16::from(system_id).checked_sub(1)?;
    base.checked_add(offset)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ardupilot_stores_items_as_the_real_one_reported_them() {
        let mut loiter = MissionItem::global(3, items::CMD_NAV_LOITER_TIME, 10, 20, 30.0);
        loiter.param1 = 4.2;
        let s = Flavour::ArduPilot.stored(MissionKind::Mission, &loiter);
        assert_eq!((s.frame, s.param1, s.param3), (3, 4.0, 1.0));
        let mut delay = MissionItem::global(2, items::CMD_NAV_DELAY, 0, 0, 0.0);
        delay.frame = items::FRAME_MISSION;
        (delay.param1, delay.param2) = (3.7, -1.0);
        let s = Flavour::ArduPilot.stored(MissionKind::Mission, &delay);
        assert_eq!((s.frame, s.param1, s.param2), (0, 3.7, -1.0));
        let rtl = MissionItem::global(5, items::CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0.0);
        assert_eq!(
            Flavour::ArduPilot.stored(MissionKind::Mission, &rtl).frame,
            0
        );
        let v = MissionItem::global(0, items::CMD_FENCE_POLYGON_VERTEX_EXCLUSION, 1, 2, 0.0);
        assert_eq!(Flavour::ArduPilot.stored(MissionKind::Fence, &v), v);
        let p = Flavour::Px4.stored(MissionKind::Fence, &v);
        assert_eq!((p.frame, p.autocontinue), (5, 0));
    }

    #[test]
    fn modes_round_trip_through_their_encodings() {
        for f in [Flavour::Generic, Flavour::ArduPilot] {
            assert_eq!(f.requested_mode(4.0, 0.0), Some(Mode::Guided));
            assert_eq!(f.custom_mode(Mode::Mission), 3);
        }
        let px4 = Flavour::Px4;
        assert_eq!(px4.requested_mode(4.0, 3.0), Some(Mode::Hold));
        assert_eq!(
            px4.requested_mode(4.0, 0.0),
            Some(Mode::Mission),
            "GUIDED's numbers"
        );
        assert_eq!(px4.custom_mode(px4.boot_mode()), 0x0304_0000);
        assert_eq!(px4.requested_mode(7.0, 0.0), None);
    }

    #[test]
    fn arming_refusals_follow_the_measured_boot() {
        let window = Duration::from_secs(8);
        let at = |s: f64| {
            Flavour::ArduPilot
                .arming_refusal(Duration::from_secs_f64(s), window)
                .map(|r| r.1)
        };
        assert_eq!(at(0.5), Some("Arm: System not initialised"));
        assert_eq!(at(3.0), Some("Arm: Accels inconsistent"));
        assert_eq!(at(7.0), Some("Arm: Gyros inconsistent"));
        assert_eq!(at(8.0), None);
        let px4 = Flavour::Px4.arming_refusal(Duration::from_secs(1), window);
        assert_eq!(
            px4.map(|r| r.0),
            Some(MavResult::MAV_RESULT_TEMPORARILY_REJECTED)
        );
    }

    #[test]
    fn px4_instances_send_from_18570_plus_their_instance() {
        assert_eq!(Flavour::Px4.default_base_port(), Some(18570));
        assert_eq!(Flavour::ArduPilot.default_base_port(), None);
        assert_eq!(instance_port(18570, 1), Some(18570));
        assert_eq!(instance_port(18570, 3), Some(18572));
        assert_eq!(instance_port(65535, 2), None);
        assert_eq!(instance_port(18570, 0), None);
    }
}
