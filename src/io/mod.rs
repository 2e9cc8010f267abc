//! The edge where plain data meets files: the scenario TOML format, the plan JSON format, the
//! SVG picture, TSPLIB instances and the scale benchmark's JSON with its processes,
//! QGroundControl plans, GeoJSON, telemetry logs and the bridge's live view as JSON. The only
//! module that uses serde.
//!
//! Owns the file formats: their layouts, their serde types (no other module derives
//! `Serialize` or `Deserialize`, tidy) and reading and writing the files. May not touch sockets
//! (it names `link` only for the link settings a fleet file checks, addresses and signing, and
//! the raw taps a tlog writes), nor the bridge's state: it reads the events, journal records
//! and `FleetView`s it is handed, and nothing under `bridge/` names `crate::io` back (tidy).

mod config_files;
pub mod events;
pub mod geojson;
mod import;
pub mod journal;
pub(crate) mod json_walk;
pub mod live_json;
// The scale benchmark's process protocol: public for the binary (`bench --scale` and its
// `bench-case` children), hidden because it is not for embedders.
#[doc(hidden)]
pub mod peer;
pub mod plan_json;
pub mod qgc;
pub mod report;
pub mod scenario_file;
pub mod svg;
pub mod tlog;
pub mod tsplib;

pub use json_walk::JsonFileError;
