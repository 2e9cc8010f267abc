//! A read-only picture of the bridge for people and scripts (the live map, `/api/state`):
//! every vehicle with its position, heading, path and progress, every target with its state,
//! the zones, in geodetic degrees. Plain data, taken at any moment without disturbing the core.

use nalgebra::Vector3;

use super::{Bridge, Phase};
use crate::fleet::Coordinates;
use crate::geodesy::{e7_to_deg, LatLonAlt};
use crate::geometry::Point;
use crate::mavlink::readback::has_position;
use crate::mavlink::MissionKind;

/// The whole picture.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetView {
    /// Seconds since the bridge started.
    pub t: f64,
    /// `waiting`, `flying` or `done`.
    pub phase: &'static str,
    pub vehicles: Vec<VehicleView>,
    pub targets: Vec<TargetView>,
    /// Zone outlines, (lat, lon) degrees.
    pub zones: Vec<ZoneView>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct VehicleView {
    pub id: String,
    pub system: u8,
    /// `ardupilot`, `px4` or `generic`.
    pub autopilot: &'static str,
    /// Heard within the heartbeat timeout.
    pub alive: bool,
    pub given_up: bool,
    /// Last reported position (lat, lon degrees, metres above home).
    pub position: Option<(f64, f64, f64)>,
    /// Course over ground, degrees from north, when moving.
    pub heading_deg: Option<f64>,
    /// The positions of its current mission, in order (lat, lon).
    pub path: Vec<(f64, f64)>,
    /// Its unvisited targets, in order.
    pub assigned: Vec<String>,
    /// Flying its current mission (started and not lost).
    pub flying: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct TargetView {
    pub id: String,
    pub position: (f64, f64),
    pub state: TargetState,
}

#[derive(Debug, Clone, PartialEq)]
pub enum TargetState {
    Open,
    Assigned { vehicle: String },
    Visited { vehicle: String, at: f64 },
}

#[derive(Debug, Clone, PartialEq)]
pub struct ZoneView {
    pub id: String,
    pub outline: Vec<(f64, f64)>,
}

impl Bridge {
    /// The bridge as it stands at `t` seconds after its start.
    pub fn view(&self, t: f64) -> FleetView {
        let vehicles = (0..self.vehicles.len())
            .map(|i| self.vehicle_view(i))
            .collect();
        let targets = (0..self.targets.len())
            .map(|k| {
                let t = &self.targets[k];
                let state = match &t.visited {
                    Some((v, at)) => TargetState::Visited {
                        vehicle: v.clone(),
                        at: *at,
                    },
                    None => match self
                        .vehicles
                        .iter()
                        .find(|v| v.assigned.contains(&k) && v.pipeline.is_active())
                    {
                        Some(v) => TargetState::Assigned {
                            vehicle: v.id.clone(),
                        },
                        None => TargetState::Open,
                    },
                };
                TargetView {
                    id: t.waypoint.id.clone(),
                    position: self.geodetic(t.waypoint.pos),
                    state,
                }
            })
            .collect();
        let zones = self
            .all_zones()
            .iter()
            .map(|z| ZoneView {
                id: z.id.clone(),
                outline: z
                    .polygon
                    .vertices()
                    .iter()
                    .map(|&p| self.geodetic(p))
                    .collect(),
            })
            .collect();
        FleetView {
            t,
            phase: match self.phase {
                Phase::WaitingForFleet { .. } => "waiting",
                Phase::Flying => "flying",
                Phase::Done => "done",
                Phase::Resuming { .. } => "resuming",
            },
            vehicles,
            targets,
            zones,
        }
    }

    fn vehicle_view(&self, i: usize) -> VehicleView {
        let v = &self.vehicles[i];
        let path = v.mission.as_ref().map_or_else(Vec::new, |m| {
            m.items
                .iter()
                .skip(usize::from(v.family.home_slot()))
                .filter(|it| {
                    has_position(MissionKind::Mission, it.command) && (it.x, it.y) != (0, 0)
                })
                .map(|it| (e7_to_deg(it.x), e7_to_deg(it.y)))
                .collect()
        });
        let speed = (v.velocity.x.powi(2) + v.velocity.y.powi(2)).sqrt();
        VehicleView {
            id: v.id.clone(),
            system: v.system,
            autopilot: v.family.as_str(),
            alive: self.alive(i),
            given_up: v.given_up,
            position: v.position.map(|p| (p.lat_deg, p.lon_deg, p.alt_m)),
            heading_deg: (speed > 0.3).then(|| {
                v.velocity
                    .x
                    .atan2(v.velocity.y)
                    .to_degrees()
                    .rem_euclid(360.0)
            }),
            path,
            assigned: v
                .assigned
                .iter()
                .filter(|&&t| self.targets[t].visited.is_none())
                .map(|&t| self.targets[t].waypoint.id.clone())
                .collect(),
            flying: v.pipeline.is_flying() && self.alive(i),
        }
    }

    /// A raw document point as (lat, lon) degrees (local points need the frame; before there is
    /// one they are reported as they are).
    fn geodetic(&self, raw: Point) -> (f64, f64) {
        match (self.doc.coordinates, &self.frame) {
            (Coordinates::Wgs84, _) => (raw.y, raw.x),
            (Coordinates::Local, Some(f)) => {
                let g: LatLonAlt = f.to_geodetic(Vector3::new(raw.x, raw.y, 0.0));
                (g.lat_deg, g.lon_deg)
            }
            (Coordinates::Local, None) => (raw.y, raw.x),
        }
    }
}
