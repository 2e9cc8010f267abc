use std::time::Duration;

use serde_json::Value;

use super::*;
use crate::bridge::events::{
    EventKind, Hold, IncompleteAt, MissionKind, PipelineEvent, Release, Tier, Trigger,
};

#[test]
fn json_lines_carry_time_name_and_fields() {
    let e = Event {
        t: 1.23456,
        kind: EventKind::TargetReached {
            vehicle: "uav1".into(),
            target: "t3".into(),
        },
    };
    let v: Value = serde_json::from_str(&to_json_line(&e)).unwrap();
    assert_eq!(v["event"], "target_reached");
    assert_eq!(v["t"], 1.235);
    assert_eq!(v["vehicle"], "uav1");
    assert_eq!(v["target"], "t3");
    assert!(e.to_string().contains("t3 by uav1"));
}

fn strings(s: &[&str]) -> Vec<String> {
    s.iter().map(|s| s.to_string()).collect()
}

/// The upload latency of the pinned `upload_done` lines, as the bridge turns it into ms.
const LATENCY: Duration = Duration::from_micros(1_234_567);

fn pipeline(vehicle: &str, event: PipelineEvent) -> EventKind {
    EventKind::Pipeline {
        vehicle: vehicle.into(),
        event,
    }
}

/// One event of every kind (and of every branch of its summary).
fn every_kind() -> Vec<Event> {
    let kinds = vec![
        EventKind::VehicleDiscovered {
            vehicle: "uav1".into(),
            system: 1,
            autopilot: "ArduPilot".into(),
        },
        EventKind::VehicleIgnored { system: 42 },
        EventKind::VehicleMissing {
            vehicle: "uav3".into(),
        },
        EventKind::Plan {
            trigger: Trigger::Startup,
            vehicles: vec![
                ("uav1".into(), strings(&["t1", "t2"])),
                ("uav2".into(), vec![]),
            ],
            mission_time: 123.456,
            objective: 130.0,
            solve_ms: 12.5,
            geometry_ms: 4.0,
            latency_ms: 20.25,
        },
        EventKind::PlanFailed {
            trigger: Trigger::VehicleLost("uav2".into()),
            reason: "no vehicle can reach t3".into(),
        },
        EventKind::PlanSuperseded {
            trigger: Trigger::FenceReceived,
            by: Trigger::TargetsReceived,
        },
        pipeline(
            "uav1",
            PipelineEvent::UploadStarted {
                kind: MissionKind::Mission,
                items: 7,
            },
        ),
        pipeline(
            "uav1",
            PipelineEvent::UploadDone {
                kind: MissionKind::Fence,
                latency: LATENCY,
                verified: true,
            },
        ),
        pipeline(
            "uav2",
            PipelineEvent::UploadDone {
                kind: MissionKind::Mission,
                latency: Duration::from_millis(250),
                verified: false,
            },
        ),
        pipeline(
            "uav2",
            PipelineEvent::UploadFailed {
                kind: MissionKind::Mission,
                reason: "MAV_MISSION_NO_SPACE".into(),
                attempt: 1,
                final_attempt: false,
            },
        ),
        pipeline(
            "uav2",
            PipelineEvent::UploadFailed {
                kind: MissionKind::Fence,
                reason: "no MISSION_ACK".into(),
                attempt: 8,
                final_attempt: true,
            },
        ),
        pipeline(
            "uav1",
            PipelineEvent::CommandFailed {
                command: "MAV_CMD_COMPONENT_ARM_DISARM".into(),
                reason: "MAV_RESULT_FAILED (Arm: Gyros inconsistent)".into(),
                attempt: 2,
                final_attempt: false,
            },
        ),
        pipeline(
            "uav1",
            PipelineEvent::CommandFailed {
                command: "MAV_CMD_MISSION_START".into(),
                reason: "no COMMAND_ACK".into(),
                attempt: 8,
                final_attempt: true,
            },
        ),
        pipeline("uav1", PipelineEvent::MissionStarted { first_seq: 2 }),
        EventKind::TargetReached {
            vehicle: "uav1".into(),
            target: "t3".into(),
        },
        EventKind::VehicleLost {
            vehicle: "uav2".into(),
            unvisited: strings(&["t4", "t5"]),
            withheld: vec![],
        },
        EventKind::VehicleLost {
            vehicle: "uav2".into(),
            unvisited: vec![],
            withheld: strings(&["t4"]),
        },
        EventKind::WithheldReleased {
            vehicle: "uav2".into(),
            targets: strings(&["t4"]),
            reason: Release::Heard,
        },
        EventKind::WithheldReleased {
            vehicle: "uav2".into(),
            targets: vec![],
            reason: Release::Expired,
        },
        EventKind::VehicleReturned {
            vehicle: "uav2".into(),
        },
        EventKind::MissionIncomplete {
            vehicle: "uav1".into(),
            missing: strings(&["t1", "t2"]),
            at: IncompleteAt::Build,
            reason: "no path passes t1".into(),
        },
        EventKind::MissionIncomplete {
            vehicle: "uav1".into(),
            missing: strings(&["t2"]),
            at: IncompleteAt::Upload,
            reason: "the upload read back has no waypoint at them".into(),
        },
        EventKind::VehicleLeftMission {
            vehicle: "uav3".into(),
            unvisited: strings(&["t6"]),
        },
        EventKind::Replan {
            trigger: Trigger::GaveUp("uav2".into()),
            tier: Tier::SubTeam,
            latency_ms: 3.5,
            objective_before: None,
            objective_after: 99.0,
            touched: vec![],
            tried: vec![(Tier::Local, None, 0.5), (Tier::SubTeam, Some(99.0), 3.0)],
        },
        EventKind::Replan {
            trigger: Trigger::StaleMission("uav1".into()),
            tier: Tier::Full,
            latency_ms: 41.125,
            objective_before: Some(150.25),
            objective_after: f64::INFINITY,
            touched: strings(&["uav1", "uav3"]),
            tried: vec![(Tier::Full, Some(f64::NAN), 40.0)],
        },
        EventKind::AllTargetsVisited {
            mission_time: 300.0,
        },
        EventKind::Resuming {
            records: 120,
            visited: 3,
        },
        EventKind::VehicleResumed {
            vehicle: "uav1".into(),
            adopted: true,
            current_seq: Some(4),
            counted: strings(&["t1"]),
            reason: String::new(),
        },
        EventKind::VehicleResumed {
            vehicle: "uav2".into(),
            adopted: true,
            current_seq: None,
            counted: vec![],
            reason: String::new(),
        },
        EventKind::VehicleResumed {
            vehicle: "uav3".into(),
            adopted: false,
            current_seq: Some(0),
            counted: vec![],
            reason: "holds another mission".into(),
        },
        EventKind::Resumed {
            adopted: strings(&["uav1"]),
            open: strings(&["t5", "t6"]),
        },
        EventKind::Resumed {
            adopted: vec![],
            open: vec![],
        },
        EventKind::FenceReceived {
            from_system: 255,
            zones: strings(&["z1", "z2"]),
        },
        EventKind::TargetsReceived {
            from_system: 255,
            targets: strings(&["t7"]),
        },
        EventKind::TargetBlocked {
            target: "t7".into(),
            reason: "inside zone z1".into(),
        },
        EventKind::VehicleBlocked {
            vehicle: "uav3".into(),
            reason: "inside zone z2".into(),
        },
        EventKind::VehicleStatus {
            vehicle: "uav1".into(),
            severity: "critical",
            text: "PreArm: \"RC\" not calibrated".into(),
        },
        pipeline(
            "uav1",
            PipelineEvent::Held {
                hold: Hold::ReturnToLaunch,
                result: "MAV_RESULT_ACCEPTED".into(),
            },
        ),
        EventKind::Operators { systems: vec![] },
        EventKind::Operators {
            systems: vec![250, 255],
        },
        EventKind::OperatorRefused {
            system: 17,
            component: 190,
            link: 0,
            what: "fence upload".into(),
            result: "MAV_MISSION_DENIED",
            reason: "system 17 is not an operator".into(),
        },
        EventKind::SpoofSuspected {
            vehicle: "uav1".into(),
            system: 1,
            link: 1,
            from: "127.0.0.1:14561".into(),
            known: "127.0.0.1:14560".into(),
            count: 10,
        },
        EventKind::LinkStats {
            link: 0,
            frames: 12345,
            bad_crc: 1,
            signed_ok: 12000,
            unsigned_accepted: 2,
            unsigned_dropped: 300,
            bad_signature: 40,
            replayed: 5,
        },
        EventKind::LinkError {
            link: 2,
            error: "connection refused".into(),
        },
    ];
    let times = [0.0, 1.23456, 12.0, 0.0005, 99999.9999];
    kinds
        .into_iter()
        .enumerate()
        .map(|(i, kind)| Event {
            t: times[i % times.len()] + i as f64,
            kind,
        })
        .collect()
}

