//! The simulated vehicle's GCS failsafe and its active item across a mission replacement, with
//! explicit instants.

use super::*;
use super::{acks, command, exchange, mission, GCS, HOME};
use crate::mavlink::autopilot::ardupilot_mode;
use crate::mavlink::heartbeat::gcs_heartbeat;
use crate::mavlink::items::CMD_NAV_WAYPOINT;
use crate::mavlink::transfer::{Transfer, Upload};
use crate::sim::failsafe::GcsFailsafeAction;

/// A generic vehicle flying `tests::mission` (takeoff, 100 m east, 100 m north, RTL) from `t0`.
fn flying(failsafe: GcsFailsafe, speedup: f64, t0: Instant) -> SimVehicle {
    let mut cfg = SimConfig::new(5, HOME);
    cfg.speedup = speedup;
    cfg.gcs_failsafe = failsafe;
    let mut v = SimVehicle::new(cfg, t0);
    let mut up = Upload::new(
        GCS,
        v.me,
        MissionKind::Mission,
        mission(&LocalFrame::new(HOME), false),
        RetryConfig::GROUND_STATION,
        t0,
    );
    exchange(&mut v, &mut up, t0);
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
    v
}

/// Runs the vehicle in 20 ms steps until `until`, a HEARTBEAT from each of `gcs` every second
/// (from `t0`); returns every STATUSTEXT it sent.
fn run(v: &mut SimVehicle, now: &mut Instant, until: Instant, gcs: &[Endpoint]) -> Vec<String> {
    let mut texts = Vec::new();
    let mut next_beat = *now;
    while *now < until {
        *now += Duration::from_millis(20);
        if *now >= next_beat {
            for g in gcs {
                v.handle_message(*g, &gcs_heartbeat(), *now);
            }
            next_beat += Duration::from_secs(1);
        }
        v.handle_timeout(*now);
        for m in std::iter::from_fn(|| v.poll_transmit()) {
            if let Msg::STATUSTEXT(t) = m {
                let end = t.text.iter().position(|&b| b == 0).unwrap_or(t.text.len());
                texts.push(String::from_utf8_lossy(&t.text[..end]).to_string());
            }
        }
    }
    texts
}

fn rtl_after(timeout_s: f64, gcs_system: u8) -> GcsFailsafe {
    GcsFailsafe::enabled(GcsFailsafeAction::Rtl, timeout_s, gcs_system).unwrap()
}

#[test]
fn a_flying_vehicle_returns_home_once_its_gcs_is_silent_for_the_timeout_and_stays_in_rtl() {
    let t0 = Instant::now();
    let mut v = flying(rtl_after(2.0, 245), 1.0, t0);
    let mut now = t0;
    let at = |s: f64| t0 + Duration::from_secs_f64(s);
    // Heard at 0, 1 and 2 s, then silent: still in AUTO 1.9 s after the last heartbeat.
    run(&mut v, &mut now, at(2.5), &[GCS]);
    let texts = run(&mut v, &mut now, at(3.9), &[]);
    assert_eq!(v.mode(), ardupilot_mode::AUTO, "{texts:?}");
    assert!(!v.in_gcs_failsafe());
    let texts = run(&mut v, &mut now, at(4.1), &[]);
    assert_eq!(texts, vec!["GCS Failsafe".to_string()]);
    assert_eq!(v.mode(), ardupilot_mode::RTL);
    // Heard again: cleared, and the mode stays RTL.
    let texts = run(&mut v, &mut now, at(5.0), &[GCS]);
    assert_eq!(texts, vec!["GCS Failsafe Cleared".to_string()]);
    assert!(!v.in_gcs_failsafe());
    run(&mut v, &mut now, at(6.0), &[GCS]);
    assert_eq!(v.mode(), ardupilot_mode::RTL);
}

