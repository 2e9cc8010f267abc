//! The edge where plain data meets files: the scenario TOML format, the plan JSON format, the
//! SVG picture, TSPLIB instances and the scale benchmark's JSON with its processes,
//! QGroundControl plans, GeoJSON, telemetry logs and the bridge's live view as JSON. The only
//! module that uses serde.

mod config_files;
pub mod events;
pub mod geojson;
mod import;
pub mod journal;
pub(crate) mod json_walk;
pub mod live_json;
pub mod peer;
pub mod plan_json;
pub mod qgc;
pub mod report;
pub mod scenario_file;
pub mod svg;
pub mod tlog;
pub mod tsplib;

pub use json_walk::JsonFileError;
