//! The MAVLink layer: our vocabulary over rust-mavlink's common dialect, a sans-IO frame codec,
//! sans-IO mission/fence transfer engines (client and server), heartbeat liveness, and the
//! conversions between plain mission items and MAVLink messages.
//!
//! Nothing here touches a socket or the clock: time arrives as `now: Instant`, bytes arrive as
//! slices, and every engine returns the messages to send and its next deadline. The transport
//! code in `link` and the binaries connect these to the world. rust-mavlink types do not leave
//! this module tree except through `Msg` in the link layer.
//!
//! Owns our MAVLink vocabulary (`Msg`, `Endpoint`, `MissionKind`, `RetryConfig`), the codec
//! and the protocol engines; the only module that names the rust-mavlink crate (tidy). May not
//! touch any other module of the crate (it names none: `link`, `sim` and the bridge build on
//! it), nor sockets, files or the clock outside its tests.

pub mod autopilot;
pub mod codec;
pub mod command;
pub mod fleet;
pub mod heartbeat;
pub mod items;
pub mod readback;
pub mod server;
pub mod signing;
pub mod transfer;

use std::time::Duration;

pub use mavlink::dialects::common as dialect;
pub use mavlink::MavlinkVersion;

/// The message type of our dialect.
pub type Msg = dialect::MavMessage;

/// MAV_COMP_ID_AUTOPILOT1: the component a vehicle's autopilot speaks from.
pub const COMP_AUTOPILOT: u8 = 1;
/// MAV_COMP_ID_MISSIONPLANNER: the component a ground station speaks from.
pub const COMP_MISSIONPLANNER: u8 = 190;

/// The system a message is addressed to (`None` for broadcasts without target fields).
pub fn target_system(msg: &Msg) -> Option<u8> {
    use mavlink::Message;
    msg.target_system_id()
}

/// One side of a conversation: a MAVLink system and component.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Endpoint {
    pub system: u8,
    pub component: u8,
}

impl Endpoint {
    pub const fn new(system: u8, component: u8) -> Self {
        Self { system, component }
    }

    /// True when a message with these target fields is meant for us: addressed to our system
    /// (or broadcast, 0) and to our component (or to any component, 0).
    pub fn accepts(&self, target_system: u8, target_component: u8) -> bool {
        (target_system == self.system || target_system == 0)
            && (target_component == self.component || target_component == 0)
    }
}

/// Where a system speaks to us: one of our links (its index) and the system id on it. System
/// ids are unique per link, not across links: several radio networks each have their own.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Address {
    pub link: usize,
    pub system: u8,
}

impl Address {
    pub const fn new(link: usize, system: u8) -> Self {
        Self { link, system }
    }
}

/// The plan a transfer carries (MAV_MISSION_TYPE).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MissionKind {
    Mission,
    Fence,
    Rally,
}

impl MissionKind {
    pub fn to_mav(self) -> dialect::MavMissionType {
        match self {
            MissionKind::Mission => dialect::MavMissionType::MAV_MISSION_TYPE_MISSION,
            MissionKind::Fence => dialect::MavMissionType::MAV_MISSION_TYPE_FENCE,
            MissionKind::Rally => dialect::MavMissionType::MAV_MISSION_TYPE_RALLY,
        }
    }

    /// `None` for MAV_MISSION_TYPE_ALL, which only MISSION_CLEAR_ALL may carry.
    pub fn from_mav(t: dialect::MavMissionType) -> Option<Self> {
        match t {
            dialect::MavMissionType::MAV_MISSION_TYPE_MISSION => Some(MissionKind::Mission),
            dialect::MavMissionType::MAV_MISSION_TYPE_FENCE => Some(MissionKind::Fence),
            dialect::MavMissionType::MAV_MISSION_TYPE_RALLY => Some(MissionKind::Rally),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            MissionKind::Mission => "mission",
            MissionKind::Fence => "fence",
            MissionKind::Rally => "rally",
        }
    }
}

/// Retry policy of one transfer: how long to wait at each step before resending, and how many
/// resends before giving up. Defaults follow QGroundControl and the MAVLink spec: 1.5 s and 5.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetryConfig {
    pub step_timeout: Duration,
    pub retries: u32,
}

impl RetryConfig {
    pub const GROUND_STATION: RetryConfig = RetryConfig {
        step_timeout: Duration::from_millis(1500),
        retries: 5,
    };

    /// The longest a transfer of `messages` steps can take before it must have ended.
    pub fn bound(&self, steps: usize) -> Duration {
        self.step_timeout * ((self.retries + 1) * (steps as u32 + 1))
    }
}
