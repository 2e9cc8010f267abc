//! The edge where plain data meets files: the scenario TOML format, the plan JSON format and
//! the SVG picture. The only module that uses serde.

pub mod events;
pub mod plan_json;
pub mod scenario_file;
pub mod svg;
