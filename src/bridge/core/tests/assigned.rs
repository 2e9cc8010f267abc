//! A plan's assignment and the missions uploaded from it never disagree (issue 20): every
//! target a plan gives a vehicle, open when the plan was applied, is a waypoint of the mission
//! that vehicle then verifies. The fleet shares one home, as `mavfleet sim --count N` places
//! its vehicles, and loses the vehicles holding the far targets at once, so that the loss
//! replan hands those to vehicles that never left the ground.

use std::collections::{BTreeMap, BTreeSet};

use super::*;
use crate::bridge::core::AssignmentGap;
use crate::bridge::events::IncompleteAt;
use crate::geodesy::deg_to_e7;
use crate::mavlink::items::CMD_NAV_WAYPOINT;

/// Watches a run: after every plan event, what it gave each vehicle that was still open; after
/// every verified mission upload, whether the vehicle's stored mission holds each of those.
/// Its coverage check is written here on purpose, apart from `mission::uncovered`: the test's
/// oracle does not share the code it checks.
#[derive(Default)]
struct Watch {
    seen: usize,
    /// Per vehicle, the targets of the latest plan that were open when it was applied.
    open: BTreeMap<String, Vec<String>>,
    /// (vehicle, target) pairs missing from a verified mission.
    missing: BTreeSet<(String, String)>,
    /// Verified mission uploads checked, and the targets they were checked for.
    checked: (usize, usize),
}

impl Watch {
    /// [`Harness::run_until`], looking after every step.
    fn run(&mut self, h: &mut Harness, limit: f64, done: impl Fn(&Harness) -> bool) -> bool {
        let end = h.at(limit);
        while h.now < end {
            h.step();
            self.look(h);
            if done(h) {
                return true;
            }
        }
        false
    }

    fn look(&mut self, h: &Harness) {
        let gaps = h.bridge.assignment_gaps(false);
        assert!(gaps.is_empty(), "{gaps:?}\n{:#?}", h.names());
        let visited: BTreeSet<String> = h.bridge.visited().into_iter().map(|v| v.0).collect();
        let frame = LocalFrame::new(ORIGIN);
        for e in &h.events[self.seen..] {
            match &e.kind {
                EventKind::Plan { vehicles, .. } => {
                    for (v, ts) in vehicles {
                        let open = ts.iter().filter(|t| !visited.contains(*t)).cloned();
                        self.open.insert(v.clone(), open.collect());
                    }
                }
                EventKind::Pipeline {
                    vehicle,
                    event:
                        PipelineEvent::UploadDone {
                            kind: MissionKind::Mission,
                            verified: true,
                            ..
                        },
                } => {
                    let k = h
                        .slots
                        .iter()
                        .position(|s| format!("uav{}", s.cfg.system_id) == *vehicle);
                    let stored = h.sim(k.unwrap()).mission();
                    let targets = self.open.get(vehicle).cloned().unwrap_or_default();
                    self.checked.0 += 1;
                    for t in targets {
                        self.checked.1 += 1;
                        let pos = h.bridge.targets.iter().find(|x| x.waypoint.id == t);
                        let p = pos.unwrap().waypoint.pos;
                        let g = frame.to_geodetic(Vector3::new(p.x, p.y, 0.0));
                        let (lat, lon) = (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg));
                        let flown = stored.iter().any(|it| {
                            it.command == CMD_NAV_WAYPOINT
                                && (it.x - lat).abs() <= 2
                                && (it.y - lon).abs() <= 2
                        });
                        if !flown {
                            self.missing.insert((vehicle.clone(), t));
                        }
                    }
                }
                _ => {}
            }
        }
        self.seen = h.events.len();
    }
}

/// 40 targets within 300 m of the shared home, and a cluster of 8 about 900 m away that a few
/// vehicles fly while most of the fleet waits on the ground.
fn near_and_far() -> Vec<(f64, f64)> {
    let mut rng = ChaCha8Rng::seed_from_u64(20);
    let mut ts: Vec<(f64, f64)> = (0..40)
        .map(|_| (rng.gen_range(40.0..300.0), rng.gen_range(-150.0..150.0)))
        .collect();
    ts.extend((0..8).map(|_| (rng.gen_range(850.0..950.0), rng.gen_range(250.0..350.0))));
    ts
}

