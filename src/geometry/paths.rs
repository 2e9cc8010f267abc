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
    /// weight[i * nodes + j]: the visibility graph (kept so a later table over the same
    /// obstacles can reuse it: [`PathTable::build_reusing`]).
    weight: Vec<f64>,
}

const NO_PRED: u32 = u32::MAX;

impl PathTable {
    /// Builds the visibility graph over `keys` and the corners of `obstacles`, then runs
    /// Dijkstra from every key point. Both steps run in parallel (rayon) on large graphs; the
    /// result does not depend on the threads.
    pub fn build(obstacles: &ObstacleSet, keys: &[Point]) -> Self {
        let mut nodes = keys.to_vec();
        nodes.extend(obstacles.graph_vertices());
        let weight = visibility(obstacles, &nodes, &|_, _| None);
        let sources: Vec<usize> = (0..keys.len()).collect();
        let trees = shortest_trees(&weight, nodes.len(), keys.len(), &sources);
        Self::assemble(
            keys.len(),
            nodes,
            weight,
            trees.into_iter().map(Some).collect(),
        )
    }

    /// [`PathTable::build`] for new key points (a replan: the vehicles moved, some waypoints
    /// came or went, zones may have changed), reusing what `previous`, built over
    /// `previous_obstacles`, already knows, so the cost grows with what changed:
    /// - the visibility between two points both tables hold, unless the segment's box meets
    ///   a piece only one of the obstacle sets has ([`ObstacleSet::changed_boxes`]);
    /// - with the same obstacles, the shortest-path tree of every key both hold, when it bends
    ///   at corners and kept keys alone: a shortest path never needs a key point to bend at
    ///   (it bends at obstacle corners), so the lengths are those `build` would find. With
    ///   other obstacles every tree is searched again (on the reused graph).
    ///
    /// Falls back to `build` when the margin, arc step or operating area differ.
    pub fn build_reusing(
        obstacles: &ObstacleSet,
        keys: &[Point],
        previous: &PathTable,
        previous_obstacles: &ObstacleSet,
    ) -> Self {
        let Some(changed) = obstacles.changed_boxes(previous_obstacles) else {
            return Self::build(obstacles, keys);
        };
        let same_obstacles = changed.is_empty();
        let (k, pk, pn) = (keys.len(), previous.keys, previous.nodes.len());
        let mut nodes = keys.to_vec();
        nodes.extend(obstacles.graph_vertices());
        let n = nodes.len();
        let old = match_nodes(&previous.nodes, &nodes);
        let mut new_of = vec![None; pn];
        for (i, o) in old.iter().enumerate() {
            if let Some(o) = *o {
                new_of[o] = Some(i);
            }
        }
        let apart = |a: Point, b: Point| {
            let (lo, hi) = (
                Point::new(a.x.min(b.x), a.y.min(b.y)),
                Point::new(a.x.max(b.x), a.y.max(b.y)),
            );
            changed
                .iter()
                .all(|(min, max)| hi.x < min.x || lo.x > max.x || hi.y < min.y || lo.y > max.y)
        };
        let weight = visibility(obstacles, &nodes, &|i, j| {
            let w = previous.weight[old[i]? * pn + old[j]?];
            apart(nodes[i], nodes[j]).then_some(w)
        });
        // A kept key's tree, in the new indices, unless it passes a node that is gone.
        let kept_tree = |src: usize| -> Option<Vec<u32>> {
            let o = old[src].filter(|&o| same_obstacles && o < pk)?;
            let mut tree = vec![NO_PRED; n];
            for (v, t) in tree.iter_mut().enumerate() {
                let Some(ov) = old[v] else { continue };
                match previous.pred[o * pn + ov] {
                    NO_PRED => {}
                    p => *t = new_of[p as usize]? as u32,
                }
            }
            Some(tree)
        };
        let kept: Vec<Option<Vec<u32>>> = (0..k).map(kept_tree).collect();
        let fresh: Vec<usize> = (0..k).filter(|&s| kept[s].is_none()).collect();
        let mut trees: Vec<Option<(Vec<f64>, Vec<u32>)>> = vec![None; k];
        for (src, tree) in fresh.iter().zip(shortest_trees(&weight, n, k, &fresh)) {
            trees[*src] = Some(tree);
        }
        for (src, tree) in kept.into_iter().enumerate() {
            let (Some(pred), Some(o)) = (tree, old[src]) else {
                continue;
            };
            let mut d = vec![f64::INFINITY; n];
            for v in 0..k {
                d[v] = match old[v] {
                    Some(ov) if ov < pk => previous.dist[o * pk + ov],
                    // A new key: the length from its own (fresh) tree, the graph being undirected.
                    _ => trees[v].as_ref().map_or(f64::INFINITY, |(dv, _)| dv[src]),
                };
            }
            trees[src] = Some((d, pred));
        }
        let mut table = Self::assemble(k, nodes, weight, trees);
        let mut is_fresh = vec![false; k];
        for &f in &fresh {
            is_fresh[f] = true;
        }
        table.link_new_keys(&fresh, &is_fresh);
        table
    }

