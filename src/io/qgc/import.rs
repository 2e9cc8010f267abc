//! Reading a `.plan` file: every field mavfleet uses is checked where it is, every error names
//! the file, the entry (`geoFence.polygons[1].polygon[2]`) and the reason.

use std::path::Path;

use super::{FenceShape, PlanTarget, QgcError, QgcPlan, MARK_KEY};
use crate::io::json_walk::{invalid, lat_lon, parse_value, read_text, Node, WalkError};
use crate::mavlink::items::{
    CMD_DO_CHANGE_SPEED, CMD_NAV_DELAY, CMD_NAV_LAND, CMD_NAV_LOITER_TIME, CMD_NAV_LOITER_UNLIM,
    CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT,
};

/// MAV_CMD_NAV_VTOL_TAKEOFF and _LAND (QGC writes them for VTOL vehicles).
const CMD_NAV_VTOL_TAKEOFF: u16 = 84;
const CMD_NAV_VTOL_LAND: u16 = 85;

/// The versions this reader knows (QGC 4.x writes these).
const PLAN_VERSION: i64 = 1;
const MISSION_VERSION: i64 = 2;
const GEOFENCE_VERSION: i64 = 2;
const FENCE_POLYGON_VERSION: i64 = 1;
const FENCE_CIRCLE_VERSION: i64 = 1;

/// Reads and checks a plan file.
pub fn read(path: &Path) -> Result<QgcPlan, QgcError> {
    parse(&read_text(path)?, path)
}

/// Parses plan text; `path` names the file in errors.
pub fn parse(text: &str, path: &Path) -> Result<QgcPlan, QgcError> {
    let value = parse_value(text, path)?;
    plan(&Node::root(&value, "")).map_err(|e| invalid(path, e).into())
}

fn plan(root: &Node<'_>) -> Result<QgcPlan, WalkError> {
    let file_type = root.key("fileType")?;
    if file_type.str()? != "Plan" {
        return file_type.fail(format!(
            "\"{}\" is not a QGroundControl plan (expected \"Plan\")",
            file_type.str()?
        ));
    }
    expect_version(&root.key("version")?, PLAN_VERSION, "plan file")?;
    let mission = root.key("mission")?;
    expect_version(&mission.key("version")?, MISSION_VERSION, "mission")?;
    let home = match mission.opt("plannedHomePosition")? {
        Some(h) => {
            let (lat, lon) = lat_lon(&h)?;
            let alt = h.items()?.get(2).map(|a| a.f64()).transpose()?;
            Some((lat, lon, alt.unwrap_or(0.0)))
        }
        None => None,
    };
    let mut out = QgcPlan {
        home,
        targets: Vec::new(),
        exclusions: Vec::new(),
        inclusions: Vec::new(),
        notes: Vec::new(),
    };
    let mut replaced = Vec::new();
    for item in mission.key("items")?.items()? {
        mission_item(&item, &mut out.targets, &mut replaced)?;
    }
    if !replaced.is_empty() {
        out.notes.push(format!(
            "mission items replaced by mavfleet's own (takeoff, speed, waits and finish are planned): {}",
            replaced.join(", ")
        ));
    }
    if let Some(fence) = root.opt("geoFence")? {
        geofence(&fence, &mut out)?;
    }
    if let Some(rally) = root.opt("rallyPoints")? {
        let version = rally.key("version")?;
        if !matches!(version.int()?, 2 | 3) {
            return version.fail(format!(
                "rally points version {} is not supported (versions 2 and 3 are)",
                version.int()?
            ));
        }
        let n = match rally.opt("points")? {
            Some(p) => p.items()?.len(),
            None => 0,
        };
        if n > 0 {
            out.notes.push(format!(
                "{n} rally points not used (vehicles return to their home)"
            ));
        }
    }
    Ok(out)
}

fn expect_version(v: &Node<'_>, known: i64, what: &str) -> Result<(), WalkError> {
    match v.int()? {
        n if n == known => Ok(()),
        n => v.fail(format!(
            "{what} version {n} is not supported (this reader knows version {known})"
        )),
    }
}

