//! The scenario TOML format (a contract other tools rely on) and its validation. Every error
//! names the file, the entry and the reason.
//!
//! Two entry points. [`read`] turns a [`Source`] (a file, or text with the path its messages
//! name, with an optional `--qgc-plan` override) into a validated [`Document`] in the file's
//! own coordinates: what a scenario and a fleet file share. [`place`] reads a source the same
//! way and places its document for use, as the caller's type says ([`Place`]): a [`Placed`]
//! scenario for planning (every vehicle with a `start`, in a local frame) or a [`FleetConfig`]
//! for the bridge (a `[bridge]` table, a system id per vehicle). The files a configuration
//! names are read by `io::config_files`, relative to it.
//!
//! Defaults: the `DEFAULT_*` constants (`defaults.rs`), each naming its key, are the only copy
//! the code applies; README's scenario and fleet file examples show them to users, and a unit
//! test checks README against the constants.
//!
//! Owns the TOML schema, its validation and every default (`defaults.rs`). May not touch the
//! file system itself (the configuration and the files it names are read by
//! `io::config_files`) or the network: link addresses are checked for syntax only and resolved
//! when the link opens.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::config_files;
use crate::fleet::{BridgeSettings, FleetConfig, FleetVehicle, Profile};
pub use crate::fleet::{Coordinates, Document};
use crate::geodesy::{LatLonAlt, LocalFrame};
use crate::geometry::{Point, Polygon};
use crate::scenario::{
    capability_allows, Dynamics, Scenario, TimingConstraint, TimingFirst, Waypoint, Zone,
    DEFAULT_MAX_ACCEL,
};
use bridge::{bridge_settings, BridgeDoc};
pub use defaults::*;
use planner::{planner_config, PlannerDoc};

mod bridge;
mod defaults;
mod planner;
mod vehicles;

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
    link: Option<String>,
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

/// Where a configuration comes from: a file, or text as if read from one. Its path names it in
/// every message and anchors the files it names.
#[derive(Debug, Clone, Copy)]
pub struct Source<'a> {
    path: &'a Path,
    text: Option<&'a str>,
    qgc_plan: Option<&'a Path>,
}

impl<'a> Source<'a> {
    /// The file at `path`, read when the source is.
    pub fn file(path: &'a Path) -> Self {
        Self {
            path,
            text: None,
            qgc_plan: None,
        }
    }

    /// `text` as if read from `path` (tests, embedded configurations): `path` is only named in
    /// messages and anchors the files the text names.
    pub fn text(text: &'a str, path: &'a Path) -> Self {
        Self {
            path,
            text: Some(text),
            qgc_plan: None,
        }
    }

    /// With `mavfleet plan --qgc-plan`: when given, `qgc_plan` is imported instead of the
    /// file's `[import] qgc_plan`.
    pub fn with_qgc_plan(self, qgc_plan: Option<&'a Path>) -> Self {
        Self { qgc_plan, ..self }
    }
}

/// Reads and validates a scenario or fleet file into a document, without placing it in a
/// frame. The sections are checked in a fixed order (`coordinates`, `[origin]`, `[bridge]`,
/// `[planner]`, vehicles, profiles, waypoints, zones, timing, then the import); the first
/// invalid entry is the error.
///
/// A wgs84 document keeps its own coordinates, and an invalid entry is named with the path:
///
/// ```
/// use std::path::Path;
/// use mavfleet::fleet::Coordinates;
/// use mavfleet::io::scenario_file::{read, ScenarioError, Source};
///
/// let text = r#"
/// coordinates = "wgs84"
///
/// [planner]
/// alpha = 0.1
///
/// [[vehicle]]
/// id = "uav1"
/// start = [-35.3632, 149.1652]
/// speed = 12.0
///
/// [[waypoint]]
/// id = "t1"
/// pos = [-35.3600, 149.1700]
/// "#;
/// let path = Path::new("fleet.toml");
/// let doc = read(Source::text(text, path))?;
/// assert_eq!(doc.coordinates, Coordinates::Wgs84);
/// assert_eq!(doc.waypoints[0].id, "t1");
/// // Raw wgs84 points are stored as (x = lon, y = lat).
/// assert_eq!((doc.waypoints[0].pos.x, doc.waypoints[0].pos.y), (149.17, -35.36));
///
/// let slow = text.replace("speed = 12.0", "speed = -1.0");
/// let err = read(Source::text(&slow, path)).unwrap_err();
/// assert!(matches!(&err, ScenarioError::Invalid { entry, .. } if entry.contains("uav1")));
/// assert!(err.to_string().starts_with("fleet.toml: "));
/// # Ok::<(), ScenarioError>(())
/// ```
pub fn read(source: Source<'_>) -> Result<Document, ScenarioError> {
    match source.text {
        Some(text) => document(text, source.path, source.qgc_plan),
        None => {
            let text = config_files::read_text(source.path)?;
            document(&text, source.path, source.qgc_plan)
        }
    }
}

