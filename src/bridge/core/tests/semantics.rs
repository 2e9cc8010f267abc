//! What the events mean at fleet scale: mission time counted from the first start, withheld
//! targets released once the lost vehicle's reach is flown past, losses that arrive together
//! batched into one replan.

use super::resume::assert_each_flown_once;
use super::*;

/// The time of the first event named `name`, with the event.
fn first<'a>(h: &'a Harness, name: &str) -> Option<&'a Event> {
    h.events.iter().find(|e| e.kind.name() == name)
}

/// When the first vehicle was started on a mission.
fn first_start(h: &Harness) -> f64 {
    let started = h.events.iter().find(|e| {
        matches!(
            e.kind,
            EventKind::Pipeline {
                event: PipelineEvent::MissionStarted { .. },
                ..
            }
        )
    });
    started.expect("a mission was started").t
}

#[test]
fn all_targets_visited_reports_mission_time_from_the_first_start_not_uptime() {
    let text = fleet(2, &[(100.0, 0.0), (100.0, 80.0)], "", "");
    let mut h = Harness::new(&text, Flavour::ArduPilot, 2);
    // The start-up plan waits for the second vehicle: nothing starts before 15 s.
    h.slots[1].boot_at = h.at(15.0);
    assert!(
        h.run_until(200.0, |h| h.count("all_targets_visited") == 1),
        "{:#?}",
        h.names()
    );
    let started = first_start(&h);
    assert!(started > 15.0, "started at {started}");
    let end = first(&h, "all_targets_visited").unwrap();
    let EventKind::AllTargetsVisited { mission_time } = end.kind else {
        unreachable!()
    };
    assert!(
        (mission_time - (end.t - started)).abs() < 1e-9,
        "mission time {mission_time} at t = {} (first start {started})",
        end.t
    );
    assert_each_flown_once(&h);
}

#[test]
fn a_resumed_bridge_counts_mission_time_from_the_journalled_first_start() {
    let text = fleet(3, &spread_targets(), "", "");
    let mut h = Harness::new(&text, Flavour::ArduPilot, 3);
    h.slots[2].boot_at = h.at(12.0);
    h.bridge.enable_journal();
    assert!(h.run_until(200.0, |h| h.bridge.visited().len() >= 2));
    let started = first_start(&h);
    h.crash_for(5.0);
    let resumed = h.resume(&text);
    assert!(
        h.run_until(500.0, |h| h.after(resumed, "all_targets_visited") == 1),
        "{:#?}",
        h.names()
    );
    let end = h.events[resumed..]
        .iter()
        .find(|e| e.kind.name() == "all_targets_visited")
        .unwrap();
    let EventKind::AllTargetsVisited { mission_time } = end.kind else {
        unreachable!()
    };
    let t = (h.now - h.t0).as_secs_f64();
    assert!(started > 12.0);
    assert!(
        (mission_time - (t - started)).abs() < 0.05,
        "mission time {mission_time} at {t} s of the run (first start {started})"
    );
}

