//! Helpers shared by the integration tests: an exhaustive reference allocator written
//! independently of the planner, and independent geometric checks of flown paths.

use std::collections::HashMap;

use mavfleet::geometry::Point;
use mavfleet::plan::{self, Plan};
use mavfleet::scenario::{Scenario, WaitMode};

/// The optimum of J over every assignment of waypoints to capable vehicles and every order,
/// by plain enumeration (no DP, no MILP). `None` when no assignment is feasible.
pub fn exhaustive_optimum(s: &Scenario) -> Option<f64> {
    let times = plan::geometry(s, None).map(|g| g.times).ok()?;
    let rows = plan::schedule::timing::rows(s).ok()?;
    let nv = s.vehicles.len();
    let nw = s.waypoints.len();
    let n_max = s.planner.n_max.unwrap_or(nw);
    let mut memo: HashMap<(usize, u64), Route> = HashMap::new();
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
                let route = memo
                    .entry((v, set))
                    .or_insert_with(|| best_order(&times, s, v, set))
                    .clone();
                if !route.2.is_finite() || s.planner.t_max.is_some_and(|tm| route.2 > tm) {
                    ok = false;
                    break;
                }
                finish.push(route);
            }
            if ok {
                if let Some(f) = earliest_finish(&finish, &rows, s.planner.wait) {
                    best = best.min(plan::objective(&f, s.planner.alpha));
                }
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

/// A vehicle's order, its arrival times without waiting, and its completion time.
type Route = (Vec<usize>, Vec<f64>, f64);

/// Fastest order for vehicle v over the waypoint set `set`, by trying every permutation.
fn best_order(times: &plan::Times, s: &Scenario, v: usize, set: u64) -> Route {
    let wps: Vec<usize> = (0..64).filter(|b| set & (1 << b) != 0).collect();
    if wps.is_empty() {
        return (Vec::new(), Vec::new(), 0.0);
    }
    let mut best = (Vec::new(), Vec::new(), f64::INFINITY);
    permute(&mut wps.clone(), 0, &mut |order| {
        let mut t = times.from_start(v, order[0]);
        let mut arrivals = vec![t];
        for w in order.windows(2) {
            t += times.between(v, w[0], w[1]);
            arrivals.push(t);
        }
        if s.planner.return_to_start {
            t += times.back(v, order[order.len() - 1]);
        }
        if t < best.2 {
            best = (order.to_vec(), arrivals, t);
        }
    });
    best
}

/// The earliest finish times of fixed routes under timing constraints, by plain relaxation on
/// arrival times (independent of the planner's longest-path schedule): while a constraint is
/// violated, make its later end arrive later; a start delay shifts the whole route, a loiter
/// only what follows it, and only as much as the route's travel times require. `None` when
/// waiting cannot satisfy them.
pub fn earliest_finish(
    routes: &[Route],
    rows: &[plan::schedule::timing::TimingRow],
    mode: WaitMode,
) -> Option<Vec<f64>> {
    use plan::schedule::timing::First;
    let mut arr: Vec<Vec<f64>> = routes.iter().map(|r| r.1.clone()).collect();
    let find = |w: usize| {
        routes
            .iter()
            .enumerate()
            .find_map(|(p, r)| r.0.iter().position(|&x| x == w).map(|k| (p, k)))
    };
    let push = |arr: &mut Vec<Vec<f64>>, (p, k): (usize, usize), by: f64| match mode {
        WaitMode::StartDelay => arr[p].iter_mut().for_each(|a| *a += by),
        WaitMode::Loiter => {
            arr[p][k] += by;
            for i in k + 1..arr[p].len() {
                let travel = routes[p].1[i] - routes[p].1[i - 1];
                arr[p][i] = arr[p][i].max(arr[p][i - 1] + travel);
            }
        }
    };
    // Like Bellman-Ford, a pass per arrival time (plus one) reaches the least solution when
    // there is one; still changing after that means the constraints cannot all hold.
    let passes = 2 + arr.iter().map(Vec::len).sum::<usize>();
    for _ in 0..passes {
        let mut changed = false;
        for r in rows {
            let b = find(r.then)?;
            let (ta, a) = match r.first {
                First::Waypoint(w) => {
                    let a = find(w)?;
                    (arr[a.0][a.1], Some(a))
                }
                First::At(t) => (t, None),
            };
            let tb = arr[b.0][b.1];
            if tb - ta < r.gap - 1e-9 {
                push(&mut arr, b, r.gap - (tb - ta));
                changed = true;
            } else if let Some(m) = r.max_gap.filter(|&m| tb - ta > m + 1e-9) {
                push(&mut arr, a?, tb - ta - m);
                changed = true;
            }
        }
        if !changed {
            return Some(
                routes
                    .iter()
                    .zip(&arr)
                    .map(|(r, a)| match a.last() {
                        None => 0.0,
                        Some(&last) => last + r.2 - r.1[r.1.len() - 1],
                    })
                    .collect(),
            );
        }
    }
    None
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
        // Time at the end of the path so far: the start delay, travel and the waits so far.
        let mut waited = vp.start_delay;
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
                let t = length / speed + waited;
                assert!(
                    (t - vp.arrivals[next]).abs() < 1e-6,
                    "arrival {t} vs {}",
                    vp.arrivals[next]
                );
                assert!(vp.loiter[next] >= 0.0);
                waited += vp.loiter[next];
                next += 1;
            }
        }
        assert_eq!(
            next,
            vp.waypoints.len(),
            "every waypoint is a vertex of the path, in order"
        );
        assert!((length / speed + waited - vp.finish_time).abs() < 1e-6);
        assert!((length / speed - vp.travel_time).abs() < 1e-6);
        if s.planner.wait == WaitMode::StartDelay {
            assert!(
                vp.loiter.iter().all(|&l| l == 0.0),
                "start_delay mode never loiters"
            );
        }
    }
    // Every timing constraint holds on the reported arrival times.
    let rows = plan::schedule::timing::rows(s).unwrap();
    let arrival = |w: usize| {
        p.vehicles
            .iter()
            .find_map(|vp| {
                vp.waypoints
                    .iter()
                    .position(|&x| x == w)
                    .map(|k| vp.arrivals[k])
            })
            .unwrap()
    };
    for r in &rows {
        let a = match r.first {
            plan::schedule::timing::First::Waypoint(w) => arrival(w),
            plan::schedule::timing::First::At(t) => t,
        };
        let d = arrival(r.then) - a;
        assert!(
            d >= r.gap - 1e-6,
            "{} is violated: {d} < {}",
            r.label,
            r.gap
        );
        if let Some(m) = r.max_gap {
            assert!(d <= m + 1e-6, "{} is violated: {d} > {m}", r.label);
        }
    }
    assert!(
        seen.iter().all(|&c| c == 1),
        "every waypoint exactly once: {seen:?}"
    );
    let finish: Vec<f64> = p.vehicles.iter().map(|v| v.finish_time).collect();
    assert!((plan::objective(&finish, s.planner.alpha) - p.objective).abs() < 1e-9);
}
