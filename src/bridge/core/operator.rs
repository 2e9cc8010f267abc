//! Fences and targets an operator's ground station uploads to the bridge, which answers as a
//! vehicle would through its own `MissionServer`. Only the systems in `[bridge] operators` may
//! change anything (others are answered DENIED). Every upload is validated completely before
//! it is acknowledged, and a refusal carries the precise MAV_MISSION_RESULT: the operator is
//! told yes only when the bridge will act on it. A fence replaces the operator's zones (the
//! configured ones stay, unless `operator_may_clear` and an empty fence), its inclusion region
//! becomes the operating area, and waypoints become new targets.

use std::time::Instant;

use super::Bridge;
use crate::bridge::events::{EventKind, Trigger};
use crate::bridge::journal::JournalRecord;
use crate::fleet::Coordinates;
use crate::geodesy::{e7_to_deg, LatLonAlt, LocalFrame};
use crate::geometry::{Point, Polygon};
use crate::mavlink::dialect::{self, MavMissionResult};
use crate::mavlink::items::{
    fence_regions, FenceError, FenceRegion, MissionItem, CMD_FENCE_CIRCLE_EXCLUSION,
    CMD_FENCE_CIRCLE_INCLUSION, CMD_FENCE_POLYGON_VERTEX_EXCLUSION,
    CMD_FENCE_POLYGON_VERTEX_INCLUSION, CMD_NAV_FENCE_RETURN_POINT, CMD_NAV_WAYPOINT,
};
use crate::mavlink::server::ServerEvent;
use crate::mavlink::{Address, Endpoint, MissionKind, Msg};
use crate::scenario::{Waypoint, Zone};

/// Sides of the polygon that stands for a fence circle (circumscribed: it keeps the radius).
const CIRCLE_SIDES: u32 = 16;

/// Why an operator's upload is not taken, and what the operator is told.
#[derive(Debug, Clone, PartialEq)]
struct Refusal {
    result: MavMissionResult,
    reason: String,
}

impl Refusal {
    fn new(result: MavMissionResult, reason: impl Into<String>) -> Self {
        Self {
            result,
            reason: reason.into(),
        }
    }
}

/// A validated fence: zones to avoid, an operating area, a return point (kept, not used).
struct FenceUpload {
    zones: Vec<Zone>,
    area: Option<Polygon>,
}

impl Bridge {
    /// True when `from` may send `msg` to the bridge: anyone may read, only operators may
    /// upload or clear. A refused message is answered DENIED and logged; nothing changes.
    pub(super) fn operator_allowed(
        &mut self,
        from: Endpoint,
        link: usize,
        msg: &Msg,
        now: Instant,
    ) -> bool {
        let (what, mission_type) = match msg {
            Msg::MISSION_COUNT(c) if self.me.accepts(c.target_system, c.target_component) => {
                ("upload", c.mission_type)
            }
            Msg::MISSION_CLEAR_ALL(c) if self.me.accepts(c.target_system, c.target_component) => {
                ("clear", c.mission_type)
            }
            _ => return true,
        };
        if self.settings.operators.contains(&from.system) {
            return true;
        }
        self.outbox.send(
            Address::new(link, from.system),
            Msg::MISSION_ACK(dialect::MISSION_ACK_DATA {
                target_system: from.system,
                target_component: from.component,
                mavtype: MavMissionResult::MAV_MISSION_DENIED,
                mission_type,
                opaque_id: 0,
            }),
        );
        self.emit(
            now,
            EventKind::OperatorRefused {
                system: from.system,
                component: from.component,
                link,
                what: format!("{} {what}", kind_name(mission_type)),
                result: "MAV_MISSION_DENIED",
                reason: "not in [bridge] operators".into(),
            },
        );
        false
    }

