//! The scenario TOML format (a contract other tools rely on) and its validation into a
//! [`Scenario`]. Every error names the file, the entry and the reason.
//!
//! Defaults: `n_max` = all waypoints, no `t_max`, `margin` = 0, `every_vehicle_used` = false,
//! `return_to_start` = false, `mip_gap` = 1e-6, `time_limit_s` = 30 (the whole plan),
//! `method` = "auto", `max_columns` = [`DEFAULT_MAX_COLUMNS`], `seed` = 0, no `iterations`
//! limit, `stall_iterations` = [`DEFAULT_STALL_ITERATIONS`] (0 = never stop on a stall),
//! `pool_size` = [`DEFAULT_POOL_SIZE`], `polish` = true, `arc_step_deg` = 15,
//! `wait` = "loiter", `trajectories` = true, `dt` = longest estimate / 100, no `separation`,
//! `deconflict` = "delay", `altitude_step` = `separation`, `replan_tolerance` = 0.05,
//! `replan_candidates` = 3; per vehicle `max_accel` = 2.5 m/s² (ArduCopter's WPNAV_ACCEL) and
//! no `min_turn_radius` (a multirotor).

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::fleet::{BridgeSettings, FleetConfig, FleetVehicle, Profile};
pub use crate::fleet::{Coordinates, Document};
use crate::geodesy::{LatLonAlt, LocalFrame};
use crate::geometry::{Point, Polygon};
use crate::scenario::{
    capability_allows, Dynamics, Scenario, TimingConstraint, TimingFirst, Waypoint, Zone,
    DEFAULT_MAX_ACCEL,
};
use bridge::{bridge_settings, BridgeDoc};
pub use planner::parse_method;
use planner::{planner_config, PlannerDoc};

mod bridge;
mod planner;

/// Default relative MIP gap: small enough that "optimal" means optimal for our sizes.
pub const DEFAULT_MIP_GAP: f64 = 1e-6;
/// `[bridge] startup_timeout_s`: long enough for freshly booted PX4s, which report no position
/// for about 30 s (research notes 9.2); vehicles heard later join at a replan.
pub const DEFAULT_STARTUP_TIMEOUT_S: f64 = 60.0;
/// `[bridge] arm_timeout_s`: how long a vehicle that refuses arming is asked again (ArduCopter
/// refuses for seconds after boot, longer on a loaded machine: research notes 9.1).
pub const DEFAULT_ARM_TIMEOUT_S: f64 = 60.0;
/// Largest `[bridge]` duration (s) or distance (m): a million (over eleven days, 1000 km).
pub const MAX_BRIDGE_VALUE: f64 = 1e6;
/// `[bridge] max_fence_vertices`: a fence of 1,000 vertices kept the bridge planning for over a
/// minute; 500 leaves room for detailed zones and bounds the work of one upload.
pub const DEFAULT_MAX_FENCE_VERTICES: i64 = 500;
/// `[bridge] arm_retry_s`: the pause between arming attempts while the vehicle refuses.
pub const DEFAULT_ARM_RETRY_S: f64 = 1.0;
/// Default wall-clock limit of a whole plan.
pub const DEFAULT_TIME_LIMIT_S: f64 = 30.0;
/// Default column budget of the exact engine (see ARCHITECTURE.md "Column budget": about
/// 1 KB per column from enumeration to the solved MILP, so the exact path peaks near 300 MB).
pub const DEFAULT_MAX_COLUMNS: usize = 300_000;
/// Default number of search iterations without a better plan after which the search stops.
pub const DEFAULT_STALL_ITERATIONS: u64 = 20_000;
/// Default number of distinct routes the search keeps for the set-partitioning polish.
pub const DEFAULT_POOL_SIZE: usize = 20_000;
/// Default chord angle for rounded corners of inflated zones.
pub const DEFAULT_ARC_STEP_DEG: f64 = 15.0;
/// Default relative difference between detailed and estimated times that triggers loop A.
pub const DEFAULT_REPLAN_TOLERANCE: f64 = 0.05;

