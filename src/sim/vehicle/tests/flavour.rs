//! Each behaviour of the real ArduCopter and PX4 that the research notes (9.1, 9.2) record,
//! reproduced by the model: a ground station's view, with explicit instants.

use super::*;
use super::{command, exchange, fly, mission, GCS, HOME};
use crate::mavlink::autopilot::{ardupilot_mode, px4_mode};
use crate::mavlink::items::{fence_items, FenceRegion, CMD_DO_CHANGE_SPEED, CMD_NAV_LOITER_TIME};
use crate::mavlink::transfer::{Download, Outcome, Transfer, Upload};

fn vehicle(flavour: Flavour, speedup: f64, t0: Instant) -> SimVehicle {
    let mut cfg = SimConfig::new(9, HOME);
    cfg.flavour = flavour;
    cfg.speedup = speedup;
    SimVehicle::new(cfg, t0)
}

pub(super) fn upload(
    v: &mut SimVehicle,
    kind: MissionKind,
    items: Vec<MissionItem>,
    now: Instant,
) -> Vec<Msg> {
    let mut up = Upload::new(GCS, v.me, kind, items, RetryConfig::GROUND_STATION, now);
    let mut seen = Vec::new();
    for _ in 0..1000 {
        let mut moved = false;
        while let Some(m) = up.poll_transmit() {
            v.handle_message(GCS, &m, now);
            moved = true;
        }
        while let Some(m) = v.poll_transmit() {
            up.handle_message(v.me, &m, now);
            seen.push(m);
            moved = true;
        }
        if !moved {
            break;
        }
    }
    assert!(matches!(up.outcome(), Some(Ok(_))), "{:?}", up.outcome());
    seen
}

fn download(v: &mut SimVehicle, kind: MissionKind, now: Instant) -> Vec<MissionItem> {
    let mut d = Download::new(GCS, v.me, kind, RetryConfig::GROUND_STATION, now);
    exchange(v, &mut d, now);
    match d.outcome() {
        Some(Ok(Outcome::Items(items))) => items.clone(),
        other => panic!("download: {other:?}"),
    }
}

pub(super) fn send(
    v: &mut SimVehicle,
    cmd: MavCmd,
    p: [f32; 3],
    now: Instant,
) -> (MavResult, Vec<String>) {
    let mut msg = command(cmd, p[0], p[1], 0.0, v.system_id());
    if let Msg::COMMAND_LONG(c) = &mut msg {
        c.param3 = p[2];
    }
    v.handle_message(GCS, &msg, now);
    let out: Vec<Msg> = std::iter::from_fn(|| v.poll_transmit()).collect();
    let texts = out.iter().filter_map(status_text).collect();
    let result = out
        .iter()
        .find_map(|m| match m {
            Msg::COMMAND_ACK(a) if a.command == cmd => Some(a.result),
            _ => None,
        })
        // Test helper: a missing acknowledgement is the failure the test reports.
        .expect("an acknowledgement");
    (result, texts)
}

fn status_text(m: &Msg) -> Option<String> {
    match m {
        Msg::STATUSTEXT(t) => Some(
            String::from_utf8_lossy(&t.text[..])
                .trim_end_matches('\0')
                .to_string(),
        ),
        _ => None,
    }
}

fn heartbeat_mode(out: &[Msg]) -> Option<u32> {
    out.iter().rev().find_map(|m| match m {
        Msg::HEARTBEAT(h) => Some(h.custom_mode),
        _ => None,
    })
}

