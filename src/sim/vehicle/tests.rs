//! The vehicle model against our own transfer engines and commands, with explicit instants.

mod failsafe;
mod fence;
mod flavour;

use super::*;
use crate::mavlink::autopilot::ardupilot_mode;
use crate::mavlink::items::{CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT};
use crate::mavlink::transfer::{Transfer, Upload};

pub(super) const GCS: Endpoint = Endpoint::new(245, 190);
pub(super) const HOME: LatLonAlt = LatLonAlt::new(-35.3632, 149.1652, 584.0);

pub(super) fn command(cmd: MavCmd, p1: f32, p2: f32, p7: f32, sys: u8) -> Msg {
    Msg::COMMAND_LONG(dialect::COMMAND_LONG_DATA {
        param1: p1,
        param2: p2,
        param3: 0.0,
        param4: 0.0,
        param5: 0.0,
        param6: 0.0,
        param7: p7,
        command: cmd,
        target_system: sys,
        target_component: 1,
        confirmation: 0,
    })
}

/// Delivers everything between the vehicle and a transfer engine at `now`.
pub(super) fn exchange(v: &mut SimVehicle, t: &mut impl Transfer, now: Instant) {
    for _ in 0..1000 {
        let mut moved = false;
        while let Some(m) = t.poll_transmit() {
            v.handle_message(GCS, &m, now);
            moved = true;
        }
        while let Some(m) = v.poll_transmit() {
            t.handle_message(v.me, &m, now);
            moved = true;
        }
        if !moved {
            return;
        }
    }
}

pub(super) fn acks(v: &mut SimVehicle) -> Vec<(MavCmd, MavResult)> {
    std::iter::from_fn(|| v.poll_transmit())
        .filter_map(|m| match m {
            Msg::COMMAND_ACK(a) => Some((a.command, a.result)),
            _ => None,
        })
        .collect()
}

pub(super) fn mission(frame: &LocalFrame, home_slot: bool) -> Vec<MissionItem> {
    let at = |e: f64, n: f64| {
        let g = frame.to_geodetic(Vector3::new(e, n, 0.0));
        (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg))
    };
    let mut items = Vec::new();
    if home_slot {
        items.push(MissionItem::global(0, CMD_NAV_WAYPOINT, 0, 0, 0.0));
    }
    items.push(MissionItem::global(
        items.len() as u16,
        CMD_NAV_TAKEOFF,
        0,
        0,
        20.0,
    ));
    let (a, b) = at(100.0, 0.0);
    items.push(MissionItem::global(
        items.len() as u16,
        CMD_NAV_WAYPOINT,
        a,
        b,
        20.0,
    ));
    let (a, b) = at(100.0, 100.0);
    items.push(MissionItem::global(
        items.len() as u16,
        CMD_NAV_WAYPOINT,
        a,
        b,
        20.0,
    ));
    items.push(MissionItem::global(
        items.len() as u16,
        CMD_NAV_RETURN_TO_LAUNCH,
        0,
        0,
        0.0,
    ));
    items
}

/// Runs the vehicle for `secs` of real time in 20 ms steps.
pub(super) fn fly(v: &mut SimVehicle, now: &mut Instant, secs: f64) -> Vec<Msg> {
    let mut out = Vec::new();
    let end = *now + Duration::from_secs_f64(secs);
    while *now < end {
        *now += Duration::from_millis(20);
        v.handle_timeout(*now);
        out.extend(std::iter::from_fn(|| v.poll_transmit()));
    }
    out
}

#[test]
fn flies_an_uploaded_mission_and_reports_every_item() {
    let t0 = Instant::now();
    let mut cfg = SimConfig::new(5, HOME);
    cfg.speedup = 10.0;
    let mut v = SimVehicle::new(cfg, t0);
    let frame = LocalFrame::new(HOME);
    let mut up = Upload::new(
        GCS,
        v.me,
        MissionKind::Mission,
        mission(&frame, false),
        RetryConfig::GROUND_STATION,
        t0,
    );
    exchange(&mut v, &mut up, t0);
    assert!(matches!(up.outcome(), Some(Ok(_))));
    for (cmd, p1, p2) in [
        (
            MavCmd::MAV_CMD_DO_SET_MODE,
            1.0,
            ardupilot_mode::GUIDED as f32,
        ),
        (MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0),
        (MavCmd::MAV_CMD_MISSION_START, 0.0, 0.0),
    ] {
        v.handle_message(GCS, &command(cmd, p1, p2, 0.0, 5), t0);
        assert_eq!(acks(&mut v), vec![(cmd, MavResult::MAV_RESULT_ACCEPTED)]);
    }
    let mut now = t0;
    // About 20 + 100 + 100 + 141 + 20 m at 10 m/s, 10x faster: under 5 s of real time.
    let out = fly(&mut v, &mut now, 6.0);
    assert_eq!(v.reached(), &[0, 1, 2, 3]);
    let reached: Vec<u16> = out
        .iter()
        .filter_map(|m| match m {
            Msg::MISSION_ITEM_REACHED(r) => Some(r.seq),
            _ => None,
        })
        .collect();
    assert_eq!(reached, vec![0, 1, 2, 3]);
    assert!(
        v.position_enu().norm() < 1.5,
        "landed at home: {:?}",
        v.position_enu()
    );
    assert!(!v.is_armed(), "disarmed after landing");
    let positions = out
        .iter()
        .filter(|m| matches!(m, Msg::GLOBAL_POSITION_INT(_)))
        .count();
    assert!(positions >= 25, "5 Hz position stream: {positions} in 6 s");
    assert!(
        out.iter()
            .filter(|m| matches!(m, Msg::HEARTBEAT(_)))
            .count()
            >= 5
    );
}

