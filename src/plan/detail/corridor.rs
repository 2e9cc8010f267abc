//! Convex flight corridors around the legs of a visibility path: for each leg a rectangle that
//! contains the leg, reaches out sideways and past both ends as far as the no-fly region (with
//! its clearance margin) allows, up to a chosen width. A trajectory whose samples on a leg stay
//! in that leg's corridor, and whose sample at a leg change lies in both corridors, never enters
//! a zone's margin: every chord between two samples lies in one convex, obstacle-free corridor.
//!
//! The leg itself is always free (it is a visibility-graph edge), so a corridor never shrinks
//! below it; a side that touches an obstacle (the inner side of a corner the path bends around)
//! stays at width zero, and the trajectory there runs along the leg.

use crate::geometry::{ObstacleSet, Point};

/// A rectangle around the leg `a`→`b`.
#[derive(Debug, Clone, PartialEq)]
pub struct Corridor {
    pub a: Point,
    pub b: Point,
    /// Unit direction of the leg.
    pub dir: Point,
    /// Unit normal to the left of the leg.
    pub normal: Point,
    pub left: f64,
    pub right: f64,
    /// Extension before `a` and after `b`.
    pub back: f64,
    pub ahead: f64,
}

/// Widths tried for each side, as fractions of the largest: the first free one is kept.
const WIDTH_LADDER: [f64; 7] = [1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125, 0.0];

impl Corridor {
    fn new(a: Point, b: Point) -> Self {
        let d = b - a;
        let len = d.norm();
        let dir = if len > 0.0 {
            d * (1.0 / len)
        } else {
            Point::new(1.0, 0.0)
        };
        Self {
            a,
            b,
            dir,
            normal: Point::new(-dir.y, dir.x),
            left: 0.0,
            right: 0.0,
            back: 0.0,
            ahead: 0.0,
        }
    }

    /// The rectangle's corners, counter-clockwise.
    pub fn corners(&self) -> Vec<Point> {
        let a = self.a - self.dir * self.back;
        let b = self.b + self.dir * self.ahead;
        let (l, r) = (self.normal * self.left, self.normal * -self.right);
        vec![a + r, b + r, b + l, a + l]
    }

    /// The corridor as half-planes `n · p <= c`.
    pub fn halfplanes(&self) -> [(Point, f64); 4] {
        let (n, d) = (self.normal, self.dir);
        [
            (n, n.dot(self.a) + self.left),
            (n * -1.0, -n.dot(self.a) + self.right),
            (d, d.dot(self.b) + self.ahead),
            (d * -1.0, -d.dot(self.a) + self.back),
        ]
    }

    /// True when `p` is inside, to `tol`.
    pub fn contains(&self, p: Point, tol: f64) -> bool {
        self.halfplanes().iter().all(|&(n, c)| n.dot(p) <= c + tol)
    }
}

/// One corridor per leg of `path` (consecutive points), each side grown up to `width`.
pub fn corridors(path: &[Point], obstacles: &ObstacleSet, width: f64) -> Vec<Corridor> {
    path.windows(2)
        .map(|leg| {
            let mut c = Corridor::new(leg[0], leg[1]);
            for side in 0..4 {
                for fraction in WIDTH_LADDER {
                    let mut trial = c.clone();
                    let w = width * fraction;
                    match side {
                        0 => trial.left = w,
                        1 => trial.right = w,
                        2 => trial.back = w,
                        _ => trial.ahead = w,
                    }
                    if fraction == 0.0 || obstacles.convex_region_is_free(&trial.corners()) {
                        c = trial;
                        break;
                    }
                }
            }
            c
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Polygon;

    #[test]
    fn corridors_grow_away_from_zones_and_stay_free() {
        // A leg running along the top edge of a square zone: no room below, full room above.
        let zone = Polygon::rect(0.0, -4.0, 4.0, 0.0).unwrap();
        let obstacles = ObstacleSet::new(vec![zone], 0.0, 0.3);
        let cs = corridors(
            &[Point::new(0.0, 0.0), Point::new(4.0, 0.0)],
            &obstacles,
            2.0,
        );
        let c = &cs[0];
        assert_eq!((c.left, c.right), (2.0, 0.0));
        assert!(c.back > 0.0 && c.ahead > 0.0);
        assert!(obstacles.convex_region_is_free(&c.corners()));
        assert!(c.contains(Point::new(2.0, 1.9), 0.0));
        assert!(!c.contains(Point::new(2.0, -0.1), 0.0));
        // A region over the zone is not free; one touching its edge is.
        let over = [
            Point::new(1.0, -1.0),
            Point::new(2.0, -1.0),
            Point::new(2.0, 1.0),
            Point::new(1.0, 1.0),
        ];
        assert!(!obstacles.convex_region_is_free(&over));
        let around = [
            Point::new(-1.0, -5.0),
            Point::new(5.0, -5.0),
            Point::new(5.0, 1.0),
            Point::new(-1.0, 1.0),
        ];
        assert!(
            !obstacles.convex_region_is_free(&around),
            "a region containing the zone"
        );
    }
}
