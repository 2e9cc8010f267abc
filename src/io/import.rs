//! Targets, zones and an operating area from other tools' files, merged into a scenario or
//! fleet document: `[import] qgc_plan = "area.plan"` (or `mavfleet plan --qgc-plan`) and
//! `[[nfz]] geojson = "zones.geojson"`. Paths are relative to the TOML file, which is where
//! `io::config_files` reads them. The foreign files are geodetic; a `coordinates = "local"`
//! document needs an `[origin]` to place them.
//!
//! Imported ids: a plan written by mavfleet carries its target ids; otherwise targets are
//! `<plan file stem>-wp<k>` (k counts the plan's waypoints from 1), zones
//! `<stem>-polygon<k>` and `<stem>-circle<k>` (k the fence's position in its list, from 1),
//! GeoJSON zones the feature's `id` or `name` property or `<nfz id>-<k>`. An exclusion circle
//! becomes the circumscribed 16-gon (every point of the circle stays forbidden, as the bridge
//! does with operators' circles); an inclusion circle the inscribed 16-gon (the operating area
//! never reaches past the circle).

use std::collections::HashSet;
use std::path::Path;

use nalgebra::Vector3;
use serde::Deserialize;

use super::config_files;
use super::geojson::GeoZone;
use super::qgc::{FenceShape, QgcPlan};
use crate::fleet::{Coordinates, Document};
use crate::geodesy::{LatLonAlt, LocalFrame};
use crate::geometry::{AreaClass, Location, Point, Polygon};
use crate::scenario::{capability_allows, Scenario, Waypoint, Zone};

/// The `[import]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ImportDoc {
    /// A QGroundControl plan (relative to the TOML file).
    pub qgc_plan: Option<String>,
    /// The type given to imported targets (default: untyped, any vehicle).
    pub target_type: Option<String>,
}

/// Sides of the polygon that stands for a fence circle.
pub const CIRCLE_SIDES: usize = 16;

/// An entry and why it cannot be imported.
pub(crate) type ImportError = (String, String);

/// Turns geodetic positions into a document's raw points.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Placement {
    coordinates: Coordinates,
    frame: Option<LocalFrame>,
}

impl Placement {
    /// How `coordinates` places geodetic data: wgs84 as it is, local metres around `origin`.
    pub fn new(
        coordinates: Coordinates,
        origin: Option<LatLonAlt>,
        entry: &str,
    ) -> Result<Self, ImportError> {
        match (coordinates, origin) {
            (Coordinates::Local, None) => Err((
                entry.to_owned(),
                "a local-coordinate file needs an [origin] to place geodetic data (or use \
                 coordinates = \"wgs84\")"
                    .into(),
            )),
            (c, o) => Ok(Self {
                coordinates: c,
                frame: o.map(LocalFrame::new),
            }),
        }
    }

    /// A (lat, lon) position as the document writes it.
    pub fn raw(&self, lat: f64, lon: f64) -> Point {
        match (self.coordinates, &self.frame) {
            (Coordinates::Local, Some(f)) => {
                let e = f.to_enu(LatLonAlt::new(lat, lon, f.origin().alt_m));
                Point::new(e.x, e.y)
            }
            // wgs84 documents keep (x = lon, y = lat).
            _ => Point::new(lon, lat),
        }
    }

    fn polygon(&self, vertices: &[(f64, f64)]) -> Result<Polygon, String> {
        Polygon::new(vertices.iter().map(|&(la, lo)| self.raw(la, lo)).collect())
            .map_err(|e| e.to_string())
    }

    /// A circle as a regular 16-gon, circumscribed (`outside`) or inscribed, computed in a
    /// tangent frame at its centre.
    fn circle(&self, centre: (f64, f64), radius_m: f64, outside: bool) -> Result<Polygon, String> {
        let local = LocalFrame::new(LatLonAlt::new(centre.0, centre.1, 0.0));
        let half_step = std::f64::consts::PI / CIRCLE_SIDES as f64;
        let r = if outside {
            radius_m / half_step.cos()
        } else {
            radius_m
        };
        let vertices: Vec<(f64, f64)> = (0..CIRCLE_SIDES)
            .map(|j| {
                let a = 2.0 * half_step * j as f64;
                let g = local.to_geodetic(Vector3::new(r * a.cos(), r * a.sin(), 0.0));
                (g.lat_deg, g.lon_deg)
            })
            .collect();
        self.polygon(&vertices)
    }
}