#[test]
fn ardupilot_reads_back_its_own_form_and_flies_whole_second_loiters() {
    let t0 = Instant::now();
    let mut v = vehicle(Flavour::ArduPilot, 10.0, t0);
    let mut now = t0;
    fly(&mut v, &mut now, 0.3); // GPS ready at 2 simulated seconds
    let frame = LocalFrame::new(HOME);
    let mut items = mission(&frame, true);
    let mut loiter = items[2];
    loiter.command = CMD_NAV_LOITER_TIME;
    loiter.param1 = 4.2;
    items[2] = loiter;
    upload(&mut v, MissionKind::Mission, items.clone(), now);
    let read = download(&mut v, MissionKind::Mission, now);
    assert_eq!(read.len(), items.len());
    assert_eq!(
        (read[1].frame, read[1].z),
        (3, 20.0),
        "takeoff: frame 6 as 3"
    );
    assert_eq!(
        (read[2].frame, read[2].param1, read[2].param3),
        (3, 4.0, 1.0),
        "loiter time in whole seconds, param3 = 1"
    );
    assert_eq!((read[2].x, read[2].y), (items[2].x, items[2].y));
    assert_eq!(read[4].frame, 0, "RTL has no position: frame 0");
    assert_eq!(
        (read[0].x, read[0].y),
        (deg_to_e7(HOME.lat_deg), deg_to_e7(HOME.lon_deg))
    );
    assert_ne!(read, items, "a byte comparison fails");
}

#[test]
fn ardupilot_refuses_arming_with_reasons_and_mission_start_with_parameters() {
    let t0 = Instant::now();
    let mut cfg = SimConfig::new(9, HOME);
    cfg.flavour = Flavour::ArduPilot;
    cfg.arm_after = Some(Duration::from_secs(9));
    let mut v = SimVehicle::new(cfg, t0);
    let mut now = t0;
    let mut reasons = Vec::new();
    let arm = [1.0, 0.0, 0.0];
    for _ in 0..9 {
        let (r, texts) = send(&mut v, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm, now);
        assert_eq!(r, MavResult::MAV_RESULT_FAILED);
        reasons.extend(texts);
        fly(&mut v, &mut now, 1.0);
    }
    reasons.dedup();
    assert_eq!(
        reasons,
        vec![
            "Arm: System not initialised",
            "Arm: Accels inconsistent",
            "Arm: Gyros inconsistent"
        ]
    );
    let frame = LocalFrame::new(HOME);
    upload(&mut v, MissionKind::Mission, mission(&frame, true), now);
    let guided = [1.0, ardupilot_mode::GUIDED as f32, 0.0];
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_DO_SET_MODE, guided, now).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    fly(&mut v, &mut now, 0.1);
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm, now).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let (r, texts) = send(&mut v, MavCmd::MAV_CMD_MISSION_START, [1.0, 0.0, 0.0], now);
    assert_eq!(r, MavResult::MAV_RESULT_DENIED, "first item not supported");
    assert!(texts[0].contains("first-item"), "{texts:?}");
    let start = [0.0, 0.0, 0.0];
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_MISSION_START, start, now).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(v.mode(), ardupilot_mode::AUTO);
    fly(&mut v, &mut now, 2.5);
    assert_eq!(
        v.reached().first(),
        Some(&1),
        "started at the takeoff, seq 1"
    );
}

#[test]
fn ardupilot_resumes_at_its_stored_index_unless_pointed_at_the_new_mission() {
    let t0 = Instant::now();
    let mut cfg = SimConfig::new(9, HOME);
    cfg.flavour = Flavour::ArduPilot;
    cfg.arm_after = Some(Duration::ZERO);
    cfg.speedup = 10.0;
    let mut v = SimVehicle::new(cfg, t0);
    let mut now = t0;
    fly(&mut v, &mut now, 0.3);
    let frame = LocalFrame::new(HOME);
    upload(&mut v, MissionKind::Mission, mission(&frame, true), now);
    send(&mut v, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0.0], now);
    send(
        &mut v,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0],
        now,
    );
    send(&mut v, MavCmd::MAV_CMD_MISSION_START, [0.0; 3], now);
    // Takeoff (20 m) and the first waypoint (100 m) at 10 m/s, 10x: about 1.2 s.
    while v.reached().len() < 2 {
        fly(&mut v, &mut now, 0.1);
    }
    assert_eq!(v.reached(), &[1, 2]);
    assert_eq!(v.current_seq, 3, "on its way to the second waypoint");
    // A new mission arrives in flight; a bare MISSION_START(0, 0) resumes at the stored index.
    let mut new = mission(&frame, true);
    new.remove(1);
    for (i, it) in new.iter_mut().enumerate() {
        it.seq = i as u16;
    }
    upload(&mut v, MissionKind::Mission, new.clone(), now);
    send(&mut v, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0.0], now);
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_MISSION_START, [0.0; 3], now).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    fly(&mut v, &mut now, 0.05);
    assert_eq!(
        v.current_seq, 3,
        "resumed where the old mission was, not at seq 1"
    );
    // Pointed at the first item first, it flies the new mission from there.
    let set = [1.0, 0.0, 0.0];
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT, set, now).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    send(&mut v, MavCmd::MAV_CMD_MISSION_START, [0.0; 3], now);
    assert_eq!(v.current_seq, 1);
}

