//! The pipeline with explicit instants: against an in-process simulated ArduCopter (its
//! arming refusals and storage form), and against scripted answers where the exact order of
//! messages is the point (MAVSDK's way of testing its engines).

use std::time::{Duration, Instant};

use super::*;
use crate::geodesy::LatLonAlt;
use crate::mavlink::autopilot::px4_mode;
use crate::mavlink::dialect::{self, MavCmd};
use crate::mavlink::items::{CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT};
use crate::mavlink::{COMP_AUTOPILOT, COMP_MISSIONPLANNER};
use crate::sim::{Flavour, SimConfig, SimVehicle};

const GCS: Endpoint = Endpoint::new(245, COMP_MISSIONPLANNER);
const VEHICLE: Endpoint = Endpoint::new(4, COMP_AUTOPILOT);
const HOME: LatLonAlt = LatLonAlt::new(-35.3632, 149.1652, 584.0);

fn config() -> PipelineConfig {
    PipelineConfig {
        me: GCS,
        retry: RetryConfig {
            step_timeout: Duration::from_millis(300),
            retries: 3,
        },
        attempts: 2,
        backoff: Duration::from_millis(100),
        arm_timeout: Duration::from_secs(20),
        arm_retry: Duration::from_millis(500),
        armed_confirm: Duration::from_secs(3),
    }
}

/// Home slot, takeoff at home, one waypoint.
fn ardupilot_run() -> MissionRun {
    let (lat, lon) = (-353_632_000, 1_491_652_000);
    let items = vec![
        MissionItem::global(0, CMD_NAV_WAYPOINT, lat, lon, 0.0),
        MissionItem::global(1, CMD_NAV_TAKEOFF, lat, lon, 20.0),
        MissionItem::global(2, CMD_NAV_WAYPOINT, lat - 5_000, lon, 20.0),
    ];
    MissionRun {
        family: Family::ArduPilot,
        items,
        fence: None,
        first_seq: 1,
        airborne: false,
        start: true,
        hold_first: None,
        required: Vec::new(),
    }
}

/// Runs the pipeline against the simulated vehicle for `secs`, in 20 ms steps, feeding the
/// vehicle's heartbeats and STATUSTEXTs as the bridge does.
fn fly(p: &mut Pipeline, v: &mut SimVehicle, now: &mut Instant, secs: f64) -> Vec<PipelineEvent> {
    let mut events = Vec::new();
    let end = *now + Duration::from_secs_f64(secs);
    while *now < end {
        *now += Duration::from_millis(20);
        v.handle_timeout(*now);
        if p.poll_timeout().is_some_and(|t| t <= *now) {
            p.handle_timeout(*now);
        }
        for _ in 0..100 {
            let mut moved = false;
            while let Some(m) = p.poll_transmit() {
                v.handle_message(GCS, &m, *now);
                moved = true;
            }
            while let Some(m) = v.poll_transmit() {
                moved = true;
                match &m {
                    Msg::HEARTBEAT(h) => p.on_armed(
                        h.base_mode
                            .contains(dialect::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED),
                        *now,
                    ),
                    Msg::STATUSTEXT(t) => {
                        let end = t.text.iter().position(|&b| b == 0).unwrap_or(50);
                        p.on_status(String::from_utf8_lossy(&t.text[..end]).into_owned());
                    }
                    _ => {}
                }
                p.handle_message(VEHICLE, &m, *now);
            }
            if !moved {
                break;
            }
        }
        events.extend(std::iter::from_fn(|| p.poll_event()));
    }
    events
}

fn ardupilot(arm_after_s: f64, t0: Instant) -> SimVehicle {
    let mut cfg = SimConfig::new(VEHICLE.system, HOME);
    cfg.flavour = Flavour::ArduPilot;
    cfg.uploads_refused_for = Duration::ZERO;
    cfg.arm_after = Some(Duration::from_secs_f64(arm_after_s));
    SimVehicle::new(cfg, t0)
}

