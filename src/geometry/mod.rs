//! Planar geometry for the planner: points, exact orientation predicates, simple polygons,
//! clearance inflation, segment-versus-obstacle tests and shortest paths on a visibility graph.
//!
//! Everything here is pure and synchronous over plain `f64` data in a local metric frame.
//! Orientation tests use Shewchuk's adaptive exact predicates (`robust` crate), so a segment
//! that grazes a vertex or runs along an edge is classified exactly, not by a tolerance.

mod obstacles;
mod paths;
mod point;
mod polygon;

pub use obstacles::{AreaClass, ObstacleSet, PointClass};
pub use paths::{leg_lengths, PathTable, ShortestPath};
pub use point::{orient, Orientation, Point};
pub use polygon::{Location, Polygon, PolygonError};
