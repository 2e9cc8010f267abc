//! Vehicle discovery and liveness for a ground station, as a pure state machine: a vehicle is
//! discovered by its first HEARTBEAT (any MAV_TYPE but GCS), remembered with the link it spoke
//! on, and any later message from it counts as a sign of life. Frames from other ground
//! stations never create vehicles.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use super::dialect::{MavAutopilot, MavType};
use super::heartbeat::{Liveness, LivenessMonitor};
use super::Msg;

/// What the monitor knows of one vehicle.
#[derive(Debug, Clone)]
pub struct VehicleInfo {
    pub system: u8,
    pub component: u8,
    /// The link the vehicle was last heard on.
    pub link: usize,
    pub autopilot: MavAutopilot,
    pub mav_type: MavType,
    pub liveness: LivenessMonitor,
}

/// A change in the fleet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FleetEvent {
    Discovered { system: u8, link: usize },
    Lost { system: u8 },
    Returned { system: u8 },
}

#[derive(Debug, Clone)]
pub struct FleetMonitor {
    lost_after: Duration,
    vehicles: BTreeMap<u8, VehicleInfo>,
}

impl FleetMonitor {
    pub fn new(lost_after: Duration) -> Self {
        Self {
            lost_after,
            vehicles: BTreeMap::new(),
        }
    }

    /// Feeds one received frame; returns what changed.
    pub fn on_frame(
        &mut self,
        link: usize,
        system: u8,
        component: u8,
        msg: &Msg,
        now: Instant,
    ) -> Option<FleetEvent> {
        if let Some(v) = self.vehicles.get_mut(&system) {
            v.link = link;
            return v.liveness.on_message(now).map(|l| match l {
                Liveness::Returned => FleetEvent::Returned { system },
                Liveness::Lost => FleetEvent::Lost { system },
            });
        }
        let Msg::HEARTBEAT(h) = msg else { return None };
        if h.mavtype == MavType::MAV_TYPE_GCS || h.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID
        {
            return None;
        }
        self.vehicles.insert(
            system,
            VehicleInfo {
                system,
                component,
                link,
                autopilot: h.autopilot,
                mav_type: h.mavtype,
                liveness: LivenessMonitor::new(self.lost_after, now),
            },
        );
        Some(FleetEvent::Discovered { system, link })
    }

    /// Declares vehicles lost whose silence reached the timeout.
    pub fn check(&mut self, now: Instant) -> Vec<FleetEvent> {
        self.vehicles
            .values_mut()
            .filter_map(|v| {
                v.liveness
                    .check(now)
                    .map(|_| FleetEvent::Lost { system: v.system })
            })
            .collect()
    }

    /// The earliest moment a vehicle could be declared lost.
    pub fn poll_timeout(&self) -> Option<Instant> {
        self.vehicles
            .values()
            .filter_map(|v| v.liveness.poll_timeout())
            .min()
    }

    pub fn get(&self, system: u8) -> Option<&VehicleInfo> {
        self.vehicles.get(&system)
    }

    pub fn alive(&self) -> impl Iterator<Item = &VehicleInfo> {
        self.vehicles.values().filter(|v| v.liveness.is_alive())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::dialect;
    use crate::mavlink::heartbeat::gcs_heartbeat;

    fn vehicle_heartbeat() -> Msg {
        Msg::HEARTBEAT(dialect::HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: dialect::MavModeFlag::empty(),
            system_status: dialect::MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    #[test]
    fn discovers_by_heartbeat_tracks_liveness_and_ignores_ground_stations() {
        let t0 = Instant::now();
        let mut f = FleetMonitor::new(Duration::from_secs(3));
        assert_eq!(f.on_frame(0, 255, 190, &gcs_heartbeat(), t0), None);
        let pos = Msg::default_message_from_id(33).unwrap();
        assert_eq!(
            f.on_frame(0, 1, 1, &pos, t0),
            None,
            "a non-heartbeat does not discover"
        );
        assert_eq!(
            f.on_frame(0, 1, 1, &vehicle_heartbeat(), t0),
            Some(FleetEvent::Discovered { system: 1, link: 0 })
        );
        assert_eq!(
            f.on_frame(1, 2, 1, &vehicle_heartbeat(), t0),
            Some(FleetEvent::Discovered { system: 2, link: 1 })
        );
        // Vehicle 1 keeps talking (any message), vehicle 2 goes silent.
        assert_eq!(f.on_frame(0, 1, 1, &pos, t0 + Duration::from_secs(2)), None);
        assert_eq!(f.poll_timeout(), Some(t0 + Duration::from_secs(3)));
        assert_eq!(
            f.check(t0 + Duration::from_secs(3)),
            vec![FleetEvent::Lost { system: 2 }]
        );
        assert_eq!(f.alive().map(|v| v.system).collect::<Vec<_>>(), vec![1]);
        assert_eq!(
            f.on_frame(1, 2, 1, &pos, t0 + Duration::from_secs(4)),
            Some(FleetEvent::Returned { system: 2 })
        );
        assert_eq!(f.get(2).unwrap().link, 1);
    }

    use mavlink::Message;
}