#[test]
fn arming_is_asked_again_within_its_window_with_the_vehicle_s_reasons() {
    let t0 = Instant::now();
    let mut v = ardupilot(6.0, t0);
    let mut p = Pipeline::new(config(), VEHICLE);
    let mut now = t0;
    p.run(ardupilot_run(), now);
    let events = fly(&mut p, &mut v, &mut now, 12.0);
    assert!(p.is_flying(), "{events:?}");
    let refusals: Vec<&String> = events
        .iter()
        .filter_map(|e| match e {
            PipelineEvent::CommandFailed {
                reason,
                final_attempt: false,
                ..
            } => Some(reason),
            _ => None,
        })
        .collect();
    // Far more refusals than `attempts` (2): the arming window decides, every 0.5 s.
    assert!(refusals.len() >= 8, "{refusals:?}");
    assert!(
        refusals
            .iter()
            .all(|r| r.starts_with("MAV_CMD_COMPONENT_ARM_DISARM: MAV_RESULT_FAILED (Arm: ")),
        "{refusals:?}"
    );
    assert!(events.contains(&PipelineEvent::MissionStarted { first_seq: 1 }));
    assert!(
        events
            .iter()
            .any(|e| matches!(e, PipelineEvent::UploadDone { verified: true, .. })),
        "read back in ArduPilot's form"
    );
}

#[test]
fn a_vehicle_that_never_arms_is_given_up_when_the_window_ends() {
    let t0 = Instant::now();
    let mut v = ardupilot(1000.0, t0);
    let mut cfg = config();
    cfg.arm_timeout = Duration::from_secs(3);
    let mut p = Pipeline::new(cfg, VEHICLE);
    let mut now = t0;
    p.run(ardupilot_run(), now);
    let events = fly(&mut p, &mut v, &mut now, 6.0);
    let last = events
        .iter()
        .rev()
        .find(|e| matches!(e, PipelineEvent::CommandFailed { .. }));
    assert!(
        matches!(last, Some(PipelineEvent::CommandFailed { final_attempt: true, reason, .. }) if reason.ends_with("not armed within arm_timeout_s")),
        "{last:?}"
    );
    assert_eq!(events.last(), Some(&PipelineEvent::GaveUp));
    assert!(!p.is_active());
}

/// Answers the pipeline's last command with `result`.
fn ack(p: &mut Pipeline, result: MavResult, now: Instant) -> MavCmd {
    let Some(Msg::COMMAND_LONG(c)) = p.poll_transmit() else {
        panic!("a command was sent")
    };
    let a = Msg::COMMAND_ACK(dialect::COMMAND_ACK_DATA {
        command: c.command,
        result,
        progress: 0,
        result_param2: 0,
        target_system: GCS.system,
        target_component: GCS.component,
    });
    p.handle_message(VEHICLE, &a, now);
    c.command
}

/// A pipeline at the start of its start sequence (the uploads skipped by a run that does not
/// upload anything is not possible, so the sequence is set up directly).
fn starting(family: Family, t0: Instant) -> Pipeline {
    let mut p = Pipeline::new(config(), VEHICLE);
    p.run = Some(MissionRun {
        family,
        ..ardupilot_run()
    });
    let first = p.start_stage().unwrap();
    p.begin(first, t0);
    p.flush(t0);
    p
}

