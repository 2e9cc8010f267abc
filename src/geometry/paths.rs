//! Shortest obstacle-avoiding paths between key points (vehicle starts and waypoints) on the
//! visibility graph over the key points and the corners of the no-fly region.

use rayon::prelude::*;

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
    /// Dijkstra from every key point. Both steps run in parallel (rayon) on large graphs; the
    /// result does not depend on the threads.
    pub fn build(obstacles: &ObstacleSet, keys: &[Point]) -> Self {
        let mut nodes = keys.to_vec();
        nodes.extend(obstacles.graph_vertices());
        let n = nodes.len();
        let weight = visibility(obstacles, &nodes);
        let k = keys.len();
        let trees: Vec<(Vec<f64>, Vec<u32>)> = if n >= PARALLEL_NODES {
            (0..k)
                .into_par_iter()
                .map(|src| dense_dijkstra(&weight, n, src))
                .collect()
        } else {
            (0..k).map(|src| dense_dijkstra(&weight, n, src)).collect()
        };
        let mut dist = vec![f64::INFINITY; k * k];
        let mut pred = vec![NO_PRED; k * n];
        for (src, (d, p)) in trees.into_iter().enumerate() {
            dist[src * k..(src + 1) * k].copy_from_slice(&d[..k]);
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

/// Graphs from this many nodes are built in parallel (below, the threads cost more than they
/// save: a graph of 60 nodes takes well under a millisecond).
const PARALLEL_NODES: usize = 64;

/// The dense weight matrix of the visibility graph over `nodes`: the length of i-j when the
/// segment is free, infinity otherwise, 0 on the diagonal.
fn visibility(obstacles: &ObstacleSet, nodes: &[Point]) -> Vec<f64> {
    let n = nodes.len();
    let row = |i: usize| -> Vec<(usize, f64)> {
        (i + 1..n)
            .filter(|&j| obstacles.segment_is_free(nodes[i], nodes[j]))
            .map(|j| (j, nodes[i].dist(nodes[j])))
            .collect()
    };
    let rows: Vec<Vec<(usize, f64)>> = if n >= PARALLEL_NODES {
        (0..n).into_par_iter().map(row).collect()
    } else {
        (0..n).map(row).collect()
    };
    let mut weight = vec![f64::INFINITY; n * n];
    for (i, visible) in rows.into_iter().enumerate() {
        weight[i * n + i] = 0.0;
        for (j, w) in visible {
            weight[i * n + j] = w;
            weight[j * n + i] = w;
        }
    }
    weight
}

/// Shortest-path lengths between given pairs of points around `obstacles`, on one visibility
/// graph of the obstacle corners shared by every pair: cheaper than a [`PathTable`] over every
/// key when only a few legs are wanted (a route's legs under other zones). Infinite when a
/// pair is not connected.
pub fn leg_lengths(obstacles: &ObstacleSet, legs: &[(Point, Point)]) -> Vec<f64> {
    let corners = obstacles.graph_vertices();
    let c = corners.len();
    let base = visibility(obstacles, &corners);
    let leg = |&(a, b): &(Point, Point)| -> f64 {
        if obstacles.segment_is_free(a, b) {
            return a.dist(b);
        }
        // Nodes: a, b, then the corners; only a's and b's rows are new.
        let n = c + 2;
        let mut weight = vec![f64::INFINITY; n * n];
        for i in 0..c {
            weight[(i + 2) * n + 2..(i + 3) * n].copy_from_slice(&base[i * c..(i + 1) * c]);
        }
        weight[0] = 0.0;
        weight[n + 1] = 0.0;
        for (k, end) in [a, b].into_iter().enumerate() {
            for (i, &corner) in corners.iter().enumerate() {
                if obstacles.segment_is_free(end, corner) {
                    let w = end.dist(corner);
                    weight[k * n + i + 2] = w;
                    weight[(i + 2) * n + k] = w;
                }
            }
        }
        dense_dijkstra(&weight, n, 0).0[1]
    };
    if legs.len() * c >= PARALLEL_NODES * PARALLEL_NODES {
        legs.par_iter().map(leg).collect()
    } else {
        legs.iter().map(leg).collect()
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
    fn leg_lengths_agree_with_the_full_table() {
        let obstacles = ObstacleSet::new(
            vec![
                Polygon::rect(0.0, 0.0, 2.0, 2.0).unwrap(),
                Polygon::rect(4.0, -1.0, 5.0, 3.0).unwrap(),
            ],
            0.2,
            0.3,
        );
        let keys = [
            Point::new(-1.0, 1.0),
            Point::new(3.0, 1.0),
            Point::new(6.0, 1.0),
            Point::new(1.0, 5.0),
        ];
        let table = PathTable::build(&obstacles, &keys);
        let legs: Vec<(Point, Point)> = (0..keys.len())
            .flat_map(|i| (0..keys.len()).map(move |j| (i, j)))
            .map(|(i, j)| (keys[i], keys[j]))
            .collect();
        let lengths = leg_lengths(&obstacles, &legs);
        for (k, &l) in lengths.iter().enumerate() {
            let expected = table.length(k / keys.len(), k % keys.len());
            assert!((l - expected).abs() < 1e-9, "leg {k}: {l} vs {expected}");
        }
        // Around both zones, not through them: longer than the straight line.
        assert!(lengths[2] > keys[0].dist(keys[2]) + 0.1);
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
