//! A read-only picture of the bridge for people and scripts (the live map, `/api/state`):
//! every vehicle with its position, heading, path and progress, every target with its state,
//! the zones, in geodetic degrees. Plain data, taken at any moment without disturbing the core.
//! Each vehicle's mission as its autopilot accepted it, with the role of every item, is in it
//! too, for `bridge --qgc` (which writes it once `settled` says no upload is under way).

use nalgebra::Vector3;

use super::{Bridge, Phase};
use crate::bridge::mission::ItemRole;
use crate::fleet::Coordinates;
use crate::geodesy::{e7_to_deg, LatLonAlt};
use crate::geometry::Point;
use crate::mavlink::items::MissionItem;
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
    /// The operating area the plans keep to (the operators' inclusion fence, else the
    /// configured one), (lat, lon) degrees.
    pub area: Option<Vec<(f64, f64)>>,
    /// No plan is being solved and no live vehicle is uploading a mission: every `uploaded`
    /// mission belongs to the latest plan.
    pub settled: bool,
}

impl FleetView {
    /// The picture before the bridge has taken a step.
    pub fn waiting() -> Self {
        Self {
            t: 0.0,
            phase: "waiting",
            vehicles: Vec::new(),
            targets: Vec::new(),
            zones: Vec::new(),
            area: None,
            settled: false,
        }
    }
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
    /// Its current mission once the vehicle has accepted it (and it read back, when it can).
    pub uploaded: Option<UploadedView>,
}

/// A mission as uploaded, for writing it out (QGroundControl plans).
#[derive(Debug, Clone, PartialEq)]
pub struct UploadedView {
    /// Where it was first planned (lat, lon degrees; the frame origin's altitude, metres).
    pub home: (f64, f64, f64),
    pub fixed_wing: bool,
    /// The speed its plans assume, m/s.
    pub speed_m_s: f64,
    /// Every item (ArduPilot's home slot included, as `ItemRole::Home`) with its role.
    pub items: Vec<UploadedItem>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct UploadedItem {
    pub item: MissionItem,
    pub role: ItemRole,
    /// For `ItemRole::Target`: the target's id and type.
    pub target: Option<(String, Option<String>)>,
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
                        .find(|v| v.tasking.assigned().contains(&k) && v.pipeline.is_active())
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
            area: self
                .airspace
                .area_or(self.doc.area.as_ref())
                .map(|a| a.vertices().iter().map(|&p| self.geodetic(p)).collect()),
            settled: !self.jobs.solving()
                && !self.replan_due.is_pending()
                && (0..self.vehicles.len()).all(|i| {
                    let p = &self.vehicles[i].pipeline;
                    !(self.alive(i) && p.is_active() && !p.mission_uploaded())
                }),
        }
    }

    /// Vehicle `i`'s mission with its roles, once accepted.
    fn uploaded_view(&self, i: usize) -> Option<UploadedView> {
        let v = &self.vehicles[i];
        let (m, frame) = (v.tasking.mission()?, self.frame.as_ref()?);
        if !v.pipeline.mission_uploaded() {
            return None;
        }
        let home = frame.to_geodetic(Vector3::new(
            v.home.map_or(0.0, |h| h.x),
            v.home.map_or(0.0, |h| h.y),
            0.0,
        ));
        let items = m
            .items
            .iter()
            .zip(m.roles())
            .map(|(it, role)| UploadedItem {
                item: *it,
                role,
                target: match role {
                    ItemRole::Target(t) => self
                        .targets
                        .get(t)
                        .map(|t| (t.waypoint.id.clone(), t.waypoint.kind.clone())),
                    _ => None,
                },
            })
            .collect();
        Some(UploadedView {
            home: (home.lat_deg, home.lon_deg, frame.origin().alt_m),
            fixed_wing: v.spec.dynamics.min_turn_radius.is_some(),
            speed_m_s: v.spec.speed,
            items,
        })
    }

    fn vehicle_view(&self, i: usize) -> VehicleView {
        let v = &self.vehicles[i];
        let path = v.tasking.mission().map_or_else(Vec::new, |m| {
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
            system: v.key.system,
            autopilot: v.family.as_str(),
            alive: self.alive(i),
            given_up: v.standing.is_given_up(),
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
                .tasking
                .assigned()
                .iter()
                .filter(|&&t| self.targets[t].visited.is_none())
                .map(|&t| self.targets[t].waypoint.id.clone())
                .collect(),
            flying: v.pipeline.is_flying() && self.alive(i),
            uploaded: self.uploaded_view(i),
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
