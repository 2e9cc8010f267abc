//! The no-fly region as a union of polygons, with exact "may this straight leg be flown" tests.
//!
//! Zones may overlap and, with a clearance margin, one zone becomes several pieces; the region
//! that is forbidden is the open interior of their union. A leg is legal when no point of it lies
//! in that open set: it may touch vertices and run along edges, but not between two pieces that
//! share an edge (both sides covered). The test splits the leg at every crossing with a piece
//! boundary and classifies each sub-interval, using exact orientation predicates for the
//! collinear cases where a tolerance would be wrong.
//!
//! An optional operating area (an operator's inclusion geofence) bounds the region from outside:
//! everything outside it is forbidden too, and with a margin so is a band of that width inside
//! its boundary (pieces like a zone's). Its outside is treated as one more region whose
//! interior lies on the right of the area's counter-clockwise edges, so flying along the area's
//! edge is legal with margin 0 and a zone edge lying on it closes it (both sides covered).

use super::point::{orient, Orientation, Point};
use super::polygon::{Location, Polygon};

/// Polygons whose union's interior is forbidden, each tagged with the zone it came from, and
/// the operating area everything must stay inside.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleSet {
    /// The zones as given (used to tell "inside a zone" from "inside its clearance margin").
    zones: Vec<Polygon>,
    /// The inflated pieces and what each belongs to.
    pieces: Vec<(Polygon, Owner)>,
    /// Legs must stay inside this closed polygon; `None` = unbounded.
    area: Option<Polygon>,
    margin: f64,
    max_arc_step: f64,
}

/// What a forbidden piece comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Owner {
    Zone(usize),
    /// The band within the margin inside the operating area's boundary.
    AreaMargin,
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

/// Where a point lies relative to the operating area.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AreaClass {
    /// Inside (or on its boundary with margin 0), or there is no area.
    Inside,
    /// Inside, but closer than the clearance margin to its boundary.
    InMargin,
    Outside,
}

/// A stretch [t0, t1] of a leg that runs along a region's edge, and whether the region lies on
/// the leg's left.
#[derive(Debug, Clone, Copy)]
struct Cover {
    t0: f64,
    t1: f64,
    left: bool,
}

/// Sub-intervals shorter than this (in the leg's parameter) are the same crossing seen twice.
const PARAM_EPS: f64 = 1e-12;

/// A leg from `a` in direction `d = b - a`, for splitting at region boundaries.
struct Leg {
    a: Point,
    b: Point,
    d: Point,
    len2: f64,
}

impl Leg {
    fn new(a: Point, b: Point) -> Self {
        let d = b - a;
        Self {
            a,
            b,
            d,
            len2: d.dot(d),
        }
    }

    fn param(&self, p: Point) -> f64 {
        (p - self.a).dot(self.d) / self.len2
    }

