//! What differs between autopilot families, in one table: how a mission is laid out (ArduPilot's
//! home slot at seq 0), which commands start it on the ground and in flight, how a vehicle is
//! told to hold, and how flight modes are encoded. The family comes from HEARTBEAT.autopilot,
//! never from the component id (mavlink.io, heartbeat.md). Everything else in the crate asks
//! this module instead of testing the autopilot itself.
//!
//! Sources, per convention:
//! - ArduCopter mode numbers (AUTO 3, GUIDED 4, LOITER 5, RTL 6, LAND 9) and DO_SET_MODE with
//!   param1 = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED: MAVSDK `ardupilot_custom_mode.hpp`, research
//!   notes section 4.
//! - ArduCopter refuses MISSION_START unless param1 = param2 = 0 ("first-item/last item not
//!   supported") and starts or resumes from its stored index, so a new mission is pointed at
//!   its first item with DO_SET_MISSION_CURRENT first: research notes 9.1.
//! - ArduPilot keeps home at seq 0 of a mission: mavlink.io mission.md, research notes 1.3/9.
//! - PX4 packs main mode in custom_mode bits 16-23 and sub mode in bits 24-31
//!   (`px4_custom_mode.h`); DO_SET_MODE param2 = main mode, param3 = sub mode (MAVSDK
//!   `system_impl.cpp`); AUTO = 4 with sub modes LOITER 3, MISSION 4, RTL 5, LAND 6: research
//!   notes 4 and 9.2.
//! - PX4 accepts MISSION_START(param1 = first item) on the ground and in flight, answers
//!   DO_SET_MISSION_CURRENT with UNSUPPORTED (v1.15), and has no home slot: research notes 9.2.
//! - A mission uploaded over the one being flown: ArduPilot truncates its stored mission to the
//!   new count at MISSION_COUNT and writes each item in place as it arrives
//!   (`MissionItemProtocol_Waypoints::truncate`, `replace_item`), while the active command,
//!   kept in memory, is finished first ("replacing the current active command will have no
//!   effect until the command is restarted", `AP_Mission::replace_cmd`); PX4 receives it into
//!   its inactive storage and switches at the final ACK (`MavlinkMissionManager`,
//!   `_transfer_dataman_id`: "use inactive storage for transmission"), then flies it from its
//!   current item, 0 unless flagged.

use super::dialect::{MavAutopilot, MavCmd, MavModeFlag};

/// The autopilot families whose conventions differ on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Family {
    ArduPilot,
    Px4,
    /// Anything else (our generic simulators among them): the common dialect's conventions
    /// (MISSION_START names its first item) with ArduCopter's mode numbers, no home slot.
    Generic,
}

/// ArduCopter custom modes.
pub mod ardupilot_mode {
    pub const AUTO: u32 = 3;
    pub const GUIDED: u32 = 4;
    pub const LOITER: u32 = 5;
    pub const RTL: u32 = 6;
    pub const LAND: u32 = 9;
}

/// PX4 main modes and AUTO sub modes (`px4_custom_mode.h`).
pub mod px4_mode {
    pub const MAIN_POSCTL: u32 = 3;
    pub const MAIN_AUTO: u32 = 4;
    pub const SUB_LOITER: u32 = 3;
    pub const SUB_MISSION: u32 = 4;
    pub const SUB_RTL: u32 = 5;
    pub const SUB_LAND: u32 = 6;

    /// HEARTBEAT.custom_mode of a main and sub mode.
    pub const fn custom_mode(main: u32, sub: u32) -> u32 {
        (main << 16) | (sub << 24)
    }

    /// (main, sub) of a HEARTBEAT.custom_mode.
    pub const fn split(custom_mode: u32) -> (u32, u32) {
        ((custom_mode >> 16) & 0xff, (custom_mode >> 24) & 0xff)
    }
}

/// Which step of the start sequence a command is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartStage {
    /// A flight mode the vehicle must be in before arming.
    Mode,
    Arm,
    /// Point the stored mission at its first item.
    SetCurrent,
    Start,
}

/// One COMMAND_LONG of a start sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartCommand {
    pub stage: StartStage,
    pub command: MavCmd,
    pub params: [f32; 7],
}

/// What a vehicle that must stop flying its mission is told to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hold {
    Loiter,
    ReturnToLaunch,
    Land,
}

impl Hold {
    pub fn as_str(self) -> &'static str {
        match self {
            Hold::Loiter => "loiter",
            Hold::ReturnToLaunch => "rtl",
            Hold::Land => "land",
        }
    }
}

