//! The edge where plain data meets files: the scenario TOML format, the plan JSON format, the
//! SVG picture, TSPLIB instances and the scale benchmark's JSON with its processes. The only
//! module that uses serde.

pub mod events;
pub mod peer;
pub mod plan_json;
pub mod scenario_file;
pub mod svg;
pub mod tsplib;
