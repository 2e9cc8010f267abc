//! Simple polygons: validation (no self-intersection, no degeneracy), counter-clockwise
//! normalisation, exact point classification and clearance inflation.

use super::point::{orient, Orientation, Point};

/// A validated simple polygon with counter-clockwise vertices and no repeated vertex.
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    vertices: Vec<Point>,
    min: Point,
    max: Point,
}

/// Why a vertex list is not a simple polygon.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolygonError {
    #[error("a polygon needs at least 3 vertices, got {0}")]
    TooFewVertices(usize),
    #[error("vertex {index} is not a finite number")]
    NotFinite { index: usize },
    #[error("vertices {first} and {second} coincide")]
    RepeatedVertex { first: usize, second: usize },
    #[error("the polygon has zero area (all vertices collinear)")]
    ZeroArea,
    #[error("edges {first} and {second} intersect (the polygon is not simple)")]
    SelfIntersecting { first: usize, second: usize },
}

/// Where a point lies relative to a closed region.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    Inside,
    Boundary,
    Outside,
}

impl Polygon {
    /// Validates `vertices` as a simple polygon (either orientation) and stores it counter-clockwise.
    pub fn new(mut vertices: Vec<Point>) -> Result<Self, PolygonError> {
        let n = vertices.len();
        if n < 3 {
            return Err(PolygonError::TooFewVertices(n));
        }
        if let Some(index) = vertices.iter().position(|p| !p.is_finite()) {
            return Err(PolygonError::NotFinite { index });
        }
        for i in 0..n {
            for j in i + 1..n {
                if vertices[i] == vertices[j] {
                    return Err(PolygonError::RepeatedVertex {
                        first: i,
                        second: j,
                    });
                }
            }
        }
        let collinear =
            (2..n).all(|k| orient(vertices[0], vertices[1], vertices[k]) == Orientation::Collinear);
        if collinear {
            return Err(PolygonError::ZeroArea);
        }
        // Edges i and j (i < j) may only share the vertex between them when adjacent.
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (vertices[i], vertices[(i + 1) % n]);
                let (c, d) = (vertices[j], vertices[(j + 1) % n]);
                let adjacent = j == i + 1 || (i == 0 && j == n - 1);
                let bad = if adjacent {
                    // Adjacent edges share one endpoint; they are bad when they fold back onto each other.
                    let (shared, p, q) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                    orient(p, shared, q) == Orientation::Collinear
                        && (p - shared).dot(q - shared) > 0.0
                } else {
                    segments_intersect(a, b, c, d)
                };
                if bad {
                    return Err(PolygonError::SelfIntersecting {
                        first: i,
                        second: j,
                    });
                }
            }
        }
        let area = signed_area(&vertices);
        if area == 0.0 {
            return Err(PolygonError::ZeroArea);
        }
        if area < 0.0 {
            vertices.reverse();
        }
        let mut min = vertices[0];
        let mut max = vertices[0];
        for p in &vertices {
            min = Point::new(min.x.min(p.x), min.y.min(p.y));
            max = Point::new(max.x.max(p.x), max.y.max(p.y));
        }
        Ok(Self { vertices, min, max })
    }

    /// An axis-aligned rectangle `[x_min, y_min, x_max, y_max]`.
    pub fn rect(x_min: f64, y_min: f64, x_max: f64, y_max: f64) -> Result<Self, PolygonError> {
        Self::new(vec![
            Point::new(x_min, y_min),
            Point::new(x_max, y_min),
            Point::new(x_max, y_max),
            Point::new(x_min, y_max),
        ])
    }

    /// Counter-clockwise vertices.
    pub fn vertices(&self) -> &[Point] {
        &self.vertices
    }

    /// The edges as (start, end) pairs, counter-clockwise, so the interior is on the left.
    pub fn edges(&self) -> impl Iterator<Item = (Point, Point)> + '_ {
        let n = self.vertices.len();
        (0..n).map(move |i| (self.vertices[i], self.vertices[(i + 1) % n]))
    }

    pub fn bbox(&self) -> (Point, Point) {
        (self.min, self.max)
    }

    /// True when the interior angle at vertex `i` is less than 180 degrees.
    pub fn is_convex_vertex(&self, i: usize) -> bool {
        let n = self.vertices.len();
        let prev = self.vertices[(i + n - 1) % n];
        let next = self.vertices[(i + 1) % n];
        orient(prev, self.vertices[i], next) == Orientation::Left
    }

    pub fn is_convex(&self) -> bool {
        (0..self.vertices.len()).all(|i| {
            let n = self.vertices.len();
            let prev = self.vertices[(i + n - 1) % n];
            let next = self.vertices[(i + 1) % n];
            orient(prev, self.vertices[i], next) != Orientation::Right
        })
    }

    /// Exact classification of `p`: on an edge is `Boundary`; otherwise by crossing parity.
    pub fn locate(&self, p: Point) -> Location {
        if p.x < self.min.x || p.x > self.max.x || p.y < self.min.y || p.y > self.max.y {
            return Location::Outside;
        }
        let mut inside = false;
        for (a, b) in self.edges() {
            if orient(a, b, p) == Orientation::Collinear && within_box(a, b, p) {
                return Location::Boundary;
            }
            // Half-open rule on y so a ray through a vertex is counted once.
            if (a.y > p.y) != (b.y > p.y) {
                let side = orient(a, b, p);
                let upward = b.y > a.y;
                if (upward && side == Orientation::Left) || (!upward && side == Orientation::Right)
                {
                    inside = !inside;
                }
            }
        }
        if inside {
            Location::Inside
        } else {
            Location::Outside
        }
    }

    /// The unit normal of edge `i` (from vertex `i` to `i + 1`) pointing out of the polygon.
    fn outward_normal(&self, i: usize) -> Point {
        let n = self.vertices.len();
        let d = self.vertices[(i + 1) % n] - self.vertices[i];
        // Outward normal of a counter-clockwise edge points to its right.
        Point::new(d.y, -d.x) * (1.0 / d.norm())
    }

    /// Pieces inside this polygon whose union contains every point of it closer than `margin`
    /// to its boundary (the band a vehicle keeping `margin` from the edge of an operating area
    /// may not enter): one rectangle per edge, reaching `margin` inwards, and a fan at every
    /// reflex corner, its arc circumscribed like [`Polygon::inflate`]'s (chords of at most
    /// `max_arc_step` radians). Empty when `margin` is 0.
    pub fn inner_margin(&self, margin: f64, max_arc_step: f64) -> Vec<Polygon> {
        if margin <= 0.0 {
            return Vec::new();
        }
        let n = self.vertices.len();
        let inward = |i: usize| self.outward_normal(i) * -1.0;
        let mut pieces = Vec::new();
        for i in 0..n {
            let (a, b) = (self.vertices[i], self.vertices[(i + 1) % n]);
            let off = inward(i) * margin;
            if let Ok(rect) = Polygon::new(vec![a, b, b + off, a + off]) {
                pieces.push(rect);
            }
            if orient(self.vertices[(i + n - 1) % n], a, b) == Orientation::Right {
                // A reflex corner: the inward normals turn clockwise from edge i-1 to edge i.
                let mut fan = vec![a];
                fan.extend(corner_arc(
                    a,
                    inward((i + n - 1) % n),
                    inward(i),
                    margin,
                    max_arc_step,
                    false,
                ));
                if let Ok(p) = Polygon::new(fan) {
                    pieces.push(p);
                }
            }
        }
        pieces
    }

    /// Pieces whose union contains every point within `margin` of this polygon (its Minkowski
    /// sum with a disc), approximated from outside: round corners become circumscribed polygonal
    /// arcs whose chords never come closer than `margin`. `max_arc_step` (radians) bounds the
    /// angle one arc segment spans. A convex polygon yields one convex piece; a non-convex one
    /// yields itself plus a rectangle per edge and a fan per convex corner.
    pub fn inflate(&self, margin: f64, max_arc_step: f64) -> Vec<Polygon> {
        if margin <= 0.0 {
            return vec![self.clone()];
        }
        let n = self.vertices.len();
        let normal = |i: usize| self.outward_normal(i);
        let arc = |i: usize| -> Vec<Point> {
            // Corner i joins edge i-1 (normal n1) and edge i (normal n2).
            let n1 = normal((i + n - 1) % n);
            let n2 = normal(i);
            corner_arc(self.vertices[i], n1, n2, margin, max_arc_step, true)
        };
        if self.is_convex() {
            let mut ring = Vec::new();
            for i in 0..n {
                if self.is_convex_vertex(i) {
                    ring.extend(arc(i));
                }
            }
            ring.dedup();
            return Polygon::new(ring)
                .map(|p| vec![p])
                .unwrap_or_else(|_| vec![self.clone()]);
        }
        let mut pieces = vec![self.clone()];
        for i in 0..n {
            let (a, b) = (self.vertices[i], self.vertices[(i + 1) % n]);
            let off = normal(i) * margin;
            if let Ok(rect) = Polygon::new(vec![a, a + off, b + off, b]) {
                pieces.push(rect);
            }
            if self.is_convex_vertex(i) {
                let mut fan = vec![self.vertices[i]];
                fan.extend(arc(i));
                if let Ok(p) = Polygon::new(fan) {
                    pieces.push(p);
                }
            }
        }
        pieces
    }
}