#[test]
fn a_batch_of_losses_gives_grounded_vehicles_at_one_home_missions_with_all_their_targets() {
    let n = 30;
    let targets = near_and_far();
    let text = fleet(n, &targets, "withhold_s = 0\nreplan = \"full\"", "")
        .replace("[planner]\n", "[planner]\niterations = 300\n");
    let mut h = Harness::new(&text, Flavour::ArduPilot, n);
    let shared = h.slots[0].cfg.home;
    for s in &mut h.slots {
        s.cfg.home = shared;
    }
    let mut watch = Watch::default();
    let started = |h: &Harness| h.count("mission_started") > 0 && !h.bridge.visited().is_empty();
    assert!(watch.run(&mut h, 60.0, started), "{:#?}", h.names());
    // The vehicles holding the far cluster are lost together.
    let far: BTreeSet<String> = (41..=48).map(|k| format!("t{k}")).collect();
    let holders: Vec<usize> = h
        .last_plan()
        .iter()
        .filter(|(_, ts)| ts.iter().any(|t| far.contains(t)))
        .map(|(v, _)| v.trim_start_matches("uav").parse::<usize>().unwrap() - 1)
        .collect();
    assert!(!holders.is_empty(), "{:?}", h.last_plan());
    let grounded_before = h.last_plan().iter().filter(|(_, ts)| ts.is_empty()).count();
    assert!(grounded_before >= 5, "{:?}", h.last_plan());
    for &k in &holders {
        h.slots[k].silent = true;
    }
    let done = watch.run(&mut h, 400.0, |h| {
        h.bridge.visited().len() == h.bridge.targets.len()
    });
    assert!(
        watch.missing.is_empty(),
        "targets assigned but not uploaded: {:?}\n{:#?}",
        watch.missing,
        h.names()
    );
    // The loss replan did task vehicles on the ground with far targets, and was checked.
    assert!(h.count("replan") >= 1, "{:#?}", h.names());
    assert!(
        watch.checked.0 > n && watch.checked.1 >= targets.len(),
        "{:?} {:#?}",
        watch.checked,
        h.names()
    );
    assert!(done, "{:#?}", h.names());
}

/// Where the first event `pick` matches is, if any.
fn first(h: &Harness, pick: impl Fn(&EventKind) -> bool) -> Option<usize> {
    h.events.iter().position(|e| pick(&e.kind))
}

/// The replan a refused or incomplete mission of `vehicle` asked for.
fn replan_for(h: &Harness, vehicle: &str) -> Option<usize> {
    first(
        h,
        |k| matches!(k, EventKind::Replan { trigger: Trigger::MissionIncomplete(v), .. } if v == vehicle),
    )
}

/// Anything uploaded to or started on `vehicle` among `events`.
fn flown_on(events: &[Event], vehicle: &str) -> Vec<String> {
    events
        .iter()
        .filter(|e| match &e.kind {
            EventKind::Pipeline {
                vehicle: v,
                event: PipelineEvent::UploadStarted { .. } | PipelineEvent::MissionStarted { .. },
            } => v == vehicle,
            _ => false,
        })
        .map(ToString::to_string)
        .collect()
}

/// Three vehicles fly to the end with `times` plan results changed by `tamper`.
fn fly_tampered(tamper: PlanTamper, times: usize) -> Harness {
    let text = fleet(3, &spread_targets(), "", "");
    let mut h = Harness::new(&text, Flavour::ArduPilot, 3);
    h.plan_tamper = Some((tamper, times));
    let done = h.run_until(300.0, |h| h.bridge.is_done());
    assert!(done, "{:#?}", h.names());
    h
}

/// Where uav1's mission was refused for one target at stage `at`, and where the replan it
/// asked for came after it.
fn refused_then_replanned(h: &Harness, at: IncompleteAt) -> (usize, usize) {
    let refused = first(h, |k| {
        matches!(k, EventKind::MissionIncomplete { vehicle, at: stage, missing, .. }
            if vehicle == "uav1" && *stage == at && missing.len() == 1)
    });
    let refused = refused.unwrap_or_else(|| panic!("{:#?}", h.names()));
    let replan = replan_for(h, "uav1").unwrap_or_else(|| panic!("{:#?}", h.names()));
    assert!(refused < replan, "{:#?}", h.names());
    (refused, replan)
}

#[test]
fn a_plan_whose_path_lacks_an_assigned_target_is_refused_before_upload_and_planned_again() {
    let h = fly_tampered(|o| o.cut_first_target_from_path(0).is_some(), 1);
    let (refused, _) = refused_then_replanned(&h, IncompleteAt::Build);
    // The refused mission never left the bridge; the replan's did (its uploads are logged
    // just before its plan event), and flew everything.
    assert_eq!(flown_on(&h.events[..refused], "uav1"), Vec::<String>::new());
    assert!(
        !flown_on(&h.events[refused..], "uav1").is_empty(),
        "{:#?}",
        h.names()
    );
    assert_all_visited_once(&h, None);
}