/// Every id a document uses (ids are unique across vehicles, waypoints, zones and profiles).
fn ids(doc: &Document) -> HashSet<String> {
    let mut seen: HashSet<String> = HashSet::new();
    seen.extend(doc.vehicles.iter().map(|v| v.id.clone()));
    seen.extend(doc.waypoints.iter().map(|w| w.id.clone()));
    seen.extend(doc.zones.iter().map(|z| z.id.clone()));
    seen.extend(doc.profiles.iter().map(|p| p.id.clone()));
    seen
}

fn unique(id: String, seen: &mut HashSet<String>, entry: &str) -> Result<String, ImportError> {
    if seen.insert(id.clone()) {
        Ok(id)
    } else {
        Err((
            entry.to_owned(),
            format!("imported id '{id}' is already used (ids are unique across vehicles, waypoints and zones)"),
        ))
    }
}

/// Merges a QGC plan into `doc`: its waypoints as targets, its exclusion fences as zones, its
/// inclusion fence as the operating area. `entry` names where the plan was asked for.
/// Returns the plan's notes (what it holds that is not used).
pub(crate) fn apply_qgc(
    doc: &mut Document,
    plan_path: &Path,
    target_type: Option<&str>,
    entry: &str,
) -> Result<Vec<String>, ImportError> {
    let plan = config_files::qgc_plan(plan_path).map_err(|r| (entry.to_owned(), r))?;
    let place = Placement::new(doc.coordinates, doc.origin, entry)?;
    let stem = plan_path
        .file_stem()
        .map_or("plan".into(), |s| s.to_string_lossy().into_owned());
    let named = |what: &str| format!("{entry} ({}: {what})", plan_path.display());
    let mut seen = ids(doc);
    for (k, t) in plan.targets.iter().enumerate() {
        let here = named(&t.entry);
        let id =
            t.id.clone()
                .unwrap_or_else(|| format!("{stem}-wp{}", k + 1));
        let id = unique(id, &mut seen, &here)?;
        let kind = t.kind.clone().or(target_type.map(str::to_owned));
        let wp = Waypoint {
            id,
            pos: place.raw(t.lat, t.lon),
            kind,
        };
        let served = doc.vehicles.iter().any(|v| v.can_serve(&wp))
            || doc
                .profiles
                .iter()
                .any(|p| capability_allows(p.capabilities.as_deref(), wp.kind.as_deref()));
        if !served {
            let kind = wp.kind.unwrap_or_default();
            return Err((
                here,
                format!("target '{}': no vehicle has the capability '{kind}'", wp.id),
            ));
        }
        doc.waypoints.push(wp);
    }
    for shape in &plan.exclusions {
        let here = named(shape.entry());
        let (id, polygon) = match shape {
            FenceShape::Polygon { vertices, .. } => (
                format!("{stem}-polygon{}", index(shape.entry())),
                place.polygon(vertices),
            ),
            FenceShape::Circle {
                centre, radius_m, ..
            } => (
                format!("{stem}-circle{}", index(shape.entry())),
                place.circle(*centre, *radius_m, true),
            ),
        };
        let polygon = polygon.map_err(|r| (here.clone(), r))?;
        let id = unique(id, &mut seen, &here)?;
        doc.zones.push(Zone { id, polygon });
    }
    doc.area = area(&plan, &place, &named)?.or(doc.area.take());
    check_inside_area(doc).map_err(|(e, r)| {
        let from = format!("operating area from {entry} {}", plan_path.display());
        (format!("{e} ({from})"), r)
    })?;
    Ok(notes(&plan, plan_path))
}

/// The 1-based position in a list from an entry like `geoFence.polygons[1]`.
fn index(entry: &str) -> usize {
    entry
        .rsplit('[')
        .next()
        .and_then(|s| s.trim_end_matches(']').parse::<usize>().ok())
        .map_or(1, |i| i + 1)
}

