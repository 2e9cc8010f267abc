//! Writing `.plan` files QGroundControl opens: one per vehicle, with its mission items as the
//! bridge uploads them, its geofence (the zones as exclusion polygons, the operating area as an
//! inclusion polygon), and `fleet.json` beside them.

use serde_json::{json, Value};

use super::MARK_KEY;
use crate::geodesy::e7_to_deg;
use crate::mavlink::items::MissionItem;

/// What a mission item is to mavfleet (written into the plan so it reads back the same).
#[derive(Debug, Clone, PartialEq)]
pub enum ItemRole {
    Target {
        id: String,
        kind: Option<String>,
    },
    /// A corner of the path around the zones.
    Corner,
    /// Takeoff, speed, waits, finish.
    Other,
}

/// One vehicle's plan file: its mission and geofence, in geodetic degrees.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleExport {
    pub vehicle: String,
    /// MAV_AUTOPILOT of the vehicle (3 ArduPilot, 12 PX4, 0 generic).
    pub firmware: u8,
    /// MAV_TYPE (2 quadrotor, 1 fixed wing).
    pub vehicle_type: u8,
    /// Cruise speed the plan assumes, m/s.
    pub speed_m_s: f64,
    /// Home: latitude, longitude, altitude (m).
    pub home: (f64, f64, f64),
    /// Mission items without ArduPilot's home slot, numbered from 0, with their roles.
    pub items: Vec<(MissionItem, ItemRole)>,
    /// No-fly zones, `[lat, lon]` vertices.
    pub zones: Vec<Vec<(f64, f64)>>,
    /// The operating area, `[lat, lon]` vertices.
    pub area: Option<Vec<(f64, f64)>>,
}

/// QGC's AltitudeMode for items relative to home (QGroundControlQmlGlobal::AltitudeModeRelative).
const ALTITUDE_MODE_RELATIVE: u8 = 1;

/// The `.plan` JSON of one vehicle.
pub fn vehicle_plan(v: &VehicleExport) -> String {
    let items: Vec<Value> = v
        .items
        .iter()
        .enumerate()
        .map(|(i, (it, role))| plan_item(it, role, i + 1))
        .collect();
    let polygon = |vs: &[(f64, f64)], inclusion: bool| {
        json!({
            "inclusion": inclusion,
            "polygon": vs.iter().map(|&(la, lo)| json!([la, lo])).collect::<Vec<_>>(),
            "version": 1,
        })
    };
    let mut polygons: Vec<Value> = v.zones.iter().map(|z| polygon(z, false)).collect();
    if let Some(a) = &v.area {
        polygons.push(polygon(a, true));
    }
    let doc = json!({
        "fileType": "Plan",
        "version": 1,
        "groundStation": "mavfleet",
        "mission": {
            "version": 2,
            "firmwareType": v.firmware,
            "vehicleType": v.vehicle_type,
            "cruiseSpeed": v.speed_m_s,
            "hoverSpeed": v.speed_m_s,
            "globalPlanAltitudeMode": ALTITUDE_MODE_RELATIVE,
            "plannedHomePosition": [v.home.0, v.home.1, v.home.2],
            "items": items,
        },
        "geoFence": {"version": 2, "polygons": polygons, "circles": []},
        "rallyPoints": {"version": 2, "points": []},
    });
    // A `Value` built from finite numbers always serialises.
    serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n"
}

/// One SimpleItem: the MISSION_ITEM_INT fields in QGC's form (degrees, the frame without _INT).
fn plan_item(it: &MissionItem, role: &ItemRole, jump_id: usize) -> Value {
    // QGC files use the float frames (GLOBAL_RELATIVE_ALT = 3) and convert when uploading.
    let frame = match it.frame {
        5 => 0,
        6 => 3,
        11 => 10,
        f => f,
    };
    let positional = matches!(frame, 0 | 3 | 10);
    let (lat, lon) = if positional {
        (e7_to_deg(it.x), e7_to_deg(it.y))
    } else {
        (f64::from(it.x), f64::from(it.y))
    };
    let p = |x: f32| f64::from(x);
    let mut item = json!({
        "type": "SimpleItem",
        "command": it.command,
        "frame": frame,
        "autoContinue": it.autocontinue != 0,
        "doJumpId": jump_id,
        "params": [p(it.param1), p(it.param2), p(it.param3), p(it.param4), lat, lon, p(it.z)],
    });
    if positional {
        item["AltitudeMode"] = json!(ALTITUDE_MODE_RELATIVE);
        item["Altitude"] = json!(p(it.z));
        item["AMSLAltAboveTerrain"] = Value::Null;
    }
    match role {
        ItemRole::Target { id, kind } => {
            item[MARK_KEY] = json!({"role": "target", "target": id, "type": kind});
        }
        ItemRole::Corner => item[MARK_KEY] = json!({"role": "corner"}),
        ItemRole::Other => {}
    }
    item
}

/// One line of `fleet.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetEntry {
    pub vehicle: String,
    pub file: String,
    pub targets: Vec<String>,
    /// Planned finish, seconds from the mission start.
    pub finish_time: f64,
}

/// `fleet.json`: which file is whose, the targets in order and the finish times.
pub fn fleet_json(entries: &[FleetEntry], mission_time: f64) -> String {
    let doc = json!({
        "mission_time": mission_time,
        "vehicles": entries.iter().map(|e| json!({
            "vehicle": e.vehicle,
            "file": e.file,
            "targets": e.targets,
            "finish_time": e.finish_time,
        })).collect::<Vec<_>>(),
    });
    serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n"
}
