//! The no-fly region as a union of polygons, with exact "may this straight leg be flown" tests.
//!
//! Zones may overlap and, with a clearance margin, one zone becomes several pieces; the region
//! that is forbidden is the open interior of their union. A leg is legal when no point of it lies
//! in that open set: it may touch vertices and run along edges, but not between two pieces that
//! share an edge (both sides covered). The test splits the leg at every crossing with a piece
//! boundary and classifies each sub-interval, using exact orientation predicates for the
//! collinear cases where a tolerance would be wrong.

use super::point::{orient, Orientation, Point};
use super::polygon::{Location, Polygon};

/// Polygons whose union's interior is forbidden, each tagged with the zone it came from.
#[derive(Debug, Clone)]
pub struct ObstacleSet {
    /// The zones as given (used to tell "inside a zone" from "inside its clearance margin").
    zones: Vec<Polygon>,
    /// The inflated pieces and the index of the zone each belongs to.
    pieces: Vec<(Polygon, usize)>,
}

/// Where a point lies relative to the no-fly region.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointClass {
    Free,
    /// Strictly inside zone `.0` itself.
    InZone(usize),
    /// Outside every zone but closer than the clearance margin to zone `.0`.
    InMargin(usize),
}

/// A stretch [t0, t1] of a leg that runs along a piece's edge, and whether the piece lies on
/// the leg's left.
#[derive(Debug, Clone, Copy)]
struct Cover {
    t0: f64,
    t1: f64,
    left: bool,
}

/// Sub-intervals shorter than this (in the leg's parameter) are the same crossing seen twice.
const PARAM_EPS: f64 = 1e-12;

impl ObstacleSet {
    /// Builds the forbidden region from `zones` inflated by `margin` (metres); `max_arc_step`
    /// bounds the angle of one chord of a rounded corner (radians).
    pub fn new(zones: Vec<Polygon>, margin: f64, max_arc_step: f64) -> Self {
        let pieces = zones
            .iter()
            .enumerate()
            .flat_map(|(i, z)| {
                z.inflate(margin, max_arc_step)
                    .into_iter()
                    .map(move |p| (p, i))
            })
            .collect();
        Self { zones, pieces }
    }

    pub fn zones(&self) -> &[Polygon] {
        &self.zones
    }

    /// The inflated pieces actually avoided (for drawing).
    pub fn pieces(&self) -> impl Iterator<Item = &Polygon> {
        self.pieces.iter().map(|(p, _)| p)
    }

    pub fn classify(&self, p: Point) -> PointClass {
        if let Some(i) = self
            .zones
            .iter()
            .position(|z| z.locate(p) == Location::Inside)
        {
            return PointClass::InZone(i);
        }
        match self
            .pieces
            .iter()
            .find(|(piece, _)| piece.locate(p) == Location::Inside)
        {
            Some(&(_, zone)) => PointClass::InMargin(zone),
            None => PointClass::Free,
        }
    }

    /// Vertices a shortest path may bend around: convex corners of pieces that are not inside
    /// another piece (reflex corners and buried corners are never on a shortest path).
    pub fn graph_vertices(&self) -> Vec<Point> {
        let mut out: Vec<Point> = Vec::new();
        for (piece, _) in &self.pieces {
            for (i, &v) in piece.vertices().iter().enumerate() {
                if !piece.is_convex_vertex(i) {
                    continue;
                }
                let buried = self
                    .pieces
                    .iter()
                    .any(|(other, _)| other.locate(v) == Location::Inside);
                if !buried && !out.contains(&v) {
                    out.push(v);
                }
            }
        }
        out
    }