/// The polygonal arc around corner `v` from `v + n1 * margin` to `v + n2 * margin` (unit
/// normals), turning counter-clockwise (`ccw`) or clockwise, circumscribing the true circular
/// arc: each chord spans at most `max_arc_step` radians and touches the circle of radius
/// `margin` at its middle, so no chord comes closer to `v` than `margin`.
fn corner_arc(
    v: Point,
    n1: Point,
    n2: Point,
    margin: f64,
    max_arc_step: f64,
    ccw: bool,
) -> Vec<Point> {
    let a1 = n1.y.atan2(n1.x);
    let a2 = n2.y.atan2(n2.x);
    let mut sweep = if ccw { a2 - a1 } else { a1 - a2 };
    while sweep < 0.0 {
        sweep += std::f64::consts::TAU;
    }
    let steps = ((sweep / max_arc_step).ceil() as usize).max(1);
    let step = sweep / steps as f64;
    let r = margin / (step / 2.0).cos();
    let turn = if ccw { step } else { -step };
    let mut pts = vec![v + n1 * margin];
    for k in 0..steps {
        let ang = a1 + turn * (k as f64 + 0.5);
        pts.push(v + Point::new(ang.cos(), ang.sin()) * r);
    }
    pts.push(v + n2 * margin);
    pts
}

