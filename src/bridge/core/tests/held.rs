//! Progress credited to the mission each vehicle holds, against the vehicles' own flights
//! (`passes`: how often a target was really flown over): a reach of the old mission while the
//! new one cannot be uploaded, a vehicle whose GCS failsafe took it off its mission (declared
//! lost and back, or never lost), and a bridge resumed while a vehicle flew an older mission
//! than the journal's latest.
#![cfg(test)]

use super::operators::{e7, exclusion};
use super::resume::assert_each_flown_once;
use super::*;
use crate::bridge::events::Release;
use crate::bridge::pipeline::PipelineEvent;
use crate::geometry::Point;
use crate::mavlink::autopilot::ardupilot_mode;
use crate::mavlink::items::{fence_items, MissionItem, CMD_NAV_WAYPOINT};
use crate::mavlink::transfer::Outcome;
use crate::sim::{GcsFailsafe, GcsFailsafeAction};

/// Vehicle v's position in the fleet's local frame.
fn position(h: &Harness, v: usize) -> Point {
    let g = LocalFrame::new(h.slots[v].cfg.home).to_geodetic(h.sim(v).position_enu());
    let p = LocalFrame::new(ORIGIN).to_enu(LatLonAlt::new(g.lat_deg, g.lon_deg, ORIGIN.alt_m));
    Point::new(p.x, p.y)
}

