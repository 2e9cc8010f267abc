//! Whole flights through the core: autopilots that refuse arming or start late, vehicles
//! that join late, are given up, read back wrong, wait at loiters, or are not configured,
//! a plan superseded while it is solved, and the fleet view.

use super::*;

#[test]
fn ardupilot_vehicles_refusing_arming_for_nine_seconds_fly_and_lose_one() {
    // Few quick retries, as before: arming must wait on the vehicle, not on `attempts`.
    let text = fleet(3, &spread_targets(), "attempts = 2\nbackoff_s = 0.1", ZONE);
    let mut h = Harness::new(&text, Flavour::ArduPilot, 3);
    for s in &mut h.slots {
        s.cfg.arm_after = Some(Duration::from_secs(9));
    }
    assert!(
        h.run_until(30.0, |h| h.count("mission_started") == 3),
        "{:#?}",
        h.names()
    );
    // The refusals were retried, with the vehicle's own reasons logged and reported.
    let reasons: Vec<&String> = h
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::VehicleStatus { text, .. } => Some(text),
            _ => None,
        })
        .collect();
    for r in [
        "Arm: System not initialised",
        "Arm: Accels inconsistent",
        "Arm: Gyros inconsistent",
    ] {
        assert!(reasons.iter().any(|t| *t == r), "{r}: {reasons:?}");
    }
    assert!(h.events.iter().any(|e| matches!(&e.kind,
        EventKind::Pipeline {
            event: PipelineEvent::CommandFailed { reason: result, final_attempt: false, .. }, ..
        } if result.contains("MAV_RESULT_FAILED (Arm: "))));
    // Read back in ArduPilot's own form, verified; started with MISSION_START(0, 0).
    assert!(
        h.events.iter().all(|e| !matches!(
            e.kind,
            EventKind::Pipeline {
                event: PipelineEvent::UploadFailed { .. },
                ..
            }
        )),
        "{:#?}",
        h.names()
    );
    let verified = h
        .events
        .iter()
        .filter(|e| {
            matches!(
                e.kind,
                EventKind::Pipeline {
                    event: PipelineEvent::UploadDone { verified: true, .. },
                    ..
                }
            )
        })
        .count();
    assert_eq!(verified, 6, "mission and fence of each vehicle");
    // The missions carry the plan's speed after a takeoff at the vehicle's position.
    for v in 0..3 {
        let m = h.sim(v).mission();
        assert_eq!(m[1].command, CMD_NAV_TAKEOFF);
        assert_ne!((m[1].x, m[1].y), (0, 0));
        assert_eq!((m[2].command, m[2].param2), (CMD_DO_CHANGE_SPEED, 10.0));
    }
    // Lose uav2 mid-mission: its targets are re-flown by the others (in flight: pointed at the
    // new mission's first item, then MISSION_START(0, 0)).
    assert!(h.run_until(40.0, |h| !h.bridge.visited().is_empty()));
    h.slots[1].silent = true;
    assert!(
        h.run_until(200.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    assert_all_visited_once(&h, Some("uav2"));
}

#[test]
fn px4_vehicles_with_default_start_up_settings_fly_their_planned_speed_and_lose_one() {
    // Default startup_timeout_s, arm_timeout_s: PX4 reports no position for 30 s.
    let text = fleet(3, &spread_targets(), "", ZONE);
    let mut h = Harness::new(&text, Flavour::Px4, 3);
    assert!(
        h.run_until(60.0, |h| h.count("mission_started") == 3),
        "{:#?}",
        h.names()
    );
    assert_eq!(
        h.count("plan"),
        1,
        "one plan, with every vehicle: {:#?}",
        h.names()
    );
    assert_eq!(h.last_plan().len(), 3);
    assert!(
        h.events.iter().any(|e| matches!(&e.kind,
        EventKind::Pipeline { event: PipelineEvent::CommandFailed { reason: result, .. }, .. }
            if result.contains("TEMPORARILY_REJECTED (Arming denied"))),
        "{:#?}",
        h.names()
    );
    for v in 0..3 {
        assert_eq!(
            h.sim(v).mission()[0].command,
            CMD_NAV_TAKEOFF,
            "no home slot on PX4"
        );
    }
    assert!(h.run_until(70.0, |h| !h.bridge.visited().is_empty()));
    for v in 0..3 {
        assert_eq!(
            h.sim(v).cruise_m_s(),
            10.0,
            "the plan's speed, not MPC_XY_CRUISE"
        );
    }
    h.slots[0].silent = true;
    assert!(
        h.run_until(250.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    assert_all_visited_once(&h, Some("uav1"));
    // The survivors were re-pointed in flight without DO_SET_MISSION_CURRENT (unsupported).
    assert!(!h.events.iter().any(|e| matches!(&e.kind,
        EventKind::Pipeline { event: PipelineEvent::CommandFailed { command, .. }, .. }
            if command.contains("SET_MISSION_CURRENT"))));
}

#[test]
fn positions_before_heartbeats_wait_for_the_vehicles_instead_of_failing_the_plan() {
    // A bridge restarted next to flying vehicles: positions arrive, heartbeats are late.
    let text = fleet(2, &spread_targets()[..3], "startup_timeout_s = 1.0", "");
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    for s in &mut h.slots {
        s.no_heartbeats_until = Some(h.t0 + Duration::from_secs(3));
    }
    assert!(
        h.run_until(20.0, |h| h.count("mission_started") == 2),
        "{:#?}",
        h.names()
    );
    assert_eq!(h.last_plan().len(), 2);
    assert!(
        h.run_until(120.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    assert_all_visited_once(&h, None);
}

#[test]
fn a_vehicle_first_heard_after_the_plan_joins_and_gets_work_under_loss() {
    // uav3 boots 8 s late, next to the targets on the east side: it must get some of them.
    let targets = [
        (150.0, 0.0),
        (170.0, 60.0),
        (400.0, 300.0),
        (420.0, 340.0),
        (380.0, 360.0),
    ];
    let text = fleet(3, &targets, "startup_timeout_s = 2.0", "");
    let mut h = Harness::new(&text, Flavour::Generic, 3);
    h.loss = 0.2;
    let late = h.at(8.0);
    h.slots[2].boot_at = late;
    let g = LocalFrame::new(ORIGIN).to_geodetic(Vector3::new(380.0, 320.0, 0.0));
    h.slots[2].cfg.home = LatLonAlt::new(g.lat_deg, g.lon_deg, ORIGIN.alt_m);
    assert!(
        h.run_until(240.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let joined = h.events.iter().any(|e| {
        matches!(&e.kind,
        EventKind::Replan { trigger: Trigger::VehicleJoined(v), .. } if v == "uav3")
    });
    assert!(joined, "{:#?}", h.names());
    assert_all_visited_once(&h, None);
    let visited = h.bridge.visited();
    for v in ["uav1", "uav2", "uav3"] {
        assert!(
            visited.iter().any(|(_, by, _)| by == v),
            "{v} got work: {visited:?}"
        );
    }
}

#[test]
fn a_vehicle_given_up_in_flight_is_told_to_hold_and_its_targets_go_to_others() {
    let text = fleet(2, &spread_targets(), "attempts = 2\nbackoff_s = 0.1", "");
    let mut h = Harness::new(&text, Flavour::ArduPilot, 2);
    assert!(
        h.run_until(40.0, |h| !h.bridge.visited().is_empty()),
        "{:#?}",
        h.names()
    );
    // uav1 stops taking missions; a new target makes the bridge re-plan and re-upload.
    let forever = h.now + Duration::from_secs(10_000);
    h.slots[0]
        .sim
        .as_mut()
        .unwrap()
        .refuse_uploads_until(forever);
    h.bridge.targets.add(crate::scenario::Waypoint {
        id: "t7".into(),
        pos: crate::geometry::Point::new(60.0, 60.0),
        kind: None,
    });
    h.bridge.phase = super::super::Phase::Flying;
    h.bridge.replan_due.ask(Trigger::TargetsReceived, h.now);
    assert!(
        h.run_until(200.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let held = h.events.iter().find_map(|e| match &e.kind {
        EventKind::Pipeline {
            vehicle,
            event: PipelineEvent::Held { hold, result },
        } if vehicle == "uav1" => Some((hold.as_str(), result.clone())),
        _ => None,
    });
    assert_eq!(
        held,
        Some(("loiter", "MAV_RESULT_ACCEPTED".into())),
        "{:#?}",
        h.names()
    );
    assert_eq!(
        h.sim(0).mode(),
        crate::mavlink::autopilot::ardupilot_mode::LOITER
    );
    assert!(h.events.iter().any(|e| matches!(&e.kind,
        EventKind::Replan { trigger: Trigger::GaveUp(v), .. } if v == "uav1")));
    assert_all_visited_once(&h, None);
}

#[test]
fn a_real_read_back_difference_is_retried_and_names_the_item_and_field() {
    let text = fleet(
        2,
        &spread_targets()[..4],
        "attempts = 2\nbackoff_s = 0.1",
        "",
    );
    let mut h = Harness::new(&text, Flavour::ArduPilot, 2);
    // uav2 stores its first waypoint (seq 3, after home, takeoff and speed) 5 m too high.
    h.tamper = Some(|k, sim| {
        let items = sim.stored_mut(MissionKind::Mission);
        if let Some(it) = items.and_then(|i| i.get_mut(3)).filter(|_| k == 1) {
            if it.z == 20.0 {
                it.z = 25.0;
            }
        }
    });
    assert!(
        h.run_until(120.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let reason = h.events.iter().find_map(|e| match &e.kind {
        EventKind::Pipeline {
            vehicle,
            event: PipelineEvent::UploadFailed { reason, .. },
        } if vehicle == "uav2" => Some(reason.clone()),
        _ => None,
    });
    let reason = reason.expect("the difference was found");
    assert!(
        reason.ends_with("item 3: z (altitude) uploaded as 20, read back as 25"),
        "{reason}"
    );
    assert!(h.events.iter().any(|e| matches!(&e.kind,
        EventKind::Replan { trigger: Trigger::GaveUp(v), .. } if v == "uav2")));
    assert!(h.bridge.visited().iter().all(|(_, v, _)| v == "uav1"));
    assert_all_visited_once(&h, None);
}

#[test]
fn loiters_are_whole_seconds_and_the_timing_still_holds_as_flown() {
    // uav1 serves t1 then t2 (1 s apart) with t1 at least 4.3 s before t2: a 3.3 s loiter that
    // ArduPilot would fly as 3 s. uav2 serves t3 at least 3 s after t2. Rounding the loiter up
    // alone would make t2 later and leave t3 only 2.3 s after it: the start delay of uav2 must
    // be re-timed too.
    let mut text = fleet(2, &[], "", "");
    text = text.replace("system_id = 1\n", "system_id = 1\ncapabilities = [\"a\"]\n");
    text = text.replace("system_id = 2\n", "system_id = 2\ncapabilities = [\"b\"]\n");
    text += "[[waypoint]]\nid = \"t1\"\npos = [50.0, 0.0]\ntype = \"a\"\n\
             [[waypoint]]\nid = \"t2\"\npos = [60.0, 0.0]\ntype = \"a\"\n\
             [[waypoint]]\nid = \"t3\"\npos = [60.0, 40.0]\ntype = \"b\"\n\
             [[timing]]\nfirst = \"t1\"\nthen = \"t2\"\ngap = 4.3\n\
             [[timing]]\nfirst = \"t2\"\nthen = \"t3\"\ngap = 3.0\n";
    let mut h = Harness::new(&text, Flavour::ArduPilot, 2);
    for s in &mut h.slots {
        s.cfg.arm_after = Some(Duration::ZERO);
    }
    assert!(
        h.run_until(120.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let loiters: Vec<f32> = h
        .sim(0)
        .mission()
        .iter()
        .filter(|it| it.command == CMD_NAV_LOITER_TIME)
        .map(|it| it.param1)
        .collect();
    assert_eq!(
        loiters,
        vec![4.0],
        "3.3 s as whole seconds: {:?}",
        h.sim(0).mission()
    );
    let at = |t: &str| {
        h.bridge
            .visited()
            .iter()
            .find(|(id, _, _)| id == t)
            .map(|(_, _, at)| *at)
            .unwrap()
    };
    // Both ends are reported on arrival within the 1 m acceptance radius: 0.1 s at 10 m/s.
    let slack = 0.15;
    assert!(
        at("t2") - at("t1") >= 4.3 - slack,
        "t1 -> t2 flown {}",
        at("t2") - at("t1")
    );
    assert!(
        at("t3") - at("t2") >= 3.0 - slack,
        "t2 -> t3 flown {}",
        at("t3") - at("t2")
    );
    assert_all_visited_once(&h, None);
}

#[test]
fn a_trigger_during_a_slow_plan_supersedes_it_and_the_bridge_keeps_answering() {
    // Plans take 4 s here; heartbeats time out after 3 s.
    let text = fleet(2, &spread_targets()[..4], "", "");
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    h.compute = Duration::from_secs(4);
    assert!(h.run_until(5.0, |h| h.count("vehicle_discovered") == 2));
    assert!(h.bridge.jobs.solving(), "the startup plan is being solved");
    // A new target arrives while it is solved.
    h.bridge.targets.add(crate::scenario::Waypoint {
        id: "t9".into(),
        pos: crate::geometry::Point::new(90.0, 100.0),
        kind: None,
    });
    h.bridge.replan_due.ask(Trigger::TargetsReceived, h.now);
    assert!(
        h.run_until(120.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let superseded = h.events.iter().any(|e| {
        matches!(
            &e.kind,
            EventKind::PlanSuperseded {
                trigger: Trigger::Startup,
                by: Trigger::TargetsReceived
            }
        )
    });
    assert!(superseded, "{:#?}", h.names());
    // Only the newer plan was flown, and nobody looked lost while plans were solved.
    let plans: Vec<&Trigger> = h
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::Plan { trigger, .. } => Some(trigger),
            _ => None,
        })
        .collect();
    assert_eq!(plans, vec![&Trigger::TargetsReceived]);
    assert_eq!(h.count("vehicle_lost"), 0, "{:#?}", h.names());
    assert_all_visited_once(&h, None);
    // Event times are when things happened: the uploads began when the plan arrived, 4 s after
    // it was asked for.
    let replan = h
        .events
        .iter()
        .find(|e| matches!(e.kind, EventKind::Replan { .. }))
        .unwrap();
    let EventKind::Replan { latency_ms, .. } = replan.kind else {
        unreachable!()
    };
    assert!((latency_ms - 4000.0).abs() < 50.0, "{latency_ms}");
    let first_upload = h
        .events
        .iter()
        .find(|e| e.kind.name() == "upload_started")
        .unwrap();
    assert!((first_upload.t - replan.t).abs() < 1e-9);
}

#[test]
fn an_unconfigured_system_joins_as_its_profile_when_accepted() {
    let targets = [(150.0, 0.0), (170.0, 60.0), (400.0, 300.0), (420.0, 340.0)];
    let profile = "[[profile]]\nid = \"scout\"\nspeed = 12.0\n";
    let text = fleet(
        1,
        &targets,
        "accept_unknown = \"scout\"\nstartup_timeout_s = 2.0",
        profile,
    );
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    // System 7 is in no [[vehicle]]; it boots late, next to the far targets.
    h.slots[1].cfg.system_id = 7;
    h.slots[1].boot_at = h.at(5.0);
    let g = LocalFrame::new(ORIGIN).to_geodetic(Vector3::new(400.0, 320.0, 0.0));
    h.slots[1].cfg.home = LatLonAlt::new(g.lat_deg, g.lon_deg, ORIGIN.alt_m);
    assert!(
        h.run_until(200.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let discovered = h.events.iter().any(|e| {
        matches!(&e.kind,
        EventKind::VehicleDiscovered { vehicle, system: 7, .. } if vehicle == "scout-7")
    });
    assert!(discovered, "{:#?}", h.names());
    let joined = h.events.iter().any(|e| {
        matches!(&e.kind,
        EventKind::Replan { trigger: Trigger::VehicleJoined(v), .. } if v == "scout-7")
    });
    assert!(joined, "{:#?}", h.names());
    assert!(h.bridge.visited().iter().any(|(_, by, _)| by == "scout-7"));
    assert_eq!(h.sim(1).cruise_m_s(), 12.0, "flies its profile's speed");
    assert_all_visited_once(&h, None);
}

#[test]
fn unconfigured_systems_are_ignored_by_default() {
    let text = fleet(1, &spread_targets()[..2], "startup_timeout_s = 1.0", "");
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    h.slots[1].cfg.system_id = 9;
    assert!(
        h.run_until(100.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    assert!(h
        .events
        .iter()
        .any(|e| matches!(e.kind, EventKind::VehicleIgnored { system: 9 })));
    assert!(h.bridge.visited().iter().all(|(_, by, _)| by == "uav1"));
}

#[test]
fn the_view_shows_vehicles_targets_and_zones_as_they_stand() {
    let text = fleet(2, &spread_targets()[..3], "", ZONE);
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    let waiting = h.bridge.view(0.0);
    assert_eq!(waiting.phase, "waiting");
    assert!(waiting
        .targets
        .iter()
        .all(|t| t.state == super::super::TargetState::Open));
    assert!(
        h.run_until(60.0, |h| !h.bridge.visited().is_empty()),
        "{:#?}",
        h.names()
    );
    let v = h.bridge.view(1.0);
    assert_eq!(v.phase, "flying");
    assert_eq!(v.vehicles.len(), 2);
    assert!(v
        .vehicles
        .iter()
        .all(|x| x.alive && x.position.is_some() && !x.path.is_empty()));
    assert!(v
        .vehicles
        .iter()
        .any(|x| x.flying && x.heading_deg.is_some()));
    assert_eq!(v.zones.len(), 1);
    assert_eq!(v.zones[0].outline.len(), 4);
    let (lat, lon) = v.zones[0].outline[0];
    assert!((lat - ORIGIN.lat_deg).abs() < 0.01 && (lon - ORIGIN.lon_deg).abs() < 0.01);
    let visited = v
        .targets
        .iter()
        .filter(|t| matches!(t.state, super::super::TargetState::Visited { .. }))
        .count();
    let assigned = v
        .targets
        .iter()
        .filter(|t| matches!(t.state, super::super::TargetState::Assigned { .. }))
        .count();
    assert_eq!(visited + assigned, 3, "{:?}", v.targets);
    h.slots[0].silent = true;
    assert!(h.run_until(120.0, |h| h.bridge.is_done()));
    let done = h.bridge.view(2.0);
    assert_eq!(done.phase, "done");
    assert!(!done.vehicles[0].alive, "the silenced vehicle shows lost");
}
