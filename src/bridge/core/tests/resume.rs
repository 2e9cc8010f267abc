//! Resuming from the journal, with explicit instants: the bridge "crashes" (it hears and sends
//! nothing, its queued frames and plans are lost, only the records it queued survive), the
//! simulated vehicles fly on, and a new bridge is built from the journal with `Bridge::resume`.
//! The truth comes from the vehicles' own positions: how often each target was flown over.
#![cfg(test)]

use super::*;
use crate::bridge::journal::{replay, JournalRecord};
use crate::fleet::FleetConfig;

fn config(text: &str) -> FleetConfig {
    FleetConfig::new(read(Source::text(text, std::path::Path::new("fleet.toml"))).unwrap()).unwrap()
}

impl Harness {
    /// The bridge dies now; the vehicles fly on for `secs`.
    pub(super) fn crash_for(&mut self, secs: f64) {
        self.down = true;
        let end = (self.now - self.t0).as_secs_f64() + secs;
        self.run_until(end, |_| false);
    }

    /// A new bridge from the journal, `now - t0` after the first one started.
    pub(super) fn resume(&mut self, text: &str) -> usize {
        let recovered = replay(&self.journal);
        self.bridge = Bridge::resume(config(text), recovered, self.now - self.t0, self.now)
            .expect("the journal fits the fleet");
        self.down = false;
        self.events.len()
    }

    pub(super) fn after(&self, from: usize, name: &str) -> usize {
        self.events[from..]
            .iter()
            .filter(|e| e.kind.name() == name)
            .count()
    }
}

/// Every target flown over exactly once, by the vehicles' own positions, and visited in the
/// bridge's account.
pub(super) fn assert_each_flown_once(h: &Harness) {
    let visited = h.bridge.visited();
    for (k, t) in h.bridge.targets.iter().enumerate() {
        let id = &t.waypoint.id;
        assert_eq!(
            h.passes[k].0,
            1,
            "{id} flown over {} times: {:#?}",
            h.passes[k].0,
            h.names()
        );
        assert_eq!(
            visited.iter().filter(|(v, _, _)| v == id).count(),
            1,
            "{id}: {visited:?}"
        );
    }
}

#[test]
fn after_a_crash_flying_vehicles_are_kept_on_their_missions_and_nothing_is_flown_twice() {
    let text = fleet(3, &spread_targets(), "", "");
    let mut h = Harness::new(&text, Flavour::ArduPilot, 3);
    h.bridge.enable_journal();
    assert!(h.run_until(120.0, |h| h.bridge.visited().len() >= 2));
    let before = h.bridge.visited();
    // Down for 8 s: the vehicles reach targets nobody records.
    h.crash_for(8.0);
    let resumed = h.resume(&text);
    assert!(
        h.run_until(400.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    assert_each_flown_once(&h);
    // Nobody was re-uploaded or restarted: every vehicle was kept on its mission.
    assert_eq!(h.after(resumed, "upload_started"), 0, "{:#?}", h.names());
    assert_eq!(h.after(resumed, "mission_started"), 0);
    let kept: Vec<(&String, &Vec<String>)> = h.events[resumed..]
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::VehicleResumed {
                vehicle,
                adopted: true,
                counted,
                ..
            } => Some((vehicle, counted)),
            _ => None,
        })
        .collect();
    assert_eq!(kept.len(), 3, "{:#?}", h.names());
    // What was reached while the bridge was down is counted from MISSION_CURRENT, for the
    // vehicle that flew it, and the visits recorded before the crash keep who and when.
    assert!(kept.iter().any(|(_, c)| !c.is_empty()), "{kept:?}");
    let visited = h.bridge.visited();
    for v in &before {
        assert!(visited.contains(v), "{v:?} in {visited:?}");
    }
}