    /// Gives every reused tree its predecessor of each new key (`fresh`), read off the new
    /// key's own tree: the node after it on its path to the tree's root.
    fn link_new_keys(&mut self, fresh: &[usize], is_fresh: &[bool]) {
        let n = self.nodes.len();
        for (src, _) in is_fresh.iter().enumerate().filter(|(_, f)| !**f) {
            for &v in fresh {
                if !self.length(src, v).is_finite() {
                    continue;
                }
                let tree = &self.pred[v * n..(v + 1) * n];
                let mut x = src;
                while tree[x] != v as u32 && tree[x] != NO_PRED {
                    x = tree[x] as usize;
                }
                if tree[x] == v as u32 {
                    self.pred[src * n + v] = x as u32;
                }
            }
        }
    }

    fn assemble(
        k: usize,
        nodes: Vec<Point>,
        weight: Vec<f64>,
        trees: Vec<Option<(Vec<f64>, Vec<u32>)>>,
    ) -> Self {
        let n = nodes.len();
        let mut dist = vec![f64::INFINITY; k * k];
        let mut pred = vec![NO_PRED; k * n];
        for (src, tree) in trees.into_iter().enumerate() {
            if let Some((d, p)) = tree {
                dist[src * k..(src + 1) * k].copy_from_slice(&d[..k]);
                pred[src * n..(src + 1) * n].copy_from_slice(&p);
            }
        }
        Self {
            keys: k,
            nodes,
            dist,
            pred,
            weight,
        }
    }

