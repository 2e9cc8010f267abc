//! The simulated ArduCopter's fence, with explicit instants: stored but not enforced until
//! DO_FENCE_ENABLE, then a mission into an exclusion zone breaches it: FENCE_STATUS and RTL.

use super::flavour::{send, upload};
use super::*;
use super::{fly, mission, HOME};
use crate::mavlink::items::{fence_items, FenceRegion};

/// An ArduCopter flying `mission` (home, takeoff, 100 m east, then 100 m north, RTL) with a
/// no-fly square across its second leg; `enable` sends DO_FENCE_ENABLE first.
fn fly_into_the_zone(enable: bool) -> (SimVehicle, Vec<Msg>, MavResult) {
    let t0 = Instant::now();
    let mut cfg = SimConfig::new(9, HOME);
    (cfg.flavour, cfg.speedup, cfg.arm_after) = (Flavour::ArduPilot, 10.0, Some(Duration::ZERO));
    let mut v = SimVehicle::new(cfg, t0);
    let mut now = t0;
    fly(&mut v, &mut now, 0.3);
    let frame = LocalFrame::new(HOME);
    let corner = |e: f64, n: f64| {
        let g = frame.to_geodetic(Vector3::new(e, n, 0.0));
        (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg))
    };
    let zone = fence_items(&[FenceRegion::Polygon {
        vertices: vec![
            corner(85.0, 40.0),
            corner(115.0, 40.0),
            corner(115.0, 60.0),
            corner(85.0, 60.0),
        ],
        inclusion: false,
    }]);
    upload(&mut v, MissionKind::Fence, zone, now);
    upload(&mut v, MissionKind::Mission, mission(&frame, true), now);
    let enabled = if enable {
        send(
            &mut v,
            MavCmd::MAV_CMD_DO_FENCE_ENABLE,
            [1.0, 0.0, 0.0],
            now,
        )
        .0
    } else {
        MavResult::MAV_RESULT_ACCEPTED
    };
    send(&mut v, MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 4.0, 0.0], now);
    send(
        &mut v,
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0.0, 0.0],
        now,
    );
    send(&mut v, MavCmd::MAV_CMD_MISSION_START, [0.0; 3], now);
    // Takeoff 20 m, 100 m east, 100 m north at 10 m/s and 10x: about 2.2 s.
    let out = fly(&mut v, &mut now, 3.0);
    (v, out, enabled)
}

fn fence_status(out: &[Msg]) -> Vec<dialect::FENCE_STATUS_DATA> {
    out.iter()
        .filter_map(|m| match m {
            Msg::FENCE_STATUS(f) => Some(f.clone()),
            _ => None,
        })
        .collect()
}

#[test]
fn a_stored_fence_is_not_enforced_until_enabled() {
    let (v, out, _) = fly_into_the_zone(false);
    assert!(fence_status(&out).is_empty());
    assert!(
        v.reached().contains(&3),
        "through the zone: {:?}",
        v.reached()
    );
}

#[test]
fn an_enabled_fence_breached_by_the_mission_reports_it_and_returns_home() {
    let (v, out, enabled) = fly_into_the_zone(true);
    assert_eq!(enabled, MavResult::MAV_RESULT_ACCEPTED);
    let status = fence_status(&out);
    assert_eq!(
        status.len(),
        1,
        "one FENCE_STATUS at the breach: {status:?}"
    );
    assert_eq!(
        (
            status[0].breach_status,
            status[0].breach_count,
            status[0].breach_type
        ),
        (1, 1, dialect::FenceBreach::FENCE_BREACH_BOUNDARY)
    );
    assert_eq!(v.mode(), ardupilot_mode_rtl());
    assert!(!v.reached().contains(&3), "{:?}", v.reached());
    let p = v.position_enu();
    assert!(p.y < 60.0 && p.x < 100.0, "on its way home: {p:?}");
}

fn ardupilot_mode_rtl() -> u32 {
    crate::mavlink::autopilot::ardupilot_mode::RTL
}

#[test]
fn fence_enable_is_ardupilot_s_and_checks_its_parameters() {
    let t0 = Instant::now();
    let mut px4 = SimConfig::new(9, HOME);
    px4.flavour = Flavour::Px4;
    let mut v = SimVehicle::new(px4, t0);
    let enable = [1.0, 0.0, 0.0];
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_DO_FENCE_ENABLE, enable, t0).0,
        MavResult::MAV_RESULT_UNSUPPORTED
    );
    let mut ap = SimConfig::new(9, HOME);
    ap.flavour = Flavour::ArduPilot;
    let mut v = SimVehicle::new(ap, t0);
    // The circle and altitude fences are always present, so enabling succeeds without a
    // fence; an unknown action fails.
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_DO_FENCE_ENABLE, enable, t0).0,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_DO_FENCE_ENABLE, [3.0, 0.0, 0.0], t0).0,
        MavResult::MAV_RESULT_FAILED
    );
    // With only the polygon type asked for and configured, there is nothing to enable.
    v.cfg.fence.types = crate::sim::fence::TYPE_POLYGON;
    assert_eq!(
        send(&mut v, MavCmd::MAV_CMD_DO_FENCE_ENABLE, enable, t0).0,
        MavResult::MAV_RESULT_FAILED
    );
}
