//! The detailed stage: trajectories that respect each vehicle's dynamics and every zone's
//! margin, timing met with detailed times, conflicts found and resolved, loop A. Every check
//! here is recomputed from the trajectory samples, not read from the planner's own verdicts.

use std::path::Path;

use mavfleet::geometry::Point;
use mavfleet::io::scenario_file::{self, Placed, Source};
use mavfleet::plan::{self, CostMethod, Method, Plan, PlanOptions};
use mavfleet::scenario::{Deconfliction, Scenario};

use crate::support::{dist_to_segment, strictly_inside};

const MILP: PlanOptions = PlanOptions {
    method: Method::Exact,
    costs: CostMethod::Dp,
};

fn config(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(name);
    scenario_file::place::<Placed>(Source::file(&path))
        .map(|p| p.scenario)
        .unwrap_or_else(|e| panic!("{e}"))
}

fn parse(text: &str) -> Scenario {
    scenario_file::place::<Placed>(Source::text(text, Path::new("test.toml")))
        .map(|p| p.scenario)
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Distance from `p` to the polygon (0 when strictly inside).
fn clearance(poly: &[Point], p: Point) -> f64 {
    if strictly_inside(poly, p, 0.0) {
        return 0.0;
    }
    (0..poly.len())
        .map(|i| dist_to_segment(p, poly[i], poly[(i + 1) % poly.len()]))
        .fold(f64::INFINITY, f64::min)
}

/// Dynamics, waypoints, zones and timing of every detailed trajectory of `p`.
fn check_detail(s: &Scenario, p: &Plan) {
    let d = p.detail.as_ref().expect("the detailed stage ran");
    for (v, vp) in p.vehicles.iter().enumerate() {
        let Some(vd) = &d.vehicles[v] else {
            assert!(vp.waypoints.is_empty());
            continue;
        };
        let id = &s.vehicles[v].id;
        assert!(vd.feasible, "{id}: {:?}", vd.failure);
        let t = &vd.trajectory;
        let (speed, accel) = (s.vehicles[v].speed, s.vehicles[v].dynamics.max_accel);
        assert_eq!(t.positions[0], s.vehicles[v].start);
        for v in &t.velocities {
            assert!(v.norm() <= speed * (1.0 + 1e-6), "{id}: speed {}", v.norm());
        }
        for w in t.velocities.windows(2) {
            let a = (w[1] - w[0]).norm() / t.dt;
            assert!(a <= accel * (1.0 + 1e-6) + 1e-9, "{id}: acceleration {a}");
        }
        for (k, &w) in vp.waypoints.iter().enumerate() {
            let at = t.positions[t.stop_steps[k]];
            assert!(at.dist(s.waypoints[w].pos) < 1e-6, "{id} misses a waypoint");
        }
        // Samples and the chords between them keep the clearance margin (to solver tolerance).
        for w in t.positions.windows(2) {
            for q in [w[0], w[0].lerp(w[1], 0.5)] {
                for z in &s.zones {
                    let c = clearance(z.polygon.vertices(), q);
                    assert!(
                        c >= s.planner.margin - 1e-5,
                        "{id} comes within {c} of zone {} at {q:?}",
                        z.id
                    );
                }
            }
        }
        // No trajectory beats the shortest path at full speed.
        assert!(vd.travel_time >= vp.travel_time - 1e-6, "{id}");
        let waits: f64 = vd.loiter.iter().sum();
        assert!((vd.finish_time - (vd.start_delay + vd.travel_time + waits)).abs() < 1e-6);
    }
    // Timing constraints hold on the detailed arrival times.
    let arrival = |w: usize| {
        p.vehicles
            .iter()
            .enumerate()
            .find_map(|(v, vp)| {
                let k = vp.waypoints.iter().position(|&x| x == w)?;
                Some(d.vehicles[v].as_ref()?.arrivals[k])
            })
            .unwrap()
    };
    for r in plan::schedule::timing::rows(s).unwrap() {
        let a = match r.first {
            plan::schedule::timing::First::Waypoint(w) => arrival(w),
            plan::schedule::timing::First::At(t) => t,
        };
        let gap = arrival(r.then) - a;
        assert!(gap >= r.gap - 1e-6, "{}: {gap}", r.label);
        assert!(r.max_gap.is_none_or(|m| gap <= m + 1e-6), "{}", r.label);
    }
}

/// Position of vehicle v at absolute time t, rebuilt from its samples, start delay and waits.
fn position(p: &Plan, v: usize, t: f64) -> Point {
    let vd = p.detail.as_ref().unwrap().vehicles[v].as_ref().unwrap();
    let tr = &vd.trajectory;
    let mut tau = t - vd.start_delay;
    for (k, &wait) in vd.loiter.iter().enumerate() {
        let arrive = tr.stop_steps[k] as f64 * tr.dt;
        if tau > arrive {
            tau = (tau - wait).max(arrive);
        }
    }
    let x = (tau.max(0.0) / tr.dt).min((tr.positions.len() - 1) as f64);
    let k = (x.floor() as usize).min(tr.positions.len() - 2);
    tr.positions[k].lerp(tr.positions[k + 1], x - k as f64)
}

/// The smallest 3-D distance between vehicles a and b over their common flight, sampled finely.
fn closest_approach(p: &Plan, a: usize, b: usize) -> f64 {
    let d = p.detail.as_ref().unwrap();
    let (va, vb) = (
        d.vehicles[a].as_ref().unwrap(),
        d.vehicles[b].as_ref().unwrap(),
    );
    let end = va.finish_time.min(vb.finish_time);
    let dz = va.altitude_offset - vb.altitude_offset;
    (0..=4000)
        .map(|k| {
            let t = end * k as f64 / 4000.0;
            (position(p, a, t).dist(position(p, b, t)).powi(2) + dz * dz).sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn every_shipped_scenario_gets_dynamically_feasible_trajectories() {
    for name in [
        "basic_3x4.toml",
        "heterogeneous_3x4.toml",
        "timing_3x4.toml",
        "paper_6x12.toml",
        "crossing_2x2.toml",
    ] {
        let s = config(name);
        let p = plan::plan(&s, plan::Request::new(MILP)).unwrap();
        check_detail(&s, &p);
        let d = p.detail.as_ref().unwrap();
        assert!(d.conflicts.is_empty(), "{name}: {:?}", d.conflicts);
        assert!(
            d.mission_time >= p.mission_time - 1e-6,
            "{name}: detailed times are never shorter"
        );
    }
}

#[test]
fn crossing_paths_are_found_and_separated_by_a_delay_or_by_altitude() {
    let mut s = config("crossing_2x2.toml");
    let sep = s.planner.detail.as_ref().unwrap().separation.unwrap();

    s.planner.detail.as_mut().unwrap().deconfliction = Deconfliction::None;
    let raw = plan::plan(&s, plan::Request::new(MILP)).unwrap();
    let d = raw.detail.as_ref().unwrap();
    assert_eq!(d.conflicts_found.len(), 1, "{:?}", d.conflicts_found);
    assert_eq!(d.conflicts, d.conflicts_found, "reported, not resolved");
    let c = &d.conflicts[0];
    assert!(closest_approach(&raw, 0, 1) < sep);
    assert!(
        c.position.dist(Point::new(10.0, 10.0)) < 3.0,
        "they meet mid-field: {c:?}"
    );

    s.planner.detail.as_mut().unwrap().deconfliction = Deconfliction::Delay;
    let delayed = plan::plan(&s, plan::Request::new(MILP)).unwrap();
    check_detail(&s, &delayed);
    let d = delayed.detail.as_ref().unwrap();
    assert!(d.conflicts.is_empty());
    assert!(closest_approach(&delayed, 0, 1) >= sep - 1e-3);
    let delays: Vec<f64> = d
        .vehicles
        .iter()
        .map(|v| v.as_ref().unwrap().start_delay)
        .collect();
    assert!(delays.iter().any(|&x| x > 0.0), "{delays:?}");
    assert!(d.cost_increase > 0.0, "a delay costs time");

    // Redesigned: one vehicle re-plans its trajectory to yield; nobody's start moves.
    s.planner.detail.as_mut().unwrap().deconfliction = Deconfliction::Redesign;
    let redesigned = plan::plan(&s, plan::Request::new(MILP)).unwrap();
    check_detail(&s, &redesigned);
    let d = redesigned.detail.as_ref().unwrap();
    assert!(d.conflicts.is_empty() && d.conflicts_found.len() == 1);
    assert!(closest_approach(&redesigned, 0, 1) >= sep - 1e-3);
    let vs: Vec<_> = d.vehicles.iter().map(|v| v.as_ref().unwrap()).collect();
    assert!(vs.iter().all(|v| v.start_delay == 0.0), "no start moved");
    let raw_d = raw.detail.as_ref().unwrap();
    let slower = (0..2)
        .filter(|&v| vs[v].travel_time > raw_d.vehicles[v].as_ref().unwrap().travel_time + 1e-6)
        .count();
    assert_eq!(slower, 1, "exactly one vehicle yields");

    s.planner.detail.as_mut().unwrap().deconfliction = Deconfliction::Altitude;
    let layered = plan::plan(&s, plan::Request::new(MILP)).unwrap();
    let d = layered.detail.as_ref().unwrap();
    assert!(d.conflicts.is_empty());
    let z: Vec<f64> = d
        .vehicles
        .iter()
        .map(|v| v.as_ref().unwrap().altitude_offset)
        .collect();
    assert!((z[0] - z[1]).abs() >= sep, "{z:?}");
    assert_eq!(d.cost_increase, 0.0);
    assert!(closest_approach(&layered, 0, 1) >= sep - 1e-9);
}

#[test]
fn a_fixed_wing_turns_no_tighter_than_its_radius_around_a_zone() {
    let s = parse(
        r#"
[planner]
alpha = 0.1
margin = 1.0
[[vehicle]]
id = "plane"
start = [0.0, 0.0]
speed = 4.0
max_accel = 3.0
min_turn_radius = 5.0
[[waypoint]]
id = "w1"
pos = [40.0, 0.0]
[[waypoint]]
id = "w2"
pos = [40.0, 40.0]
[[nfz]]
id = "z1"
rect = [15.0, -10.0, 25.0, 10.0]
"#,
    );
    let p = plan::plan(&s, plan::Request::new(MILP)).unwrap();
    check_detail(&s, &p);
    let t = &p.detail.as_ref().unwrap().vehicles[0]
        .as_ref()
        .unwrap()
        .trajectory;
    for k in 0..t.velocities.len() - 1 {
        let v = t.velocities[k];
        let a = (t.velocities[k + 1] - v) * (1.0 / t.dt);
        assert!(v.norm() > 0.0, "a fixed-wing never hovers");
        let curvature = v.cross(a).abs() / v.norm().powi(3);
        assert!(
            curvature <= 1.0 / 5.0 + 1e-6,
            "turn radius {}",
            1.0 / curvature
        );
    }
}

#[test]
fn loop_a_replaces_an_allocation_whose_detailed_time_is_far_off() {
    // By straight lines uav1 should take both waypoints (a right-angle turn at w1); with
    // 0.1 m/s² that turn costs far more than the estimate, and giving w2 to uav2 is better.
    let text = r#"
[planner]
alpha = 0.1
replan_candidates = 3
[[vehicle]]
id = "uav1"
start = [0.0, 0.0]
speed = 1.0
max_accel = 0.1
[[vehicle]]
id = "uav2"
start = [10.0, 14.5]
speed = 1.0
max_accel = 0.1
[[waypoint]]
id = "w1"
pos = [10.0, 0.0]
[[waypoint]]
id = "w2"
pos = [10.0, 2.0]
"#;
    let s = parse(text);
    let p = plan::plan(&s, plan::Request::new(MILP)).unwrap();
    check_detail(&s, &p);
    let d = p.detail.as_ref().unwrap();
    let a = d.loop_a.as_ref().expect("loop A ran");
    assert!(a.candidates >= 2);
    assert!(a.chosen > 0, "a later allocation won: {a:?}");
    assert!(a.improvement.is_some_and(|x| x > 0.0));
    assert_eq!(p.vehicles[1].waypoints, vec![1], "uav2 takes w2");

    // Without loop A (tolerance above any deviation) the estimate's optimum is kept.
    let s = parse(&text.replace(
        "replan_candidates = 3",
        "replan_candidates = 3\nreplan_tolerance = 100.0",
    ));
    let q = plan::plan(&s, plan::Request::new(MILP)).unwrap();
    assert!(q.detail.as_ref().unwrap().loop_a.is_none());
    assert_eq!(q.vehicles[0].waypoints.len(), 2);
    assert!(q.detail.as_ref().unwrap().objective > d.objective);
}

#[test]
fn an_allocation_whose_detailed_times_break_a_window_gives_way_to_the_next() {
    // By straight lines uav1 serves a then b, 5.1 apart, inside the 5..5.2 window; flown, the
    // right-angle turn at a takes longer than 5.2, and start delays cannot shorten it, so loop
    // A takes the next allocation (uav2 serves b, its start delayed to fit the window).
    let text = r#"
[planner]
alpha = 0.1
wait = "start_delay"
[[vehicle]]
id = "uav1"
start = [0.0, 0.0]
speed = 1.0
[[vehicle]]
id = "uav2"
start = [10.0, 20.0]
speed = 1.0
[[waypoint]]
id = "a"
pos = [10.0, 0.0]
[[waypoint]]
id = "b"
pos = [10.0, 5.1]
[[timing]]
first = "a"
then = "b"
gap = 5.0
max_gap = 5.2
"#;
    let s = parse(text);
    let p = plan::plan(&s, plan::Request::new(MILP)).unwrap();
    check_detail(&s, &p);
    let d = p.detail.as_ref().unwrap();
    let a = d.loop_a.as_ref().expect("loop A ran");
    assert!(a.chosen > 0 && a.improvement.is_none(), "{a:?}");
    assert_eq!(p.vehicles[1].waypoints, vec![1], "uav2 takes b");
    // Without a second vehicle no allocation has a detailed plan: a named timing error.
    let single = text.replace(
        "[[vehicle]]\nid = \"uav2\"\nstart = [10.0, 20.0]\nspeed = 1.0\n",
        "",
    );
    match plan::plan(&parse(&single), plan::Request::new(MILP)) {
        Err(plan::PlanError::TimingInfeasible { constraints, .. }) => {
            assert_eq!(constraints, vec!["timing 1 (a -> b)".to_owned()])
        }
        other => panic!("{other:?}"),
    }
}
