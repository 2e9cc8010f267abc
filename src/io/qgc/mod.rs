//! QGroundControl's `.plan` files (JSON: `fileType` "Plan", `version` 1; QGC's
//! `PlanMasterController`, `MissionController`, `GeoFenceController`, `QGCFencePolygon`,
//! `QGCFenceCircle`): read into targets, no-fly zones and an operating area, and written per
//! vehicle from the mission mavfleet flies, with its geofence, so QGroundControl opens it.
//!
//! Reading (`read`): `mission.items` of type `SimpleItem` with MAV_CMD_NAV_WAYPOINT become
//! targets; takeoff, landing, return-to-launch, loiters, delays and speed changes are read and
//! reported as replaced (mavfleet writes its own); any other command, any `ComplexItem`
//! (survey, corridor or structure scan: their transects must be flown in order by one vehicle,
//! which an allocation does not keep) and any unknown type or version is an error naming it.
//! `geoFence.polygons` and `.circles` with `inclusion: false` are no-fly zones; one inclusion
//! polygon or circle is the operating area. Rally points are read and reported as unused.
//!
//! Writing (`export`): one plan per vehicle with its mission items as uploaded (without the
//! home slot: QGC keeps home in `plannedHomePosition`), each waypoint marked with a `mavfleet`
//! key saying whether it is a target (with its id and type) or a corner of the path around the
//! zones, so that reading the file back gives the same targets; QGC ignores the key on load and
//! drops it when it saves, after which every waypoint reads back as a target. `plan --qgc`
//! writes the missions a plan would give (`from_plan`); `bridge --qgc` the missions the
//! vehicles accepted, from the bridge's picture (`from_bridge`).
//!
//! Owns the `.plan` layout both ways and the `mavfleet` key. May not touch the missions'
//! content: `from_plan` builds the items with `bridge::mission::build`, the builder the bridge
//! uploads with, and `from_bridge` reads the items the vehicles accepted from a `FleetView`, so
//! a written file shows what is or would be flown; reading gives targets, zones and an
//! area, never missions.

mod export;
mod from_bridge;
mod from_plan;
mod import;

use std::path::PathBuf;

use super::json_walk::JsonFileError;

pub use export::{fleet_json, vehicle_plan, FleetEntry, ItemRole, VehicleExport};
pub use from_bridge::{bridge_exports, estimated_finish, QgcDir};
pub use from_plan::{plan_exports, ExportSettings};
pub use import::{parse, read};

/// A QGC plan as mavfleet reads it, in geodetic degrees.
#[derive(Debug, Clone, PartialEq)]
pub struct QgcPlan {
    /// `mission.plannedHomePosition`.
    pub home: Option<(f64, f64, f64)>,
    pub targets: Vec<PlanTarget>,
    /// `inclusion: false` polygons and circles.
    pub exclusions: Vec<FenceShape>,
    /// `inclusion: true` polygons and circles (the importer accepts one).
    pub inclusions: Vec<FenceShape>,
    /// What was read and is not used, for the user (e.g. "1 takeoff item replaced").
    pub notes: Vec<String>,
}

/// A waypoint that becomes a target.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanTarget {
    /// The target's id when the file was written by mavfleet.
    pub id: Option<String>,
    pub kind: Option<String>,
    pub lat: f64,
    pub lon: f64,
    /// Where it is in the file (`mission.items[3]`).
    pub entry: String,
}

/// A geofence region.
#[derive(Debug, Clone, PartialEq)]
pub enum FenceShape {
    /// `[lat, lon]` vertices in the file's order.
    Polygon {
        entry: String,
        vertices: Vec<(f64, f64)>,
    },
    Circle {
        entry: String,
        centre: (f64, f64),
        radius_m: f64,
    },
}

impl FenceShape {
    pub fn entry(&self) -> &str {
        match self {
            FenceShape::Polygon { entry, .. } | FenceShape::Circle { entry, .. } => entry,
        }
    }
}

/// A plan file that cannot be used (exit code 2: unreadable, not JSON, or an entry that is
/// wrong, as every JSON format mavfleet reads), or one that cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum QgcError {
    #[error(transparent)]
    File(#[from] JsonFileError),
    #[error("{path}: cannot write: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// The key of mavfleet's own annotation on a mission item.
pub const MARK_KEY: &str = "mavfleet";