/// A PX4 mission: takeoff where the vehicle is (or at 0, 0), one waypoint, RTL.
fn px4_mission(frame: &LocalFrame, takeoff_at_zero: bool, speed: Option<f32>) -> Vec<MissionItem> {
    let mut items = mission(frame, false);
    if !takeoff_at_zero {
        let g = frame.origin();
        (items[0].x, items[0].y) = (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg));
    }
    if let Some(s) = speed {
        let mut c = MissionItem::global(1, CMD_DO_CHANGE_SPEED, 0, 0, 0.0);
        (c.frame, c.param1, c.param2, c.param3) = (items::FRAME_MISSION, 1.0, s, -1.0);
        items.insert(1, c);
    }
    for (i, it) in items.iter_mut().enumerate() {
        it.seq = i as u16;
    }
    items
}

#[test]
fn px4_has_no_position_and_refuses_arming_until_its_estimator_settles() {
    let t0 = Instant::now();
    let mut cfg = SimConfig::new(9, HOME);
    cfg.flavour = Flavour::Px4;
    cfg.speedup = 10.0;
    let mut v = SimVehicle::new(cfg, t0);
    let mut now = t0;
    let out = fly(&mut v, &mut now, 2.5); // 25 simulated seconds
    assert!(!out.iter().any(|m| matches!(m, Msg::GLOBAL_POSITION_INT(_))));
    let boot_mode = px4_mode::custom_mode(px4_mode::MAIN_AUTO, px4_mode::SUB_LOITER);
    assert_eq!(heartbeat_mode(&out), Some(boot_mode));
    let hb = out.iter().find_map(|m| match m {
        Msg::HEARTBEAT(h) => Some(h.autopilot),
        _ => None,
    });
    assert_eq!(hb, Some(dialect::MavAutopilot::MAV_AUTOPILOT_PX4));
    let (r, texts) = send(
        &mut v,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0],
        now,
    );
    assert_eq!(r, MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
    assert!(
        texts.iter().any(|t| t.starts_with("Arming denied")),
        "{texts:?}"
    );
    let out = fly(&mut v, &mut now, 0.6); // 31 s: positions, streamed unasked
    assert!(out
        .iter()
        .any(|m| matches!(m, Msg::GLOBAL_POSITION_INT(p) if p.lat != 0)));
    assert_eq!(
        send(
            &mut v,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0],
            now
        )
        .0,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        "still about 2 s after the first position"
    );
    fly(&mut v, &mut now, 0.2);
    assert_eq!(
        send(
            &mut v,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0],
            now
        )
        .0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    // Armed and never taking off: disarmed after 10 simulated seconds.
    let out = fly(&mut v, &mut now, 1.1);
    assert!(!v.is_armed());
    assert!(out
        .iter()
        .filter_map(status_text)
        .any(|t| t == "Disarmed by auto preflight disarming"));
}

