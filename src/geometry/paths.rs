//! Shortest obstacle-avoiding paths between key points (vehicle starts and waypoints) on the
//! visibility graph over the key points and the corners of the no-fly region.

use super::obstacles::ObstacleSet;
use super::point::Point;

/// One shortest path: its length and the polyline flown (first and last points are the key points).
#[derive(Debug, Clone, PartialEq)]
pub struct ShortestPath {
    pub length: f64,
    pub points: Vec<Point>,
}

/// All-pairs shortest paths between key points. `length(i, j)` is `f64::INFINITY` when no
/// path exists (a key point enclosed by zones).
#[derive(Debug, Clone)]
pub struct PathTable {
    keys: usize,
    /// Every node of the graph: the key points first, then the obstacle corners.
    nodes: Vec<Point>,
    /// dist[i * keys + j]
    dist: Vec<f64>,
    /// pred[i * nodes + v]: predecessor of node v on the shortest path tree rooted at key i.
    pred: Vec<u32>,
}

const NO_PRED: u32 = u32::MAX;

impl PathTable {
    /// Builds the visibility graph over `keys` and the corners of `obstacles`, then runs
    /// Dijkstra from every key point.
    pub fn build(obstacles: &ObstacleSet, keys: &[Point]) -> Self {
        let mut nodes = keys.to_vec();
        nodes.extend(obstacles.graph_vertices());
        let n = nodes.len();
        // Dense adjacency: the visibility graph of a few hundred nodes is dense anyway.
        let mut weight = vec![f64::INFINITY; n * n];
        for i in 0..n {
            weight[i * n + i] = 0.0;
            for j in i + 1..n {
                if obstacles.segment_is_free(nodes[i], nodes[j]) {
                    let w = nodes[i].dist(nodes[j]);
                    weight[i * n + j] = w;
                    weight[j * n + i] = w;
                }
            }
        }
        let k = keys.len();
        let mut dist = vec![f64::INFINITY; k * k];
        let mut pred = vec![NO_PRED; k * n];
        for src in 0..k {
            let (d, p) = dense_dijkstra(&weight, n, src);
            for j in 0..k {
                dist[src * k + j] = d[j];
            }
            pred[src * n..(src + 1) * n].copy_from_slice(&p);
        }
        Self {
            keys: k,
            nodes,
            dist,
            pred,
        }
    }

    /// The position of key point `key`.
    pub fn nodes_point(&self, key: usize) -> Point {
        self.nodes[key]
    }

    pub fn key_count(&self) -> usize {
        self.keys
    }

    pub fn length(&self, from: usize, to: usize) -> f64 {
        self.dist[from * self.keys + to]
    }

    /// The polyline from key `from` to key `to`, or `None` when unreachable.
    pub fn path(&self, from: usize, to: usize) -> Option<ShortestPath> {
        let length = self.length(from, to);
        if !length.is_finite() {
            return None;
        }
        let n = self.nodes.len();
        let mut points = vec![self.nodes[to]];
        let mut v = to;
        while v != from {
            let p = self.pred[from * n + v];
            // Dijkstra set a predecessor for every reached node except the root.
            if p == NO_PRED {
                return None;
            }
            v = p as usize;
            points.push(self.nodes[v]);
        }
        points.reverse();
        Some(ShortestPath { length, points })
    }
}

/// O(n²) Dijkstra on a dense weight matrix; returns distances and predecessors.
fn dense_dijkstra(weight: &[f64], n: usize, src: usize) -> (Vec<f64>, Vec<u32>) {
    let mut dist = vec![f64::INFINITY; n];
    let mut pred = vec![NO_PRED; n];
    let mut done = vec![false; n];
    dist[src] = 0.0;
    for _ in 0..n {
        let mut u = usize::MAX;
        let mut best = f64::INFINITY;
        for v in 0..n {
            if !done[v] && dist[v] < best {
                best = dist[v];
                u = v;
            }
        }
        if u == usize::MAX {
            break;
        }
        done[u] = true;
        let row = &weight[u * n..(u + 1) * n];
        for v in 0..n {
            let nd = best + row[v];
            if nd < dist[v] {
                dist[v] = nd;
                pred[v] = u as u32;
            }
        }
    }
    (dist, pred)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Polygon;

    #[test]
    fn path_goes_around_a_square_through_its_corners() {
        let obstacles =
            ObstacleSet::new(vec![Polygon::rect(0.0, 0.0, 2.0, 2.0).unwrap()], 0.0, 0.3);
        let keys = [Point::new(-1.0, 1.0), Point::new(3.0, 1.0)];
        let table = PathTable::build(&obstacles, &keys);
        let path = table.path(0, 1).unwrap();
        let expected = 2.0 * 2f64.sqrt() + 2.0;
        assert!((path.length - expected).abs() < 1e-12, "{}", path.length);
        assert_eq!(path.points.len(), 4);
        assert_eq!(path.points[0], keys[0]);
        assert_eq!(path.points[3], keys[1]);
        let polyline: f64 = path.points.windows(2).map(|w| w[0].dist(w[1])).sum();
        assert!((polyline - path.length).abs() < 1e-12);
    }

    #[test]
    fn enclosed_point_is_unreachable() {
        // A ring of four rectangles around (5, 5).
        let zones = vec![
            Polygon::rect(0.0, 0.0, 10.0, 1.0).unwrap(),
            Polygon::rect(0.0, 9.0, 10.0, 10.0).unwrap(),
            Polygon::rect(0.0, 0.0, 1.0, 10.0).unwrap(),
            Polygon::rect(9.0, 0.0, 10.0, 10.0).unwrap(),
        ];
        let obstacles = ObstacleSet::new(zones, 0.0, 0.3);
        let table = PathTable::build(&obstacles, &[Point::new(5.0, 5.0), Point::new(20.0, 5.0)]);
        assert!(table.length(0, 1).is_infinite());
        assert!(table.path(0, 1).is_none());
        assert_eq!(table.length(1, 1), 0.0);
    }
}