#[test]
fn mission_start_waits_for_a_heartbeat_that_says_armed() {
    let t0 = Instant::now();
    let mut p = starting(Family::ArduPilot, t0);
    assert_eq!(
        ack(&mut p, MavResult::MAV_RESULT_ACCEPTED, t0),
        MavCmd::MAV_CMD_DO_SET_MODE
    );
    assert_eq!(
        ack(&mut p, MavResult::MAV_RESULT_ACCEPTED, t0),
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM
    );
    assert!(
        p.poll_transmit().is_none(),
        "no MISSION_START on the acknowledgement alone"
    );
    p.on_armed(false, t0 + Duration::from_millis(500));
    assert!(p.poll_transmit().is_none());
    p.on_armed(true, t0 + Duration::from_secs(1));
    let Some(Msg::COMMAND_LONG(c)) = p.poll_transmit() else {
        panic!()
    };
    assert_eq!(
        (c.command, c.param1, c.param2),
        (MavCmd::MAV_CMD_MISSION_START, 0.0, 0.0)
    );
}

#[test]
fn a_vehicle_that_disarmed_before_its_start_is_armed_again() {
    let t0 = Instant::now();
    let mut p = starting(Family::Px4, t0);
    ack(&mut p, MavResult::MAV_RESULT_ACCEPTED, t0);
    ack(&mut p, MavResult::MAV_RESULT_ACCEPTED, t0);
    p.on_armed(true, t0);
    // PX4 disarmed itself meanwhile and refuses the start.
    p.on_armed(false, t0);
    assert_eq!(
        ack(&mut p, MavResult::MAV_RESULT_DENIED, t0),
        MavCmd::MAV_CMD_MISSION_START
    );
    let later = t0 + Duration::from_secs(1);
    p.handle_timeout(later);
    let Some(Msg::COMMAND_LONG(c)) = p.poll_transmit() else {
        panic!("retried")
    };
    assert_eq!(c.command, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
}

#[test]
fn a_hold_stops_the_mission_in_the_family_s_own_mode() {
    let t0 = Instant::now();
    let mut p = Pipeline::new(config(), VEHICLE);
    p.hold(Family::Px4, Hold::Loiter, t0);
    let Some(Msg::COMMAND_LONG(c)) = p.poll_transmit() else {
        panic!()
    };
    assert_eq!(
        (c.command, c.param1, c.param2, c.param3),
        (
            MavCmd::MAV_CMD_DO_SET_MODE,
            1.0,
            px4_mode::MAIN_AUTO as f32,
            px4_mode::SUB_LOITER as f32
        )
    );
    let a = Msg::COMMAND_ACK(dialect::COMMAND_ACK_DATA {
        command: c.command,
        result: MavResult::MAV_RESULT_ACCEPTED,
        progress: 0,
        result_param2: 0,
        target_system: GCS.system,
        target_component: GCS.component,
    });
    p.handle_message(VEHICLE, &a, t0);
    assert_eq!(
        p.poll_event(),
        Some(PipelineEvent::Held {
            hold: Hold::Loiter,
            result: "MAV_RESULT_ACCEPTED".into()
        })
    );
    assert!(!p.is_active());
}

#[test]
fn the_start_moves_on_only_before_the_start_sequence_begins() {
    let t0 = Instant::now();
    let mut now = t0;
    let mut v = ardupilot(0.0, t0);
    let mut p = Pipeline::new(config(), VEHICLE);
    p.run(ardupilot_run(), now);
    // Uploading: the start can move on, never back.
    assert!(p.start_later(2, now));
    assert!(!p.start_later(1, now));
    let events = fly(&mut p, &mut v, &mut now, 30.0);
    assert!(
        events.contains(&PipelineEvent::MissionStarted { first_seq: 2 }),
        "{events:?}"
    );
    // Started: too late.
    assert!(!p.start_later(3, now));
}

#[test]
fn an_in_flight_start_under_way_begins_again_at_the_later_item() {
    let t0 = Instant::now();
    let mut p = Pipeline::new(config(), VEHICLE);
    let mut run = ardupilot_run();
    run.airborne = true;
    p.adopt(run.clone());
    p.run(run, t0);
    // Answer the upload until the start sequence sends its first command.
    let mut v = ardupilot(0.0, t0);
    let mut now = t0;
    let first_command = loop {
        now += Duration::from_millis(20);
        v.handle_timeout(now);
        let msg = p.poll_transmit();
        match msg {
            Some(Msg::COMMAND_LONG(c)) => break c,
            Some(m) => v.handle_message(GCS, &m, now),
            None => {}
        }
        while let Some(m) = v.poll_transmit() {
            p.handle_message(VEHICLE, &m, now);
        }
        assert!(now < t0 + Duration::from_secs(10), "no start command");
    };
    assert_eq!(
        first_command.command,
        MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT
    );
    assert_eq!(first_command.param1, 1.0);
    // The ack is not in yet: the start begins again at item 2.
    assert!(p.start_later(2, now));
    let again = std::iter::from_fn(|| p.poll_transmit())
        .find_map(|m| match m {
            Msg::COMMAND_LONG(c) => Some(c),
            _ => None,
        })
        .expect("the start sent again");
    assert_eq!(again.command, MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT);
    assert_eq!(again.param1, 2.0);
}

#[test]
fn an_upload_without_a_waypoint_at_a_required_target_is_never_started() {
    let t0 = Instant::now();
    let mut v = ardupilot(0.0, t0);
    let mut p = Pipeline::new(config(), VEHICLE);
    let mut now = t0;
    let mut run = ardupilot_run();
    let (lat, lon) = (run.items[2].x, run.items[2].y);
    // Target 4 is the waypoint uploaded; target 9 is 2e-7 degrees (2 cm) east of it: no item
    // flies it.
    run.required = vec![
        Required {
            target: 4,
            lat,
            lon,
        },
        Required {
            target: 9,
            lat,
            lon: lon + 2,
        },
    ];
    p.run(run, now);
    let events = fly(&mut p, &mut v, &mut now, 6.0);
    assert!(
        events.contains(&PipelineEvent::Incomplete { missing: vec![9] }),
        "{events:?}"
    );
    assert!(
        events.iter().all(|e| !matches!(
            e,
            PipelineEvent::MissionStarted { .. } | PipelineEvent::CommandFailed { .. }
        )),
        "never armed nor started: {events:?}"
    );
    assert!(!p.is_active() && !p.is_flying());
    assert!(!v.is_armed(), "the vehicle stays on the ground");
    // The same upload with every required target covered starts.
    let mut p = Pipeline::new(config(), VEHICLE);
    let mut run = ardupilot_run();
    run.required = vec![Required {
        target: 4,
        lat,
        lon: lon + 1,
    }];
    p.run(run, now);
    let events = fly(&mut p, &mut v, &mut now, 6.0);
    assert!(p.is_flying(), "within one degE7 of rounding: {events:?}");
}

#[test]
fn an_airborne_vehicle_with_an_incomplete_upload_is_told_to_hold() {
    let t0 = Instant::now();
    let mut v = ardupilot(0.0, t0);
    let mut now = t0;
    let mut p = Pipeline::new(config(), VEHICLE);
    p.run(ardupilot_run(), now);
    fly(&mut p, &mut v, &mut now, 20.0);
    assert!(p.is_flying() && v.is_armed());
    let mut run = ardupilot_run();
    run.airborne = true;
    run.items[2].x -= 3_000;
    run.required = vec![Required {
        target: 1,
        lat: 0,
        lon: 0,
    }];
    p.run(run, now);
    let events = fly(&mut p, &mut v, &mut now, 6.0);
    let incomplete = events
        .iter()
        .position(|e| *e == PipelineEvent::Incomplete { missing: vec![1] });
    let held = events.iter().position(|e| {
        matches!(e, PipelineEvent::Held { hold: Hold::Loiter, result } if result == "MAV_RESULT_ACCEPTED")
    });
    assert!(
        matches!((incomplete, held), (Some(a), Some(b)) if a < b),
        "{events:?}"
    );
    assert!(events
        .iter()
        .all(|e| !matches!(e, PipelineEvent::MissionStarted { .. })));
}