    /// True when the convex polygon `corners` (counter-clockwise; it may be degenerate, e.g. a
    /// segment) has no point in the open interior of the union. Its edges must be free legs;
    /// then a piece could only overlap it by lying inside it (a piece vertex or edge midpoint
    /// strictly inside) or by containing it (its centroid inside the piece).
    pub fn convex_region_is_free(&self, corners: &[Point]) -> bool {
        let n = corners.len();
        if n == 0 {
            return true;
        }
        for i in 0..n {
            if !self.segment_is_free(corners[i], corners[(i + 1) % n]) {
                return false;
            }
        }
        let strictly_inside = |p: Point| {
            n >= 3
                && (0..n).all(|i| orient(corners[i], corners[(i + 1) % n], p) == Orientation::Left)
        };
        for (piece, _) in &self.pieces {
            for (a, b) in piece.edges() {
                if strictly_inside(a) || strictly_inside(a.lerp(b, 0.5)) {
                    return false;
                }
            }
        }
        let centroid = corners.iter().fold(Point::new(0.0, 0.0), |s, &p| s + p) * (1.0 / n as f64);
        !self
            .pieces
            .iter()
            .any(|(piece, _)| piece.locate(centroid) == Location::Inside)
    }

    /// True when the closed segment a-b has no point in the open interior of the union.
    pub fn segment_is_free(&self, a: Point, b: Point) -> bool {
        if a == b {
            return !matches!(
                self.classify(a),
                PointClass::InZone(_) | PointClass::InMargin(_)
            );
        }
        let (lo, hi) = (
            Point::new(a.x.min(b.x), a.y.min(b.y)),
            Point::new(a.x.max(b.x), a.y.max(b.y)),
        );
        let d = b - a;
        let len2 = d.dot(d);
        let param = |p: Point| (p - a).dot(d) / len2;
        let mut breaks = vec![0.0, 1.0];
        // Per relevant piece: its collinear stretches (t0, t1, interior on the left of a->b?).
        let mut relevant: Vec<(&Polygon, Vec<Cover>)> = Vec::new();
        for (piece, _) in &self.pieces {
            let (pmin, pmax) = piece.bbox();
            if pmax.x < lo.x || pmin.x > hi.x || pmax.y < lo.y || pmin.y > hi.y {
                continue;
            }
            let mut covers = Vec::new();
            for (e0, e1) in piece.edges() {
                let o0 = orient(a, b, e0);
                let o1 = orient(a, b, e1);
                if o0 == Orientation::Collinear && o1 == Orientation::Collinear {
                    let (t0, t1) = (param(e0), param(e1));
                    let (s, e) = (t0.min(t1).max(0.0), t0.max(t1).min(1.0));
                    if e - s > PARAM_EPS {
                        // The piece is counter-clockwise: its interior lies left of e0->e1.
                        let left = (e1 - e0).dot(d) > 0.0;
                        covers.push(Cover { t0: s, t1: e, left });
                        breaks.push(s);
                        breaks.push(e);
                    }
                } else if o0 != o1 {
                    let q0 = orient(e0, e1, a);
                    let q1 = orient(e0, e1, b);
                    if q0 != q1 || q0 == Orientation::Collinear {
                        let ed = e1 - e0;
                        let denom = d.cross(ed);
                        if denom != 0.0 {
                            let t = (e0 - a).cross(ed) / denom;
                            breaks.push(t.clamp(0.0, 1.0));
                        }
                    }
                }
            }
            relevant.push((piece, covers));
        }
        if relevant.is_empty() {
            return true;
        }
        breaks.sort_by(f64::total_cmp);
        for w in breaks.windows(2) {
            let (t0, t1) = (w[0], w[1]);
            if t1 - t0 <= PARAM_EPS {
                continue;
            }
            let tm = 0.5 * (t0 + t1);
            let m = a.lerp(b, tm);
            let (mut left, mut right) = (false, false);
            for (piece, covers) in &relevant {
                if let Some(cover) = covers.iter().find(|c| c.t0 <= tm && tm <= c.t1) {
                    if cover.left {
                        left = true;
                    } else {
                        right = true;
                    }
                } else if piece.locate(m) == Location::Inside {
                    return false;
                }
            }
            if left && right {
                return false;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point {
        Point::new(x, y)
    }

    fn square_set(margin: f64) -> ObstacleSet {
        ObstacleSet::new(
            vec![Polygon::rect(0.0, 0.0, 2.0, 2.0).unwrap()],
            margin,
            0.3,
        )
    }

    #[test]
    fn legs_touching_corners_and_running_along_edges_are_free() {
        let s = square_set(0.0);
        assert!(s.segment_is_free(p(-1.0, -1.0), p(3.0, -1.0)));
        // Along the bottom edge and beyond.
        assert!(s.segment_is_free(p(-1.0, 0.0), p(3.0, 0.0)));
        // Grazing the corner (2, 0) diagonally.
        assert!(s.segment_is_free(p(1.0, -1.0), p(3.0, 1.0)));
        // From a corner outward.
        assert!(s.segment_is_free(p(2.0, 2.0), p(4.0, 5.0)));
        // Edge itself, corner to corner.
        assert!(s.segment_is_free(p(0.0, 0.0), p(2.0, 0.0)));
    }

    #[test]
    fn legs_through_the_interior_are_blocked() {
        let s = square_set(0.0);
        assert!(!s.segment_is_free(p(-1.0, 1.0), p(3.0, 1.0)));
        // The diagonal joins two corners but crosses the inside.
        assert!(!s.segment_is_free(p(0.0, 0.0), p(2.0, 2.0)));
        // Starting on the boundary and going in.
        assert!(!s.segment_is_free(p(1.0, 0.0), p(1.0, 1.0)));
        // Entirely inside.
        assert!(!s.segment_is_free(p(0.5, 0.5), p(1.5, 1.5)));
    }

    #[test]
    fn shared_edge_of_two_overlapping_zones_is_interior_of_the_union() {
        let s = ObstacleSet::new(
            vec![
                Polygon::rect(0.0, 0.0, 2.0, 2.0).unwrap(),
                Polygon::rect(2.0, 0.0, 4.0, 2.0).unwrap(),
            ],
            0.0,
            0.3,
        );
        assert!(!s.segment_is_free(p(2.0, -1.0), p(2.0, 3.0)));
        // Along the common outer boundary is still fine.
        assert!(s.segment_is_free(p(-1.0, 0.0), p(5.0, 0.0)));
        let v = s.graph_vertices();
        assert!(v.contains(&p(0.0, 0.0)) && v.contains(&p(4.0, 2.0)));
    }

    #[test]
    fn overlapping_zones_bury_each_others_corners() {
        let s = ObstacleSet::new(
            vec![
                Polygon::rect(0.0, 0.0, 2.0, 2.0).unwrap(),
                Polygon::rect(1.0, 1.0, 3.0, 3.0).unwrap(),
            ],
            0.0,
            0.3,
        );
        let v = s.graph_vertices();
        assert!(!v.contains(&p(2.0, 2.0)));
        assert!(!v.contains(&p(1.0, 1.0)));
        assert!(v.contains(&p(3.0, 3.0)));
    }

    #[test]
    fn margin_blocks_legs_that_pass_too_close() {
        let s = square_set(0.5);
        assert!(!s.segment_is_free(p(-1.0, -0.3), p(3.0, -0.3)));
        assert!(s.segment_is_free(p(-1.0, -0.6), p(3.0, -0.6)));
        assert_eq!(s.classify(p(1.0, -0.3)), PointClass::InMargin(0));
        assert_eq!(s.classify(p(1.0, 0.3)), PointClass::InZone(0));
        assert_eq!(s.classify(p(1.0, -0.7)), PointClass::Free);
    }

    #[test]
    fn concave_zone_notch_is_free_but_the_arms_are_not() {
        let u = Polygon::new(vec![
            p(0.0, 0.0),
            p(3.0, 0.0),
            p(3.0, 3.0),
            p(2.0, 3.0),
            p(2.0, 1.0),
            p(1.0, 1.0),
            p(1.0, 3.0),
            p(0.0, 3.0),
        ])
        .unwrap();
        let s = ObstacleSet::new(vec![u], 0.0, 0.3);
        assert!(s.segment_is_free(p(1.5, 4.0), p(1.5, 1.0)));
        assert!(!s.segment_is_free(p(0.5, 4.0), p(0.5, 1.0)));
        // Across the mouth of the notch, touching both inner corners.
        assert!(s.segment_is_free(p(1.0, 3.0), p(2.0, 3.0)));
        // Reflex corners are not graph vertices.
        let v = s.graph_vertices();
        assert!(!v.contains(&p(1.0, 1.0)) && !v.contains(&p(2.0, 1.0)));
    }
}