fn area(
    plan: &QgcPlan,
    place: &Placement,
    named: &dyn Fn(&str) -> String,
) -> Result<Option<Polygon>, ImportError> {
    match plan.inclusions.as_slice() {
        [] => Ok(None),
        [one] => {
            let polygon = match one {
                FenceShape::Polygon { vertices, .. } => place.polygon(vertices),
                FenceShape::Circle {
                    centre, radius_m, ..
                } => place.circle(*centre, *radius_m, false),
            };
            polygon.map(Some).map_err(|r| (named(one.entry()), r))
        }
        many => Err((
            named("geoFence"),
            format!(
                "{} inclusion fences ({}): mavfleet plans inside one operating area",
                many.len(),
                many.iter()
                    .map(FenceShape::entry)
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )),
    }
}

fn notes(plan: &QgcPlan, path: &Path) -> Vec<String> {
    let mut notes: Vec<String> = plan
        .notes
        .iter()
        .map(|n| format!("{}: {n}", path.display()))
        .collect();
    if plan.home.is_some() {
        notes.push(format!(
            "{}: plannedHomePosition not used (vehicles start where the fleet file or their position reports say)",
            path.display()
        ));
    }
    notes
}

/// Every waypoint, and every start the document gives, lies inside the operating area.
pub(crate) fn check_inside_area(doc: &Document) -> Result<(), ImportError> {
    let Some(area) = &doc.area else {
        return Ok(());
    };
    let outside = |p: Point| area.locate(p) == Location::Outside;
    for v in &doc.vehicles {
        if v.start.is_some_and(outside) {
            return Err((
                format!("vehicle '{}'", v.id),
                "start lies outside the operating area".into(),
            ));
        }
    }
    for w in &doc.waypoints {
        if outside(w.pos) {
            return Err((
                format!("waypoint '{}'", w.id),
                "lies outside the operating area".into(),
            ));
        }
    }
    Ok(())
}

/// The zones of an `[[nfz]] geojson = "..."` entry (`file` relative to `base`, the TOML's
/// directory).
pub(crate) fn geojson_zones(
    nfz_id: &str,
    file: &Path,
    coordinates: Coordinates,
    origin: Option<LatLonAlt>,
    entry: &str,
) -> Result<Vec<Zone>, ImportError> {
    let place = Placement::new(coordinates, origin, entry)?;
    let zones = config_files::geojson_zones(file).map_err(|r| (entry.to_owned(), r))?;
    let many = zones.len() > 1;
    zones
        .into_iter()
        .enumerate()
        .map(
            |(
                k,
                GeoZone {
                    name,
                    entry: at,
                    ring,
                },
            )| {
                let id = name.unwrap_or_else(|| {
                    if many {
                        format!("{nfz_id}-{}", k + 1)
                    } else {
                        nfz_id.to_owned()
                    }
                });
                let vertices: Vec<(f64, f64)> = ring.iter().map(|&(lon, lat)| (lat, lon)).collect();
                let polygon = place
                    .polygon(&vertices)
                    .map_err(|r| (format!("{entry} ({}: {at})", file.display()), r))?;
                Ok(Zone { id, polygon })
            },
        )
        .collect()
}

/// Every start and waypoint of a placed scenario lies inside its operating area, at least the
/// clearance margin from its edge (the planner then keeps every leg there too).
pub(crate) fn check_margins(s: &Scenario) -> Result<(), ImportError> {
    if s.area.is_none() {
        return Ok(());
    }
    let obstacles = crate::plan::obstacles(s);
    let check = |what: String, p: Point| match obstacles.area_class(p) {
        AreaClass::Inside => Ok(()),
        AreaClass::InMargin => Err((
            what,
            format!(
                "lies within the clearance margin ({} m) of the operating area's edge",
                s.planner.margin
            ),
        )),
        AreaClass::Outside => Err((what, "lies outside the operating area".into())),
    };
    for v in &s.vehicles {
        check(format!("vehicle '{}': start", v.id), v.start)?;
    }
    for w in &s.waypoints {
        check(format!("waypoint '{}'", w.id), w.pos)?;
    }
    Ok(())
}
