//! GeoJSON (RFC 7946): a plan as a FeatureCollection, and no-fly zones read from one.
//!
//! Written: zones and the operating area (Polygon, exterior ring counter-clockwise and closed),
//! vehicle starts and targets (Point), each vehicle's path (LineString, the polyline it flies)
//! and trajectory (LineString, its detailed positions every `dt`). Coordinates are
//! `[longitude, latitude]` in WGS84 degrees (7 decimals, MAVLink's 1e-7) when the scenario is
//! geodetic; otherwise they are local metres `[east, north]`, which RFC 7946 has no `crs`
//! member for: every feature says so in its `frame` property (`"wgs84"` or `"local_m"`).
//!
//! Read (`[[nfz]] geojson = "zones.geojson"`, whose text `io::config_files` reads): a
//! FeatureCollection, a Feature or a bare geometry; each Polygon, and each polygon of a
//! MultiPolygon, is one zone (its `id` or `name` property names it). Holes and any other
//! geometry type are errors naming them.

use std::path::Path;

use nalgebra::Vector3;
use serde_json::{json, Map, Value};

use super::json_walk::{invalid, parse_value, JsonFileError, Node, WalkError};
use crate::geodesy::LocalFrame;
use crate::geometry::{Point, Polygon};
use crate::plan::Plan;
use crate::scenario::Scenario;

/// A GeoJSON file that cannot be used (exit code 2): unreadable, not JSON, or an entry that is
/// wrong (the shape every JSON format mavfleet reads shares).
pub type GeojsonError = JsonFileError;

/// A zone read from GeoJSON: its name (if the feature has one) and `[lon, lat]` vertices.
#[derive(Debug, Clone, PartialEq)]
pub struct GeoZone {
    pub name: Option<String>,
    /// Where it is in the file (`features[2].geometry`).
    pub entry: String,
    /// `(lon, lat)` degrees, the ring without its closing point.
    pub ring: Vec<(f64, f64)>,
}

/// Parses GeoJSON text into zones; `path` names the file in errors.
pub fn parse_zones(text: &str, path: &Path) -> Result<Vec<GeoZone>, GeojsonError> {
    let value = parse_value(text, path)?;
    let mut out = Vec::new();
    object(&Node::root(&value, ""), None, &mut out).map_err(|e| invalid(path, e))?;
    if out.is_empty() {
        let reason = "no Polygon or MultiPolygon in it".to_owned();
        return Err(invalid(path, (String::new(), reason)));
    }
    Ok(out)
}

fn object(n: &Node<'_>, name: Option<&str>, out: &mut Vec<GeoZone>) -> Result<(), WalkError> {
    let kind = n.key("type")?;
    match kind.str()? {
        "FeatureCollection" => {
            for f in n.key("features")?.items()? {
                object(&f, None, out)?;
            }
        }
        "Feature" => {
            let props = n.opt("properties")?;
            let name = match &props {
                Some(p) => match (p.opt("id")?, p.opt("name")?) {
                    (Some(id), _) => Some(label(&id)?),
                    (None, Some(nm)) => Some(label(&nm)?),
                    (None, None) => None,
                },
                None => None,
            };
            let name = name.or(match n.opt("id")? {
                Some(id) => Some(label(&id)?),
                None => None,
            });
            if let Some(g) = n.opt("geometry")? {
                object(&g, name.as_deref(), out)?;
            }
        }
        "Polygon" => out.push(polygon(&n.key("coordinates")?, name)?),
        "MultiPolygon" => {
            let parts = n.key("coordinates")?.items()?;
            for (k, part) in parts.iter().enumerate() {
                let named = name.map(|s| {
                    if parts.len() > 1 {
                        format!("{s}-{}", k + 1)
                    } else {
                        s.to_owned()
                    }
                });
                out.push(polygon(part, named.as_deref())?);
            }
        }
        other => {
            return kind.fail(format!(
                "geometry type \"{other}\" cannot be a no-fly zone (Polygon and MultiPolygon can)"
            ))
        }
    }
    Ok(())
}

fn label(n: &Node<'_>) -> Result<String, WalkError> {
    match n.value {
        Value::String(s) => Ok(s.clone()),
        Value::Number(x) => Ok(x.to_string()),
        _ => n.fail("an id or name must be a string or a number"),
    }
}