/// Reads `source` as [`read`] does and places its document as `T`: `place::<Placed>` for
/// `mavfleet plan`, `place::<FleetConfig>` for the bridge.
///
/// Text read into a scenario ready for [`plan::plan`](crate::plan::plan), with the planner's
/// defaults filled in:
///
/// ```
/// use std::path::Path;
/// use mavfleet::io::scenario_file::{place, Placed, Source, DEFAULT_TIME_LIMIT_S};
///
/// let text = r#"
/// [planner]
/// alpha = 0.1
///
/// [[vehicle]]
/// id = "uav1"
/// start = [0.0, 0.0]
/// speed = 2.0
///
/// [[waypoint]]
/// id = "a"
/// pos = [10.0, 0.0]
///
/// [[waypoint]]
/// id = "b"
/// pos = [10.0, 10.0]
///
/// [[nfz]]
/// id = "z"
/// rect = [4.0, -2.0, 6.0, 2.0]
/// "#;
/// let placed: Placed = place(Source::text(text, Path::new("inline.toml")))?;
/// let s = &placed.scenario;
/// assert!(placed.frame.is_none(), "a local file needs no geodetic frame");
/// assert_eq!(s.vehicles[0].id, "uav1");
/// assert_eq!(s.vehicles[0].speed, 2.0);
/// let ids: Vec<&str> = s.waypoints.iter().map(|w| w.id.as_str()).collect();
/// assert_eq!(ids, ["a", "b"]);
/// assert_eq!(s.zones.len(), 1);
/// assert_eq!(s.planner.time_limit_s, DEFAULT_TIME_LIMIT_S);
///
/// // Planning needs a start for every vehicle; a fleet file may leave it to the vehicle.
/// let no_start = text.replace("start = [0.0, 0.0]\n", "");
/// assert!(place::<Placed>(Source::text(&no_start, Path::new("inline.toml"))).is_err());
/// # Ok::<(), mavfleet::io::scenario_file::ScenarioError>(())
/// ```
pub fn place<T: Place>(source: Source<'_>) -> Result<T, ScenarioError> {
    T::from_document(read(source)?, source.path)
}

/// What [`place`] makes of a document: a [`Placed`] scenario or a [`FleetConfig`].
pub trait Place: sealed::FromDocument {}

impl Place for Placed {}
impl Place for FleetConfig {}

mod sealed {
    use super::{Document, Path, ScenarioError};

    /// A document placed for use; `path` names the file in errors.
    pub trait FromDocument: Sized {
        fn from_document(document: Document, path: &Path) -> Result<Self, ScenarioError>;
    }
}

/// A scenario with where it lies on the earth and what its imports held that is not used.
#[derive(Debug, Clone)]
pub struct Placed {
    pub scenario: Scenario,
    /// The local frame of a geodetic scenario (wgs84, or local with an `[origin]`).
    pub frame: Option<LocalFrame>,
    pub document: Document,
}

/// A scenario for `mavfleet plan`: every vehicle needs a `start`; geodetic files are placed in
/// a local frame around `[origin]` or, without one, around the first vehicle's start.
impl sealed::FromDocument for Placed {
    fn from_document(doc: Document, path: &Path) -> Result<Self, ScenarioError> {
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
        super::import::check_margins(&scenario)
            .map_err(|(entry, reason)| invalid(entry, reason))?;
        Ok(Placed {
            scenario,
            frame,
            document: doc,
        })
    }
}

/// A fleet for the bridge: a document with a `[bridge]` table whose every vehicle has a
/// system id.
impl sealed::FromDocument for FleetConfig {
    fn from_document(doc: Document, path: &Path) -> Result<Self, ScenarioError> {
        FleetConfig::new(doc).map_err(|e| ScenarioError::Invalid {
            path: path.to_owned(),
            entry: "[bridge]".into(),
            reason: e.to_string(),
        })
    }
}

/// The document of scenario or fleet text, importing `qgc_plan` (which replaces the file's
/// `[import] qgc_plan`) when given. The sections are validated in the order below.
fn document(text: &str, path: &Path, qgc_plan: Option<&Path>) -> Result<Document, ScenarioError> {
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
    let vehicles = vehicles::vehicles(doc.vehicle, bridge.as_ref(), &mut seen, &cx)?;
    let profiles = vehicles::profiles(doc.profile, bridge.as_ref(), &mut seen, &cx)?;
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
            let file = config_files::relative_to(cx.path, file);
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
                .map(|f| config_files::relative_to(cx.path, f)),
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
    mod defaults;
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

    /// The scenario of `text` for planning.
    fn scenario(text: &str) -> Result<Scenario, ScenarioError> {
        place::<Placed>(Source::text(text, Path::new("s.toml"))).map(|p| p.scenario)
    }

    fn err(text: &str) -> String {
        scenario(text).unwrap_err().to_string()
    }

    #[test]
    fn good_file_parses_with_documented_defaults() {
        let s = scenario(GOOD).unwrap();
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
