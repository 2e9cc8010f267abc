//! Vehicle discovery and liveness for a ground station, as a pure state machine: a vehicle is
//! discovered by its first HEARTBEAT (any MAV_TYPE but GCS), remembered with the link it spoke
//! on, and any later message from it counts as a sign of life. Frames from other ground
//! stations never create vehicles.
//!
//! A vehicle is known by a [`VehicleKey`]: its system id on one link, or its system id on any
//! link (one system-id space all links share). The caller says which for every frame, so the
//! monitor holds no rule of its own about which links share system ids.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use super::dialect::{MavAutopilot, MavType};
use super::heartbeat::{Liveness, LivenessMonitor};
use super::{Address, Msg};

/// Who a vehicle is: its system id on one link (`link: Some`), or its system id on whichever
/// link it is heard (`link: None`: links that share one system-id space, as every link of a
/// fleet whose links have no names does).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VehicleKey {
    pub link: Option<usize>,
    pub system: u8,
}

impl VehicleKey {
    /// The system at `address`, on that link only.
    pub const fn on(address: Address) -> Self {
        Self {
            link: Some(address.link),
            system: address.system,
        }
    }

    /// The system with this id on any link.
    pub const fn any_link(system: u8) -> Self {
        Self { link: None, system }
    }
}

/// What the monitor knows of one vehicle.
#[derive(Debug, Clone)]
pub struct VehicleInfo {
    pub key: VehicleKey,
    pub component: u8,
    /// The link the vehicle was last heard on (its key's link, when it has one).
    pub link: usize,
    pub autopilot: MavAutopilot,
    pub mav_type: MavType,
    pub liveness: LivenessMonitor,
}

/// A change in the fleet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FleetEvent {
    Discovered { key: VehicleKey, link: usize },
    Lost { key: VehicleKey },
    Returned { key: VehicleKey },
}

#[derive(Debug, Clone)]
pub struct FleetMonitor {
    lost_after: Duration,
    vehicles: BTreeMap<VehicleKey, VehicleInfo>,
}

impl FleetMonitor {
    pub fn new(lost_after: Duration) -> Self {
        Self {
            lost_after,
            vehicles: BTreeMap::new(),
        }
    }

    /// Feeds one frame received on `link` from the vehicle the caller knows as `key`; returns
    /// what changed.
    pub fn on_frame(
        &mut self,
        key: VehicleKey,
        link: usize,
        component: u8,
        msg: &Msg,
        now: Instant,
    ) -> Option<FleetEvent> {
        if let Some(v) = self.vehicles.get_mut(&key) {
            v.link = link;
            return v.liveness.on_message(now).map(|l| match l {
                Liveness::Returned => FleetEvent::Returned { key },
                Liveness::Lost => FleetEvent::Lost { key },
            });
        }
        let Msg::HEARTBEAT(h) = msg else { return None };
        if h.mavtype == MavType::MAV_TYPE_GCS || h.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID
        {
            return None;
        }
        self.vehicles.insert(
            key,
            VehicleInfo {
                key,
                component,
                link,
                autopilot: h.autopilot,
                mav_type: h.mavtype,
                liveness: LivenessMonitor::new(self.lost_after, now),
            },
        );
        Some(FleetEvent::Discovered { key, link })
    }

    /// Declares vehicles lost whose silence reached the timeout.
    pub fn check(&mut self, now: Instant) -> Vec<FleetEvent> {
        self.vehicles
            .values_mut()
            .filter_map(|v| {
                v.liveness
                    .check(now)
                    .map(|_| FleetEvent::Lost { key: v.key })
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

    pub fn get(&self, key: VehicleKey) -> Option<&VehicleInfo> {
        self.vehicles.get(&key)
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
        let any = VehicleKey::any_link;
        let mut f = FleetMonitor::new(Duration::from_secs(3));
        assert_eq!(f.on_frame(any(255), 0, 190, &gcs_heartbeat(), t0), None);
        let pos = Msg::default_message_from_id(33).unwrap();
        assert_eq!(
            f.on_frame(any(1), 0, 1, &pos, t0),
            None,
            "a non-heartbeat does not discover"
        );
        assert_eq!(
            f.on_frame(any(1), 0, 1, &vehicle_heartbeat(), t0),
            Some(FleetEvent::Discovered {
                key: any(1),
                link: 0
            })
        );
        assert_eq!(
            f.on_frame(any(2), 1, 1, &vehicle_heartbeat(), t0),
            Some(FleetEvent::Discovered {
                key: any(2),
                link: 1
            })
        );
        // Vehicle 1 keeps talking (any message), vehicle 2 goes silent.
        let t2 = t0 + Duration::from_secs(2);
        assert_eq!(f.on_frame(any(1), 0, 1, &pos, t2), None);
        assert_eq!(f.poll_timeout(), Some(t0 + Duration::from_secs(3)));
        assert_eq!(
            f.check(t0 + Duration::from_secs(3)),
            vec![FleetEvent::Lost { key: any(2) }]
        );
        let alive: Vec<u8> = f.alive().map(|v| v.key.system).collect();
        assert_eq!(alive, vec![1]);
        assert_eq!(
            f.on_frame(any(2), 1, 1, &pos, t0 + Duration::from_secs(4)),
            Some(FleetEvent::Returned { key: any(2) })
        );
        assert_eq!(
            f.get(any(2)).unwrap().link,
            1,
            "the link it was last heard on"
        );
    }

    #[test]
    fn one_system_id_on_two_links_is_two_vehicles_when_keyed_by_link() {
        let t0 = Instant::now();
        let on = |link, system| VehicleKey::on(Address::new(link, system));
        let mut f = FleetMonitor::new(Duration::from_secs(3));
        let beat = vehicle_heartbeat();
        assert_eq!(
            f.on_frame(on(0, 1), 0, 1, &beat, t0),
            Some(FleetEvent::Discovered {
                key: on(0, 1),
                link: 0
            })
        );
        assert_eq!(
            f.on_frame(on(1, 1), 1, 1, &beat, t0),
            Some(FleetEvent::Discovered {
                key: on(1, 1),
                link: 1
            })
        );
        // Only the one on link 1 keeps talking: the one on link 0 alone is lost.
        f.on_frame(on(1, 1), 1, 1, &beat, t0 + Duration::from_secs(2));
        assert_eq!(
            f.check(t0 + Duration::from_secs(3)),
            vec![FleetEvent::Lost { key: on(0, 1) }]
        );
        assert!(f.get(on(1, 1)).unwrap().liveness.is_alive());
        assert!(f.get(VehicleKey::any_link(1)).is_none());
    }

    use mavlink::Message;
}