fn signed_area(v: &[Point]) -> f64 {
    let n = v.len();
    (0..n).map(|i| v[i].cross(v[(i + 1) % n])).sum::<f64>() / 2.0
}

/// True when p lies in the axis-aligned box spanned by a and b (used with a collinearity test).
pub(crate) fn within_box(a: Point, b: Point, p: Point) -> bool {
    p.x >= a.x.min(b.x) && p.x <= a.x.max(b.x) && p.y >= a.y.min(b.y) && p.y <= a.y.max(b.y)
}

/// Closed segments ab and cd share at least one point (exact).
pub(crate) fn segments_intersect(a: Point, b: Point, c: Point, d: Point) -> bool {
    use Orientation::Collinear;
    let o1 = orient(a, b, c);
    let o2 = orient(a, b, d);
    let o3 = orient(c, d, a);
    let o4 = orient(c, d, b);
    if o1 != Collinear && o2 != Collinear && o3 != Collinear && o4 != Collinear {
        return o1 != o2 && o3 != o4;
    }
    // With a collinear triple, the segments meet exactly when that point lies on the other segment.
    (o1 == Collinear && within_box(a, b, c))
        || (o2 == Collinear && within_box(a, b, d))
        || (o3 == Collinear && within_box(c, d, a))
        || (o4 == Collinear && within_box(c, d, b))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point {
        Point::new(x, y)
    }

    #[test]
    fn clockwise_input_is_stored_counter_clockwise() {
        let poly = Polygon::new(vec![p(0.0, 0.0), p(0.0, 1.0), p(1.0, 1.0), p(1.0, 0.0)]).unwrap();
        assert!(signed_area(poly.vertices()) > 0.0);
    }

    #[test]
    fn rejects_bow_tie_and_degenerate_polygons() {
        let bow = Polygon::new(vec![p(0.0, 0.0), p(1.0, 1.0), p(1.0, 0.0), p(0.0, 1.0)]);
        assert!(matches!(bow, Err(PolygonError::SelfIntersecting { .. })));
        let line = Polygon::new(vec![p(0.0, 0.0), p(1.0, 1.0), p(2.0, 2.0)]);
        assert_eq!(line, Err(PolygonError::ZeroArea));
        let two = Polygon::new(vec![p(0.0, 0.0), p(1.0, 1.0)]);
        assert_eq!(two, Err(PolygonError::TooFewVertices(2)));
        let rep = Polygon::new(vec![p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(1.0, 0.0)]);
        assert!(matches!(rep, Err(PolygonError::RepeatedVertex { .. })));
        let spike = Polygon::new(vec![p(0.0, 0.0), p(2.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)]);
        assert!(spike.is_err());
        let nan = Polygon::new(vec![p(0.0, 0.0), p(f64::NAN, 0.0), p(1.0, 1.0)]);
        assert_eq!(nan, Err(PolygonError::NotFinite { index: 1 }));
    }

    #[test]
    fn locate_is_exact_on_edges_and_vertices() {
        let sq = Polygon::rect(0.0, 0.0, 2.0, 2.0).unwrap();
        assert_eq!(sq.locate(p(1.0, 1.0)), Location::Inside);
        assert_eq!(sq.locate(p(2.0, 1.0)), Location::Boundary);
        assert_eq!(sq.locate(p(0.0, 0.0)), Location::Boundary);
        assert_eq!(sq.locate(p(3.0, 1.0)), Location::Outside);
        assert_eq!(sq.locate(p(-1.0, 2.0)), Location::Outside);
        // A concave "U": the notch is outside.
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
        assert_eq!(u.locate(p(1.5, 2.0)), Location::Outside);
        assert_eq!(u.locate(p(0.5, 2.0)), Location::Inside);
        assert_eq!(u.locate(p(1.5, 1.0)), Location::Boundary);
    }

    #[test]
    fn inflated_convex_polygon_keeps_the_margin() {
        let sq = Polygon::rect(0.0, 0.0, 2.0, 2.0).unwrap();
        let inflated = sq.inflate(1.0, 0.3);
        assert_eq!(inflated.len(), 1);
        let ring = &inflated[0];
        // Every point at distance just under 1 from the square is inside the inflated ring.
        for k in 0..360 {
            let a = (k as f64).to_radians();
            let q = p(2.0, 2.0) + p(a.cos(), a.sin()) * 0.999;
            if q.x > 2.0 || q.y > 2.0 {
                assert_eq!(ring.locate(q), Location::Inside, "angle {k}");
            }
        }
        // And the ring stays within margin / cos(step / 2) of the square.
        for v in ring.vertices() {
            let dx = (v.x - 1.0).abs() - 1.0;
            let dy = (v.y - 1.0).abs() - 1.0;
            let d = p(dx.max(0.0), dy.max(0.0)).norm();
            assert!(d <= 1.0 / (0.15f64).cos() + 1e-9);
        }
    }
}
