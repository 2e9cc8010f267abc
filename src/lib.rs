//! mavfleet: cooperative multi-UAV task allocation and path planning (Bellingham, Tillerson,
//! Richards and How) with a MAVLink ground-control bridge.
//!
//! # Layout
//! - [`geometry`]: points, polygons, the no-fly region and shortest paths around it (pure).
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
