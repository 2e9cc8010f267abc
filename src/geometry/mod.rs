//! Planar geometry for the planner: points, exact orientation predicates, simple polygons,
//! clearance inflation, segment-versus-obstacle tests and shortest paths on a visibility graph.
//!
//! Everything here is pure and synchronous over plain `f64` data in a local metric frame.
//! Orientation tests use Shewchuk's adaptive exact predicates (`robust` crate), so a segment
//! that grazes a vertex or runs along an edge is classified exactly, not by a tolerance.
//!
//! Owns the planar types (`Point`, `Polygon`, `ObstacleSet`, `PathTable`) and the exact
//! predicates under them. May not touch any other module of the crate (it names none: the
//! scenario, the planner, the bridge and the file formats build on it), nor files, sockets or
//! the clock (large visibility graphs and path trees are built on rayon's pool).

mod obstacles;
mod paths;
mod point;
mod polygon;

pub use obstacles::{AreaClass, ObstacleSet, PointClass};
pub use paths::{leg_lengths, PathTable, ShortestPath};
pub use point::{orient, Orientation, Point};
pub use polygon::{Location, Polygon, PolygonError};