/// A scenario file that cannot be used, with where and why.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Syntax { path: PathBuf, message: String },
    #[error("{path}: {entry}: {reason}")]
    Invalid {
        path: PathBuf,
        entry: String,
        reason: String,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioDoc {
    coordinates: Option<String>,
    origin: Option<OriginDoc>,
    bridge: Option<BridgeDoc>,
    planner: Option<PlannerDoc>,
    #[serde(default)]
    vehicle: Vec<VehicleDoc>,
    #[serde(default)]
    waypoint: Vec<WaypointDoc>,
    #[serde(default)]
    nfz: Vec<ZoneDoc>,
    #[serde(default)]
    timing: Vec<TimingDoc>,
    #[serde(default)]
    profile: Vec<ProfileDoc>,
    import: Option<super::import::ImportDoc>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ProfileDoc {
    id: String,
    speed: f64,
    capabilities: Option<Vec<String>>,
    max_accel: Option<f64>,
    min_turn_radius: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TimingDoc {
    first: String,
    then: String,
    gap: f64,
    max_gap: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct OriginDoc {
    lat: f64,
    lon: f64,
    alt: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct VehicleDoc {
    id: String,
    system_id: Option<i64>,
    start: Option<[f64; 2]>,
    speed: f64,
    capabilities: Option<Vec<String>>,
    max_accel: Option<f64>,
    min_turn_radius: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WaypointDoc {
    id: String,
    pos: [f64; 2],
    #[serde(rename = "type")]
    kind: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ZoneDoc {
    id: String,
    rect: Option<[f64; 4]>,
    polygon: Option<Vec<[f64; 2]>>,
    /// A GeoJSON file (relative to this file) whose polygons become zones.
    geojson: Option<String>,
}

/// The text of a scenario or fleet file.
fn read_text(path: &Path) -> Result<String, ScenarioError> {
    std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
        path: path.to_owned(),
        source,
    })
}

/// Reads and validates a scenario file.
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    load_placed(path, None).map(|p| p.scenario)
}

/// A scenario with where it lies on the earth and what its imports held that is not used.
#[derive(Debug, Clone)]
pub struct Placed {
    pub scenario: Scenario,
    /// The local frame of a geodetic scenario (wgs84, or local with an `[origin]`).
    pub frame: Option<LocalFrame>,
    pub document: Document,
}

/// Reads a scenario file for `mavfleet plan`, importing `qgc_plan` (the `--qgc-plan` flag,
/// which replaces the file's `[import] qgc_plan`) when given.
pub fn load_placed(path: &Path, qgc_plan: Option<&Path>) -> Result<Placed, ScenarioError> {
    let text = read_text(path)?;
    parse_placed(&text, path, qgc_plan)
}

/// Parses and validates scenario text for `mavfleet plan`; `path` is only used in error
/// messages. Every vehicle needs a `start`; geodetic files are placed in a local frame around
/// `[origin]` or, without one, around the first vehicle's start.
pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
    parse_placed(text, path, None).map(|p| p.scenario)
}

/// [`parse`] with the scenario's frame and document, importing `qgc_plan` when given.
pub fn parse_placed(
    text: &str,
    path: &Path,
    qgc_plan: Option<&Path>,
) -> Result<Placed, ScenarioError> {
    let doc = parse_document_importing(text, path, qgc_plan)?;
    let invalid = |entry: String, reason: String| ScenarioError::Invalid {
        path: path.to_owned(),
        entry,
        reason,
    };
    let mut starts = Vec::new();
    for (i, v) in doc.vehicles.iter().enumerate() {
        let s = v.start.ok_or_else(|| {
            invalid(
                format!("vehicle '{}' (entry {})", v.id, i + 1),
                "start is required for planning".into(),
            )
        })?;
        starts.push(s);
    }
    let frame = match doc.coordinates {
        Coordinates::Local => None,
        Coordinates::Wgs84 => Some(LocalFrame::new(doc.origin.unwrap_or_else(|| {
            // A wgs84 document stores raw points as (x = lon, y = lat).
            LatLonAlt::new(starts[0].y, starts[0].x, 0.0)
        }))),
    };
    let starts: Vec<Point> = starts
        .iter()
        .map(|&p| doc.coordinates.to_local(frame.as_ref(), p))
        .collect();
    let frame = frame.or(doc.origin.map(LocalFrame::new));
    let scenario = doc.scenario(frame.as_ref(), &starts);
    super::import::check_margins(&scenario).map_err(|(entry, reason)| invalid(entry, reason))?;
    Ok(Placed {
        scenario,
        frame,
        document: doc,
    })
}

/// Reads and validates a scenario or fleet file.
pub fn load_document(path: &Path) -> Result<Document, ScenarioError> {
    let text = read_text(path)?;
    parse_document(&text, path)
}

/// Parses and validates a scenario or fleet document without placing it in a frame.
pub fn parse_document(text: &str, path: &Path) -> Result<Document, ScenarioError> {
    parse_document_importing(text, path, None)
}

/// [`parse_document`], importing `qgc_plan` (which replaces the file's `[import] qgc_plan`).
/// The sections are validated in the order below; the first invalid entry is the error.
pub fn parse_document_importing(
    text: &str,
    path: &Path,
    qgc_plan: Option<&Path>,
) -> Result<Document, ScenarioError> {
    let doc: ScenarioDoc = toml::from_str(text).map_err(|e| ScenarioError::Syntax {
        path: path.to_owned(),
        message: e.to_string().trim_end().to_owned(),
    })?;
    let cx = FileContext {
        path,
        coordinates: coordinates(doc.coordinates.as_deref(), path)?,
    };
    let origin = doc.origin.map(|o| origin(o, &cx)).transpose()?;
    let bridge = doc.bridge.map(|b| bridge_settings(b, path)).transpose()?;
    let planner_doc = doc.planner.ok_or_else(|| {
        cx.invalid(
            "[planner]".into(),
            "missing table (it needs at least `alpha`)".into(),
        )
    })?;
    let planner = planner_config(planner_doc)
        .map_err(|(key, reason)| cx.invalid(format!("[planner] {key}"), reason))?;
    // Ids are unique across vehicles, profiles, waypoints and zones.
    let mut seen = HashSet::new();
    let vehicles = vehicles(doc.vehicle, bridge.as_ref(), &mut seen, &cx)?;
    let profiles = profiles(doc.profile, bridge.as_ref(), &mut seen, &cx)?;
    let waypoints = waypoints(doc.waypoint, &vehicles, &profiles, &mut seen, &cx)?;
    let zones = zones(doc.nfz, origin, &mut seen, &cx)?;
    let timing = timing(doc.timing, &waypoints, &cx)?;
    let mut document = Document {
        planner,
        coordinates: cx.coordinates,
        origin,
        bridge,
        vehicles,
        waypoints,
        zones,
        timing,
        profiles,
        area: None,
        notes: Vec::new(),
    };
    import_qgc_plan(&mut document, qgc_plan, doc.import.as_ref(), &cx)?;
    Ok(document)
}

/// What every section's checks need: the file, which every error names, and how its
/// positions are written.
struct FileContext<'a> {
    path: &'a Path,
    coordinates: Coordinates,
}

impl FileContext<'_> {
    fn invalid(&self, entry: String, reason: String) -> ScenarioError {
        ScenarioError::Invalid {
            path: self.path.to_owned(),
            entry,
            reason,
        }
    }

    /// A position as written: in wgs84 files points are written [lat, lon]; they are kept as
    /// (x = lon, y = lat).
    fn raw(&self, p: [f64; 2], what: &str) -> Result<Point, String> {
        let pt = point(p).ok_or_else(|| format!("{what} is not a finite number"))?;
        match self.coordinates {
            Coordinates::Local => Ok(pt),
            Coordinates::Wgs84 => {
                if !(-90.0..=90.0).contains(&pt.x) || !(-180.0..=180.0).contains(&pt.y) {
                    return Err(format!("{what} {p:?} is not a [lat, lon] position"));
                }
                Ok(Point::new(pt.y, pt.x))
            }
        }
    }
}

/// `coordinates`: "local" (the default) or "wgs84".
fn coordinates(value: Option<&str>, path: &Path) -> Result<Coordinates, ScenarioError> {
    match value {
        None | Some("local") => Ok(Coordinates::Local),
        Some("wgs84") => Ok(Coordinates::Wgs84),
        Some(other) => Err(ScenarioError::Invalid {
            path: path.to_owned(),
            entry: "coordinates".into(),
            reason: format!("must be \"local\" or \"wgs84\", got \"{other}\""),
        }),
    }
}

/// `[origin]`: a valid geodetic position.
fn origin(o: OriginDoc, cx: &FileContext) -> Result<LatLonAlt, ScenarioError> {
    if !(o.lat.is_finite() && o.lon.is_finite() && o.alt.is_finite())
        || o.lat.abs() > 90.0
        || o.lon.abs() > 180.0
    {
        return Err(cx.invalid(
            "[origin]".into(),
            "lat, lon and alt must be a valid position".into(),
        ));
    }
    Ok(LatLonAlt::new(o.lat, o.lon, o.alt))
}

/// `[[vehicle]]`: at least one; in a fleet file (one with `[bridge]`) each with a system id
/// unique among the vehicles and the bridge's own.
fn vehicles(
    docs: Vec<VehicleDoc>,
    bridge: Option<&BridgeSettings>,
    seen: &mut HashSet<String>,
    cx: &FileContext,
) -> Result<Vec<FleetVehicle>, ScenarioError> {
    let invalid = |entry: String, reason: String| cx.invalid(entry, reason);
    if docs.is_empty() {
        return Err(invalid(
            "[[vehicle]]".into(),
            "the scenario has no vehicle".into(),
        ));
    }
    let mut system_ids = HashSet::new();
    let mut vehicles = Vec::new();
    for (i, v) in docs.into_iter().enumerate() {
        let entry = format!("vehicle '{}' (entry {})", v.id, i + 1);
        check_id(&v.id, "vehicle", seen).map_err(|r| invalid(entry.clone(), r))?;
        let start = v
            .start
            .map(|s| cx.raw(s, "start"))
            .transpose()
            .map_err(|r| invalid(entry.clone(), r))?;
        if !(v.speed.is_finite() && v.speed > 0.0) {
            return Err(invalid(
                entry,
                format!("speed must be a positive number, got {}", v.speed),
            ));
        }
        let system_id = match v.system_id {
            None => None,
            Some(id) if (1..=254).contains(&id) => {
                if !system_ids.insert(id) {
                    return Err(invalid(entry, format!("duplicate system_id {id}")));
                }
                Some(id as u8)
            }
            Some(id) => {
                return Err(invalid(
                    entry,
                    format!("system_id must be 1..254, got {id}"),
                ))
            }
        };
        if bridge.is_some() && system_id.is_none() {
            return Err(invalid(
                entry,
                "a fleet file needs a system_id for every vehicle".into(),
            ));
        }
        let dynamics =
            dynamics(v.max_accel, v.min_turn_radius).map_err(|r| invalid(entry.clone(), r))?;
        vehicles.push(FleetVehicle {
            id: v.id,
            system_id,
            start,
            speed: v.speed,
            capabilities: v.capabilities,
            dynamics,
        });
    }
    if let Some(b) = bridge {
        if system_ids.contains(&i64::from(b.system_id)) {
            return Err(invalid(
                "[bridge] system_id".into(),
                format!("{} is also a vehicle's system_id", b.system_id),
            ));
        }
    }
    Ok(vehicles)
}

/// `[[profile]]`: the vehicles the bridge may accept unknown; `[bridge] accept_unknown` must
/// name one of them.
fn profiles(
    docs: Vec<ProfileDoc>,
    bridge: Option<&BridgeSettings>,
    seen: &mut HashSet<String>,
    cx: &FileContext,
) -> Result<Vec<Profile>, ScenarioError> {
    let invalid = |entry: String, reason: String| cx.invalid(entry, reason);
    let mut profiles = Vec::new();
    for (i, p) in docs.into_iter().enumerate() {
        let entry = format!("profile '{}' (entry {})", p.id, i + 1);
        check_id(&p.id, "profile", seen).map_err(|r| invalid(entry.clone(), r))?;
        if !(p.speed.is_finite() && p.speed > 0.0) {
            return Err(invalid(
                entry,
                format!("speed must be a positive number, got {}", p.speed),
            ));
        }
        let dynamics =
            dynamics(p.max_accel, p.min_turn_radius).map_err(|r| invalid(entry.clone(), r))?;
        profiles.push(Profile {
            id: p.id,
            speed: p.speed,
            capabilities: p.capabilities,
            dynamics,
        });
    }
    if let Some(id) = bridge.and_then(|b| b.accept_unknown.as_ref()) {
        if !profiles.iter().any(|p| &p.id == id) {
            return Err(invalid(
                "[bridge] accept_unknown".into(),
                format!("no [[profile]] with id '{id}'"),
            ));
        }
    }
    Ok(profiles)
}

/// `[[waypoint]]`: the targets, each servable by a vehicle or a profile.
fn waypoints(
    docs: Vec<WaypointDoc>,
    vehicles: &[FleetVehicle],
    profiles: &[Profile],
    seen: &mut HashSet<String>,
    cx: &FileContext,
) -> Result<Vec<Waypoint>, ScenarioError> {
    let invalid = |entry: String, reason: String| cx.invalid(entry, reason);
    // A target only an accepted unknown vehicle can serve waits for one.
    let serves = |w: &Waypoint| {
        vehicles.iter().any(|v| v.can_serve(w))
            || profiles
                .iter()
                .any(|p| capability_allows(p.capabilities.as_deref(), w.kind.as_deref()))
    };
    let mut waypoints = Vec::new();
    for (i, w) in docs.into_iter().enumerate() {
        let entry = format!("waypoint '{}' (entry {})", w.id, i + 1);
        check_id(&w.id, "waypoint", seen).map_err(|r| invalid(entry.clone(), r))?;
        let pos = cx
            .raw(w.pos, "pos")
            .map_err(|r| invalid(entry.clone(), r))?;
        let wp = Waypoint {
            id: w.id,
            pos,
            kind: w.kind,
        };
        if !serves(&wp) {
            let kind = wp.kind.clone().unwrap_or_default();
            return Err(invalid(
                entry,
                format!("no vehicle has the capability '{kind}'"),
            ));
        }
        waypoints.push(wp);
    }
    Ok(waypoints)
}

/// `[[nfz]]`: no-fly zones, each a `rect`, a `polygon` or the polygons of a GeoJSON file.
fn zones(
    docs: Vec<ZoneDoc>,
    origin: Option<LatLonAlt>,
    seen: &mut HashSet<String>,
    cx: &FileContext,
) -> Result<Vec<Zone>, ScenarioError> {
    let invalid = |entry: String, reason: String| cx.invalid(entry, reason);
    let mut zones = Vec::new();
    for (i, z) in docs.into_iter().enumerate() {
        let entry = format!("nfz '{}' (entry {})", z.id, i + 1);
        if let (None, None, Some(file)) = (&z.rect, &z.polygon, &z.geojson) {
            let file = super::import::relative_to(cx.path, file);
            let read = super::import::geojson_zones(&z.id, &file, cx.coordinates, origin, &entry)
                .map_err(|(e, r)| invalid(e, r))?;
            for zone in read {
                check_id(&zone.id, "nfz", seen).map_err(|r| invalid(entry.clone(), r))?;
                zones.push(zone);
            }
            continue;
        }
        check_id(&z.id, "nfz", seen).map_err(|r| invalid(entry.clone(), r))?;
        let polygon = zone_polygon(z.rect, z.polygon, entry, cx)?;
        zones.push(Zone { id: z.id, polygon });
    }
    Ok(zones)
}

/// The polygon of an `[[nfz]]` entry given by exactly one of `rect` or `polygon`.
fn zone_polygon(
    rect: Option<[f64; 4]>,
    polygon: Option<Vec<[f64; 2]>>,
    entry: String,
    cx: &FileContext,
) -> Result<Polygon, ScenarioError> {
    let invalid = |entry: String, reason: String| cx.invalid(entry, reason);
    match (rect, polygon) {
        (Some(r), None) => {
            if r.iter().any(|x| !x.is_finite()) {
                return Err(invalid(entry, "rect is not a finite number".into()));
            }
            if !(r[0] < r[2] && r[1] < r[3]) {
                return Err(invalid(
                    entry,
                    format!("rect needs x_min < x_max and y_min < y_max, got {r:?}"),
                ));
            }
            match cx.coordinates {
                Coordinates::Local => Polygon::rect(r[0], r[1], r[2], r[3]),
                // [lat_min, lon_min, lat_max, lon_max]
                Coordinates::Wgs84 => Polygon::rect(r[1], r[0], r[3], r[2]),
            }
        }
        (None, Some(vs)) => {
            let pts: Result<Vec<Point>, String> =
                vs.into_iter().map(|v| cx.raw(v, "vertex")).collect();
            Polygon::new(pts.map_err(|r| invalid(entry.clone(), r))?)
        }
        _ => {
            return Err(invalid(
                entry,
                "give exactly one of `rect`, `polygon` or `geojson`".into(),
            ))
        }
    }
    .map_err(|e| invalid(entry.clone(), e.to_string()))
}

/// `[[timing]]`: gaps between two distinct waypoints' visits.
fn timing(
    docs: Vec<TimingDoc>,
    waypoints: &[Waypoint],
    cx: &FileContext,
) -> Result<Vec<TimingConstraint>, ScenarioError> {
    let invalid = |entry: String, reason: String| cx.invalid(entry, reason);
    let waypoint_ids: HashSet<&str> = waypoints.iter().map(|w| w.id.as_str()).collect();
    let mut timing = Vec::new();
    for (i, t) in docs.into_iter().enumerate() {
        let label = format!("timing {} ({} -> {})", i + 1, t.first, t.then);
        let entry = format!("[[timing]] entry {} ({} -> {})", i + 1, t.first, t.then);
        for id in [&t.first, &t.then] {
            if !waypoint_ids.contains(id.as_str()) {
                return Err(invalid(entry, format!("'{id}' is not a waypoint id")));
            }
        }
        if t.first == t.then {
            return Err(invalid(
                entry,
                "first and then are the same waypoint".into(),
            ));
        }
        if !t.gap.is_finite() {
            return Err(invalid(
                entry,
                format!("gap must be a finite number, got {}", t.gap),
            ));
        }
        if let Some(m) = t.max_gap {
            if !(m.is_finite() && m >= t.gap) {
                return Err(invalid(
                    entry,
                    format!(
                        "max_gap must be a finite number >= gap ({}), got {m}",
                        t.gap
                    ),
                ));
            }
        }
        timing.push(TimingConstraint {
            label,
            first: TimingFirst::Waypoint(t.first),
            then: t.then,
            gap: t.gap,
            max_gap: t.max_gap,
        });
    }
    Ok(timing)
}

/// Imports the QGroundControl plan of `--qgc-plan` or else of `[import] qgc_plan` (relative
/// to the file) into the document, keeping the import's notes.
fn import_qgc_plan(
    document: &mut Document,
    qgc_plan: Option<&Path>,
    import: Option<&super::import::ImportDoc>,
    cx: &FileContext,
) -> Result<(), ScenarioError> {
    let (qgc_plan, entry, target_type) = match (qgc_plan, import) {
        (Some(p), i) => (
            Some(p.to_owned()),
            "--qgc-plan",
            i.and_then(|i| i.target_type.clone()),
        ),
        (None, Some(i)) => (
            i.qgc_plan
                .as_ref()
                .map(|f| super::import::relative_to(cx.path, f)),
            "[import] qgc_plan",
            i.target_type.clone(),
        ),
        (None, None) => (None, "", None),
    };
    if let Some(plan) = qgc_plan {
        let notes = super::import::apply_qgc(document, &plan, target_type.as_deref(), entry)
            .map_err(|(e, r)| cx.invalid(e, r))?;
        document.notes.extend(notes);
    }
    Ok(())
}

/// Reads and validates a fleet file for the bridge: a document with a `[bridge]` table whose
/// every vehicle has a system id.
pub fn load_fleet(path: &Path) -> Result<FleetConfig, ScenarioError> {
    let doc = load_document(path)?;
    FleetConfig::new(doc).map_err(|e| ScenarioError::Invalid {
        path: path.to_owned(),
        entry: "[bridge]".into(),
        reason: e.to_string(),
    })
}

/// A vehicle's dynamics with their defaults.
fn dynamics(max_accel: Option<f64>, min_turn_radius: Option<f64>) -> Result<Dynamics, String> {
    let max_accel = max_accel.unwrap_or(DEFAULT_MAX_ACCEL);
    if !(max_accel.is_finite() && max_accel > 0.0) {
        return Err(format!(
            "max_accel must be a positive number, got {max_accel}"
        ));
    }
    if let Some(r) = min_turn_radius {
        if !(r.is_finite() && r > 0.0) {
            return Err(format!(
                "min_turn_radius must be a positive number, got {r}"
            ));
        }
    }
    Ok(Dynamics {
        max_accel,
        min_turn_radius,
    })
}

fn check_id(id: &str, _kind: &str, seen: &mut HashSet<String>) -> Result<(), String> {
    if id.trim().is_empty() {
        return Err("id must not be empty".into());
    }
    if !seen.insert(id.to_owned()) {
        return Err(format!(
            "duplicate id '{id}' (ids must be unique across vehicles, waypoints and zones)"
        ));
    }
    Ok(())
}

fn point([x, y]: [f64; 2]) -> Option<Point> {
    let p = Point::new(x, y);
    p.is_finite().then_some(p)
}

#[cfg(test)]
mod tests {
    mod fleet;

    use super::*;

    const GOOD: &str = r#"
[planner]
alpha = 0.1
[[vehicle]]
id = "uav1"
start = [0.0, 0.0]
speed = 1.0
capabilities = ["strike"]
[[waypoint]]
id = "wp1"
pos = [10.0, 4.0]
type = "strike"
[[nfz]]
id = "z1"
rect = [2.0, 2.0, 4.0, 4.0]
"#;

    fn err(text: &str) -> String {
        parse(text, Path::new("s.toml")).unwrap_err().to_string()
    }

    #[test]
    fn good_file_parses_with_documented_defaults() {
        let s = parse(GOOD, Path::new("s.toml")).unwrap();
        assert_eq!(s.vehicles.len(), 1);
        assert_eq!(s.planner.n_max, None);
        assert_eq!(s.planner.margin, 0.0);
        assert_eq!(s.planner.mip_gap, DEFAULT_MIP_GAP);
        assert_eq!(s.zones[0].polygon.vertices().len(), 4);
    }

    #[test]
    fn errors_name_file_entry_and_reason() {
        let e = err(&GOOD.replace("speed = 1.0", "speed = 0.0"));
        assert!(
            e.contains("s.toml") && e.contains("vehicle 'uav1'") && e.contains("positive"),
            "{e}"
        );
        let e = err(&GOOD.replace("speed = 1.0", "speed = 1.0\ncolour = \"red\""));
        assert!(e.contains("unknown field `colour`"), "{e}");
        let e = err(&GOOD.replace("id = \"wp1\"", "id = \"uav1\""));
        assert!(e.contains("duplicate id 'uav1'"), "{e}");
        let e = err(&GOOD.replace("type = \"strike\"", "type = \"recon\""));
        assert!(e.contains("waypoint 'wp1'") && e.contains("'recon'"), "{e}");
        let e = err(&GOOD.replace(
            "rect = [2.0, 2.0, 4.0, 4.0]",
            "polygon = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]",
        ));
        assert!(e.contains("nfz 'z1'") && e.contains("not simple"), "{e}");
        let e = err(&GOOD.replace("pos = [10.0, 4.0]", "pos = [nan, 4.0]"));
        assert!(e.contains("waypoint 'wp1'") && e.contains("finite"), "{e}");
        let e = err(&GOOD.replace("alpha = 0.1", "alpha = inf"));
        assert!(e.contains("[planner] alpha"), "{e}");
        let e = err(&GOOD.replace("rect = [2.0, 2.0, 4.0, 4.0]", "rect = [4.0, 2.0, 2.0, 4.0]"));
        assert!(e.contains("x_min < x_max"), "{e}");
        let e = err(&GOOD.replace("alpha = 0.1", "alpha = 0.1\nn_max = 0"));
        assert!(e.contains("n_max"), "{e}");
    }
}
