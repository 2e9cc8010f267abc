//! Replanning tiers in the bridge: what a change re-plans, and that every vehicle the tier
//! leaves alone keeps flying its mission without a single upload.

use super::operators::{e7, exclusion, flying};
use super::*;
use crate::geometry::Point;
use crate::mavlink::items::{fence_items, MissionItem, CMD_NAV_WAYPOINT};
use crate::mavlink::transfer::Outcome;
use crate::plan::replan::Tier;

/// The replans so far: (tier, vehicles whose missions changed).
fn replans(h: &Harness) -> Vec<(Tier, Vec<String>)> {
    h.events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Replan { tier, touched, .. } => Some((*tier, touched.clone())),
            _ => None,
        })
        .collect()
}

/// Vehicles an upload of `kind` was started for, from event `since` on.
fn uploads_since(h: &Harness, since: usize, kind: &str) -> Vec<String> {
    h.events[since..]
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Pipeline {
                vehicle,
                event: PipelineEvent::UploadStarted { kind: k, .. },
            } if k.as_str() == kind => Some(vehicle.clone()),
            _ => None,
        })
        .collect()
}

/// Distance from p to the segment ab.
fn to_segment(p: Point, a: Point, b: Point) -> f64 {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let len2 = dx * dx + dy * dy;
    let t = if len2 == 0.0 {
        0.0
    } else {
        (((p.x - a.x) * dx + (p.y - a.y) * dy) / len2).clamp(0.0, 1.0)
    };
    ((p.x - a.x - t * dx).powi(2) + (p.y - a.y - t * dy).powi(2)).sqrt()
}

#[test]
fn a_new_target_by_local_repair_goes_to_one_vehicle_and_no_other_is_re_uploaded() {
    let mut h = flying("replan = \"local\"", "");
    let mark = h.events.len();
    let (la, lo) = e7(200.0, 60.0);
    let wp = vec![MissionItem::global(0, CMD_NAV_WAYPOINT, la, lo, 20.0)];
    let r = h.operator_upload(250, MissionKind::Mission, wp);
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    assert!(
        h.run_until(60.0, |h| h.count("replan") >= 1),
        "{:#?}",
        h.names()
    );
    let (tier, touched) = replans(&h).remove(0);
    assert_eq!(tier, Tier::Local);
    assert_eq!(touched.len(), 1, "{:#?}", h.names());
    let host = &touched[0];
    let new_target = h.bridge.targets.iter().last().unwrap().waypoint.id.clone();
    assert!(
        h.last_plan()
            .iter()
            .any(|(v, ts)| v == host && ts.contains(&new_target)),
        "{:?}",
        h.last_plan()
    );
    assert!(
        h.run_until(200.0, |h| h.count("all_targets_visited") == 1),
        "{:#?}",
        h.names()
    );
    assert_eq!(uploads_since(&h, mark, "mission"), vec![host.clone()]);
    assert_all_visited_once(&h, None);
    // Every job after the start-up plan reused the last plan's geometry.
    assert!(h.jobs.0 >= 2 && h.jobs.1 == h.jobs.0 - 1, "{:?}", h.jobs);
}

