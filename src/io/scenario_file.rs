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

use crate::fleet::{
    BridgeSettings, FleetConfig, FleetVehicle, LinkConfig, OnFinish, Profile,
    DEFAULT_BRIDGE_SYSTEM_ID,
};
pub use crate::fleet::{Coordinates, Document};
use crate::geodesy::{LatLonAlt, LocalFrame};
use crate::geometry::{Point, Polygon};
use crate::link::LinkAddress;
use crate::mavlink::signing::SigningKey;
use crate::scenario::{
    capability_allows, Dynamics, Scenario, TimingConstraint, TimingFirst, Waypoint, Zone,
    DEFAULT_MAX_ACCEL,
};
pub use planner::parse_method;
use planner::{planner_config, PlannerDoc};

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

/// A `[bridge] links` entry: an address, or a table with its own signing.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum LinkDoc {
    Address(String),
    Table(LinkTableDoc),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LinkTableDoc {
    address: String,
    signing: Option<String>,
    signing_key_file: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BridgeDoc {
    links: Vec<LinkDoc>,
    signing: Option<String>,
    signing_key_file: Option<String>,
    system_id: Option<i64>,
    heartbeat_timeout_s: Option<f64>,
    startup_timeout_s: Option<f64>,
    altitude_m: Option<f64>,
    on_finish: Option<String>,
    start: Option<bool>,
    upload_fence: Option<bool>,
    step_timeout_s: Option<f64>,
    retries: Option<i64>,
    target_type: Option<String>,
    accept_unknown: Option<String>,
    operators: Option<Vec<i64>>,
    operator_may_clear: Option<bool>,
    max_fence_vertices: Option<i64>,
    link_stats_s: Option<f64>,
    attempts: Option<i64>,
    backoff_s: Option<f64>,
    arm_timeout_s: Option<f64>,
    arm_retry_s: Option<f64>,
    tlog: Option<String>,
    state: Option<String>,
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
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
        path: path.to_owned(),
        source,
    })?;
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
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
        path: path.to_owned(),
        source,
    })?;
    parse_document(&text, path)
}

/// Reads and validates a fleet file for the bridge, importing `qgc_plan` when given.
pub fn load_document_importing(
    path: &Path,
    qgc_plan: Option<&Path>,
) -> Result<Document, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
        path: path.to_owned(),
        source,
    })?;
    parse_document_importing(&text, path, qgc_plan)
}

/// Parses and validates a scenario or fleet document without placing it in a frame.
pub fn parse_document(text: &str, path: &Path) -> Result<Document, ScenarioError> {
    parse_document_importing(text, path, None)
}

