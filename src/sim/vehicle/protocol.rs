//! The simulated vehicle's side of the mission protocol beyond its server's rules: frames in
//! with their MAVLink version, ArduCopter refusing to clear the mission it is flying (an upload,
//! even of 0 items, is taken: `AP_Mission::clear` fails while the mission runs; research §1.3),
//! the server's texts as STATUSTEXT, and the plan ids MISSION_CURRENT reports.

use super::*;
use crate::mavlink::MavlinkVersion;

impl SimVehicle {
    /// A frame's message and the MAVLink version it came in.
    pub fn handle_frame(
        &mut self,
        from: Endpoint,
        msg: &Msg,
        version: MavlinkVersion,
        now: Instant,
    ) {
        self.update(now);
        if !self.refuses_clear(from, msg) {
            self.server.handle_frame(from, msg, version, now);
        }
        self.after_server(now);
        self.on_message(from, msg, now);
    }

    /// ArduCopter: MISSION_CLEAR_ALL of the mission while flying it in AUTO is answered ERROR.
    fn refuses_clear(&mut self, from: Endpoint, msg: &Msg) -> bool {
        let Msg::MISSION_CLEAR_ALL(c) = msg else {
            return false;
        };
        let mission = matches!(
            c.mission_type,
            dialect::MavMissionType::MAV_MISSION_TYPE_MISSION
                | dialect::MavMissionType::MAV_MISSION_TYPE_ALL
        );
        let running =
            self.mode == Mode::Mission && matches!(self.activity, Activity::Mission { .. });
        if self.flavour() != Flavour::ArduPilot
            || !mission
            || !running
            || !self.me.accepts(c.target_system, c.target_component)
        {
            return false;
        }
        self.queue
            .push_back(Msg::MISSION_ACK(dialect::MISSION_ACK_DATA {
                target_system: from.system,
                target_component: from.component,
                mavtype: dialect::MavMissionResult::MAV_MISSION_ERROR,
                mission_type: c.mission_type,
                opaque_id: 0,
            }));
        true
    }

    /// MISSION_CURRENT's mission_id, fence_id and rally_points_id: the server's plan ids (PX4
    /// CRC32s, ArduPilot none).
    pub(super) fn plan_ids(&self) -> (u32, u32, u32) {
        (
            self.server.opaque_id(MissionKind::Mission),
            self.server.opaque_id(MissionKind::Fence),
            self.server.opaque_id(MissionKind::Rally),
        )
    }
}