    /// The position of key point `key`.
    pub fn nodes_point(&self, key: usize) -> Point {
        self.nodes[key]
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

/// The previous index of each node (keys and corners alike: all are points of one graph),
/// matched by position one to one. Several nodes may share a position (vehicles of one
/// simulator or one launch site at the same home): each is matched to a distinct previous
/// node there, in order, so a reused tree's root is its own key and never another at the
/// same spot (whose tree it would then not reach: issue 20's missing first targets).
fn match_nodes(previous: &[Point], nodes: &[Point]) -> Vec<Option<usize>> {
    let bits = |p: &Point| (p.x.to_bits(), p.y.to_bits());
    let mut earlier: std::collections::HashMap<(u64, u64), std::collections::VecDeque<usize>> =
        Default::default();
    for (i, p) in previous.iter().enumerate() {
        earlier.entry(bits(p)).or_default().push_back(i);
    }
    nodes
        .iter()
        .map(|p| earlier.get_mut(&bits(p)).and_then(|free| free.pop_front()))
        .collect()
}

/// Graphs from this many nodes are built in parallel (below, the threads cost more than they
/// save: a graph of 60 nodes takes well under a millisecond).
const PARALLEL_NODES: usize = 64;

/// The dense weight matrix of the visibility graph over `nodes`: the length of i-j when the
/// segment is free, infinity otherwise, 0 on the diagonal; `known(i, j)` gives a weight
/// already known (a previous graph's), which is then not tested again.
fn visibility(
    obstacles: &ObstacleSet,
    nodes: &[Point],
    known: &(dyn Fn(usize, usize) -> Option<f64> + Sync),
) -> Vec<f64> {
    let n = nodes.len();
    let row = |i: usize| -> Vec<(usize, f64)> {
        (i + 1..n)
            .filter_map(|j| match known(i, j) {
                Some(w) => w.is_finite().then_some((j, w)),
                None => obstacles
                    .segment_is_free(nodes[i], nodes[j])
                    .then(|| (j, nodes[i].dist(nodes[j]))),
            })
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

/// Shortest-path trees from each of `sources` (in parallel on large graphs), in the order
/// given, over a graph whose first `keys` nodes are key points and the rest obstacle corners
/// ([`key_dijkstra`]).
fn shortest_trees(
    weight: &[f64],
    n: usize,
    keys: usize,
    sources: &[usize],
) -> Vec<(Vec<f64>, Vec<u32>)> {
    if n >= PARALLEL_NODES {
        sources
            .par_iter()
            .map(|&src| key_dijkstra(weight, n, keys, src))
            .collect()
    } else {
        sources
            .iter()
            .map(|&src| key_dijkstra(weight, n, keys, src))
            .collect()
    }
}

/// The shortest-path tree from `src` when the first `keys` nodes are key points and the rest
/// obstacle corners: a shortest path around polygons bends only at their corners, never at a
/// key point (a bend at a free point can always be cut short), so Dijkstra runs over the
/// source and the corners alone, O((C+1)²), and each key is then reached in one step from the
/// source or the best corner that sees it, O(K·C). Without zones that is O(K) per source
/// where a Dijkstra over every node was O((K+C)²): at 1000 vehicles and 2000 targets the
/// difference between milliseconds and most of a minute.
fn key_dijkstra(weight: &[f64], n: usize, keys: usize, src: usize) -> (Vec<f64>, Vec<u32>) {
    let corners: Vec<usize> = std::iter::once(src).chain(keys..n).collect();
    let c = corners.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut pred = vec![NO_PRED; n];
    let mut done = vec![false; c];
    dist[src] = 0.0;
    for _ in 0..c {
        let mut u = usize::MAX;
        let mut best = f64::INFINITY;
        for (a, &v) in corners.iter().enumerate() {
            if !done[a] && dist[v] < best {
                best = dist[v];
                u = a;
            }
        }
        if u == usize::MAX {
            break;
        }
        done[u] = true;
        let from = corners[u];
        let row = &weight[from * n..(from + 1) * n];
        for &v in &corners {
            let nd = best + row[v];
            if nd < dist[v] {
                dist[v] = nd;
                pred[v] = from as u32;
            }
        }
    }
    for t in (0..keys).filter(|&t| t != src) {
        for &from in &corners {
            let nd = dist[from] + weight[from * n + t];
            if nd < dist[t] {
                dist[t] = nd;
                pred[t] = from as u32;
            }
        }
    }
    (dist, pred)
}

/// Shortest-path lengths between given pairs of points around `obstacles`, on one visibility
/// graph of the obstacle corners shared by every pair: cheaper than a [`PathTable`] over every
/// key when only a few legs are wanted (a route's legs under other zones). Infinite when a
/// pair is not connected.
pub fn leg_lengths(obstacles: &ObstacleSet, legs: &[(Point, Point)]) -> Vec<f64> {
    let corners = obstacles.graph_vertices();
    let c = corners.len();
    let base = visibility(obstacles, &corners, &|_, _| None);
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
        key_dijkstra(&weight, n, 2, 0).0[1]
    };
    if legs.len() * c >= PARALLEL_NODES * PARALLEL_NODES {
        legs.par_iter().map(leg).collect()
    } else {
        legs.iter().map(leg).collect()
    }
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
        let obstacles = two_zones();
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

    fn two_zones() -> ObstacleSet {
        ObstacleSet::new(
            vec![
                Polygon::rect(0.0, 0.0, 2.0, 2.0).unwrap(),
                Polygon::rect(4.0, -1.0, 5.0, 3.0).unwrap(),
            ],
            0.2,
            0.3,
        )
    }

    /// Every length and every path of `table` as `build` over the same keys has them.
    fn assert_same_as_built(obstacles: &ObstacleSet, keys: &[Point], table: &PathTable) {
        let built = PathTable::build(obstacles, keys);
        for i in 0..keys.len() {
            for j in 0..keys.len() {
                let (a, b) = (table.length(i, j), built.length(i, j));
                assert!((a - b).abs() < 1e-9, "{i}->{j}: {a} vs {b}");
                let path = table
                    .path(i, j)
                    .unwrap_or_else(|| panic!("{i}->{j}: no path"));
                assert_eq!(
                    (path.points[0], *path.points.last().unwrap()),
                    (keys[i], keys[j])
                );
                let polyline: f64 = path.points.windows(2).map(|w| w[0].dist(w[1])).sum();
                assert!(
                    (polyline - a).abs() < 1e-9,
                    "{i}->{j}: polyline {polyline} vs {a}"
                );
            }
        }
    }

    #[test]
    fn a_table_built_from_a_previous_one_is_the_table_built_afresh() {
        let obstacles = two_zones();
        let (a, b, c, d) = (
            Point::new(-1.0, 1.0),
            Point::new(3.0, 1.0),
            Point::new(6.0, 1.0),
            Point::new(1.0, 5.0),
        );
        let previous = PathTable::build(&obstacles, &[a, b, c, d]);
        // Keys reordered, one gone, two new (a vehicle that moved, a new waypoint).
        let keys = [Point::new(-1.5, 0.5), d, b, Point::new(7.0, -2.0), a];
        let table = PathTable::build_reusing(&obstacles, &keys, &previous, &obstacles);
        assert_same_as_built(&obstacles, &keys, &table);
        // Reused, not rebuilt: the kept pair's length is the previous table's, bit for bit.
        assert_eq!(
            table.length(1, 4).to_bits(),
            previous.length(3, 0).to_bits()
        );
        // A zone added across a kept leg, one removed, one grown, another margin: the
        // visibility is reused apart from the changed pieces, the trees searched again.
        let first = Polygon::rect(0.0, 0.0, 2.0, 2.0).unwrap();
        let second = Polygon::rect(4.0, -1.0, 5.0, 3.0).unwrap();
        let across = Polygon::rect(0.5, 4.5, 1.5, 5.5).unwrap();
        for zones in [
            vec![
                first.clone(),
                second.clone(),
                Polygon::rect(2.5, 3.0, 3.5, 4.5).unwrap(),
            ],
            vec![first.clone(), second.clone(), across],
            vec![second.clone()],
            vec![Polygon::rect(0.0, 0.0, 2.5, 2.5).unwrap(), second.clone()],
        ] {
            for margin in [0.2, 0.3] {
                let other = ObstacleSet::new(zones.clone(), margin, 0.3);
                let keys: Vec<Point> = keys
                    .iter()
                    .copied()
                    .filter(|&p| other.classify(p) == crate::geometry::PointClass::Free)
                    .collect();
                let table = PathTable::build_reusing(&other, &keys, &previous, &obstacles);
                assert_same_as_built(&other, &keys, &table);
            }
        }
    }

    /// Between `least` and 4 rectangles in a 40 m square (0.5 m margin) and `points` free
    /// points around them.
    fn random_field(
        rng: &mut rand_chacha::ChaCha8Rng,
        least: usize,
        points: usize,
    ) -> (ObstacleSet, Vec<Point>) {
        use rand::Rng;
        let zones: Vec<Polygon> = (0..rng.gen_range(least..5))
            .map(|_| {
                let (x, y) = (rng.gen_range(0.0..40.0), rng.gen_range(0.0..40.0));
                let (w, h) = (rng.gen_range(1.0..8.0), rng.gen_range(1.0..8.0));
                Polygon::rect(x, y, x + w, y + h).unwrap()
            })
            .collect();
        let obstacles = ObstacleSet::new(zones, 0.5, 0.3);
        let mut pool = Vec::new();
        while pool.len() < points {
            let p = Point::new(rng.gen_range(-5.0..45.0), rng.gen_range(-5.0..45.0));
            if obstacles.classify(p) == crate::geometry::PointClass::Free {
                pool.push(p);
            }
        }
        (obstacles, pool)
    }

    #[test]
    fn chains_of_reused_tables_stay_the_tables_built_afresh() {
        // A replanning bridge reuses each plan's table for the next: keys come and go (targets
        // withheld and released, vehicles lost), grounded vehicles keep their bits, flying ones
        // move. Every generation must still be the table built afresh.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..40 {
            let (obstacles, pool) = random_field(&mut rng, 1, 30);
            let mut keys: Vec<Point> = pool[..12].to_vec();
            let mut table = PathTable::build(&obstacles, &keys);
            for _ in 0..6 {
                let mut next: Vec<Point> =
                    keys.iter().copied().filter(|_| rng.gen_bool(0.8)).collect();
                for _ in 0..rng.gen_range(0..5) {
                    let p = pool[rng.gen_range(0..pool.len())];
                    if !next.contains(&p) || rng.gen_bool(0.3) {
                        next.insert(rng.gen_range(0..=next.len()), p);
                    }
                }
                if next.len() < 2 {
                    next = pool[..3].to_vec();
                }
                let reused = PathTable::build_reusing(&obstacles, &next, &table, &obstacles);
                assert_same_as_built(&obstacles, &next, &reused);
                (keys, table) = (next, reused);
            }
        }
    }

    /// Dijkstra over every node, key points included: what `key_dijkstra` must agree with.
    fn full_dijkstra(weight: &[f64], n: usize, src: usize) -> Vec<f64> {
        let mut dist = vec![f64::INFINITY; n];
        let mut done = vec![false; n];
        dist[src] = 0.0;
        for _ in 0..n {
            let Some(u) = (0..n)
                .filter(|&v| !done[v] && dist[v].is_finite())
                .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))
            else {
                break;
            };
            done[u] = true;
            for v in 0..n {
                dist[v] = dist[v].min(dist[u] + weight[u * n + v]);
            }
        }
        dist
    }

    #[test]
    fn paths_that_never_bend_at_key_points_are_as_short_as_paths_through_every_node() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(26);
        for _ in 0..60 {
            let (obstacles, mut nodes) = random_field(&mut rng, 0, 15);
            let keys = nodes.len();
            nodes.extend(obstacles.graph_vertices());
            let n = nodes.len();
            let weight = visibility(&obstacles, &nodes, &|_, _| None);
            for src in 0..keys {
                let (fast, _) = key_dijkstra(&weight, n, keys, src);
                let full = full_dijkstra(&weight, n, src);
                for t in 0..n {
                    let (a, b) = (fast[t], full[t]);
                    assert!(
                        a == b || (a - b).abs() < 1e-9,
                        "{src} -> {t}: {a} against {b}"
                    );
                }
            }
        }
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
