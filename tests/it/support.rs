//! Helpers shared by the integration tests: an exhaustive reference allocator written
//! independently of the planner, and independent geometric checks of flown paths.

use std::collections::HashMap;

use mavfleet::geometry::Point;
use mavfleet::plan::{self, Plan};
use mavfleet::scenario::Scenario;

/// The optimum of J over every assignment of waypoints to capable vehicles and every order,
/// by plain enumeration (no DP, no MILP). `None` when no assignment is feasible.
pub fn exhaustive_optimum(s: &Scenario) -> Option<f64> {
    let times = plan::cost_tables(s).ok()?;
    let nv = s.vehicles.len();
    let nw = s.waypoints.len();
    let n_max = s.planner.n_max.unwrap_or(nw);
    let mut memo: HashMap<(usize, u64), f64> = HashMap::new();
    let mut best = f64::INFINITY;
    let mut assign = vec![0usize; nw];
    loop {
        // Evaluate this assignment.
        let mut sets = vec![0u64; nv];
        let mut ok = true;
        for (w, &v) in assign.iter().enumerate() {
            if !times.can_serve(v, w) {
                ok = false;
                break;
            }
            sets[v] |= 1 << w;
        }
        if ok {
            let mut finish = Vec::with_capacity(nv);
            for (v, &set) in sets.iter().enumerate() {
                if set.count_ones() as usize > n_max || (s.planner.every_vehicle_used && set == 0) {
                    ok = false;
                    break;
                }
                let t = *memo
                    .entry((v, set))
                    .or_insert_with(|| best_order_time(&times, s, v, set));
                if !t.is_finite() || s.planner.t_max.is_some_and(|tm| t > tm) {
                    ok = false;
                    break;
                }
                finish.push(t);
            }
            if ok {
                best = best.min(plan::objective(&finish, s.planner.alpha));
            }
        }
        // Next assignment (odometer).
        let mut i = 0;
        while i < nw {
            assign[i] += 1;
            if assign[i] < nv {
                break;
            }
            assign[i] = 0;
            i += 1;
        }
        if i == nw {
            break;
        }
    }
    best.is_finite().then_some(best)
}

/// Fastest order for vehicle v over the waypoint set `set`, by trying every permutation.
fn best_order_time(times: &plan::Times, s: &Scenario, v: usize, set: u64) -> f64 {
    let wps: Vec<usize> = (0..64).filter(|b| set & (1 << b) != 0).collect();
    if wps.is_empty() {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    permute(&mut wps.clone(), 0, &mut |order| {
        let mut t = times.from_start(v, order[0]);
        for w in order.windows(2) {
            t += times.between(v, w[0], w[1]);
        }
        if s.planner.return_to_start {
            t += times.back(v, order[order.len() - 1]);
        }
        best = best.min(t);
    });
    best
}

fn permute(v: &mut Vec<usize>, k: usize, f: &mut dyn FnMut(&[usize])) {
    if k == v.len() {
        f(v);
        return;
    }
    for i in k..v.len() {
        v.swap(k, i);
        permute(v, k + 1, f);
        v.swap(k, i);
    }
}

/// Ray-casting point-in-polygon written here, independent of the library's exact predicates.
/// Points within `tol` of an edge count as outside (boundaries may be flown along).
pub fn strictly_inside(poly: &[Point], p: Point, tol: f64) -> bool {
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if dist_to_segment(p, a, b) <= tol {
            return false;
        }
    }
    let mut inside = false;
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

pub fn dist_to_segment(p: Point, a: Point, b: Point) -> f64 {
    let d = b - a;
    let t = ((p - a).dot(d) / d.dot(d)).clamp(0.0, 1.0);
    p.dist(a + d * t)
}

/// Every structural promise of a plan: each waypoint once, paths start at the vehicle, pass
/// its waypoints in order, avoid every zone (by dense sampling), and times match lengths.
pub fn check_plan(s: &Scenario, p: &Plan) {
    let mut seen = vec![0; s.waypoints.len()];
    for (v, vp) in p.vehicles.iter().enumerate() {
        for &w in &vp.waypoints {
            seen[w] += 1;
            assert!(
                s.vehicles[v].can_serve(&s.waypoints[w]),
                "vehicle {v} cannot serve {w}"
            );
        }
        if let Some(n) = s.planner.n_max {
            assert!(vp.waypoints.len() <= n);
        }
        if vp.waypoints.is_empty() {
            assert!(vp.path.is_empty());
            assert_eq!(vp.finish_time, 0.0);
            continue;
        }
        assert_eq!(vp.path[0], s.vehicles[v].start);
        if s.planner.return_to_start {
            assert_eq!(*vp.path.last().unwrap(), s.vehicles[v].start);
        }
        let speed = s.vehicles[v].speed;
        let mut length = 0.0;
        let mut next = 0;
        if vp.path[0] == s.waypoints[vp.waypoints[0]].pos {
            next = 1;
        }
        for seg in vp.path.windows(2) {
            length += seg[0].dist(seg[1]);
            for k in 0..=200 {
                let q = seg[0].lerp(seg[1], k as f64 / 200.0);
                for z in &s.zones {
                    assert!(
                        !strictly_inside(z.polygon.vertices(), q, 1e-7),
                        "vehicle {} path enters zone {} at {q:?}",
                        s.vehicles[v].id,
                        z.id
                    );
                }
            }
            if next < vp.waypoints.len() && seg[1] == s.waypoints[vp.waypoints[next]].pos {
                let t = length / speed;
                assert!(
                    (t - vp.arrivals[next]).abs() < 1e-6,
                    "arrival {t} vs {}",
                    vp.arrivals[next]
                );
                next += 1;
            }
        }
        assert_eq!(
            next,
            vp.waypoints.len(),
            "every waypoint is a vertex of the path, in order"
        );
        assert!((length / speed - vp.finish_time).abs() < 1e-6);
    }
    assert!(
        seen.iter().all(|&c| c == 1),
        "every waypoint exactly once: {seen:?}"
    );
    let finish: Vec<f64> = p.vehicles.iter().map(|v| v.finish_time).collect();
    assert!((plan::objective(&finish, s.planner.alpha) - p.objective).abs() < 1e-9);
}