/// [`parse_document`], importing `qgc_plan` (which replaces the file's `[import] qgc_plan`).
pub fn parse_document_importing(
    text: &str,
    path: &Path,
    qgc_plan: Option<&Path>,
) -> Result<Document, ScenarioError> {
    let doc: ScenarioDoc = toml::from_str(text).map_err(|e| ScenarioError::Syntax {
        path: path.to_owned(),
        message: e.to_string().trim_end().to_owned(),
    })?;
    let invalid = |entry: String, reason: String| ScenarioError::Invalid {
        path: path.to_owned(),
        entry,
        reason,
    };
    let coordinates = match doc.coordinates.as_deref() {
        None | Some("local") => Coordinates::Local,
        Some("wgs84") => Coordinates::Wgs84,
        Some(other) => {
            return Err(invalid(
                "coordinates".into(),
                format!("must be \"local\" or \"wgs84\", got \"{other}\""),
            ))
        }
    };
    // In wgs84 files points are written [lat, lon]; keep them as (x = lon, y = lat).
    let raw = |p: [f64; 2], what: &str| -> Result<Point, String> {
        let pt = point(p).ok_or_else(|| format!("{what} is not a finite number"))?;
        match coordinates {
            Coordinates::Local => Ok(pt),
            Coordinates::Wgs84 => {
                if !(-90.0..=90.0).contains(&pt.x) || !(-180.0..=180.0).contains(&pt.y) {
                    return Err(format!("{what} {p:?} is not a [lat, lon] position"));
                }
                Ok(Point::new(pt.y, pt.x))
            }
        }
    };
    let origin = match doc.origin {
        None => None,
        Some(o) => {
            if !(o.lat.is_finite() && o.lon.is_finite() && o.alt.is_finite())
                || o.lat.abs() > 90.0
                || o.lon.abs() > 180.0
            {
                return Err(invalid(
                    "[origin]".into(),
                    "lat, lon and alt must be a valid position".into(),
                ));
            }
            Some(LatLonAlt::new(o.lat, o.lon, o.alt))
        }
    };
    let bridge = doc.bridge.map(|b| bridge_settings(b, path)).transpose()?;
    let planner_doc = doc.planner.ok_or_else(|| {
        invalid(
            "[planner]".into(),
            "missing table (it needs at least `alpha`)".into(),
        )
    })?;
    let planner = planner_config(planner_doc)
        .map_err(|(key, reason)| invalid(format!("[planner] {key}"), reason))?;

    if doc.vehicle.is_empty() {
        return Err(invalid(
            "[[vehicle]]".into(),
            "the scenario has no vehicle".into(),
        ));
    }
    let mut seen = HashSet::new();
    let mut system_ids = HashSet::new();
    let mut vehicles = Vec::new();
    for (i, v) in doc.vehicle.into_iter().enumerate() {
        let entry = format!("vehicle '{}' (entry {})", v.id, i + 1);
        check_id(&v.id, "vehicle", &mut seen).map_err(|r| invalid(entry.clone(), r))?;
        let start = v
            .start
            .map(|s| raw(s, "start"))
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
    if let Some(b) = &bridge {
        if system_ids.contains(&i64::from(b.system_id)) {
            return Err(invalid(
                "[bridge] system_id".into(),
                format!("{} is also a vehicle's system_id", b.system_id),
            ));
        }
    }
    let mut profiles = Vec::new();
    for (i, p) in doc.profile.into_iter().enumerate() {
        let entry = format!("profile '{}' (entry {})", p.id, i + 1);
        check_id(&p.id, "profile", &mut seen).map_err(|r| invalid(entry.clone(), r))?;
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
    if let Some(id) = bridge.as_ref().and_then(|b| b.accept_unknown.as_ref()) {
        if !profiles.iter().any(|p| &p.id == id) {
            return Err(invalid(
                "[bridge] accept_unknown".into(),
                format!("no [[profile]] with id '{id}'"),
            ));
        }
    }
    // A target only an accepted unknown vehicle can serve waits for one.
    let serves = |w: &Waypoint| {
        vehicles.iter().any(|v| v.can_serve(w))
            || profiles
                .iter()
                .any(|p| capability_allows(p.capabilities.as_deref(), w.kind.as_deref()))
    };

    let mut waypoints = Vec::new();
    for (i, w) in doc.waypoint.into_iter().enumerate() {
        let entry = format!("waypoint '{}' (entry {})", w.id, i + 1);
        check_id(&w.id, "waypoint", &mut seen).map_err(|r| invalid(entry.clone(), r))?;
        let pos = raw(w.pos, "pos").map_err(|r| invalid(entry.clone(), r))?;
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

    let mut zones = Vec::new();
    for (i, z) in doc.nfz.into_iter().enumerate() {
        let entry = format!("nfz '{}' (entry {})", z.id, i + 1);
        if let (None, None, Some(file)) = (&z.rect, &z.polygon, &z.geojson) {
            let file = super::import::relative_to(path, file);
            let read = super::import::geojson_zones(&z.id, &file, coordinates, origin, &entry)
                .map_err(|(e, r)| invalid(e, r))?;
            for zone in read {
                check_id(&zone.id, "nfz", &mut seen).map_err(|r| invalid(entry.clone(), r))?;
                zones.push(zone);
            }
            continue;
        }
        check_id(&z.id, "nfz", &mut seen).map_err(|r| invalid(entry.clone(), r))?;
        let polygon = match (z.rect, z.polygon) {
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
                match coordinates {
                    Coordinates::Local => Polygon::rect(r[0], r[1], r[2], r[3]),
                    // [lat_min, lon_min, lat_max, lon_max]
                    Coordinates::Wgs84 => Polygon::rect(r[1], r[0], r[3], r[2]),
                }
            }
            (None, Some(vs)) => {
                let pts: Result<Vec<Point>, String> =
                    vs.into_iter().map(|v| raw(v, "vertex")).collect();
                Polygon::new(pts.map_err(|r| invalid(entry.clone(), r))?)
            }
            _ => {
                return Err(invalid(
                    entry,
                    "give exactly one of `rect`, `polygon` or `geojson`".into(),
                ))
            }
        }
        .map_err(|e| invalid(entry.clone(), e.to_string()))?;
        zones.push(Zone { id: z.id, polygon });
    }

    let waypoint_ids: HashSet<&str> = waypoints.iter().map(|w| w.id.as_str()).collect();
    let mut timing = Vec::new();
    for (i, t) in doc.timing.into_iter().enumerate() {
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

    let mut document = Document {
        planner,
        coordinates,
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
    let (qgc_plan, entry, target_type) = match (qgc_plan, &doc.import) {
        (Some(p), i) => (
            Some(p.to_owned()),
            "--qgc-plan",
            i.as_ref().and_then(|i| i.target_type.clone()),
        ),
        (None, Some(i)) => (
            i.qgc_plan
                .as_ref()
                .map(|f| super::import::relative_to(path, f)),
            "[import] qgc_plan",
            i.target_type.clone(),
        ),
        (None, None) => (None, "", None),
    };
    if let Some(plan) = qgc_plan {
        let notes = super::import::apply_qgc(&mut document, &plan, target_type.as_deref(), entry)
            .map_err(|(e, r)| invalid(e, r))?;
        document.notes.extend(notes);
    }
    Ok(document)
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

/// The `[bridge] links` entries with their signing: a table's `signing`/`signing_key_file`,
/// else the `[bridge]` ones, else off. A key file is read relative to the fleet file.
fn link_configs(b: &BridgeDoc, path: &Path) -> Result<Vec<LinkConfig>, ScenarioError> {
    if b.links.is_empty() {
        return Err(ScenarioError::Invalid {
            path: path.to_owned(),
            entry: "[bridge] links".into(),
            reason: "at least one link is needed".into(),
        });
    }
    let mut links = Vec::new();
    for (k, l) in b.links.iter().enumerate() {
        let invalid = |reason: String| ScenarioError::Invalid {
            path: path.to_owned(),
            entry: format!("[bridge] links[{k}]"),
            reason,
        };
        let (address, signing, key_file) = match l {
            LinkDoc::Address(a) => (a, &b.signing, &b.signing_key_file),
            LinkDoc::Table(t) => (
                &t.address,
                if t.signing.is_some() {
                    &t.signing
                } else {
                    &b.signing
                },
                if t.signing_key_file.is_some() {
                    &t.signing_key_file
                } else {
                    &b.signing_key_file
                },
            ),
        };
        let address = LinkAddress::parse(address).map_err(|e| invalid(e.to_string()))?;
        let required = match signing.as_deref().unwrap_or("off") {
            "off" => {
                links.push(LinkConfig::plain(address));
                continue;
            }
            "sign" => false,
            "required" => true,
            other => {
                return Err(invalid(format!(
                    "signing must be off, sign or required, got \"{other}\""
                )))
            }
        };
        let Some(file) = key_file else {
            return Err(invalid("signing needs signing_key_file".into()));
        };
        let key_path = path.parent().unwrap_or(Path::new("")).join(file);
        let text = std::fs::read_to_string(&key_path)
            .map_err(|e| invalid(format!("signing_key_file {}: {e}", key_path.display())))?;
        let key = SigningKey::parse(&text)
            .map_err(|e| invalid(format!("signing_key_file {}: {e}", key_path.display())))?;
        links.push(LinkConfig {
            address,
            signing: Some(crate::link::LinkSigning { key, required }),
        });
    }
    Ok(links)
}

fn bridge_settings(b: BridgeDoc, path: &Path) -> Result<BridgeSettings, ScenarioError> {
    let invalid = |key: &str, reason: String| ScenarioError::Invalid {
        path: path.to_owned(),
        entry: format!("[bridge] {key}"),
        reason,
    };
    let positive = |key: &str, x: Option<f64>, default: f64| -> Result<f64, ScenarioError> {
        // Bounded too: these become durations and distances, and a `1e300` must be refused
        // here rather than overflow a `Duration` later.
        match x.unwrap_or(default) {
            v if v.is_finite() && v > 0.0 && v <= MAX_BRIDGE_VALUE => Ok(v),
            v => Err(invalid(
                key,
                format!("must be a number in (0, {MAX_BRIDGE_VALUE}], got {v}"),
            )),
        }
    };
    let links = link_configs(&b, path)?;
    let system_id = match b.system_id.unwrap_or(i64::from(DEFAULT_BRIDGE_SYSTEM_ID)) {
        id if (1..=255).contains(&id) => id as u8,
        id => return Err(invalid("system_id", format!("must be 1..255, got {id}"))),
    };
    let on_finish = match b.on_finish.as_deref().unwrap_or("rtl") {
        "rtl" => OnFinish::Rtl,
        "loiter" => OnFinish::Loiter,
        "land" => OnFinish::Land,
        other => {
            return Err(invalid(
                "on_finish",
                format!("must be rtl, loiter or land, got \"{other}\""),
            ))
        }
    };
    let retries = match b.retries.unwrap_or(5) {
        r if (0..=100).contains(&r) => r as u32,
        r => return Err(invalid("retries", format!("must be 0..100, got {r}"))),
    };
    Ok(BridgeSettings {
        links,
        system_id,
        heartbeat_timeout_s: positive("heartbeat_timeout_s", b.heartbeat_timeout_s, 3.0)?,
        startup_timeout_s: positive(
            "startup_timeout_s",
            b.startup_timeout_s,
            DEFAULT_STARTUP_TIMEOUT_S,
        )?,
        altitude_m: positive("altitude_m", b.altitude_m, 30.0)?,
        on_finish,
        start: b.start.unwrap_or(true),
        upload_fence: b.upload_fence.unwrap_or(true),
        step_timeout_s: positive("step_timeout_s", b.step_timeout_s, 1.5)?,
        retries,
        target_type: b.target_type,
        accept_unknown: b.accept_unknown,
        operators: b
            .operators
            .unwrap_or_default()
            .into_iter()
            .map(|id| match id {
                1..=255 => Ok(id as u8),
                _ => Err(invalid(
                    "operators",
                    format!("system ids are 1..255, got {id}"),
                )),
            })
            .collect::<Result<Vec<u8>, _>>()?,
        operator_may_clear: b.operator_may_clear.unwrap_or(false),
        link_stats_s: positive("link_stats_s", b.link_stats_s, 10.0)?,
        max_fence_vertices: match b.max_fence_vertices.unwrap_or(DEFAULT_MAX_FENCE_VERTICES) {
            n if (3..=u16::MAX as i64).contains(&n) => n as usize,
            n => {
                return Err(invalid(
                    "max_fence_vertices",
                    format!("must be 3..65535, got {n}"),
                ))
            }
        },
        attempts: match b.attempts.unwrap_or(8) {
            a if (1..=1000).contains(&a) => a as u32,
            a => return Err(invalid("attempts", format!("must be 1..1000, got {a}"))),
        },
        backoff_s: positive("backoff_s", b.backoff_s, 0.5)?,
        arm_timeout_s: positive("arm_timeout_s", b.arm_timeout_s, DEFAULT_ARM_TIMEOUT_S)?,
        arm_retry_s: positive("arm_retry_s", b.arm_retry_s, DEFAULT_ARM_RETRY_S)?,
        tlog: b.tlog.map(|f| super::import::relative_to(path, &f)),
        state: b.state.map(|f| super::import::relative_to(path, &f)),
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

#[cfg(test)]
mod fleet_tests {
    use super::*;

    pub const FLEET: &str = r#"
coordinates = "wgs84"
[origin]
lat = -35.3632
lon = 149.1652
alt = 584.0

[bridge]
links = ["udpin:0.0.0.0:14550"]
system_id = 245
heartbeat_timeout_s = 3.0
startup_timeout_s = 20.0
altitude_m = 30.0
on_finish = "rtl"
start = true
upload_fence = true

[planner]
alpha = 0.1

[[vehicle]]
id = "uav1"
system_id = 1
speed = 10.0
capabilities = ["strike"]

[[waypoint]]
id = "t1"
pos = [-35.3610, 149.1690]
type = "strike"

[[nfz]]
id = "z1"
polygon = [[-35.3620, 149.1660], [-35.3620, 149.1675], [-35.3630, 149.1675], [-35.3630, 149.1660]]
"#;

    #[test]
    fn the_issues_fleet_file_parses_and_places_in_the_local_frame() {
        let d = parse_document(FLEET, Path::new("fleet.toml")).unwrap();
        let b = d.bridge.clone().unwrap();
        assert_eq!(b.system_id, 245);
        assert_eq!(b.on_finish, OnFinish::Rtl);
        assert_eq!(d.vehicles[0].system_id, Some(1));
        assert_eq!(d.coordinates, Coordinates::Wgs84);
        let frame = LocalFrame::new(d.origin.unwrap());
        let s = d.scenario(Some(&frame), &[Point::new(0.0, 0.0)]);
        // t1 is about 340 m east and 245 m north of the origin.
        let t = s.waypoints[0].pos;
        assert!(
            (t.x - 336.0).abs() < 10.0 && (t.y - 244.0).abs() < 10.0,
            "{t:?}"
        );
        assert!(s.zones[0]
            .polygon
            .vertices()
            .iter()
            .all(|v| v.x.abs() < 300.0 && v.y.abs() < 300.0));
    }

    #[test]
    fn link_signing_is_read_per_link_with_bridge_defaults_and_bad_entries_named() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("fleet.key"), "a passphrase\n").unwrap();
        let path = dir.path().join("fleet.toml");
        let with = |links: &str, extra: &str| {
            FLEET.replace(
                "links = [\"udpin:0.0.0.0:14550\"]",
                &format!("links = {links}\n{extra}"),
            )
        };
        let text = with(
            r#"["udpin:0.0.0.0:14550", { address = "tcpin:0.0.0.0:5760", signing = "sign" }]"#,
            "signing = \"required\"\nsigning_key_file = \"fleet.key\"",
        );
        let b = parse_document(&text, &path).unwrap().bridge.unwrap();
        let key = SigningKey::parse("a passphrase").unwrap();
        let modes: Vec<Option<(bool, bool)>> = b
            .links
            .iter()
            .map(|l| l.signing.as_ref().map(|s| (s.required, s.key == key)))
            .collect();
        assert_eq!(modes, [Some((true, true)), Some((false, true))]);
        let plain = parse_document(FLEET, &path).unwrap().bridge.unwrap();
        assert!(
            plain.links.iter().all(|l| l.signing.is_none()),
            "off by default"
        );
        let e = |t: String| parse_document(&t, &path).unwrap_err().to_string();
        let no_key = e(with(r#"["udpin:0.0.0.0:1"]"#, "signing = \"required\""));
        assert!(
            no_key.contains("[bridge] links[0]") && no_key.contains("signing_key_file"),
            "{no_key}"
        );
        let missing = e(with(
            r#"[{ address = "udpin:0.0.0.0:1", signing = "sign", signing_key_file = "nope.key" }]"#,
            "",
        ));
        assert!(missing.contains("nope.key"), "{missing}");
        let bad = e(with(r#"["udpin:0.0.0.0:1"]"#, "signing = \"maybe\""));
        assert!(bad.contains("off, sign or required"), "{bad}");
    }

    #[test]
    fn bad_fleet_files_are_rejected_before_any_link_opens() {
        let e = |t: &str| {
            parse_document(t, Path::new("fleet.toml"))
                .unwrap_err()
                .to_string()
        };
        assert!(
            e(&FLEET.replace("udpin:0.0.0.0:14550", "udpin:nowhere")).contains("[bridge] links")
        );
        assert!(
            e(&FLEET.replace("on_finish = \"rtl\"", "on_finish = \"crash\"")).contains("on_finish")
        );
        assert!(e(&FLEET.replace("system_id = 1\n", "")).contains("needs a system_id"));
        let no_profile = FLEET.replace("start = true", "start = true\naccept_unknown = \"scout\"");
        assert!(
            e(&no_profile).contains("no [[profile]] with id 'scout'"),
            "{}",
            e(&no_profile)
        );
        let zero_window = FLEET.replace("start = true", "start = true\narm_timeout_s = 0.0");
        assert!(
            e(&zero_window).contains("[bridge] arm_timeout_s"),
            "{}",
            e(&zero_window)
        );
        let d = parse_document(
            &FLEET.replace("startup_timeout_s = 20.0\n", ""),
            Path::new("f"),
        );
        let b = d.unwrap().bridge.unwrap();
        assert_eq!(
            (b.startup_timeout_s, b.arm_timeout_s, b.arm_retry_s),
            (60.0, 60.0, 1.0),
            "documented defaults"
        );
        assert!(e(&FLEET.replace("system_id = 245", "system_id = 1")).contains("also a vehicle"));
        assert!(
            e(&FLEET.replace("coordinates = \"wgs84\"", "coordinates = \"utm\""))
                .contains("coordinates")
        );
        assert!(
            e(&FLEET.replace("[-35.3610, 149.1690]", "[149.1690, -35.3610]"))
                .contains("not a [lat, lon]")
        );
        assert!(
            e(&FLEET.replace("heartbeat_timeout_s = 3.0", "heartbeat_timeout_s = -1.0"))
                .contains("heartbeat_timeout_s")
        );
    }

    #[test]
    fn plan_accepts_a_geodetic_file_with_starts() {
        let text = FLEET.replace(
            "system_id = 1\n",
            "system_id = 1\nstart = [-35.3632, 149.1652]\n",
        );
        let s = parse(&text, Path::new("fleet.toml")).unwrap();
        assert!(
            s.vehicles[0].start.norm() < 1e-6,
            "the first start is at the origin"
        );
    }
}