/// The rings of one Polygon: exactly one (the exterior), closed, of `[lon, lat]` positions.
fn polygon(rings: &Node<'_>, name: Option<&str>) -> Result<GeoZone, WalkError> {
    let list = rings.items()?;
    match list.len() {
        0 => return rings.fail("a Polygon needs its exterior ring"),
        1 => {}
        n => {
            return list[1].fail(format!(
                "holes are not supported ({} interior rings): a zone is one simple polygon",
                n - 1
            ))
        }
    }
    let ring = &list[0];
    let mut pts = Vec::new();
    for p in ring.items()? {
        let xy = p.items()?;
        if !(2..=3).contains(&xy.len()) {
            return p.fail("expected [longitude, latitude(, altitude)]");
        }
        let (lon, lat) = (xy[0].f64()?, xy[1].f64()?);
        if lon.abs() > 180.0 || lat.abs() > 90.0 {
            return p.fail(format!("[{lon}, {lat}] is not a longitude and latitude"));
        }
        pts.push((lon, lat));
    }
    if pts.len() < 4 || pts.first() != pts.last() {
        return ring.fail("a linear ring needs at least 4 positions, the last equal to the first");
    }
    pts.pop();
    Ok(GeoZone {
        name: name.map(str::to_owned),
        entry: ring.entry.clone(),
        ring: pts,
    })
}

/// The plan as a FeatureCollection: WGS84 through `frame` when given, local metres otherwise.
pub fn plan_features(s: &Scenario, p: &Plan, frame: Option<&LocalFrame>) -> String {
    let frame_name = if frame.is_some() { "wgs84" } else { "local_m" };
    let pos = |q: Point| -> Value {
        match frame {
            Some(f) => {
                let g = f.to_geodetic(Vector3::new(q.x, q.y, 0.0));
                json!([round7(g.lon_deg), round7(g.lat_deg)])
            }
            None => json!([q.x, q.y]),
        }
    };
    let ring = |poly: &Polygon| -> Value {
        let mut r: Vec<Value> = poly.vertices().iter().map(|&v| pos(v)).collect();
        r.push(pos(poly.vertices()[0]));
        json!([r])
    };
    let feature = |geometry: Value, props: Value| {
        let mut props = props;
        props["frame"] = json!(frame_name);
        json!({"type": "Feature", "geometry": geometry, "properties": props})
    };
    let mut features = Vec::new();
    for z in &s.zones {
        features.push(feature(
            json!({"type": "Polygon", "coordinates": ring(&z.polygon)}),
            json!({"kind": "zone", "id": z.id}),
        ));
    }
    if let Some(a) = &s.area {
        features.push(feature(
            json!({"type": "Polygon", "coordinates": ring(a)}),
            json!({"kind": "area"}),
        ));
    }
    let assigned = |w: usize| {
        p.vehicles.iter().enumerate().find_map(|(k, vp)| {
            let i = vp.waypoints.iter().position(|&x| x == w)?;
            Some((s.vehicles[k].id.clone(), vp.arrivals[i]))
        })
    };
    for (w, wp) in s.waypoints.iter().enumerate() {
        let mut props = Map::new();
        props.insert("kind".into(), json!("target"));
        props.insert("id".into(), json!(wp.id));
        props.insert("type".into(), json!(wp.kind));
        if let Some((vehicle, arrival)) = assigned(w) {
            props.insert("vehicle".into(), json!(vehicle));
            props.insert("arrival".into(), json!(arrival));
        }
        features.push(feature(
            json!({"type": "Point", "coordinates": pos(wp.pos)}),
            Value::Object(props),
        ));
    }
    for (k, (v, vp)) in s.vehicles.iter().zip(&p.vehicles).enumerate() {
        features.push(feature(
            json!({"type": "Point", "coordinates": pos(v.start)}),
            json!({"kind": "start", "vehicle": v.id}),
        ));
        if vp.path.len() >= 2 {
            let line: Vec<Value> = vp.path.iter().map(|&q| pos(q)).collect();
            let targets: Vec<&str> = vp
                .waypoints
                .iter()
                .map(|&w| s.waypoints[w].id.as_str())
                .collect();
            features.push(feature(
                json!({"type": "LineString", "coordinates": line}),
                json!({"kind": "path", "vehicle": v.id, "targets": targets, "finish_time": vp.finish_time}),
            ));
        }
        let detail = p.detail.as_ref().and_then(|d| d.vehicles[k].as_ref());
        if let Some(d) = detail.filter(|d| d.trajectory.positions.len() >= 2) {
            let line: Vec<Value> = d.trajectory.positions.iter().map(|&q| pos(q)).collect();
            features.push(feature(
                json!({"type": "LineString", "coordinates": line}),
                json!({"kind": "trajectory", "vehicle": v.id, "dt": d.trajectory.dt,
                       "start_delay": d.start_delay, "feasible": d.feasible}),
            ));
        }
    }
    let doc = json!({"type": "FeatureCollection", "features": features});
    // A `Value` built from finite numbers always serialises.
    serde_json::to_string(&doc).unwrap_or_default() + "\n"
}

fn round7(x: f64) -> f64 {
    (x * 1e7).round() / 1e7
}