#[test]
fn a_fence_across_one_route_re_plans_that_vehicle_only_and_re_uploads_nothing_else() {
    let mut h = flying("replan = \"subteam\"", "");
    // A leg far ahead on some vehicle's route that no other route comes near.
    let pos = |id: &str| {
        let t = h
            .bridge
            .targets
            .iter()
            .find(|t| t.waypoint.id == id)
            .unwrap();
        t.waypoint.pos
    };
    let plan = h.last_plan();
    let legs = |v: &(String, Vec<String>)| -> Vec<(Point, Point)> {
        let k: usize = v.0.trim_start_matches("uav").parse().unwrap();
        let h0 = LocalFrame::new(ORIGIN).to_enu(home(k - 1));
        let mut points = vec![Point::new(h0.x, h0.y)];
        points.extend(v.1.iter().map(|t| pos(t)));
        points.windows(2).map(|w| (w[0], w[1])).collect()
    };
    let (vehicle, mid) = plan
        .iter()
        .filter(|v| v.1.len() >= 2)
        .find_map(|v| {
            let (a, b) = *legs(v).last()?;
            let mid = Point::new((a.x + b.x) / 2.0, (a.y + b.y) / 2.0);
            let clear = plan
                .iter()
                .filter(|o| o.0 != v.0)
                .flat_map(legs)
                .all(|(p, q)| to_segment(mid, p, q) > 25.0);
            clear.then(|| (v.0.clone(), mid))
        })
        .expect("a leg no other route comes near");
    let mark = h.events.len();
    let square = [
        (mid.x - 3.0, mid.y - 3.0),
        (mid.x + 3.0, mid.y - 3.0),
        (mid.x + 3.0, mid.y + 3.0),
        (mid.x - 3.0, mid.y + 3.0),
    ];
    let r = h.operator_upload(250, MissionKind::Fence, fence_items(&[exclusion(&square)]));
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    assert!(
        h.run_until(60.0, |h| h.count("replan") >= 1),
        "{:#?}",
        h.names()
    );
    assert_eq!(replans(&h), vec![(Tier::SubTeam, vec![vehicle.clone()])]);
    assert!(
        h.run_until(200.0, |h| h.count("all_targets_visited") == 1),
        "{:#?}",
        h.names()
    );
    assert_eq!(uploads_since(&h, mark, "mission"), vec![vehicle.clone()]);
    assert_eq!(uploads_since(&h, mark, "fence"), vec![vehicle]);
    assert_all_visited_once(&h, None);
}

#[test]
fn a_lost_vehicle_s_targets_are_all_re_inserted_by_local_repair() {
    // None withheld: every target of uav1 is handed on at once.
    let mut h = flying("replan = \"local\"\nwithhold_s = 0.0", "");
    assert!(h.run_until(60.0, |h| h.count("target_reached") >= 1));
    h.slots[0].silent = true;
    assert!(
        h.run_until(90.0, |h| h.count("replan") >= 1),
        "{:#?}",
        h.names()
    );
    let (tier, touched) = replans(&h).remove(0);
    assert_eq!(tier, Tier::Local);
    assert!(!touched.contains(&"uav1".to_string()));
    let orphans = h
        .events
        .iter()
        .find_map(|e| match &e.kind {
            EventKind::VehicleLost {
                vehicle, unvisited, ..
            } if vehicle == "uav1" => Some(unvisited.clone()),
            _ => None,
        })
        .unwrap();
    let plan = h.last_plan();
    for t in &orphans {
        assert!(
            plan.iter().any(|(v, ts)| v != "uav1" && ts.contains(t)),
            "{t} re-inserted: {plan:?}"
        );
    }
    assert!(
        h.run_until(300.0, |h| h.count("all_targets_visited") == 1),
        "{:#?}",
        h.names()
    );
    assert_all_visited_once(&h, Some("uav1"));
}

#[test]
fn a_fence_too_big_for_the_replan_budget_is_refused_before_it_is_run() {
    use crate::mavlink::dialect::MavMissionResult;
    let mut h = flying("replan_budget_s = 0.01", "");
    let zones = h.bridge.all_zones().len();
    // A 200-vertex star far from the fleet: within max_fence_vertices, too big for 10 ms.
    let star: Vec<(f64, f64)> = (0..200)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 200.0;
            let r = if i % 2 == 0 { 60.0 } else { 45.0 };
            (600.0 + r * a.cos(), 600.0 + r * a.sin())
        })
        .collect();
    let r = h.operator_upload(250, MissionKind::Fence, fence_items(&[exclusion(&star)]));
    let code = r.as_ref().err().and_then(|e| e.denial());
    assert_eq!(
        code,
        Some(MavMissionResult::MAV_MISSION_NO_SPACE as u8),
        "{r:?}"
    );
    assert!(h.events.iter().any(|e| matches!(&e.kind,
        EventKind::OperatorRefused { reason, .. } if reason.contains("replan_budget_s"))));
    assert_eq!(h.bridge.all_zones().len(), zones, "nothing changed");
    assert_eq!(h.count("replan"), 0);
    // A small fence fits the same budget.
    let square = [
        (600.0, 600.0),
        (610.0, 600.0),
        (610.0, 610.0),
        (600.0, 610.0),
    ];
    let r = h.operator_upload(250, MissionKind::Fence, fence_items(&[exclusion(&square)]));
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
}

