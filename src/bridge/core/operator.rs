//! Fences and targets an operator's ground station uploads to the bridge (which answers as a
//! vehicle would, through its own `MissionServer`): a fence replaces the zone set, waypoints
//! become new targets, and the remaining work is re-planned around them.

use std::time::Instant;

use super::{Bridge, Phase, Target};
use crate::bridge::events::{EventKind, Trigger};
use crate::fleet::Coordinates;
use crate::geodesy::{e7_to_deg, LatLonAlt, LocalFrame};
use crate::geometry::Point;
use crate::mavlink::items::{fence_regions, FenceRegion, MissionItem, CMD_NAV_WAYPOINT};
use crate::mavlink::server::ServerEvent;
use crate::mavlink::MissionKind;
use crate::scenario::{Waypoint, Zone};

impl Bridge {
    /// Sends the server's replies and acts on completed operator uploads.
    pub(super) fn after_server(&mut self, now: Instant) {
        while let Some(m) = self.server.poll_transmit() {
            if let Some(to) = crate::mavlink::target_system(&m) {
                self.out.push_back((to, m));
            }
        }
        while let Some(ev) = self.server.poll_event() {
            let ServerEvent::PlanReplaced { kind, from, .. } = ev else {
                continue;
            };
            let items = self.server.items(kind).to_vec();
            match kind {
                MissionKind::Fence => self.on_fence(from.system, &items, now),
                MissionKind::Mission => self.on_new_targets(from.system, &items, now),
                MissionKind::Rally => {}
            }
        }
    }

    /// A raw document point for a geodetic degE7 position.
    pub(super) fn raw_point(&mut self, lat_e7: i32, lon_e7: i32) -> Point {
        let (lat, lon) = (e7_to_deg(lat_e7), e7_to_deg(lon_e7));
        match self.doc.coordinates {
            Coordinates::Wgs84 => Point::new(lon, lat),
            Coordinates::Local => {
                // Without a frame yet, the first geodetic position received becomes the origin.
                let frame = *self
                    .frame
                    .get_or_insert_with(|| LocalFrame::new(LatLonAlt::new(lat, lon, 0.0)));
                let e = frame.to_enu(LatLonAlt::new(lat, lon, frame.origin().alt_m));
                Point::new(e.x, e.y)
            }
        }
    }

    /// A new fence replaces the zone set; the remaining work is re-planned around it.
    fn on_fence(&mut self, from_system: u8, items: &[MissionItem], now: Instant) {
        let regions = match fence_regions(items) {
            Ok(r) => r,
            Err(e) => {
                self.emit(
                    now,
                    EventKind::PlanFailed {
                        trigger: Trigger::FenceReceived,
                        reason: e.to_string(),
                    },
                );
                return;
            }
        };
        let mut zones = Vec::new();
        for (k, r) in regions.iter().enumerate() {
            let vertices: Vec<Point> = match r {
                FenceRegion::Polygon {
                    inclusion: false,
                    vertices,
                } => vertices
                    .iter()
                    .map(|&(la, lo)| self.raw_point(la, lo))
                    .collect(),
                FenceRegion::Circle {
                    inclusion: false,
                    centre,
                    radius_m,
                } => {
                    // A circumscribed 16-gon keeps at least the radius everywhere.
                    let c = self.raw_point(centre.0, centre.1);
                    let local = self.doc.coordinates == Coordinates::Local;
                    let steps = 16;
                    let r_out =
                        f64::from(*radius_m) / (std::f64::consts::PI / f64::from(steps)).cos();
                    (0..steps)
                        .map(|j| {
                            let a = std::f64::consts::TAU * f64::from(j) / f64::from(steps);
                            let (de, dn) = (r_out * a.cos(), r_out * a.sin());
                            if local {
                                Point::new(c.x + de, c.y + dn)
                            } else {
                                // Metres to degrees near the centre (raw wgs84 points are (lon, lat)).
                                let m_per_deg_lat = 111_320.0;
                                let m_per_deg_lon = m_per_deg_lat * c.y.to_radians().cos();
                                Point::new(c.x + de / m_per_deg_lon, c.y + dn / m_per_deg_lat)
                            }
                        })
                        .collect()
                }
                // Inclusion regions bound the flight area; the planner only avoids exclusions.
                _ => continue,
            };
            match crate::geometry::Polygon::new(vertices) {
                Ok(polygon) => zones.push(Zone {
                    id: format!("fence{}", k + 1),
                    polygon,
                }),
                Err(e) => {
                    self.emit(
                        now,
                        EventKind::PlanFailed {
                            trigger: Trigger::FenceReceived,
                            reason: format!("fence region {}: {e}", k + 1),
                        },
                    );
                    return;
                }
            }
        }
        let names = zones.iter().map(|z| z.id.clone()).collect();
        self.zones = zones;
        self.emit(
            now,
            EventKind::FenceReceived {
                from_system,
                zones: names,
            },
        );
        if self.replanning_pays() {
            self.replan_due = Some((Trigger::FenceReceived, now));
        }
    }

    /// Waypoints uploaded to the bridge become new targets.
    fn on_new_targets(&mut self, from_system: u8, items: &[MissionItem], now: Instant) {
        let mut ids = Vec::new();
        for it in items
            .iter()
            .filter(|it| it.command == CMD_NAV_WAYPOINT && (it.x != 0 || it.y != 0))
        {
            self.received_targets += 1;
            let id = format!("op{}", self.received_targets);
            let pos = self.raw_point(it.x, it.y);
            self.targets.push(Target {
                waypoint: Waypoint {
                    id: id.clone(),
                    pos,
                    kind: self.settings.target_type.clone(),
                },
                visited: None,
            });
            ids.push(id);
        }
        if ids.is_empty() {
            return;
        }
        if self.phase == Phase::Done {
            self.phase = Phase::Flying;
        }
        self.emit(
            now,
            EventKind::TargetsReceived {
                from_system,
                targets: ids,
            },
        );
        if self.planned() {
            self.replan_due = Some((Trigger::TargetsReceived, now));
        }
    }
}