#[test]
fn ardupilot_flavour_needs_asking_refuses_early_and_needs_a_takeoff_item() {
    let t0 = Instant::now();
    let mut cfg = SimConfig::new(6, HOME);
    cfg.flavour = Flavour::ArduPilot;
    cfg.arm_after = Some(Duration::from_secs(3));
    let mut v = SimVehicle::new(cfg, t0);
    let mut now = t0;
    let out = fly(&mut v, &mut now, 0.5);
    assert!(
        !out.iter().any(|m| matches!(m, Msg::GLOBAL_POSITION_INT(_))),
        "no stream until asked"
    );
    v.handle_message(
        GCS,
        &command(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            33.0,
            200_000.0,
            0.0,
            6,
        ),
        now,
    );
    assert_eq!(
        acks(&mut v),
        vec![(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            MavResult::MAV_RESULT_ACCEPTED
        )]
    );
    let out = fly(&mut v, &mut now, 0.5);
    let zero = out
        .iter()
        .filter(|m| matches!(m, Msg::GLOBAL_POSITION_INT(p) if p.lat == 0 && p.lon == 0))
        .count();
    assert!(zero >= 2, "zero position before the GPS is ready");
    // Upload at 1 s after boot is refused with NO_SPACE; arming is refused too.
    let frame = LocalFrame::new(HOME);
    let mut up = Upload::new(
        GCS,
        v.me,
        MissionKind::Mission,
        mission(&frame, true),
        RetryConfig::GROUND_STATION,
        t0 + Duration::from_millis(900),
    );
    exchange(&mut v, &mut up, t0 + Duration::from_millis(900));
    assert_eq!(up.outcome().unwrap().clone().unwrap_err().denial(), Some(4));
    v.handle_message(
        GCS,
        &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0, 6),
        now,
    );
    assert_eq!(
        acks(&mut v),
        vec![(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_FAILED
        )]
    );
    let out = fly(&mut v, &mut now, 3.0);
    assert!(
        out.iter()
            .any(|m| matches!(m, Msg::GLOBAL_POSITION_INT(p) if p.lat != 0)),
        "GPS ready later"
    );
    // A mission without a takeoff item does not start from the ground.
    let mut no_takeoff = mission(&frame, true);
    no_takeoff.remove(1);
    for (i, it) in no_takeoff.iter_mut().enumerate() {
        it.seq = i as u16;
    }
    let mut up = Upload::new(
        GCS,
        v.me,
        MissionKind::Mission,
        no_takeoff,
        RetryConfig::GROUND_STATION,
        now,
    );
    exchange(&mut v, &mut up, now);
    assert!(matches!(up.outcome(), Some(Ok(_))));
    v.handle_message(
        GCS,
        &command(
            MavCmd::MAV_CMD_DO_SET_MODE,
            1.0,
            ardupilot_mode::GUIDED as f32,
            0.0,
            6,
        ),
        now,
    );
    v.handle_message(
        GCS,
        &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0, 6),
        now,
    );
    v.handle_message(
        GCS,
        &command(MavCmd::MAV_CMD_MISSION_START, 0.0, 0.0, 0.0, 6),
        now,
    );
    let results: Vec<MavResult> = acks(&mut v).into_iter().map(|(_, r)| r).collect();
    assert_eq!(
        results,
        vec![
            MavResult::MAV_RESULT_ACCEPTED,
            MavResult::MAV_RESULT_ACCEPTED,
            MavResult::MAV_RESULT_DENIED
        ]
    );
    // With the takeoff item it starts at seq 1 (seq 0 is home).
    let mut up = Upload::new(
        GCS,
        v.me,
        MissionKind::Mission,
        mission(&frame, true),
        RetryConfig::GROUND_STATION,
        now,
    );
    exchange(&mut v, &mut up, now);
    v.handle_message(
        GCS,
        &command(MavCmd::MAV_CMD_MISSION_START, 0.0, 0.0, 0.0, 6),
        now,
    );
    assert_eq!(
        acks(&mut v),
        vec![(
            MavCmd::MAV_CMD_MISSION_START,
            MavResult::MAV_RESULT_ACCEPTED
        )]
    );
    fly(&mut v, &mut now, 2.0);
    assert_eq!(v.reached().first(), Some(&1));
}

#[test]
fn commands_for_another_system_are_ignored() {
    let t0 = Instant::now();
    let mut v = SimVehicle::new(SimConfig::new(7, HOME), t0);
    v.handle_message(
        GCS,
        &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0, 8),
        t0,
    );
    assert!(acks(&mut v).is_empty());
    assert!(!v.is_armed());
}