#[test]
fn vehicles_lost_within_one_settle_window_make_one_replan() {
    let text = fleet(
        4,
        &spread_targets(),
        "withhold_s = 0\nreplan_settle_s = 0.3",
        "",
    );
    let mut h = Harness::new(&text, Flavour::Generic, 4);
    assert!(
        h.run_until(120.0, |h| h.bridge.visited().len() >= 2),
        "{:#?}",
        h.names()
    );
    let (jobs, replans) = (h.jobs.0, h.count("replan"));
    // Two vehicles die 100 ms apart: their silences end 100 ms apart, within the window.
    h.slots[0].sim = None;
    h.slots[0].boot_at = h.at(1e6);
    let second = h.now + Duration::from_millis(100);
    assert!(h.run_until(200.0, |h| h.now >= second));
    h.slots[1].sim = None;
    h.slots[1].boot_at = h.at(1e6);
    assert!(
        h.run_until(200.0, |h| h.count("vehicle_lost") == 2
            && h.count("replan") > replans),
        "{:#?}",
        h.names()
    );
    let settled = h.now + Duration::from_secs(2);
    assert!(h.run_until(200.0, |h| h.now >= settled));
    // One plan for both losses (its anytime improvement follows it), none superseded.
    let for_losses = h.events.iter().filter(|e| {
        matches!(
            &e.kind,
            EventKind::Plan {
                trigger: Trigger::VehicleLost(_),
                ..
            }
        )
    });
    assert_eq!(for_losses.count(), 1, "{:#?}", h.names());
    assert_eq!(h.count("plan_superseded"), 0, "{:#?}", h.names());
    assert!(h.jobs.0 > jobs && h.count("replan") > replans);
    assert!(
        h.run_until(400.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    for (k, t) in h.bridge.targets.iter().enumerate() {
        assert!(t.visited.is_some(), "{} never visited", t.waypoint.id);
        assert!(h.passes[k].0 <= 1, "{} flown twice", t.waypoint.id);
    }
}

#[test]
fn a_resume_plans_as_soon_as_every_vehicle_heard_has_said_what_it_flies() {
    let text = fleet(4, &spread_targets(), "withhold_s = 0", "");
    let mut h = Harness::new(&text, Flavour::ArduPilot, 4);
    h.bridge.enable_journal();
    assert!(h.run_until(200.0, |h| h.bridge.visited().len() >= 2));
    // uav4 dies and the journal records its loss; then the bridge is down for 5 s.
    h.slots[3].sim = None;
    h.slots[3].boot_at = h.at(1e6);
    assert!(h.run_until(200.0, |h| h.count("vehicle_lost") == 1));
    h.crash_for(5.0);
    let resumed = h.resume(&text);
    let restart = (h.now - h.t0).as_secs_f64();
    assert!(
        h.run_until(400.0, |h| h.after(resumed, "resumed") == 1),
        "{:#?}",
        h.names()
    );
    let after: Vec<&Event> = h.events[resumed..].iter().collect();
    let judged = after
        .iter()
        .filter(|e| e.kind.name() == "vehicle_resumed")
        .map(|e| e.t)
        .fold(f64::NAN, f64::max);
    let planned = after.iter().find(|e| e.kind.name() == "resumed").unwrap().t;
    assert!(judged.is_finite(), "{:#?}", h.names());
    // Not the 60 s start-up wait for the dead uav4: within a second of the last read-back.
    assert!(
        planned - judged < 1.0 && planned - restart < 5.0,
        "restart {restart}, last read back {judged}, resumed {planned}"
    );
    assert!(
        h.run_until(500.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    assert_each_flown_once(&h);
}

/// The start-up plan gives uav1 both its own target and uav2's, uav2 nothing (a quick plan
/// stopped at its limit).
fn poor_startup(outcome: &mut super::super::PlanOutcome) -> bool {
    outcome.replace_startup_plan(&[vec![0, 1], vec![], vec![2], vec![3]])
}

#[test]
fn an_anytime_improvement_re_uploads_only_the_vehicles_whose_routes_change() {
    let targets = [(100.0, 0.0), (100.0, 40.0), (100.0, 80.0), (100.0, 120.0)];
    let text = fleet(4, &targets, "", "");
    let mut h = Harness::new(&text, Flavour::Generic, 4);
    h.plan_tamper = Some((poor_startup, 1));
    h.compute = Duration::from_secs(2);
    let improved = |h: &Harness| {
        h.events.iter().any(|e| {
            matches!(&e.kind, EventKind::Replan { trigger: Trigger::Improved, touched, .. }
                if !touched.is_empty())
        })
    };
    assert!(h.run_until(60.0, |h| improved(h)), "{:#?}", h.names());
    let at = h
        .events
        .iter()
        .position(|e| {
            matches!(
                &e.kind,
                EventKind::Replan {
                    trigger: Trigger::Improved,
                    ..
                }
            )
        })
        .unwrap();
    let EventKind::Replan {
        touched,
        objective_before,
        objective_after,
        ..
    } = &h.events[at].kind
    else {
        unreachable!()
    };
    let mut touched = touched.clone();
    touched.sort();
    assert_eq!(touched, ["uav1", "uav2"], "{:#?}", h.names());
    assert!(objective_after < &objective_before.unwrap());
    // After the start-up plan (whose uploads begin before its event), the improved plan went
    // out to those two only.
    let since = 1 + h
        .events
        .iter()
        .position(|e| {
            matches!(
                &e.kind,
                EventKind::Plan {
                    trigger: Trigger::Startup,
                    ..
                }
            )
        })
        .unwrap();
    assert!(
        h.run_until(120.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let mut sent: Vec<String> = h.events[since..]
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Pipeline {
                vehicle,
                event: PipelineEvent::UploadStarted { kind, .. },
            } if kind.as_str() == "mission" => Some(vehicle.clone()),
            _ => None,
        })
        .collect();
    sent.sort();
    sent.dedup();
    assert_eq!(sent, ["uav1", "uav2"], "{:#?}", h.names());
    let by = |id: &str| {
        let t = h
            .bridge
            .targets
            .iter()
            .find(|t| t.waypoint.id == id)
            .unwrap();
        t.visited.clone().map(|(v, _)| v)
    };
    assert_eq!(by("t2"), Some("uav2".into()), "{:#?}", h.names());
    assert_each_flown_once(&h);
}