/// The first target of vehicle v's mission not visited yet, and how far v is from it.
fn next_target(h: &Harness, v: usize) -> Option<(usize, f64)> {
    let t = *h.bridge.vehicles[v]
        .tasking
        .assigned()
        .iter()
        .find(|&&t| h.bridge.targets[t].visited.is_none())?;
    let (p, q) = (position(h, v), h.bridge.targets[t].waypoint.pos);
    Some((t, ((p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sqrt()))
}

/// Vehicle v started and within `m` metres of its next target: that target.
fn approaching(h: &mut Harness, v: usize, m: f64) -> usize {
    let near = |h: &Harness| {
        h.bridge.vehicles[v].pipeline.is_flying() && next_target(h, v).is_some_and(|(_, d)| d < m)
    };
    assert!(h.run_until(120.0, near), "{:#?}", h.names());
    next_target(h, v).map(|(t, _)| t).unwrap()
}

/// A new target 15 m from target t, and a replan for it (local repair puts it next to t).
fn add_target_beside(h: &mut Harness, t: usize) {
    let p = h.bridge.targets[t].waypoint.pos;
    h.bridge.targets.add(crate::scenario::Waypoint {
        id: "t9".into(),
        pos: Point::new(p.x + 15.0, p.y + 15.0),
        kind: None,
    });
    h.bridge.replan_due.ask(Trigger::TargetsReceived, h.now);
}

fn replanned_by(h: &Harness, by: impl Fn(&Trigger) -> bool) -> bool {
    h.events
        .iter()
        .any(|e| matches!(&e.kind, EventKind::Replan { trigger, .. } if by(trigger)))
}

#[test]
fn a_target_reached_under_the_old_mission_while_the_new_one_is_pending_is_not_flown_again() {
    let text = fleet(2, &spread_targets(), "replan = \"local\"", "");
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    let t = approaching(&mut h, 0, 30.0);
    // uav1 hears nothing for 6 s: the replan's new mission for it (with t) cannot be uploaded
    // while it flies over t with its old one.
    h.slots[0].deaf = true;
    add_target_beside(&mut h, t);
    let deaf_until = h.now + Duration::from_secs(6);
    assert!(h.run_until(120.0, |h| h.now >= deaf_until));
    assert!(h.bridge.vehicles[0].progress.held().is_some());
    let by = h.bridge.targets[t].visited.clone();
    assert_eq!(
        by.map(|(v, _)| v),
        Some("uav1".into()),
        "credited to the old mission: {:#?}",
        h.names()
    );
    assert!(replanned_by(
        &h,
        |t| matches!(t, Trigger::StaleMission(v) if v == "uav1")
    ));
    h.slots[0].deaf = false;
    assert!(
        h.run_until(200.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    assert_each_flown_once(&h);
}

fn with_failsafe(h: &mut Harness) {
    for s in &mut h.slots {
        s.cfg.gcs_failsafe = GcsFailsafe::enabled(GcsFailsafeAction::Rtl, 2.0, 245).unwrap();
    }
}

/// Two vehicles, two targets each on their own side, 400 m apart.
fn two_sides() -> Vec<(f64, f64)> {
    vec![
        (100.0, -100.0),
        (150.0, -100.0),
        (100.0, 300.0),
        (150.0, 300.0),
    ]
}

/// The targets of vehicle v's `vehicle_lost` events that it withheld.
fn withheld_at_loss(h: &Harness, v: &str) -> Vec<String> {
    h.events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::VehicleLost {
                vehicle, withheld, ..
            } if vehicle == v => Some(withheld.clone()),
            _ => None,
        })
        .flatten()
        .collect()
}

/// Whether target t was in some vehicle's share of the latest plan.
fn planned(h: &Harness, t: usize) -> bool {
    let id = &h.bridge.targets[t].waypoint.id;
    h.last_plan().iter().any(|(_, ts)| ts.contains(id))
}

#[test]
fn a_lost_vehicle_heard_again_is_credited_what_it_reached_while_silent() {
    let text = fleet(
        2,
        &two_sides(),
        "withhold_s = 90.0\nwithhold_until = \"heard\"",
        "",
    );
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    with_failsafe(&mut h);
    let t = approaching(&mut h, 0, 10.0);
    // Silent for 60 s: uav1 reaches t unheard, its failsafe sends it home at 2 s, the bridge
    // calls it lost at 3 s. t is within its unheard reach (5 s at 10 m/s), so it is withheld:
    // handed to uav2, 400 m away, it would be flown again before uav1 is heard.
    h.slots[0].silent = true;
    assert!(
        h.run_until(120.0, |h| h.count("replan") >= 1
            && h.count("vehicle_lost") == 1),
        "{:#?}",
        h.names()
    );
    let id = h.bridge.targets[t].waypoint.id.clone();
    assert_eq!(withheld_at_loss(&h, "uav1"), vec![id.clone()]);
    assert!(!planned(&h, t), "{:#?}", h.names());
    let silent_until = h.now + Duration::from_secs(57);
    assert!(h.run_until(120.0, |h| h.now >= silent_until));
    assert_eq!(h.sim(0).mode(), ardupilot_mode::RTL, "the failsafe's RTL");
    assert!(h.bridge.targets[t].visited.is_none());
    h.slots[0].silent = false;
    assert!(
        h.run_until(300.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let by = h.bridge.targets[t].visited.clone().map(|(v, _)| v);
    assert_eq!(by, Some("uav1".into()), "{:#?}", h.names());
    let released = h.events.iter().any(|e| {
        matches!(&e.kind, EventKind::WithheldReleased { vehicle, reason: Release::Heard, .. }
            if vehicle == "uav1")
    });
    assert!(released, "{:#?}", h.names());
    assert_each_flown_once(&h);
}

#[test]
fn a_lost_vehicle_not_heard_within_withhold_s_has_its_withheld_targets_planned() {
    let text = fleet(
        2,
        &two_sides(),
        "withhold_s = 10.0\nwithhold_until = \"heard\"",
        "",
    );
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    with_failsafe(&mut h);
    let t = approaching(&mut h, 0, 20.0);
    // uav1 is never heard again: t waits 10 s for it, then goes to uav2 (it may be flown
    // twice, as uav1 may have reached it; it is never dropped).
    h.slots[0].silent = true;
    assert!(
        h.run_until(120.0, |h| h.count("vehicle_lost") == 1),
        "{:#?}",
        h.names()
    );
    let id = h.bridge.targets[t].waypoint.id.clone();
    assert!(withheld_at_loss(&h, "uav1").contains(&id));
    assert!(
        h.run_until(120.0, |h| h.count("withheld_released") == 1),
        "{:#?}",
        h.names()
    );
    let expired = h.events.iter().any(|e| {
        matches!(&e.kind, EventKind::WithheldReleased { reason: Release::Expired, targets, .. }
            if targets.contains(&id))
    });
    assert!(expired, "{:#?}", h.names());
    assert!(
        h.run_until(300.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let by = h.bridge.targets[t].visited.clone().map(|(v, _)| v);
    assert_eq!(by, Some("uav2".into()), "{:#?}", h.names());
    assert!(replanned_by(
        &h,
        |t| matches!(t, Trigger::WithholdExpired(v) if v == "uav1")
    ));
}

#[test]
fn a_vehicle_its_failsafe_took_off_its_mission_is_replanned_without_being_lost() {
    let text = fleet(2, &two_sides(), "", "");
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    with_failsafe(&mut h);
    approaching(&mut h, 0, 60.0);
    // 2.5 s without the bridge's heartbeats: uav1 returns home; the bridge still hears it.
    h.slots[0].deaf = true;
    let until = h.now + Duration::from_millis(2500);
    assert!(h.run_until(120.0, |h| h.now >= until));
    h.slots[0].deaf = false;
    assert!(
        h.run_until(300.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    assert_eq!(h.count("vehicle_lost"), 0, "{:#?}", h.names());
    assert!(h.count("vehicle_left_mission") >= 1, "{:#?}", h.names());
    assert!(replanned_by(
        &h,
        |t| matches!(t, Trigger::LeftMission(v) if v == "uav1")
    ));
    assert_each_flown_once(&h);
}

#[test]
fn a_vehicle_found_flying_an_older_mission_after_a_crash_is_credited_what_it_flew_of_it() {
    let extra = "replan = \"local\"\noperators = [250]";
    let text = fleet(2, &spread_targets(), extra, "");
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    h.bridge.enable_journal();
    let t = approaching(&mut h, 0, 60.0);
    // An operator's target beside t gives uav1 a new mission it never hears of; the bridge
    // dies during its upload.
    h.slots[0].deaf = true;
    let p = h.bridge.targets[t].waypoint.pos;
    let (la, lo) = e7(p.x + 15.0, p.y + 15.0);
    let wp = vec![MissionItem::global(0, CMD_NAV_WAYPOINT, la, lo, 20.0)];
    let r = h.operator_upload(250, MissionKind::Mission, wp);
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    assert!(h.run_until(120.0, |h| h.count("replan") >= 1));
    assert!(
        h.bridge.vehicles[0].tasking.mission_no()
            > h.bridge.vehicles[0].progress.held().unwrap().no,
        "uav1 was given a new mission: {:#?}",
        h.names()
    );
    h.crash_for(10.0);
    h.slots[0].deaf = false;
    let resumed = h.resume(&text);
    assert!(
        h.run_until(400.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let verdict = h.events[resumed..].iter().find_map(|e| match &e.kind {
        EventKind::VehicleResumed {
            vehicle,
            adopted,
            counted,
            reason,
            ..
        } if vehicle == "uav1" => Some((*adopted, counted.clone(), reason.clone())),
        _ => None,
    });
    let (adopted, counted, reason) = verdict.expect("uav1 was judged");
    assert!(!adopted && reason.contains("older mission"), "{reason}");
    assert!(!counted.is_empty(), "{:#?}", h.names());
    assert_each_flown_once(&h);
}

/// Corrupts uav1's stored missions while set (their read-back fails, so uploads are retried).
static CORRUPT_UAV1: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

#[test]
fn a_vehicle_whose_new_mission_drops_the_target_it_flies_to_holds_until_it_is_started() {
    use std::sync::atomic::Ordering;
    let extra = "operators = [250]\nattempts = 20\nbackoff_s = 0.2";
    let text = fleet(2, &spread_targets(), extra, "");
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    h.tamper = Some(|k, sim| {
        if k == 0 && CORRUPT_UAV1.load(Ordering::Relaxed) {
            if let Some(it) = sim
                .stored_mut(MissionKind::Mission)
                .and_then(|m| m.get_mut(1))
            {
                it.z += 5.0;
            }
        }
    });
    let t = approaching(&mut h, 0, 40.0);
    // A zone around t: uav1's new mission leaves it out, but cannot be uploaded for 4 s.
    CORRUPT_UAV1.store(true, Ordering::Relaxed);
    let p = h.bridge.targets[t].waypoint.pos;
    let zone = exclusion(&[
        (p.x - 8.0, p.y - 8.0),
        (p.x + 8.0, p.y - 8.0),
        (p.x + 8.0, p.y + 8.0),
        (p.x - 8.0, p.y + 8.0),
    ]);
    let r = h.operator_upload(250, MissionKind::Fence, fence_items(&[zone]));
    assert!(matches!(r, Ok(Outcome::Accepted { .. })), "{r:?}");
    let (mark, until) = (h.events.len(), h.now + Duration::from_secs(4));
    let mut closest = f64::INFINITY;
    while h.now < until {
        h.step();
        let q = position(&h, 0);
        closest = closest.min(((q.x - p.x).powi(2) + (q.y - p.y).powi(2)).sqrt());
    }
    CORRUPT_UAV1.store(false, Ordering::Relaxed);
    assert!(
        h.run_until(120.0, |h| h.after_mark(mark, "mission_started", "uav1")),
        "{:#?}",
        h.names()
    );
    assert!(
        closest > 20.0,
        "uav1 flew on to {} ({closest:.1} m): {:#?}",
        h.bridge.targets[t].waypoint.id,
        h.names()
    );
    assert!(h.events[mark..].iter().any(|e| matches!(&e.kind,
        EventKind::Pipeline { vehicle, event: PipelineEvent::Held { hold: Hold::Loiter, .. } }
            if vehicle == "uav1")));
}

/// Whether `vehicle` was told to hold after event `mark`.
fn held_since(h: &Harness, mark: usize, vehicle: &str) -> bool {
    h.events[mark..].iter().any(|e| {
        matches!(&e.kind, EventKind::Pipeline {
            vehicle: v,
            event: PipelineEvent::Held { hold: Hold::Loiter, .. },
        } if v == vehicle)
    })
}

#[test]
fn a_vehicle_that_takes_missions_in_place_holds_before_a_new_one_even_if_it_keeps_its_targets() {
    for (flavour, holds) in [(Flavour::Generic, true), (Flavour::Px4, false)] {
        let text = fleet(2, &spread_targets(), "replan = \"local\"", "");
        let mut h = Harness::new(&text, flavour, 2);
        let t = approaching(&mut h, 0, 40.0);
        // A target beside t: uav1's new mission keeps t and adds the new one. Written in place,
        // the upload would meet uav1 flying on into half-written items.
        let mark = h.events.len();
        add_target_beside(&mut h, t);
        assert!(h.run_until(200.0, |h| h.after_mark(mark, "mission_started", "uav1")));
        assert_eq!(
            held_since(&h, mark, "uav1"),
            holds,
            "{flavour:?}: {:#?}",
            h.names()
        );
        assert!(
            h.run_until(300.0, |h| h.bridge.is_done()),
            "{:#?}",
            h.names()
        );
        assert_each_flown_once(&h);
    }
}

impl Harness {
    /// An event `name` about `vehicle` since event `mark`.
    fn after_mark(&self, mark: usize, name: &str, vehicle: &str) -> bool {
        self.events[mark..]
            .iter()
            .any(|e| e.kind.name() == name && e.to_string().contains(vehicle))
    }
}

#[test]
fn the_last_target_credited_on_a_return_stops_the_vehicle_it_was_given_to() {
    // One target, far from uav2: uav1 reaches it unheard and comes back after it went to uav2.
    let text = fleet(2, &[(100.0, -100.0)], "", "");
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    with_failsafe(&mut h);
    let t = approaching(&mut h, 0, 10.0);
    h.slots[0].silent = true;
    let given = |h: &Harness| {
        h.count("vehicle_lost") == 1
            && h.last_plan()
                .iter()
                .any(|(v, ts)| v == "uav2" && !ts.is_empty())
    };
    assert!(h.run_until(120.0, given), "{:#?}", h.names());
    h.slots[0].silent = false;
    assert!(
        h.run_until(120.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    // Done: nothing is planned any more, and uav2, sent to a visited target, is stopped (on
    // the ground: never started).
    let end = (h.now - h.t0).as_secs_f64() + 60.0;
    h.run_until(end, |_| false);
    assert_eq!(h.passes[t].0, 1, "{:#?}", h.names());
    assert!(
        !h.after_mark(0, "mission_started", "uav2"),
        "{:#?}",
        h.names()
    );
}

/// The waypoints of vehicle v's mission within 2e-7 degrees of target t (its points).
fn waypoints_at(h: &Harness, v: usize, t: usize) -> usize {
    let p = h.bridge.targets[t].waypoint.pos;
    let (la, lo) = e7(p.x, p.y);
    let m = h.bridge.vehicles[v].tasking.mission().expect("a mission");
    m.items
        .iter()
        .filter(|it| {
            it.command == CMD_NAV_WAYPOINT && (it.x - la).abs() <= 2 && (it.y - lo).abs() <= 2
        })
        .count()
}

#[test]
fn a_target_visited_while_the_plan_was_solved_leaves_the_path_too() {
    let text = fleet(2, &spread_targets(), "", "");
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    let job = loop {
        h.advance();
        if let Some(super::super::Action::Plan(job)) = h.bridge.poll_action() {
            break job;
        }
        assert!(h.now < h.at(60.0), "no plan asked for: {:#?}", h.names());
    };
    let outcome = job.solve();
    let t = outcome.first_target_of(0).expect("uav1 gets a target");
    // uav2 reports t reached before the plan that gives it to uav1 comes back.
    let now = h.now;
    h.bridge.credit(1, t, now);
    h.bridge.on_plan_result(outcome, now);
    h.exchange();
    assert!(!h.bridge.vehicles[0].tasking.assigned().contains(&t));
    assert_eq!(
        waypoints_at(&h, 0, t),
        0,
        "uav1 would fly over t for nothing"
    );
    assert!(
        !h.bridge.vehicles[0].tasking.assigned().is_empty(),
        "its other targets stay"
    );
}

#[test]
fn a_vehicle_that_reached_its_new_missions_first_target_during_the_upload_starts_after_it() {
    let text = fleet(2, &spread_targets(), "replan = \"local\"", "");
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    let t = approaching(&mut h, 0, 60.0);
    // Deaf: the new mission's upload stalls; meanwhile the vehicle flies on. Plans take 2 s,
    // as the soak's did under load: the stale-mission replan comes after the start.
    h.slots[0].deaf = true;
    h.compute = Duration::from_secs(2);
    let before = h.bridge.vehicles[0].tasking.mission_no();
    add_target_beside(&mut h, t);
    assert!(
        h.run_until(120.0, |h| h.bridge.vehicles[0].tasking.mission_no()
            > before)
    );
    let m = h.bridge.vehicles[0].tasking.mission().cloned().unwrap();
    let (first, seq) = m.target_seqs[0];
    // The vehicle holds the new mission (as after its final MISSION_ACK) and reports its first
    // target reached under it (the in-place replacement let it fly on into the new items)
    // before the mission is started.
    h.bridge.on_pipeline_progress(
        0,
        &PipelineEvent::Accepted {
            kind: MissionKind::Mission,
        },
    );
    let now = h.now;
    h.bridge.credit(0, first, now);
    let moved = h.bridge.vehicles[0].tasking.mission().unwrap().first_seq;
    assert_eq!(moved, seq + 1, "the start moves past it");
    let from = h.events.len();
    h.slots[0].deaf = false;
    let started = |h: &Harness| {
        h.events[from..].iter().find_map(|e| match &e.kind {
            EventKind::Pipeline {
                vehicle,
                event: PipelineEvent::MissionStarted { first_seq },
            } if vehicle == "uav1" => Some(*first_seq),
            _ => None,
        })
    };
    assert!(
        h.run_until(200.0, |h| started(h).is_some()),
        "{:#?}",
        h.names()
    );
    assert_eq!(started(&h), Some(seq + 1), "{:#?}", h.names());
}

#[test]
fn a_dead_vehicles_withheld_targets_go_back_once_it_would_have_flown_past_them() {
    let text = fleet(
        2,
        &two_sides(),
        "withhold_s = 90.0\nunheard_flight_s = 20.0",
        "",
    );
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    let t = approaching(&mut h, 0, 60.0);
    // uav1 dies 60 m short of t: its reach (20 s at 10 m/s) covers t and its next target,
    // about 110 m along its mission, so both are withheld until about 11 s after it was last
    // heard, not for withhold_s.
    let died = (h.now - h.t0).as_secs_f64();
    h.slots[0].sim = None;
    h.slots[0].boot_at = h.at(1e6);
    assert!(
        h.run_until(120.0, |h| h.count("withheld_released") == 1),
        "{:#?}",
        h.names()
    );
    let id = h.bridge.targets[t].waypoint.id.clone();
    assert!(
        withheld_at_loss(&h, "uav1").contains(&id),
        "{:#?}",
        h.names()
    );
    let release = h
        .events
        .iter()
        .find(|e| e.kind.name() == "withheld_released")
        .unwrap();
    assert!(
        matches!(&release.kind, EventKind::WithheldReleased { reason: Release::FlownPast, targets, .. }
            if targets.contains(&id)),
        "{release}"
    );
    let after = release.t - died;
    assert!(
        (10.0..13.0).contains(&after),
        "released {after} s after it died"
    );
    assert!(
        h.run_until(300.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let by = h.bridge.targets[t].visited.clone().map(|(v, _)| v);
    assert_eq!(by, Some("uav2".into()), "{:#?}", h.names());
    assert_each_flown_once(&h);
}