    /// Sends the server's replies (each on the link its operator was last heard on) and
    /// decides every completed operator upload.
    pub(super) fn after_server(&mut self, now: Instant) {
        loop {
            while let Some(m) = self.server.poll_transmit() {
                if let Some(to) = crate::mavlink::target_system(&m) {
                    let links = match self.roster.operator_link(to) {
                        Some(link) => link..link + 1,
                        None => 0..self.roster.links(),
                    };
                    self.outbox.send_on(links, to, m);
                }
            }
            let Some(ev) = self.server.poll_event() else {
                return;
            };
            let (kind, from, decision) = match ev {
                ServerEvent::UploadReceived { kind, from, items } => {
                    (kind, from, self.decide_upload(kind, from, &items, now))
                }
                ServerEvent::UploadTooLarge { kind, from, count } => {
                    let reason = format!(
                        "{count} items, more than max_fence_vertices = {}",
                        self.settings.max_fence_vertices
                    );
                    self.refused(
                        from,
                        kind,
                        MavMissionResult::MAV_MISSION_NO_SPACE,
                        reason,
                        now,
                    );
                    continue;
                }
                _ => continue,
            };
            match decision {
                Ok(()) => self.server.accept_upload(from, kind),
                Err(r) => {
                    self.server.refuse_upload(from, kind, r.result);
                    self.refused(from, kind, r.result, r.reason, now);
                }
            }
        }
    }

    fn decide_upload(
        &mut self,
        kind: MissionKind,
        from: Endpoint,
        items: &[MissionItem],
        now: Instant,
    ) -> Result<(), Refusal> {
        match kind {
            MissionKind::Fence => self.take_fence(from.system, items, now),
            MissionKind::Mission => self.take_targets(from.system, items, now),
            MissionKind::Rally => Err(Refusal::new(
                MavMissionResult::MAV_MISSION_UNSUPPORTED,
                "rally points are not used by the bridge",
            )),
        }
    }