/// How a vehicle takes a mission uploaded over the one it flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Replacement {
    /// Items are written into the stored mission as they arrive; the item being flown is
    /// finished as it was, then the next one is read from storage (ArduPilot).
    InPlace,
    /// The old mission stays until the final ACK, then the new one is flown from item 0 (PX4).
    AtFinalAck,
}

/// DO_SET_MODE's param1: the mode is a custom (autopilot-specific) one.
const CUSTOM_MODE_ENABLED: f32 = 1.0;

fn command(stage: StartStage, command: MavCmd, p: [f32; 3]) -> StartCommand {
    StartCommand {
        stage,
        command,
        params: [p[0], p[1], p[2], 0.0, 0.0, 0.0, 0.0],
    }
}

fn set_mode(main: u32, sub: u32) -> StartCommand {
    command(
        StartStage::Mode,
        MavCmd::MAV_CMD_DO_SET_MODE,
        [CUSTOM_MODE_ENABLED, main as f32, sub as f32],
    )
}

const ARM: [f32; 3] = [1.0, 0.0, 0.0];

impl Family {
    pub fn from_heartbeat(autopilot: MavAutopilot) -> Self {
        match autopilot {
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA => Family::ArduPilot,
            MavAutopilot::MAV_AUTOPILOT_PX4 => Family::Px4,
            _ => Family::Generic,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Family::ArduPilot => "ardupilot",
            Family::Px4 => "px4",
            Family::Generic => "generic",
        }
    }

    /// Seq 0 of a mission is the autopilot's home, not a mission item.
    pub fn home_slot(self) -> bool {
        self == Family::ArduPilot
    }

    /// How a mission uploaded in flight replaces the old one. The generic family is read as
    /// ArduPilot: the safer assumption about an autopilot nobody described (and what our
    /// generic simulators do with the item being flown).
    pub fn replacement(self) -> Replacement {
        match self {
            Family::ArduPilot | Family::Generic => Replacement::InPlace,
            Family::Px4 => Replacement::AtFinalAck,
        }
    }

    /// Whether a HEARTBEAT's custom_mode is the mode that flies the stored mission (ArduCopter
    /// AUTO; PX4 AUTO/MISSION).
    pub fn flies_mission(self, custom_mode: u32) -> bool {
        match self {
            Family::ArduPilot | Family::Generic => custom_mode == ardupilot_mode::AUTO,
            Family::Px4 => {
                px4_mode::split(custom_mode) == (px4_mode::MAIN_AUTO, px4_mode::SUB_MISSION)
            }
        }
    }

    /// The commands that start a freshly uploaded mission at `first_seq`, for a vehicle on the
    /// ground or already flying. Arming is part of the ground sequence only.
    pub fn start_sequence(self, airborne: bool, first_seq: u16) -> Vec<StartCommand> {
        let arm = command(StartStage::Arm, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, ARM);
        let start = |p1: f32| {
            command(
                StartStage::Start,
                MavCmd::MAV_CMD_MISSION_START,
                [p1, 0.0, 0.0],
            )
        };
        let set_current = command(
            StartStage::SetCurrent,
            MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
            [f32::from(first_seq), 0.0, 0.0],
        );
        match (self, airborne) {
            // ArduPilot: MISSION_START(0, 0) starts at the first item from the ground, but in
            // flight it resumes at the stored index, so the new mission is pointed at its first
            // item first.
            (Family::ArduPilot, false) => {
                vec![set_mode(ardupilot_mode::GUIDED, 0), arm, start(0.0)]
            }
            (Family::ArduPilot, true) => vec![set_current, start(0.0)],
            // PX4: hold in AUTO/LOITER on the ground, arm, then MISSION_START at the first item
            // (also in flight: DO_SET_MISSION_CURRENT is unsupported).
            (Family::Px4, false) => vec![
                set_mode(px4_mode::MAIN_AUTO, px4_mode::SUB_LOITER),
                arm,
                start(f32::from(first_seq)),
            ],
            (Family::Px4, true) => vec![start(f32::from(first_seq))],
            // The common dialect's reading: MISSION_START names its first item.
            (Family::Generic, false) => vec![
                set_mode(ardupilot_mode::GUIDED, 0),
                arm,
                start(f32::from(first_seq)),
            ],
            (Family::Generic, true) => vec![set_current, start(f32::from(first_seq))],
        }
    }

