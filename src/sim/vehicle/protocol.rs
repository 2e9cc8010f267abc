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
        if matches!(msg, Msg::HEARTBEAT(_)) && from.system == self.cfg.gcs_failsafe.gcs_system {
            self.gcs_heard(now);
        }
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

/// ArduCopter's boot texts not tied to a refusal, sent once each.
#[derive(Debug, Default)]
pub(super) struct BootTexts {
    prearm: bool,
    origin: bool,
}

impl SimVehicle {
    /// The MISSION_SET_CURRENT message: PX4 says "WPM: WP CURR CMD: Not in list" for an item
    /// past the mission (`handle_mission_set_current`).
    pub(super) fn mission_set_current(&mut self, seq: u16) {
        if self.set_current_by_request(seq) != MavResult::MAV_RESULT_ACCEPTED
            && self.flavour() == Flavour::Px4
        {
            self.status_text(
                MavSeverity::MAV_SEVERITY_CRITICAL,
                "WPM: WP CURR CMD: Not in list",
            );
        }
    }

    /// With each heartbeat: SYSTEM_TIME (PX4 and the generic vehicle stream it; ArduPilot,
    /// like its other streams, not unasked), and ArduCopter's boot texts: "PreArm: Need
    /// Position Estimate" until the GPS is ready, "EKF3 IMU0 origin set" and "EKF3 IMU0 is
    /// using GPS" at 4.0 of the measured 4.8 s before arming was possible (research 9, 9.1).
    pub(super) fn once_a_second(&mut self) {
        if self.flavour() != Flavour::ArduPilot {
            self.queue
                .push_back(Msg::SYSTEM_TIME(dialect::SYSTEM_TIME_DATA {
                    // No wall clock in the model: 0 is "unknown" (no GPS time).
                    time_unix_usec: 0,
                    time_boot_ms: (self.sim_time * 1000.0) as u32,
                }));
            return;
        }
        if !self.boot_texts.prearm && !self.gps_ready() {
            self.boot_texts.prearm = true;
            self.status_text(
                MavSeverity::MAV_SEVERITY_CRITICAL,
                "PreArm: Need Position Estimate",
            );
        }
        let origin_at = self.cfg.arm_after().mul_f64(4.0 / 4.8);
        if !self.boot_texts.origin && self.since_boot() >= origin_at {
            self.boot_texts.origin = true;
            self.status_text(MavSeverity::MAV_SEVERITY_INFO, "EKF3 IMU0 origin set");
            self.status_text(MavSeverity::MAV_SEVERITY_INFO, "EKF3 IMU0 is using GPS");
        }
    }
}
