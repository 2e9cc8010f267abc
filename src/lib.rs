//! mavfleet: cooperative multi-UAV task allocation and path planning (Bellingham, Tillerson,
//! Richards and How) with a MAVLink ground-control bridge.
//!
//! # Layout
//! - [`geometry`]: points, polygons, the no-fly region and shortest paths around it (pure).
pub mod bench;
pub mod bench_bridge;
pub mod bench_scale;
pub mod bench_soak;
pub mod bench_tiers;
pub mod bridge;
pub mod demo;
pub mod fleet;
pub mod fuzz;
pub mod geodesy;
pub mod geometry;
pub mod io;
pub mod link;
pub mod live;
pub mod mavlink;
pub mod plan;
pub mod report;
pub mod scenario;
pub mod sim;