#[test]
fn a_crash_before_the_start_replans_everything_and_flies_each_target_once() {
    let text = fleet(3, &spread_targets(), "", ZONE);
    let mut h = Harness::new(&text, Flavour::Generic, 3);
    h.bridge.enable_journal();
    assert!(h.run_until(30.0, |h| h.count("upload_done") >= 1));
    h.crash_for(3.0);
    let resumed = h.resume(&text);
    assert!(
        h.run_until(400.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    assert_each_flown_once(&h);
    let plan = h.events[resumed..]
        .iter()
        .find_map(|e| match &e.kind {
            EventKind::Plan {
                trigger, vehicles, ..
            } => Some((trigger.clone(), vehicles.len())),
            _ => None,
        })
        .expect("a resume plan");
    assert_eq!(plan, (Trigger::Resumed, 3));
    assert_eq!(h.after(resumed, "mission_started"), 3);
}

#[test]
fn a_vehicle_that_never_comes_back_has_its_targets_flown_by_the_others() {
    let text = fleet(3, &spread_targets(), "startup_timeout_s = 5.0", "");
    let mut h = Harness::new(&text, Flavour::Generic, 3);
    h.bridge.enable_journal();
    assert!(h.run_until(120.0, |h| !h.bridge.visited().is_empty()));
    // uav3 dies with the bridge.
    h.slots[2].silent = true;
    h.crash_for(2.0);
    let resumed = h.resume(&text);
    assert!(
        h.run_until(400.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    // Every target was flown over (what uav3 may have flown before it went silent counts), and
    // the two others were kept on their missions, planned only for uav3's leftovers.
    for (k, t) in h.bridge.targets.iter().enumerate() {
        assert!(h.passes[k].0 >= 1, "{} never flown", t.waypoint.id);
    }
    assert!(h.events[resumed..].iter().any(|e| matches!(&e.kind,
        EventKind::VehicleResumed { vehicle, adopted: false, .. } if vehicle == "uav3")));
    assert!(h.events[resumed..].iter().any(|e| matches!(
        &e.kind,
        EventKind::Plan {
            trigger: Trigger::Resumed,
            ..
        }
    )));
}

#[test]
fn the_plan_records_come_in_the_step_whose_frames_begin_the_uploads() {
    // The runner commits a step's records before it sends that step's frames; this is the
    // core's half: every MISSION_COUNT of a step has its vehicle's plan record in that step.
    let text = fleet(2, &spread_targets(), "", "");
    let mut h = Harness::new(&text, Flavour::Generic, 2);
    h.bridge.enable_journal();
    let job = loop {
        h.advance();
        if let Some(super::super::Action::Plan(job)) = h.bridge.poll_action() {
            break job;
        }
        assert!(h.now < h.at(30.0), "no plan asked for: {:#?}", h.names());
    };
    h.journal
        .extend(std::iter::from_fn(|| h.bridge.poll_record()));
    let already = h.journal.len();
    h.bridge.on_plan_result(job.solve(), h.now);
    let records: Vec<JournalRecord> = std::iter::from_fn(|| h.bridge.poll_record()).collect();
    let counts: Vec<u8> = std::iter::from_fn(|| h.bridge.poll_transmit())
        .filter(|(_, m)| matches!(m, Msg::MISSION_COUNT(_)))
        .map(|(to, _)| to.system)
        .collect();
    assert_eq!(counts.len(), 2, "both uploads begin in this step");
    for s in counts {
        assert!(
            records
                .iter()
                .any(|r| matches!(r, JournalRecord::Plan(p) if p.system == s)),
            "no plan record for system {s}: {records:?}"
        );
    }
    // The frame's origin comes first, once.
    assert!(matches!(records[0], JournalRecord::Origin { .. }));
    assert_eq!(already, 0, "nothing was decided before the plan");
}

#[test]
fn a_resume_during_which_the_last_targets_are_credited_still_ends_and_says_so() {
    let text = fleet(3, &spread_targets(), "", "");
    let mut h = Harness::new(&text, Flavour::ArduPilot, 3);
    h.bridge.enable_journal();
    let n = h.bridge.targets.len();
    assert!(h.run_until(200.0, |h| h.bridge.visited().len() + 1 >= n));
    // Down until the last target is flown: the resumed bridge learns it from MISSION_CURRENT,
    // while it is still resuming.
    h.crash_for(40.0);
    let resumed = h.resume(&text);
    assert!(
        h.run_until(400.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let step = h.now;
    assert!(h.run_until(500.0, |h| h.now >= step + Duration::from_secs(70)));
    assert_eq!(h.after(resumed, "resumed"), 1, "{:#?}", h.names());
    assert_eq!(
        h.after(resumed, "all_targets_visited"),
        1,
        "{:#?}",
        h.names()
    );
    assert_each_flown_once(&h);
}

#[test]
fn a_target_added_after_a_resume_goes_to_one_vehicle_and_the_kept_ones_fly_on() {
    let text = fleet(3, &spread_targets(), "", "");
    let mut h = Harness::new(&text, Flavour::ArduPilot, 3);
    h.bridge.enable_journal();
    assert!(h.run_until(120.0, |h| h.bridge.visited().len() >= 2));
    h.crash_for(4.0);
    let resumed = h.resume(&text);
    assert!(
        h.run_until(200.0, |h| h.after(resumed, "resumed") == 1),
        "{:#?}",
        h.names()
    );
    assert_eq!(
        h.after(resumed, "upload_started"),
        0,
        "all kept: {:#?}",
        h.names()
    );
    // An operator's target beside the first target still open.
    let open = h
        .bridge
        .targets
        .iter()
        .position(|t| t.visited.is_none())
        .unwrap();
    let p = h.bridge.targets[open].waypoint.pos;
    h.bridge.targets.add(crate::scenario::Waypoint {
        id: "t9".into(),
        pos: crate::geometry::Point::new(p.x + 15.0, p.y + 15.0),
        kind: None,
    });
    h.bridge.replan_due.ask(Trigger::TargetsReceived, h.now);
    let mark = h.events.len();
    assert!(
        h.run_until(400.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    // A tiered replan from the kept routes: one vehicle takes t9, the others are not touched.
    let uploads: Vec<&Event> = h.events[mark..]
        .iter()
        .filter(|e| e.kind.name() == "upload_started")
        .collect();
    assert!(uploads.len() <= 2, "{:#?}", h.names());
    assert!(
        h.events[mark..]
            .iter()
            .all(|e| !matches!(&e.kind, EventKind::Plan { trigger: Trigger::TargetsReceived, vehicles, .. }
                if vehicles.iter().filter(|(_, ts)| !ts.is_empty()).count() == 0)),
        "{:#?}",
        h.names()
    );
    assert_each_flown_once(&h);
}