    /// Pushes onto `breaks` the leg parameters where it meets the edges of `polygon`, and
    /// returns the stretches where it runs along them. The region's interior lies left of the
    /// polygon's counter-clockwise edges, or right of them when `exterior` (the outside of the
    /// operating area).
    fn crossings(&self, polygon: &Polygon, exterior: bool, breaks: &mut Vec<f64>) -> Vec<Cover> {
        let (a, b, d) = (self.a, self.b, self.d);
        let mut covers = Vec::new();
        for (e0, e1) in polygon.edges() {
            let o0 = orient(a, b, e0);
            let o1 = orient(a, b, e1);
            if o0 == Orientation::Collinear && o1 == Orientation::Collinear {
                let (t0, t1) = (self.param(e0), self.param(e1));
                let (s, e) = (t0.min(t1).max(0.0), t0.max(t1).min(1.0));
                if e - s > PARAM_EPS {
                    let same_direction = (e1 - e0).dot(d) > 0.0;
                    covers.push(Cover {
                        t0: s,
                        t1: e,
                        left: same_direction != exterior,
                    });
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
        covers
    }
}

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
                    .map(move |p| (p, Owner::Zone(i)))
            })
            .collect();
        Self {
            zones,
            pieces,
            area: None,
            margin,
            max_arc_step,
        }
    }

    /// The same set bounded by an operating area (`None`: unbounded): legs must stay inside
    /// it, at least the margin away from its boundary.
    pub fn with_area(mut self, area: Option<Polygon>) -> Self {
        self.pieces.retain(|(_, owner)| *owner != Owner::AreaMargin);
        if let Some(a) = &area {
            let band = a.inner_margin(self.margin, self.max_arc_step);
            self.pieces
                .extend(band.into_iter().map(|p| (p, Owner::AreaMargin)));
        }
        self.area = area;
        self
    }

    /// Where `self` differs from `previous`: the bounding boxes (min, max corners) of the
    /// pieces only one of them has. A segment whose box is apart from all of them is free in
    /// one set exactly when it is free in the other. `None` when the margin, the arc step or
    /// the operating area differ (everything may have changed).
    pub fn changed_boxes(&self, previous: &ObstacleSet) -> Option<Vec<(Point, Point)>> {
        if self.margin != previous.margin
            || self.max_arc_step != previous.max_arc_step
            || self.area != previous.area
        {
            return None;
        }
        let only_in = |a: &ObstacleSet, b: &ObstacleSet| -> Vec<(Point, Point)> {
            a.pieces
                .iter()
                .filter(|(p, _)| !b.pieces.iter().any(|(q, _)| q == p))
                .map(|(p, _)| p.bbox())
                .collect()
        };
        let mut boxes = only_in(self, previous);
        boxes.extend(only_in(previous, self));
        Some(boxes)
    }

    pub fn zones(&self) -> &[Polygon] {
        &self.zones
    }

    pub fn area(&self) -> Option<&Polygon> {
        self.area.as_ref()
    }

    /// The inflated pieces actually avoided (for drawing): the zones' and the band inside the
    /// operating area's boundary.
    pub fn pieces(&self) -> impl Iterator<Item = &Polygon> {
        self.pieces.iter().map(|(p, _)| p)
    }

    /// Where `p` lies relative to the zones (the operating area is [`ObstacleSet::area_class`]'s).
    pub fn classify(&self, p: Point) -> PointClass {
        if let Some(i) = self
            .zones
            .iter()
            .position(|z| z.locate(p) == Location::Inside)
        {
            return PointClass::InZone(i);
        }
        let in_zone_margin = self.pieces.iter().find_map(|(piece, owner)| match owner {
            Owner::Zone(z) if piece.locate(p) == Location::Inside => Some(*z),
            _ => None,
        });
        match in_zone_margin {
            Some(zone) => PointClass::InMargin(zone),
            None => PointClass::Free,
        }
    }

    /// Where `p` lies relative to the operating area (always `Inside` without one).
    pub fn area_class(&self, p: Point) -> AreaClass {
        let Some(area) = &self.area else {
            return AreaClass::Inside;
        };
        match area.locate(p) {
            Location::Outside => AreaClass::Outside,
            Location::Boundary if self.margin > 0.0 => AreaClass::InMargin,
            _ if self.pieces.iter().any(|(piece, owner)| {
                *owner == Owner::AreaMargin && piece.locate(p) == Location::Inside
            }) =>
            {
                AreaClass::InMargin
            }
            _ => AreaClass::Inside,
        }
    }

    /// Vertices a shortest path may bend around: convex corners of pieces that are not inside
    /// another piece (reflex corners and buried corners are never on a shortest path), and the
    /// reflex corners of the operating area (with a margin, the arcs rounding them are pieces'
    /// corners already); never a point outside the area or within its margin.
    pub fn graph_vertices(&self) -> Vec<Point> {
        let mut out: Vec<Point> = Vec::new();
        let consider = |v: Point, out: &mut Vec<Point>| {
            let buried = self
                .pieces
                .iter()
                .any(|(other, _)| other.locate(v) == Location::Inside);
            if !buried && self.area_class(v) == AreaClass::Inside && !out.contains(&v) {
                out.push(v);
            }
        };
        for (piece, _) in &self.pieces {
            for (i, &v) in piece.vertices().iter().enumerate() {
                if piece.is_convex_vertex(i) {
                    consider(v, &mut out);
                }
            }
        }
        if let (Some(area), true) = (&self.area, self.margin <= 0.0) {
            let n = area.vertices().len();
            for (i, &v) in area.vertices().iter().enumerate() {
                let (prev, next) = (
                    area.vertices()[(i + n - 1) % n],
                    area.vertices()[(i + 1) % n],
                );
                if orient(prev, v, next) == Orientation::Right {
                    consider(v, &mut out);
                }
            }
        }
        out
    }

    /// True when the convex polygon `corners` (counter-clockwise; it may be degenerate, e.g. a
    /// segment) has no point in the open interior of the union. Its edges must be free legs;
    /// then a piece could only overlap it by lying inside it (a piece vertex or edge midpoint
    /// strictly inside) or by containing it (its centroid inside the piece). Free edges also
    /// keep it inside the operating area, which has no holes.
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

    /// True when the closed segment a-b has no point in the open interior of the union, nor
    /// outside the operating area.
    pub fn segment_is_free(&self, a: Point, b: Point) -> bool {
        if a == b {
            return self.classify(a) == PointClass::Free && self.area_class(a) == AreaClass::Inside;
        }
        let (lo, hi) = (
            Point::new(a.x.min(b.x), a.y.min(b.y)),
            Point::new(a.x.max(b.x), a.y.max(b.y)),
        );
        let leg = Leg::new(a, b);
        let mut breaks = vec![0.0, 1.0];
        // Per relevant piece: its collinear stretches (t0, t1, interior on the left of a->b?).
        let mut relevant: Vec<(&Polygon, Vec<Cover>)> = Vec::new();
        for (piece, _) in &self.pieces {
            let (pmin, pmax) = piece.bbox();
            if pmax.x < lo.x || pmin.x > hi.x || pmax.y < lo.y || pmin.y > hi.y {
                continue;
            }
            let covers = leg.crossings(piece, false, &mut breaks);
            relevant.push((piece, covers));
        }
        let area = self
            .area
            .as_ref()
            .map(|area| (area, leg.crossings(area, true, &mut breaks)));
        if relevant.is_empty() && area.is_none() {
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
            let mut side = |covers: &[Cover]| match covers.iter().find(|c| c.t0 <= tm && tm <= c.t1)
            {
                Some(c) if c.left => {
                    left = true;
                    true
                }
                Some(_) => {
                    right = true;
                    true
                }
                None => false,
            };
            for (piece, covers) in &relevant {
                if !side(covers) && piece.locate(m) == Location::Inside {
                    return false;
                }
            }
            if let Some((area, covers)) = &area {
                if !side(covers) && area.locate(m) == Location::Outside {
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