    /// Logs an operator's upload the bridge did not take (the sender was answered `result`).
    fn refused(
        &mut self,
        from: Endpoint,
        kind: MissionKind,
        result: MavMissionResult,
        reason: String,
        now: Instant,
    ) {
        self.emit(
            now,
            EventKind::OperatorRefused {
                system: from.system,
                component: from.component,
                link: self.roster.operator_link(from.system).unwrap_or(0),
                what: format!("{} upload", kind.as_str()),
                result: result_name(result),
                reason,
            },
        );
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

    /// A fence from an operator, validated, becomes the operator's zones and operating area.
    fn take_fence(
        &mut self,
        from_system: u8,
        items: &[MissionItem],
        now: Instant,
    ) -> Result<(), Refusal> {
        let clear_configured = items.is_empty() && self.settings.operator_may_clear;
        let upload = if items.is_empty() {
            FenceUpload {
                zones: Vec::new(),
                area: None,
            }
        } else {
            self.validate_fence(items)?
        };
        let names = upload.zones.iter().map(|z| z.id.clone()).collect();
        self.record(JournalRecord::Fence {
            zones: upload.zones.clone(),
            area: upload.area.clone(),
            cleared_configured: clear_configured,
        });
        self.airspace
            .set_operator_fence(upload.zones, upload.area, clear_configured);
        self.emit(
            now,
            EventKind::FenceReceived {
                from_system,
                zones: names,
            },
        );
        if self.replanning_pays() {
            self.replan_due.ask(Trigger::FenceReceived, now);
        }
        Ok(())
    }

    fn validate_fence(&mut self, items: &[MissionItem]) -> Result<FenceUpload, Refusal> {
        for it in items {
            check_position(it)?;
            let known = matches!(
                it.command,
                CMD_NAV_FENCE_RETURN_POINT
                    | CMD_FENCE_POLYGON_VERTEX_INCLUSION
                    | CMD_FENCE_POLYGON_VERTEX_EXCLUSION
                    | CMD_FENCE_CIRCLE_INCLUSION
                    | CMD_FENCE_CIRCLE_EXCLUSION
            );
            if !known {
                return Err(Refusal::new(
                    MavMissionResult::MAV_MISSION_UNSUPPORTED,
                    format!(
                        "item {}: command {} is not a fence item",
                        it.seq, it.command
                    ),
                ));
            }
            if !it.param1.is_finite() {
                return Err(Refusal::new(
                    MavMissionResult::MAV_MISSION_INVALID_PARAM1,
                    format!("item {}: param1 is not a finite number", it.seq),
                ));
            }
        }
        // The return point (MAVProxy's fence files start with one) is accepted and not used.
        let regions_only: Vec<MissionItem> = items
            .iter()
            .filter(|it| it.command != CMD_NAV_FENCE_RETURN_POINT)
            .copied()
            .collect();
        let regions = fence_regions(&regions_only).map_err(|e| {
            let result = match e {
                FenceError::UnsupportedCommand { .. } => MavMissionResult::MAV_MISSION_UNSUPPORTED,
                _ => MavMissionResult::MAV_MISSION_INVALID_PARAM1,
            };
            Refusal::new(result, e.to_string())
        })?;
        let vertices: usize = regions
            .iter()
            .map(|r| match r {
                FenceRegion::Polygon { vertices, .. } => vertices.len(),
                FenceRegion::Circle { .. } => CIRCLE_SIDES as usize,
            })
            .sum();
        if vertices > self.settings.max_fence_vertices {
            return Err(Refusal::new(
                MavMissionResult::MAV_MISSION_NO_SPACE,
                format!(
                    "{vertices} vertices, more than max_fence_vertices = {}",
                    self.settings.max_fence_vertices
                ),
            ));
        }
        self.check_geometry_budget(vertices)?;
        let mut upload = FenceUpload {
            zones: Vec::new(),
            area: None,
        };
        for (k, r) in regions.iter().enumerate() {
            let (polygon, inclusion) = self.region_polygon(k, r)?;
            if !inclusion {
                upload.zones.push(Zone {
                    id: format!("fence{}", k + 1),
                    polygon,
                });
            } else if upload.area.replace(polygon).is_some() {
                return Err(Refusal::new(
                    MavMissionResult::MAV_MISSION_UNSUPPORTED,
                    "more than one inclusion region: the operating area is one polygon or circle",
                ));
            }
        }
        Ok(upload)
    }

    /// A fence whose zones would make the geometry of the next replan alone take longer than
    /// `replan_budget_s` (estimated from the vertices and the live vehicles and open targets,
    /// `plan::exact::estimate::geometry_seconds`) is refused before it is run.
    fn check_geometry_budget(&self, new_vertices: usize) -> Result<(), Refusal> {
        let configured = self.airspace.configured_vertices();
        let keys =
            self.vehicles.len() + self.targets.iter().filter(|t| t.visited.is_none()).count();
        let seconds =
            crate::plan::exact::estimate::geometry_seconds(keys, configured + new_vertices);
        let budget = self.settings.replan.budget_s;
        if seconds > budget {
            return Err(Refusal::new(
                MavMissionResult::MAV_MISSION_NO_SPACE,
                format!(
                    "planning around {} zone vertices with {keys} vehicles and open targets would take about {seconds:.1} s, more than replan_budget_s = {budget}",
                    configured + new_vertices
                ),
            ));
        }
        Ok(())
    }

    /// A fence region as a simple polygon in the document's coordinates.
    fn region_polygon(&mut self, k: usize, r: &FenceRegion) -> Result<(Polygon, bool), Refusal> {
        let (vertices, inclusion): (Vec<Point>, bool) = match r {
            FenceRegion::Polygon {
                vertices,
                inclusion,
            } => (
                vertices
                    .iter()
                    .map(|&(la, lo)| self.raw_point(la, lo))
                    .collect(),
                *inclusion,
            ),
            FenceRegion::Circle {
                centre,
                radius_m,
                inclusion,
            } => {
                if !(radius_m.is_finite() && *radius_m > 0.0) {
                    return Err(Refusal::new(
                        MavMissionResult::MAV_MISSION_INVALID_PARAM1,
                        format!(
                            "fence region {}: radius {radius_m} is not a positive number",
                            k + 1
                        ),
                    ));
                }
                let c = self.raw_point(centre.0, centre.1);
                (self.circle(c, f64::from(*radius_m)), *inclusion)
            }
        };
        Polygon::new(vertices).map(|p| (p, inclusion)).map_err(|e| {
            Refusal::new(
                MavMissionResult::MAV_MISSION_INVALID,
                format!("fence region {}: {e}", k + 1),
            )
        })
    }

    /// A circumscribed polygon around a circle (it keeps at least the radius everywhere).
    fn circle(&self, c: Point, radius_m: f64) -> Vec<Point> {
        let local = self.doc.coordinates == Coordinates::Local;
        let r_out = radius_m / (std::f64::consts::PI / f64::from(CIRCLE_SIDES)).cos();
        (0..CIRCLE_SIDES)
            .map(|j| {
                let a = std::f64::consts::TAU * f64::from(j) / f64::from(CIRCLE_SIDES);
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

    /// Waypoints uploaded to the bridge, validated, become new targets. Seq 0 written as home
    /// (a NAV_WAYPOINT in an absolute-altitude frame, as MAVProxy and QGroundControl send to an
    /// ArduPilot) is not a target. Other commands are accepted and not used.
    fn take_targets(
        &mut self,
        from_system: u8,
        items: &[MissionItem],
        now: Instant,
    ) -> Result<(), Refusal> {
        let is_home = |it: &MissionItem| {
            it.seq == 0 && it.command == CMD_NAV_WAYPOINT && matches!(it.frame, 0 | 5)
        };
        let wanted: Vec<&MissionItem> = items
            .iter()
            .filter(|it| !is_home(it) && it.command == CMD_NAV_WAYPOINT && (it.x, it.y) != (0, 0))
            .collect();
        for it in &wanted {
            check_position(it)?;
        }
        let mut ids = Vec::new();
        for it in wanted {
            let id = format!("op{}", self.targets.added_by_operators() + 1);
            let pos = self.raw_point(it.x, it.y);
            self.targets.add(Waypoint {
                id: id.clone(),
                pos,
                kind: self.settings.target_type.clone(),
            });
            ids.push(id);
        }
        if ids.is_empty() {
            return Ok(());
        }
        let added = self
            .targets
            .iter()
            .skip(self.targets.len() - ids.len())
            .map(|t| t.waypoint.clone())
            .collect();
        self.record(JournalRecord::TargetsAdded { targets: added });
        self.phase.work_added();
        self.emit(
            now,
            EventKind::TargetsReceived {
                from_system,
                targets: ids,
            },
        );
        if self.planned() {
            self.replan_due.ask(Trigger::TargetsReceived, now);
        }
        Ok(())
    }
}

/// Latitude and longitude of an item within the globe (degE7).
fn check_position(it: &MissionItem) -> Result<(), Refusal> {
    if !(-900_000_000..=900_000_000).contains(&it.x) {
        return Err(Refusal::new(
            MavMissionResult::MAV_MISSION_INVALID_PARAM5_X,
            format!(
                "item {}: latitude {} is out of range",
                it.seq,
                e7_to_deg(it.x)
            ),
        ));
    }
    if !(-1_800_000_000..=1_800_000_000).contains(&it.y) {
        return Err(Refusal::new(
            MavMissionResult::MAV_MISSION_INVALID_PARAM6_Y,
            format!(
                "item {}: longitude {} is out of range",
                it.seq,
                e7_to_deg(it.y)
            ),
        ));
    }
    Ok(())
}

fn kind_name(t: dialect::MavMissionType) -> &'static str {
    MissionKind::from_mav(t).map_or("all", MissionKind::as_str)
}

fn result_name(r: MavMissionResult) -> &'static str {
    use MavMissionResult::*;
    match r {
        MAV_MISSION_ACCEPTED => "MAV_MISSION_ACCEPTED",
        MAV_MISSION_ERROR => "MAV_MISSION_ERROR",
        MAV_MISSION_UNSUPPORTED_FRAME => "MAV_MISSION_UNSUPPORTED_FRAME",
        MAV_MISSION_UNSUPPORTED => "MAV_MISSION_UNSUPPORTED",
        MAV_MISSION_NO_SPACE => "MAV_MISSION_NO_SPACE",
        MAV_MISSION_INVALID => "MAV_MISSION_INVALID",
        MAV_MISSION_INVALID_PARAM1 => "MAV_MISSION_INVALID_PARAM1",
        MAV_MISSION_INVALID_PARAM5_X => "MAV_MISSION_INVALID_PARAM5_X",
        MAV_MISSION_INVALID_PARAM6_Y => "MAV_MISSION_INVALID_PARAM6_Y",
        MAV_MISSION_DENIED => "MAV_MISSION_DENIED",
        _ => "MAV_MISSION_ERROR",
    }
}