/// What `every_kind` writes today, in order: its JSON line, then its summary line. The JSON
/// lines are a contract (README, scripts reading `--events`): byte for byte, keys sorted.
const LINES: &[(&str, &str)] = &[
    (
        r#"{"autopilot":"ArduPilot","event":"vehicle_discovered","system_id":1,"t":0.0,"vehicle":"uav1"}"#,
        r#"    0.00s  vehicle_discovered   uav1 (system 1, ArduPilot)"#,
    ),
    (
        r#"{"event":"vehicle_ignored","system_id":42,"t":2.235}"#,
        r#"    2.23s  vehicle_ignored      system 42 is not in the fleet file"#,
    ),
    (
        r#"{"event":"vehicle_missing","t":14.0,"vehicle":"uav3"}"#,
        r#"   14.00s  vehicle_missing      uav3 did not report a position in time; planning without it"#,
    ),
    (
        r#"{"assignments":[{"targets":["t1","t2"],"vehicle":"uav1"},{"targets":[],"vehicle":"uav2"}],"event":"plan","geometry_ms":4.0,"latency_ms":20.25,"mission_time":123.456,"objective":130.0,"solve_ms":12.5,"t":3.001,"trigger":"startup"}"#,
        r#"    3.00s  plan                 [startup] est. mission time 123.5 s, planned in 20.2 ms; uav1: t1,t2  uav2: -"#,
    ),
    (
        r#"{"event":"plan_failed","reason":"no vehicle can reach t3","t":100004.0,"trigger":"vehicle_lost:uav2"}"#,
        r#"100004.00s  plan_failed          [vehicle_lost:uav2] no vehicle can reach t3"#,
    ),
    (
        r#"{"by":"targets_received","event":"plan_superseded","t":5.0,"trigger":"fence_received"}"#,
        r#"    5.00s  plan_superseded      [fence_received] overtaken by targets_received; its result will be dropped"#,
    ),
    (
        r#"{"event":"upload_started","items":7,"mission_type":"mission","t":7.235,"vehicle":"uav1"}"#,
        r#"    7.23s  upload_started       uav1: mission of 7 items"#,
    ),
    (
        r#"{"event":"upload_done","latency_ms":1234.567,"mission_type":"fence","t":19.0,"vehicle":"uav1","verified":true}"#,
        r#"   19.00s  upload_done          uav1: fence accepted and read back identical after 1235 ms"#,
    ),
    (
        r#"{"event":"upload_done","latency_ms":250.0,"mission_type":"mission","t":8.001,"vehicle":"uav2","verified":false}"#,
        r#"    8.00s  upload_done          uav2: mission accepted (not read back) after 250 ms"#,
    ),
    (
        r#"{"attempt":1,"event":"upload_failed","final":false,"mission_type":"mission","reason":"MAV_MISSION_NO_SPACE","t":100009.0,"vehicle":"uav2"}"#,
        r#"100009.00s  upload_failed        uav2: mission attempt 1 failed: MAV_MISSION_NO_SPACE"#,
    ),
    (
        r#"{"attempt":8,"event":"upload_failed","final":true,"mission_type":"fence","reason":"no MISSION_ACK","t":10.0,"vehicle":"uav2"}"#,
        r#"   10.00s  upload_failed        uav2: fence attempt 8 failed: no MISSION_ACK (giving up)"#,
    ),
    (
        r#"{"attempt":2,"command":"MAV_CMD_COMPONENT_ARM_DISARM","event":"command_failed","final":false,"result":"MAV_RESULT_FAILED (Arm: Gyros inconsistent)","t":12.235,"vehicle":"uav1"}"#,
        r#"   12.23s  command_failed       uav1: attempt 2: MAV_RESULT_FAILED (Arm: Gyros inconsistent)"#,
    ),
    (
        r#"{"attempt":8,"command":"MAV_CMD_MISSION_START","event":"command_failed","final":true,"result":"no COMMAND_ACK","t":24.0,"vehicle":"uav1"}"#,
        r#"   24.00s  command_failed       uav1: attempt 8: no COMMAND_ACK (giving up)"#,
    ),
    (
        r#"{"event":"mission_started","first_seq":2,"t":13.001,"vehicle":"uav1"}"#,
        r#"   13.00s  mission_started      uav1 from item 2"#,
    ),
    (
        r#"{"event":"target_reached","t":100014.0,"target":"t3","vehicle":"uav1"}"#,
        r#"100014.00s  target_reached       t3 by uav1"#,
    ),
    (
        r#"{"event":"vehicle_lost","t":15.0,"unvisited":["t4","t5"],"vehicle":"uav2","withheld":[]}"#,
        r#"   15.00s  vehicle_lost         uav2; unvisited: t4,t5"#,
    ),
    (
        r#"{"event":"vehicle_lost","t":17.235,"unvisited":[],"vehicle":"uav2","withheld":["t4"]}"#,
        r#"   17.23s  vehicle_lost         uav2; unvisited: ; withheld: t4"#,
    ),
    (
        r#"{"event":"withheld_released","reason":"heard","t":29.0,"targets":["t4"],"vehicle":"uav2"}"#,
        r#"   29.00s  withheld_released    uav2 (heard): t4"#,
    ),
    (
        r#"{"event":"withheld_released","reason":"expired","t":18.001,"targets":[],"vehicle":"uav2"}"#,
        r#"   18.00s  withheld_released    uav2 (expired): "#,
    ),
    (
        r#"{"event":"vehicle_returned","t":100019.0,"vehicle":"uav2"}"#,
        r#"100019.00s  vehicle_returned     uav2"#,
    ),
    (
        r#"{"at":"build","event":"mission_incomplete","missing":["t1","t2"],"reason":"no path passes t1","t":20.0,"vehicle":"uav1"}"#,
        r#"   20.00s  mission_incomplete   uav1: not flown, lacks t1,t2 (build: no path passes t1); replanning"#,
    ),
    (
        r#"{"at":"upload","event":"mission_incomplete","missing":["t2"],"reason":"the upload read back has no waypoint at them","t":22.235,"vehicle":"uav1"}"#,
        r#"   22.23s  mission_incomplete   uav1: not flown, lacks t2 (upload: the upload read back has no waypoint at them); replanning"#,
    ),
    (
        r#"{"event":"vehicle_left_mission","t":34.0,"unvisited":["t6"],"vehicle":"uav3"}"#,
        r#"   34.00s  vehicle_left_mission uav3; unvisited: t6"#,
    ),
    (
        r#"{"event":"replan","j_after":99.0,"j_before":null,"latency_ms":3.5,"t":23.001,"tier":"subteam","tiers_tried":[{"j":null,"ms":0.5,"tier":"local"},{"j":99.0,"ms":3.0,"tier":"subteam"}],"trigger":"gave_up:uav2","vehicles_touched":[]}"#,
        r#"   23.00s  replan               gave_up:uav2: subteam in 3.5 ms, J - -> 99.0, no mission changed"#,
    ),
    (
        r#"{"event":"replan","j_after":null,"j_before":150.25,"latency_ms":41.125,"t":100024.0,"tier":"full","tiers_tried":[{"j":null,"ms":40.0,"tier":"full"}],"trigger":"stale_mission:uav1","vehicles_touched":["uav1","uav3"]}"#,
        r#"100024.00s  replan               stale_mission:uav1: full in 41.1 ms, J 150.2 -> inf, missions changed: uav1,uav3"#,
    ),
    (
        r#"{"event":"all_targets_visited","mission_time":300.0,"t":25.0}"#,
        r#"   25.00s  all_targets_visited  after 300.0 s"#,
    ),
    (
        r#"{"event":"resuming","records":120,"t":27.235,"visited":3}"#,
        r#"   27.23s  resuming             120 journal records, 3 targets visited"#,
    ),
    (
        r#"{"adopted":true,"counted":["t1"],"current_seq":4,"event":"vehicle_resumed","reason":"","t":39.0,"vehicle":"uav1"}"#,
        r#"   39.00s  vehicle_resumed      uav1 kept on its mission at item 4; passed meanwhile: t1"#,
    ),
    (
        r#"{"adopted":true,"counted":[],"current_seq":null,"event":"vehicle_resumed","reason":"","t":28.001,"vehicle":"uav2"}"#,
        r#"   28.00s  vehicle_resumed      uav2 kept on its mission at item ?"#,
    ),
    (
        r#"{"adopted":false,"counted":[],"current_seq":0,"event":"vehicle_resumed","reason":"holds another mission","t":100029.0,"vehicle":"uav3"}"#,
        r#"100029.00s  vehicle_resumed      uav3 replanned: holds another mission"#,
    ),
    (
        r#"{"adopted":["uav1"],"event":"resumed","open":["t5","t6"],"t":30.0}"#,
        r#"   30.00s  resumed              kept uav1; planning t5,t6"#,
    ),
    (
        r#"{"adopted":[],"event":"resumed","open":[],"t":32.235}"#,
        r#"   32.23s  resumed              kept none; planning nothing"#,
    ),
    (
        r#"{"event":"fence_received","from_system":255,"t":44.0,"zones":["z1","z2"]}"#,
        r#"   44.00s  fence_received       from system 255: 2 zone(s) z1,z2"#,
    ),
    (
        r#"{"event":"targets_received","from_system":255,"t":33.001,"targets":["t7"]}"#,
        r#"   33.00s  targets_received     from system 255: t7"#,
    ),
    (
        r#"{"event":"target_blocked","reason":"inside zone z1","t":100034.0,"target":"t7"}"#,
        r#"100034.00s  target_blocked       t7: inside zone z1 (kept for later)"#,
    ),
    (
        r#"{"event":"vehicle_blocked","reason":"inside zone z2","t":35.0,"vehicle":"uav3"}"#,
        r#"   35.00s  vehicle_blocked      uav3: inside zone z2 (left out of this plan)"#,
    ),
    (
        r#"{"event":"vehicle_status","severity":"critical","t":37.235,"text":"PreArm: \"RC\" not calibrated","vehicle":"uav1"}"#,
        r#"   37.23s  vehicle_status       uav1 [critical] PreArm: "RC" not calibrated"#,
    ),
    (
        r#"{"event":"vehicle_held","hold":"rtl","result":"MAV_RESULT_ACCEPTED","t":49.0,"vehicle":"uav1"}"#,
        r#"   49.00s  vehicle_held         uav1 told to rtl instead of its old mission: MAV_RESULT_ACCEPTED"#,
    ),
    (
        r#"{"event":"operators","systems":[],"t":38.001}"#,
        r#"   38.00s  operators            none configured: fence and target uploads are refused"#,
    ),
    (
        r#"{"event":"operators","systems":[250,255],"t":100039.0}"#,
        r#"100039.00s  operators            systems 250, 255 may upload fences and targets"#,
    ),
    (
        r#"{"component":190,"event":"operator_refused","link":0,"reason":"system 17 is not an operator","result":"MAV_MISSION_DENIED","system_id":17,"t":40.0,"what":"fence upload"}"#,
        r#"   40.00s  operator_refused     system 17: fence upload refused (MAV_MISSION_DENIED): system 17 is not an operator"#,
    ),
    (
        r#"{"count":10,"event":"spoof_suspected","from":"127.0.0.1:14561","known":"127.0.0.1:14560","link":1,"system_id":1,"t":42.235,"vehicle":"uav1"}"#,
        r#"   42.23s  spoof_suspected      uav1: frame 10 from 127.0.0.1:14561, the vehicle is at 127.0.0.1:14560; ignored"#,
    ),
    (
        r#"{"bad_crc":1,"bad_signature":40,"event":"link_stats","frames":12345,"link":0,"replayed":5,"signed_ok":12000,"t":54.0,"unsigned_accepted":2,"unsigned_dropped":300}"#,
        r#"   54.00s  link_stats           link 0: 12345 frames, 12000 signed; dropped 300 unsigned, 40 badly signed, 5 replayed"#,
    ),
    (
        r#"{"error":"connection refused","event":"link_error","link":2,"t":43.001}"#,
        r#"   43.00s  link_error           link 2: connection refused (reopening)"#,
    ),
];

