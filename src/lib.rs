//! mavfleet: cooperative multi-UAV task allocation and path planning (Bellingham, Tillerson,
//! Richards and How) with a MAVLink ground-control bridge.
//!
//! # Layout
//! Lower layers never name higher ones (checked by `tests/it/tidy.rs`):
//! - [`geometry`]: points, polygons, the no-fly region and shortest paths around it (pure).
//! - [`geodesy`]: WGS84, ECEF and the local east-north-up frame (pure).
//! - [`scenario`]: the planning problem as plain validated data, and seeded random scenarios.
//! - [`fleet`]: what a fleet file holds: vehicles' system ids and the bridge's settings.
//! - [`plan`]: cost estimation, allocation (MILP on HiGHS, search, greedy), trajectories, replans.
//! - [`mavlink`]: our MAVLink vocabulary, the sans-IO codec and protocol engines.
//! - [`link`]: transports (UDP, TCP, serial); the only library code on sockets.
//! - [`bridge`]: the sans-IO bridge core, per-vehicle pipelines, missions, events, its runner.
//! - [`sim`]: simulated ArduCopter/PX4 vehicles speaking real MAVLink, and their UDP runner.
//! - [`io`]: files and formats (scenario TOML, plan JSON, QGC, GeoJSON, tlog, SVG, journal).
//! - [`live`]: the live map's HTTP server.
//! - `bench`: the harnesses on top: benchmarks, the demo (`mavfleet demo`) and the fuzzer
//!   (not for embedders, so not in these docs).
// Public for the binary (`src/main.rs`, `src/cli/`), the integration tests and the examples,
// which are separate crates; hidden because nothing in it is meant for embedders.
#[doc(hidden)]
pub mod bench;
pub mod bridge;
pub mod fleet;
pub mod geodesy;
pub mod geometry;
pub mod io;
pub mod link;
pub mod live;
pub mod mavlink;
pub mod plan;
pub mod scenario;
pub mod sim;