    /// The command that makes a flying vehicle stop its mission and `hold`.
    pub fn hold_command(self, hold: Hold) -> StartCommand {
        let mut c = match self {
            Family::ArduPilot | Family::Generic => set_mode(
                match hold {
                    Hold::Loiter => ardupilot_mode::LOITER,
                    Hold::ReturnToLaunch => ardupilot_mode::RTL,
                    Hold::Land => ardupilot_mode::LAND,
                },
                0,
            ),
            Family::Px4 => set_mode(
                px4_mode::MAIN_AUTO,
                match hold {
                    Hold::Loiter => px4_mode::SUB_LOITER,
                    Hold::ReturnToLaunch => px4_mode::SUB_RTL,
                    Hold::Land => px4_mode::SUB_LAND,
                },
            ),
        };
        c.stage = StartStage::Mode;
        c
    }
}

/// True when a HEARTBEAT's base_mode says the vehicle is armed.
pub fn heartbeat_armed(base_mode: MavModeFlag) -> bool {
    base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stages(seq: &[StartCommand]) -> Vec<(StartStage, MavCmd, [f32; 3])> {
        seq.iter()
            .map(|c| (c.stage, c.command, [c.params[0], c.params[1], c.params[2]]))
            .collect()
    }

    #[test]
    fn ardupilot_starts_with_mission_start_zero_and_points_a_flying_vehicle_first() {
        use MavCmd::*;
        assert_eq!(
            stages(&Family::ArduPilot.start_sequence(false, 1)),
            vec![
                (StartStage::Mode, MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0.0]),
                (
                    StartStage::Arm,
                    MAV_CMD_COMPONENT_ARM_DISARM,
                    [1.0, 0.0, 0.0]
                ),
                (StartStage::Start, MAV_CMD_MISSION_START, [0.0, 0.0, 0.0]),
            ]
        );
        assert_eq!(
            stages(&Family::ArduPilot.start_sequence(true, 1)),
            vec![
                (
                    StartStage::SetCurrent,
                    MAV_CMD_DO_SET_MISSION_CURRENT,
                    [1.0, 0.0, 0.0]
                ),
                (StartStage::Start, MAV_CMD_MISSION_START, [0.0, 0.0, 0.0]),
            ]
        );
    }

    #[test]
    fn px4_uses_its_own_modes_and_the_first_item_parameter_also_in_flight() {
        use MavCmd::*;
        assert_eq!(
            stages(&Family::Px4.start_sequence(false, 0)),
            vec![
                (StartStage::Mode, MAV_CMD_DO_SET_MODE, [1.0, 4.0, 3.0]),
                (
                    StartStage::Arm,
                    MAV_CMD_COMPONENT_ARM_DISARM,
                    [1.0, 0.0, 0.0]
                ),
                (StartStage::Start, MAV_CMD_MISSION_START, [0.0, 0.0, 0.0]),
            ]
        );
        let flying = Family::Px4.start_sequence(true, 2);
        assert_eq!(
            stages(&flying),
            vec![(StartStage::Start, MAV_CMD_MISSION_START, [2.0, 0.0, 0.0])]
        );
        assert!(!flying
            .iter()
            .any(|c| c.command == MAV_CMD_DO_SET_MISSION_CURRENT));
    }

    #[test]
    fn holds_and_mode_encodings() {
        let h = Family::Px4.hold_command(Hold::ReturnToLaunch);
        assert_eq!(&h.params[..3], &[1.0, 4.0, 5.0]);
        let h = Family::ArduPilot.hold_command(Hold::Loiter);
        assert_eq!(&h.params[..2], &[1.0, 5.0]);
        let m = px4_mode::custom_mode(px4_mode::MAIN_AUTO, px4_mode::SUB_LOITER);
        assert_eq!(m, 0x0304_0000);
        assert_eq!(px4_mode::split(m), (4, 3));
        assert!(Family::ArduPilot.home_slot() && !Family::Px4.home_slot());
        assert_eq!(
            Family::from_heartbeat(MavAutopilot::MAV_AUTOPILOT_PX4),
            Family::Px4
        );
        let mission = px4_mode::custom_mode(px4_mode::MAIN_AUTO, px4_mode::SUB_MISSION);
        assert!(Family::Px4.flies_mission(mission) && !Family::Px4.flies_mission(m));
        assert!(Family::ArduPilot.flies_mission(ardupilot_mode::AUTO));
        assert!(!Family::Generic.flies_mission(ardupilot_mode::RTL));
    }
}