#[test]
fn an_upload_that_misses_an_assigned_target_is_not_started_and_the_target_is_flown() {
    let h = fly_tampered(|o| o.shift_first_target(0, 5.0).is_some(), 1);
    let (_, replan) = refused_then_replanned(&h, IncompleteAt::Upload);
    // It was uploaded and verified, then not started: the upload, not the vehicle, was wrong.
    let before = flown_on(&h.events[..replan], "uav1");
    assert!(
        before.iter().all(|l| !l.contains("mission_started")),
        "{before:#?}"
    );
    assert!(
        before.iter().any(|l| l.contains("upload_started")),
        "{before:#?}"
    );
    // Every target was really flown over, the shifted one included (within 1.5 m of the
    // bridge's own position for it, not 5 m off).
    assert_all_visited_once(&h, None);
}

#[test]
fn a_vehicle_whose_missions_are_refused_twice_running_is_given_up_and_the_others_fly_its_work() {
    let h = fly_tampered(|o| o.cut_first_target_from_path(0).is_some(), 2);
    let refusals = h
        .events
        .iter()
        .filter(|e| matches!(&e.kind, EventKind::MissionIncomplete { vehicle, .. } if vehicle == "uav1"))
        .count();
    assert_eq!(refusals, 2, "{:#?}", h.names());
    let gave_up = first(
        &h,
        |k| matches!(k, EventKind::Replan { trigger: Trigger::GaveUp(v), .. } if v == "uav1"),
    );
    assert!(gave_up.is_some(), "{:#?}", h.names());
    assert_eq!(flown_on(&h.events, "uav1"), Vec::<String>::new());
    assert_all_visited_once(&h, None);
}

#[test]
fn the_ledger_check_finds_a_target_missing_from_a_mission_and_one_assigned_to_nobody() {
    let text = fleet(3, &spread_targets(), "", "");
    let mut h = Harness::new(&text, Flavour::ArduPilot, 3);
    assert!(
        h.run_until(30.0, |h| h.count("plan") == 1),
        "{:#?}",
        h.names()
    );
    assert_eq!(h.bridge.assignment_gaps(true), Vec::new());
    // uav1's mission flies its own targets, not uav2's first.
    let theirs = h.bridge.vehicles[1].tasking.assigned()[0];
    h.bridge.vehicles[0].tasking.assigned_mut().push(theirs);
    let id = h.bridge.targets[theirs].waypoint.id.clone();
    assert_eq!(
        h.bridge.assignment_gaps(false),
        vec![AssignmentGap::NotInMission {
            vehicle: "uav1".into(),
            target: id.clone()
        }]
    );
    // Nobody flies uav2's targets, and no replan is due for them.
    h.bridge.vehicles[0].tasking.assigned_mut().pop();
    let dropped = std::mem::take(h.bridge.vehicles[1].tasking.assigned_mut());
    let gaps = h.bridge.assignment_gaps(true);
    assert_eq!(gaps.len(), dropped.len(), "{gaps:?}");
    assert!(gaps.contains(&AssignmentGap::Unassigned { target: id }));
    assert_eq!(h.bridge.assignment_gaps(false), Vec::new());
}

#[test]
fn a_replan_that_finds_no_path_on_reused_geometry_is_solved_again_on_geometry_built_afresh() {
    let text = fleet(3, &spread_targets(), "withhold_s = 0", "");
    let mut h = Harness::new(&text, Flavour::ArduPilot, 3);
    let fail = |o: &mut super::super::PlanOutcome| o.fail_with_no_path_if_reused();
    h.plan_tamper = Some((fail, 1));
    assert!(
        h.run_until(40.0, |h| !h.bridge.visited().is_empty()),
        "{:#?}",
        h.names()
    );
    h.slots[1].silent = true;
    let done = h.run_until(300.0, |h| h.bridge.is_done());
    assert!(done, "{:#?}", h.names());
    let failed = first(
        &h,
        |k| matches!(k, EventKind::PlanFailed { reason, .. } if reason.ends_with("planning again on geometry built afresh")),
    );
    let failed = failed.unwrap_or_else(|| panic!("{:#?}", h.names()));
    let replan = first(
        &h,
        |k| matches!(k, EventKind::Replan { trigger: Trigger::VehicleLost(v), .. } if v == "uav2"),
    );
    assert!(replan.is_some_and(|r| r > failed), "{:#?}", h.names());
    // The startup plan and the failed replan reused nothing and something; the one after it
    // was built afresh; then the anytime improvement of its local repair and its adoption
    // reuse that: five jobs, three reusing.
    assert_eq!(h.jobs, (5, 3), "{:#?}", h.names());
    assert_all_visited_once(&h, Some("uav2"));
}