#[test]
fn px4_rejects_a_takeoff_at_zero_and_starts_with_the_first_item_parameter() {
    let t0 = Instant::now();
    let mut cfg = SimConfig::new(9, HOME);
    cfg.flavour = Flavour::Px4;
    cfg.speedup = 10.0;
    cfg.position_after = Duration::ZERO;
    cfg.arm_after = Some(Duration::ZERO);
    let mut v = SimVehicle::new(cfg, t0);
    let mut now = t0;
    fly(&mut v, &mut now, 0.1);
    let frame = LocalFrame::new(HOME);
    let seen = upload(
        &mut v,
        MissionKind::Mission,
        px4_mission(&frame, true, None),
        now,
    );
    #[allow(deprecated)]
    let first_request_is_legacy =
        matches!(seen.first(), Some(Msg::MISSION_REQUEST(r)) if r.seq == 0);
    assert!(first_request_is_legacy, "{:?}", seen.first());
    assert!(seen
        .iter()
        .any(|m| matches!(m, Msg::MISSION_REQUEST_INT(r) if r.seq == 1)));
    let texts: Vec<String> = seen.iter().filter_map(status_text).collect();
    let too_far = texts
        .iter()
        .find_map(|t| t.strip_prefix("First waypoint too far away: "))
        .and_then(|rest| rest.split('m').next()?.parse::<f64>().ok());
    assert!(too_far.is_some_and(|d| d > 1e6), "{texts:?}");
    send(
        &mut v,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0],
        now,
    );
    let (r, texts) = send(&mut v, MavCmd::MAV_CMD_MISSION_START, [0.0; 3], now);
    assert_eq!(r, MavResult::MAV_RESULT_DENIED);
    assert_eq!(texts, vec!["Mission start denied! No valid mission"]);
    // ArduCopter's GUIDED numbers are AUTO to PX4: refused with the invalid mission too.
    let guided = [1.0, ardupilot_mode::GUIDED as f32, 0.0];
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_DO_SET_MODE, guided, now).0,
        MavResult::MAV_RESULT_DENIED
    );
    // With the takeoff at the vehicle and a speed item, it flies the plan's speed.
    upload(
        &mut v,
        MissionKind::Mission,
        px4_mission(&frame, false, Some(8.0)),
        now,
    );
    let read = download(&mut v, MissionKind::Mission, now);
    assert_eq!(read[0].current, 1, "the active item is reported current");
    assert_eq!(read[0].frame, 6, "PX4 keeps frame 6");
    let loiter = [1.0, px4_mode::MAIN_AUTO as f32, px4_mode::SUB_LOITER as f32];
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_DO_SET_MODE, loiter, now).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(v.cruise_m_s(), 5.0, "MPC_XY_CRUISE until told");
    assert_eq!(
        send(
            &mut v,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0],
            now
        )
        .0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_MISSION_START, [0.0; 3], now).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let out = fly(&mut v, &mut now, 1.05); // a heartbeat, and the takeoff done
    assert_eq!(v.cruise_m_s(), 8.0);
    assert_eq!(v.reached()[..2], [0, 1]);
    assert_eq!(heartbeat_mode(&out), Some(px4_mode::custom_mode(4, 4)));
    // DO_SET_MISSION_CURRENT is unsupported; MISSION_START re-points a flying vehicle.
    let (r, _) = send(
        &mut v,
        MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT,
        [2.0, 0.0, 0.0],
        now,
    );
    assert_eq!(r, MavResult::MAV_RESULT_UNSUPPORTED);
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_MISSION_START, [3.0, 0.0, 0.0], now).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(v.current_seq, 3);
    // The last reached item is repeated about every second.
    let reached = v.reached().len();
    let out = fly(&mut v, &mut now, 0.05);
    let repeats = |out: &[Msg]| {
        out.iter()
            .filter(|m| matches!(m, Msg::MISSION_ITEM_REACHED(_)))
            .count()
    };
    assert_eq!(v.reached().len(), reached);
    let more = fly(&mut v, &mut now, 2.1);
    assert!(repeats(&out) + repeats(&more) >= 2, "repeated at 1 Hz");
}

#[test]
fn px4_reports_fence_vertices_in_its_own_form() {
    let t0 = Instant::now();
    let mut v = vehicle(Flavour::Px4, 1.0, t0);
    let items = fence_items(&[FenceRegion::Polygon {
        vertices: vec![(1, 2), (3, 4), (5, 6)],
        inclusion: false,
    }]);
    upload(&mut v, MissionKind::Fence, items.clone(), t0);
    let read = download(&mut v, MissionKind::Fence, t0);
    assert!(read.iter().all(|it| it.frame == 5 && it.autocontinue == 0));
    assert_eq!(
        read.iter().map(|it| it.current).collect::<Vec<_>>(),
        vec![1, 0, 0]
    );
    assert_eq!(
        read.iter().map(|it| (it.x, it.y)).collect::<Vec<_>>(),
        items.iter().map(|it| (it.x, it.y)).collect::<Vec<_>>()
    );
}