#[test]
fn a_grounded_vehicle_without_targets_is_not_sent_its_identical_mission_again() {
    // Four vehicles, two targets in front of uav1 and uav2: uav3 and uav4 get none, only their
    // finish. uav1 is lost; its target goes to a neighbour, and the idle ones, whose missions
    // the replan leaves as they were, must not be uploaded again (issue 26: 132 of them were,
    // in both replans of a 200-vehicle fleet).
    let text = fleet(4, &[(100.0, 0.0), (100.0, 40.0)], "withhold_s = 0.0", "");
    let mut h = Harness::new(&text, Flavour::Generic, 4);
    assert!(h.run_until(60.0, |h| h.count("mission_started") >= 2));
    let plan = h.last_plan();
    let idle: Vec<String> = plan
        .iter()
        .filter(|(_, ts)| ts.is_empty())
        .map(|(v, _)| v.clone())
        .collect();
    assert!(!idle.is_empty(), "some vehicle has no target: {plan:?}");
    let first = uploads_since(&h, 0, "mission");
    for v in &idle {
        assert_eq!(
            first.iter().filter(|u| *u == v).count(),
            1,
            "{v}: its one finish"
        );
    }
    let working = plan
        .iter()
        .find(|(_, ts)| !ts.is_empty())
        .unwrap()
        .0
        .clone();
    let k: usize = working.trim_start_matches("uav").parse().unwrap();
    let since = h.events.len();
    h.slots[k - 1].silent = true;
    assert!(
        h.run_until(120.0, |h| h.count("all_targets_visited") == 1),
        "{:#?}",
        h.names()
    );
    let after = h.last_plan();
    let again = uploads_since(&h, since, "mission");
    assert!(
        !again.is_empty(),
        "the lost vehicle's target was handed on: {after:?}"
    );
    for v in idle
        .iter()
        .filter(|v| after.iter().any(|(w, ts)| w == *v && ts.is_empty()))
    {
        assert!(
            !again.contains(v),
            "{v} was sent its identical mission again: {again:?}"
        );
    }
    // The replan's `vehicles_touched` names exactly the vehicles sent a mission.
    let touched: Vec<String> = replans(&h).into_iter().flat_map(|(_, t)| t).collect();
    let mut sent = again.clone();
    sent.sort();
    sent.dedup();
    let mut named = touched.clone();
    named.sort();
    named.dedup();
    assert_eq!(named, sent, "touched {touched:?}, uploads {again:?}");
    assert_all_visited_once(&h, Some(&working));
}

#[test]
fn a_target_a_fence_blocks_is_reported_once_by_a_replan_and_its_improvement() {
    let mut h = flying("", "");
    let mark = h.events.len();
    // t6 at (120, 140) falls inside this square: it waits for a fence that frees it.
    let square = [
        (110.0, 130.0),
        (130.0, 130.0),
        (130.0, 150.0),
        (110.0, 150.0),
    ];
    let r = h.operator_upload(250, MissionKind::Fence, fence_items(&[exclusion(&square)]));
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    let improved = |h: &Harness| {
        h.events[mark..].iter().any(|e| {
            matches!(
                &e.kind,
                EventKind::Replan {
                    trigger: Trigger::Improved,
                    ..
                }
            )
        })
    };
    assert!(h.run_until(60.0, improved), "{:#?}", h.names());
    let blocked: Vec<&Event> = h.events[mark..]
        .iter()
        .filter(|e| e.kind.name() == "target_blocked")
        .collect();
    assert_eq!(blocked.len(), 1, "{:#?}", h.names());
    assert!(blocked[0].to_string().contains("t6"), "{}", blocked[0]);
}