#[test]
fn every_kind_keeps_its_json_line_and_its_summary_line() {
    let events = every_kind();
    assert_eq!(events.len(), LINES.len());
    for (e, (json, summary)) in events.iter().zip(LINES) {
        assert_eq!(to_json_line(e), *json);
        assert_eq!(e.to_string(), *summary);
    }
}

#[test]
fn the_pipeline_events_the_bridge_acts_on_have_lines_too() {
    let lines: Vec<String> = [
        PipelineEvent::Accepted {
            kind: MissionKind::Mission,
        },
        PipelineEvent::Pointed { first_seq: 3 },
        PipelineEvent::GaveUp,
        PipelineEvent::Incomplete {
            missing: vec![0, 4],
        },
    ]
    .into_iter()
    .map(|event| {
        let e = Event {
            t: 1.0,
            kind: pipeline("uav1", event),
        };
        format!("{}\n{e}", to_json_line(&e))
    })
    .collect();
    assert_eq!(
        lines,
        [
            r#"{"event":"upload_accepted","mission_type":"mission","t":1.0,"vehicle":"uav1"}
    1.00s  upload_accepted      uav1: mission accepted, reading it back"#,
            r#"{"event":"mission_pointed","first_seq":3,"t":1.0,"vehicle":"uav1"}
    1.00s  mission_pointed      uav1 pointed at item 3"#,
            r#"{"event":"gave_up","t":1.0,"vehicle":"uav1"}
    1.00s  gave_up              uav1: its mission never got flying; giving up"#,
            r#"{"event":"upload_incomplete","missing":[0,4],"t":1.0,"vehicle":"uav1"}
    1.00s  upload_incomplete    uav1: the mission read back lacks 2 assigned target(s); not started"#,
        ]
    );
}