#[test]
fn only_sysid_mygcs_counts_and_a_gcs_never_heard_triggers_nothing() {
    let t0 = Instant::now();
    let at = |s: f64| t0 + Duration::from_secs_f64(s);
    // SYSID_MYGCS 255 by default: the bridge's 245 keeps nothing quiet, and 255 never spoke.
    let mut v = flying(rtl_after(2.0, 255), 1.0, t0);
    let mut now = t0;
    let texts = run(&mut v, &mut now, at(10.0), &[GCS]);
    assert!(texts.is_empty(), "{texts:?}");
    assert_eq!(v.mode(), ardupilot_mode::AUTO);
    // 255 heard once, then only 245: the failsafe triggers.
    let mine = Endpoint::new(255, 190);
    run(&mut v, &mut now, at(10.5), &[mine, GCS]);
    run(&mut v, &mut now, at(13.0), &[GCS]);
    assert_eq!(v.mode(), ardupilot_mode::RTL);
    // Disabled (ArduCopter's default): nothing, whatever is heard.
    let mut v = flying(GcsFailsafe::default(), 1.0, t0);
    let mut now = t0;
    run(&mut v, &mut now, at(0.5), &[mine]);
    assert!(run(&mut v, &mut now, at(10.0), &[]).is_empty());
    assert_eq!(v.mode(), ardupilot_mode::AUTO);
}

#[test]
fn on_the_ground_an_armed_vehicle_disarms_and_a_disarmed_one_only_announces() {
    let t0 = Instant::now();
    let at = |s: f64| t0 + Duration::from_secs_f64(s);
    let mut cfg = SimConfig::new(5, HOME);
    cfg.gcs_failsafe = rtl_after(2.0, 245);
    let mut v = SimVehicle::new(cfg.clone(), t0);
    v.handle_message(
        GCS,
        &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0, 0.0, 5),
        t0,
    );
    assert!(v.is_armed());
    let mut now = t0;
    run(&mut v, &mut now, at(0.5), &[GCS]);
    let texts = run(&mut v, &mut now, at(3.0), &[]);
    assert_eq!(texts, vec!["GCS Failsafe - Disarming".to_string()]);
    assert!(!v.is_armed());
    let mut v = SimVehicle::new(cfg, t0);
    let mut now = t0;
    let mode = v.mode();
    run(&mut v, &mut now, at(0.5), &[GCS]);
    assert_eq!(run(&mut v, &mut now, at(3.0), &[]), vec!["GCS Failsafe"]);
    assert_eq!(v.mode(), mode);
}

#[test]
fn a_replaced_mission_changes_the_next_items_not_the_one_being_flown() {
    let t0 = Instant::now();
    let frame = LocalFrame::new(HOME);
    let mut v = flying(GcsFailsafe::default(), 10.0, t0);
    let mut now = t0;
    // Climbed and on its way to item 1 (100 m east).
    run(&mut v, &mut now, t0 + Duration::from_millis(500), &[]);
    assert_eq!(v.reached(), &[0]);
    // A new mission of the same length whose items 1 and 2 are elsewhere.
    let mut new = mission(&frame, false);
    for (k, it) in new.iter_mut().enumerate().skip(1).take(2) {
        let g = frame.to_geodetic(Vector3::new(-60.0, 30.0 * k as f64, 0.0));
        (it.x, it.y) = (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg));
    }
    let old = mission(&frame, false);
    let mut up = Upload::new(
        GCS,
        v.me,
        MissionKind::Mission,
        new.clone(),
        RetryConfig::GROUND_STATION,
        now,
    );
    exchange(&mut v, &mut up, now);
    assert!(matches!(up.outcome(), Some(Ok(_))));
    run(&mut v, &mut now, t0 + Duration::from_secs(4), &[]);
    // Item 1 was flown as it was when begun (the old one), item 2 as stored now (the new one).
    let flown: Vec<(u16, i32, i32)> = v.flown().to_vec();
    assert_eq!(
        flown[1],
        (CMD_NAV_WAYPOINT, old[1].x, old[1].y),
        "{flown:?}"
    );
    assert_eq!(
        flown[2],
        (CMD_NAV_WAYPOINT, new[2].x, new[2].y),
        "{flown:?}"
    );
}