/// One `mission.items` entry: a waypoint becomes a target, the flight-control items mavfleet
/// writes itself are noted, anything else is refused by name.
fn mission_item(
    item: &Node<'_>,
    targets: &mut Vec<PlanTarget>,
    replaced: &mut Vec<String>,
) -> Result<(), WalkError> {
    let kind = item.key("type")?;
    match kind.str()? {
        "SimpleItem" => {}
        "ComplexItem" => {
            let complex = item.key("complexItemType")?.str()?;
            return item.fail(format!(
                "ComplexItem \"{complex}\" is not supported: a pattern's transects must be flown in \
                 order by one vehicle, which an allocation of targets does not keep; draw its points \
                 as waypoints"
            ));
        }
        other => {
            return kind.fail(format!(
                "unknown mission item type \"{other}\" (expected SimpleItem or ComplexItem)"
            ))
        }
    }
    let command = item.key("command")?;
    let cmd = u16::try_from(command.int()?).or_else(|_| command.fail("not a MAV_CMD number"))?;
    let name = match cmd {
        CMD_NAV_WAYPOINT => return waypoint(item, targets),
        CMD_NAV_TAKEOFF | CMD_NAV_VTOL_TAKEOFF => "takeoff",
        CMD_NAV_LAND | CMD_NAV_VTOL_LAND => "land",
        CMD_NAV_RETURN_TO_LAUNCH => "return to launch",
        CMD_NAV_LOITER_UNLIM => "loiter",
        CMD_NAV_LOITER_TIME => "loiter time",
        CMD_NAV_DELAY => "delay",
        CMD_DO_CHANGE_SPEED => "change speed",
        other => {
            return command.fail(format!(
                "MAV_CMD {other} is not supported: waypoints (16) become targets, and takeoff, \
                 landing, return to launch, loiters, delays and speed changes are replaced by \
                 mavfleet's own"
            ))
        }
    };
    replaced.push(format!("{name} ({})", item.entry));
    Ok(())
}

/// A NAV_WAYPOINT: a target, unless mavfleet marked it as a corner of a path.
fn waypoint(item: &Node<'_>, targets: &mut Vec<PlanTarget>) -> Result<(), WalkError> {
    let frame = item.key("frame")?;
    // MAV_FRAME_GLOBAL, _RELATIVE_ALT, _TERRAIN_ALT and their _INT forms: latitude, longitude.
    if !matches!(frame.int()?, 0 | 3 | 5 | 6 | 10 | 11) {
        return frame.fail(format!(
            "MAV_FRAME {} is not a global frame (a waypoint needs latitude and longitude)",
            frame.int()?
        ));
    }
    let params = item.key("params")?;
    let p = params.items()?;
    if p.len() != 7 {
        return params.fail(format!("expected 7 parameters, got {}", p.len()));
    }
    let (lat, lon) = (p[4].f64()?, p[5].f64()?);
    if lat.abs() > 90.0 || lon.abs() > 180.0 {
        return params.fail(format!("[{lat}, {lon}] is not a latitude and longitude"));
    }
    let (mut id, mut kind) = (None, None);
    if let Some(mark) = item.opt(MARK_KEY)? {
        match mark.key("role")?.str()? {
            "corner" => return Ok(()),
            "target" => {
                id = Some(mark.key("target")?.str()?.to_owned());
                kind = mark
                    .opt("type")?
                    .map(|t| t.str().map(str::to_owned))
                    .transpose()?;
            }
            other => {
                return mark.fail(format!(
                    "unknown role \"{other}\" (expected \"target\" or \"corner\")"
                ))
            }
        }
    }
    targets.push(PlanTarget {
        id,
        kind,
        lat,
        lon,
        entry: item.entry.clone(),
    });
    Ok(())
}

fn geofence(fence: &Node<'_>, out: &mut QgcPlan) -> Result<(), WalkError> {
    expect_version(&fence.key("version")?, GEOFENCE_VERSION, "geofence")?;
    for p in fence.key("polygons")?.items()? {
        expect_version(&p.key("version")?, FENCE_POLYGON_VERSION, "fence polygon")?;
        let inclusion = p.key("inclusion")?.bool()?;
        let ring = p.key("polygon")?;
        let vertices = ring
            .items()?
            .iter()
            .map(lat_lon)
            .collect::<Result<Vec<_>, _>>()?;
        if vertices.len() < 3 {
            return ring.fail(format!(
                "a fence polygon needs at least 3 vertices, got {}",
                vertices.len()
            ));
        }
        let shape = FenceShape::Polygon {
            entry: p.entry.clone(),
            vertices,
        };
        push_region(out, shape, inclusion);
    }
    for c in fence.key("circles")?.items()? {
        if let Some(v) = c.opt("version")? {
            if v.int()? != FENCE_CIRCLE_VERSION {
                // Version 2 is QGC's home-centred circle, whose centre is the vehicle's home.
                return v.fail(format!(
                    "fence circle version {} is not supported (version 1, a fixed centre, is)",
                    v.int()?
                ));
            }
        }
        let inclusion = c.key("inclusion")?.bool()?;
        let circle = c.key("circle")?;
        let centre = lat_lon(&circle.key("center")?)?;
        let radius = circle.key("radius")?;
        let radius_m = radius.f64()?;
        if radius_m <= 0.0 {
            return radius.fail(format!("the radius must be positive, got {radius_m}"));
        }
        let shape = FenceShape::Circle {
            entry: c.entry.clone(),
            centre,
            radius_m,
        };
        push_region(out, shape, inclusion);
    }
    Ok(())
}

fn push_region(out: &mut QgcPlan, shape: FenceShape, inclusion: bool) {
    if inclusion {
        out.inclusions.push(shape);
    } else {
        out.exclusions.push(shape);
    }
}
