//! Both simulated vehicles (ours in Rust, the independent one on pymavlink) reproduce what a
//! real ArduCopter and a real PX4 did on the wire (research notes 9, 9.1, 9.2): one checklist
//! per flavour, run over loopback UDP against each implementation, with our ground-station
//! engines.

use std::time::Duration;

use mavfleet::geodesy::deg_to_e7;
use mavfleet::mavlink::autopilot::{ardupilot_mode, px4_mode, Family};
use mavfleet::mavlink::dialect::{self, MavAutopilot, MavCmd, MavModeFlag, MavResult};
use mavfleet::mavlink::items::{
    fence_items, FenceRegion, MissionItem, CMD_DO_CHANGE_SPEED, CMD_NAV_DELAY, CMD_NAV_LOITER_TIME,
    CMD_NAV_RETURN_TO_LAUNCH, CMD_NAV_TAKEOFF, CMD_NAV_WAYPOINT, FRAME_MISSION,
};
use mavfleet::mavlink::readback;
use mavfleet::mavlink::transfer::Outcome;
use mavfleet::mavlink::{MissionKind, Msg};
use mavfleet::sim::Flavour;

use crate::flavour_gcs::Spec;
pub(crate) use crate::flavour_gcs::{Gcs, Implementation, HOME, SYSTEM};
use crate::flavour_steps as steps;

/// A mission: [home slot], takeoff (at `takeoff`), 8 m/s, a waypoint 100 m south with a 4.2 s
/// loiter, a 3.7 s NAV_DELAY, RTL.
fn mission(home_slot: bool, takeoff: (i32, i32)) -> Vec<MissionItem> {
    let (lat, lon) = (deg_to_e7(HOME.lat_deg), deg_to_e7(HOME.lon_deg));
    let north = lat - 9_000; // about 100 m south
    let mut items = Vec::new();
    if home_slot {
        items.push(MissionItem::global(0, CMD_NAV_WAYPOINT, lat, lon, 0.0));
    }
    items.push(MissionItem::global(
        0,
        CMD_NAV_TAKEOFF,
        takeoff.0,
        takeoff.1,
        20.0,
    ));
    let mut speed = MissionItem::global(0, CMD_DO_CHANGE_SPEED, 0, 0, 0.0);
    (speed.frame, speed.param1, speed.param2, speed.param3) = (FRAME_MISSION, 1.0, 8.0, -1.0);
    items.push(speed);
    items.push(MissionItem::global(0, CMD_NAV_WAYPOINT, north, lon, 20.0));
    let mut loiter = MissionItem::global(0, CMD_NAV_LOITER_TIME, north, lon, 20.0);
    loiter.param1 = 4.2;
    items.push(loiter);
    let mut delay = MissionItem::global(0, CMD_NAV_DELAY, 0, 0, 0.0);
    delay.frame = FRAME_MISSION;
    (delay.param1, delay.param2, delay.param3, delay.param4) = (3.7, -1.0, -1.0, -1.0);
    items.push(delay);
    items.push(MissionItem::global(0, CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0.0));
    for (i, it) in items.iter_mut().enumerate() {
        it.seq = i as u16;
    }
    items
}

fn fence() -> Vec<MissionItem> {
    fence_items(&[FenceRegion::Polygon {
        vertices: vec![
            (-353_620_000, 1_491_660_000),
            (-353_620_000, 1_491_675_000),
            (-353_630_000, 1_491_675_000),
        ],
        inclusion: false,
    }])
}

#[allow(deprecated)] // MISSION_REQUEST is what ArduPilot and PX4 send
pub(crate) fn requests(seen: &[Msg]) -> Vec<(bool, u16)> {
    seen.iter()
        .filter_map(|m| match m {
            Msg::MISSION_REQUEST(r) => Some((true, r.seq)),
            Msg::MISSION_REQUEST_INT(r) => Some((false, r.seq)),
            _ => None,
        })
        .collect()
}

async fn ardupilot_checklist(imp: Implementation) {
    let spec = Spec {
        flavour: Flavour::ArduPilot,
        speedup: 2.0,
        arm_after: 3.0,
        position_after: None,
        mavlink_channel: 0,
    };
    let mut g = Gcs::connect(imp, spec).await;
    let booted = tokio::time::Instant::now();
    ardupilot_boot(&mut g, imp, booted).await;
    ardupilot_plans(&mut g, imp).await;
    // Armed after the window; MISSION_START only with (0, 0), then AUTO from seq 1.
    tokio::time::sleep_until(booted + Duration::from_millis(1600)).await;
    ardupilot_arming(&mut g, imp).await;
    ardupilot_start(&mut g, imp).await;
    ardupilot_fence_breach(&mut g, imp).await;
}

/// Boot: ArduCopter's heartbeat, early refusals (uploads, arming, unless forced), no position
/// stream until asked, then a position once the GPS is ready.
async fn ardupilot_boot(g: &mut Gcs, imp: Implementation, booted: tokio::time::Instant) {
    let h = g.boot_heartbeat.clone();
    assert_eq!(
        (h.autopilot, h.custom_mode),
        (MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, 0),
        "{imp:?}"
    );
    // An upload before the first position (2 simulated s = 1 s here) is refused.
    let home = (deg_to_e7(HOME.lat_deg), deg_to_e7(HOME.lon_deg));
    let early = g.upload(MissionKind::Mission, &mission(true, home)).await;
    assert_eq!(early.unwrap_err().denial(), Some(4), "{imp:?}: NO_SPACE");
    // Arming is refused with FAILED and the reason.
    assert_eq!(
        g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_FAILED
    );
    assert!(g.text_starting("Arm: "), "{imp:?}: {:?}", g.texts);
    assert!(
        g.text_starting("PreArm: Need Position Estimate"),
        "{imp:?}: {:?}",
        g.texts
    );
    // Forced (param2 = 21196), it arms anyway.
    let arm = MavCmd::MAV_CMD_COMPONENT_ARM_DISARM;
    assert_eq!(
        g.command(arm, [1.0, 21196.0, 0.0]).await,
        MavResult::MAV_RESULT_ACCEPTED,
        "{imp:?}: forced"
    );
    assert_eq!(
        g.command(arm, [0.0, 0.0, 0.0]).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    // No position stream until asked (and a command for another system is not answered).
    assert!(
        !g.seen
            .iter()
            .any(|m| matches!(m, Msg::GLOBAL_POSITION_INT(_))),
        "{imp:?}"
    );
    steps::other_systems_commands_are_ignored(g, imp).await;
    let fix = g
        .wait(
            Duration::from_secs(5),
            |m| matches!(m, Msg::GLOBAL_POSITION_INT(p) if p.lat != 0),
        )
        .await;
    assert!(fix.is_some(), "{imp:?}: a position once the GPS is ready");
    assert!(
        booted.elapsed() >= Duration::from_millis(700),
        "{imp:?}: lat/lon 0 for 2 simulated s"
    );
}

/// Plans: the mission protocol's rules, the mission and fence read back in ArduPilot's form,
/// the non-atomic mission, then a no-fly zone across the way south, enabled.
async fn ardupilot_plans(g: &mut Gcs, imp: Implementation) {
    let home = (deg_to_e7(HOME.lat_deg), deg_to_e7(HOME.lon_deg));
    steps::ardupilot_fence_protocol(g, imp).await;
    // Items requested with MISSION_REQUEST; read back in ArduPilot's form.
    let sent = mission(true, home);
    g.seen.clear();
    assert!(matches!(
        g.upload(MissionKind::Mission, &sent).await,
        Ok(Outcome::Accepted { .. })
    ));
    assert!(
        requests(&g.seen).iter().all(|(legacy, _)| *legacy),
        "{imp:?}: {:?}",
        requests(&g.seen)
    );
    let read = g.download(MissionKind::Mission).await;
    assert_eq!(
        readback::compare(Family::ArduPilot, MissionKind::Mission, &sent, &read),
        Ok(()),
        "{imp:?}: {read:?}"
    );
    assert!(
        readback::compare(Family::Generic, MissionKind::Mission, &sent, &read).is_err(),
        "not byte-identical"
    );
    assert_eq!(read[1].frame, 3, "{imp:?}: frame 6 reads back as 3");
    assert_eq!(
        (read[4].param1, read[4].param3),
        (4.0, 1.0),
        "{imp:?}: whole-second loiter, param3 1"
    );
    assert_eq!(
        (read[5].frame, read[5].param1, read[5].param4),
        (0, 3.7, -1.0),
        "{imp:?}: NAV_DELAY: frame 0, param1 kept as a float, the -1s kept"
    );
    assert_eq!(read[6].frame, 0, "{imp:?}: RTL without a position: frame 0");
    assert_eq!((read[0].x, read[0].y), home, "{imp:?}: seq 0 is home");
    steps::ardupilot_mission_is_not_atomic(g, imp, &sent).await;
    assert!(
        matches!(
            g.upload(MissionKind::Mission, &sent).await,
            Ok(Outcome::Accepted { opaque_id: 0 })
        ),
        "{imp:?}: no opaque id"
    );
    steps::legacy_request_is_answered(g, imp, 1).await;
    let fence = fence();
    assert!(g.upload(MissionKind::Fence, &fence).await.is_ok());
    assert_eq!(
        g.download(MissionKind::Fence).await,
        fence,
        "{imp:?}: fence read back unchanged"
    );
    assert!(
        g.text_starting("EKF3 IMU0 origin set"),
        "{imp:?}: {:?}",
        g.texts
    );
    // A no-fly zone across the way south, enforced only once enabled: FENCE_STATUS streams
    // only then.
    let zone = steps::zone(0.0, -50.0, 10.0);
    assert!(g.upload(MissionKind::Fence, &zone).await.is_ok());
    let status = [162.0, 200_000.0, 0.0];
    assert_eq!(
        g.command(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, status)
            .await,
        MavResult::MAV_RESULT_ACCEPTED,
        "{imp:?}"
    );
    g.seen.clear();
    g.wait(Duration::from_secs(3), |m| matches!(m, Msg::HEARTBEAT(_)))
        .await;
    assert!(
        !g.seen.iter().any(|m| matches!(m, Msg::FENCE_STATUS(_))),
        "{imp:?}: no FENCE_STATUS while no fence is enabled"
    );
    assert_eq!(
        g.command(MavCmd::MAV_CMD_DO_FENCE_ENABLE, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED,
        "{imp:?}"
    );
    let clear = g
        .wait(Duration::from_secs(3), |m| {
            matches!(m, Msg::FENCE_STATUS(_))
        })
        .await;
    assert!(
        matches!(&clear, Some(Msg::FENCE_STATUS(f)) if f.breach_status == 0),
        "{imp:?}: {clear:?}"
    );
}

/// Arming: not before MISSION_START, not in AUTO; in GUIDED.
async fn ardupilot_arming(g: &mut Gcs, imp: Implementation) {
    let arm = MavCmd::MAV_CMD_COMPONENT_ARM_DISARM;
    // Disarmed: no MISSION_START, AUTO is entered but arming in it refused.
    let start = MavCmd::MAV_CMD_MISSION_START;
    assert_eq!(
        g.command(start, [0.0; 3]).await,
        MavResult::MAV_RESULT_DENIED,
        "{imp:?}"
    );
    let mode = MavCmd::MAV_CMD_DO_SET_MODE;
    let auto_mode = [1.0, ardupilot_mode::AUTO as f32, 0.0];
    assert_eq!(
        g.command(mode, auto_mode).await,
        MavResult::MAV_RESULT_ACCEPTED,
        "{imp:?}"
    );
    g.texts.clear();
    assert_eq!(
        g.command(arm, [1.0, 0.0, 0.0]).await,
        MavResult::MAV_RESULT_FAILED,
        "{imp:?}: not in AUTO"
    );
    assert!(
        g.text_starting("Arm: Mode not armable"),
        "{imp:?}: {:?}",
        g.texts
    );
    assert_eq!(
        g.command(mode, [1.0, ardupilot_mode::GUIDED as f32, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let armed = g.wait(Duration::from_secs(3), |m| matches!(m, Msg::HEARTBEAT(h) if h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED))).await;
    assert!(armed.is_some(), "{imp:?}: the heartbeat says armed");
}

/// The start: no start from the ground past the takeoff, a GUIDED takeoff, MISSION_START only
/// with (0, 0), AUTO from seq 1, DO_SET_MISSION_CURRENT in flight.
async fn ardupilot_start(g: &mut Gcs, imp: Implementation) {
    // Pointed past the takeoff on the ground, it refuses to start; pointed back, it climbs.
    let set = MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT;
    assert_eq!(
        g.command(set, [3.0, 0.0, 0.0]).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    g.texts.clear();
    assert_eq!(
        g.command(MavCmd::MAV_CMD_MISSION_START, [0.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_DENIED,
        "{imp:?}: resumes at 3, no takeoff there"
    );
    assert!(
        g.text_starting("Auto: Missing Takeoff Cmd"),
        "{imp:?}: {:?}",
        g.texts
    );
    assert_eq!(
        g.command(set, [1.0, 0.0, 0.0]).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.command7(MavCmd::MAV_CMD_NAV_TAKEOFF, [0.0; 3], 10.0)
            .await,
        MavResult::MAV_RESULT_ACCEPTED,
        "{imp:?}: GUIDED takeoff"
    );
    let up = g
        .wait(
            Duration::from_secs(5),
            |m| matches!(m, Msg::GLOBAL_POSITION_INT(p) if p.relative_alt >= 5_000),
        )
        .await;
    assert!(up.is_some(), "{imp:?}: climbing");
    assert_eq!(
        g.command(MavCmd::MAV_CMD_MISSION_START, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_DENIED,
        "{imp:?}"
    );
    g.seen.clear();
    assert_eq!(
        g.command(MavCmd::MAV_CMD_MISSION_START, [0.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED,
        "{imp:?}"
    );
    let auto = g
        .wait(
            Duration::from_secs(3),
            |m| matches!(m, Msg::HEARTBEAT(h) if h.custom_mode == ardupilot_mode::AUTO),
        )
        .await;
    assert!(auto.is_some(), "{imp:?}: AUTO");
    // (From 10 m up the takeoff item may be reached before that heartbeat.)
    let reached_before = |g: &Gcs| {
        g.seen
            .iter()
            .any(|m| matches!(m, Msg::MISSION_ITEM_REACHED(_)))
    };
    if !reached_before(g) {
        let reached = g
            .wait(Duration::from_secs(10), |m| {
                matches!(m, Msg::MISSION_ITEM_REACHED(_))
            })
            .await;
        assert!(reached.is_some(), "{imp:?}");
    }
    let first = g.seen.iter().find_map(|m| match m {
        Msg::MISSION_ITEM_REACHED(r) => Some(r.seq),
        _ => None,
    });
    assert_eq!(first, Some(1), "{imp:?}: the takeoff at seq 1 first");
    let set = [4.0, 0.0, 0.0];
    assert_eq!(
        g.command(MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT, set).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let current = g
        .wait(
            Duration::from_secs(3),
            |m| matches!(m, Msg::MISSION_CURRENT(c) if c.seq == 4),
        )
        .await;
    assert!(current.is_some(), "{imp:?}: MISSION_CURRENT 4");
}

/// In flight: no clear of the mission flown; the zone breached, FENCE_STATUS and RTL; back in
/// AUTO, an upload of no items.
async fn ardupilot_fence_breach(g: &mut Gcs, imp: Implementation) {
    let mode = MavCmd::MAV_CMD_DO_SET_MODE;
    let auto_mode = [1.0, ardupilot_mode::AUTO as f32, 0.0];
    // The mission it flies cannot be cleared.
    g.link.send(
        Some(SYSTEM),
        Msg::MISSION_CLEAR_ALL(dialect::MISSION_CLEAR_ALL_DATA {
            target_system: SYSTEM,
            target_component: 1,
            mission_type: MissionKind::Mission.to_mav(),
        }),
    );
    let refused = g
        .wait(Duration::from_secs(3), |m| matches!(m, Msg::MISSION_ACK(_)))
        .await;
    assert!(
        matches!(&refused, Some(Msg::MISSION_ACK(a)) if a.mavtype == dialect::MavMissionResult::MAV_MISSION_ERROR),
        "{imp:?}: {refused:?}"
    );
    // On its way south it enters the zone: FENCE_STATUS says so and it returns home.
    let breach = g
        .wait(
            Duration::from_secs(15),
            |m| matches!(m, Msg::FENCE_STATUS(f) if f.breach_status == 1),
        )
        .await;
    assert!(
        matches!(&breach, Some(Msg::FENCE_STATUS(f)) if f.breach_type == dialect::FenceBreach::FENCE_BREACH_BOUNDARY && f.breach_count == 1),
        "{imp:?}: {breach:?}"
    );
    let rtl = g
        .wait(
            Duration::from_secs(3),
            |m| matches!(m, Msg::HEARTBEAT(h) if h.custom_mode == ardupilot_mode::RTL),
        )
        .await;
    assert!(rtl.is_some(), "{imp:?}: RTL after the breach");
    // Back in AUTO (the fence off), a mission of no items is taken where a clear was not.
    let fence_off = [0.0, 0.0, 0.0];
    let enable = MavCmd::MAV_CMD_DO_FENCE_ENABLE;
    assert_eq!(
        g.command(enable, fence_off).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.command(mode, auto_mode).await,
        MavResult::MAV_RESULT_ACCEPTED,
        "{imp:?}: resumed in the air"
    );
    assert!(
        matches!(
            g.upload(MissionKind::Mission, &[]).await,
            Ok(Outcome::Accepted { .. })
        ),
        "{imp:?}"
    );
    assert!(g.download(MissionKind::Mission).await.is_empty(), "{imp:?}");
}

async fn px4_checklist(imp: Implementation) {
    let spec = Spec {
        flavour: Flavour::Px4,
        speedup: 4.0,
        arm_after: 6.0,
        position_after: Some(4.0),
        mavlink_channel: 0,
    };
    let mut g = Gcs::connect(imp, spec).await;
    let booted = tokio::time::Instant::now();
    px4_boot(&mut g, imp, booted).await;
    let home = (deg_to_e7(HOME.lat_deg), deg_to_e7(HOME.lon_deg));
    let sent = mission(false, home);
    px4_plans(&mut g, imp, &sent).await;
    px4_set_current(&mut g, imp).await;
    // Armed (after 6 simulated s) and left on the ground, it disarms itself 10 s later.
    tokio::time::sleep_until(booted + Duration::from_millis(1700)).await;
    px4_flight(&mut g, imp, &sent).await;
}

/// Boot: PX4's heartbeat and arming refusal, no position until the estimator settles, the
/// mission protocol's rules.
async fn px4_boot(g: &mut Gcs, imp: Implementation, booted: tokio::time::Instant) {
    let h = g.boot_heartbeat.clone();
    let boot_mode = px4_mode::custom_mode(px4_mode::MAIN_AUTO, px4_mode::SUB_LOITER);
    assert_eq!(
        (h.autopilot, h.custom_mode),
        (MavAutopilot::MAV_AUTOPILOT_PX4, boot_mode),
        "{imp:?}"
    );
    assert_eq!(
        g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        "{imp:?}"
    );
    let denied = "Arming denied: Resolve system health failures first";
    assert!(
        g.texts.iter().any(|t| t == denied),
        "{imp:?}: {:?}",
        g.texts
    );
    // No position at all until the estimator settles (4 simulated s = 1 s here), then streamed
    // without being asked.
    let first = g
        .wait(Duration::from_secs(5), |m| {
            matches!(m, Msg::GLOBAL_POSITION_INT(_))
        })
        .await;
    assert!(
        matches!(first, Some(Msg::GLOBAL_POSITION_INT(p)) if p.lat != 0),
        "{imp:?}"
    );
    assert!(
        booted.elapsed() >= Duration::from_millis(800),
        "{imp:?}: no position before"
    );
    steps::px4_protocol(g, imp).await;
    steps::other_systems_commands_are_ignored(g, imp).await;
}

/// Plans: a takeoff at 0, 0 refused, a valid mission and a fence with their CRC32 ids, read
/// back in PX4's form; a clear.
async fn px4_plans(g: &mut Gcs, imp: Implementation, sent: &[MissionItem]) {
    // A takeoff at 0, 0 invalidates the whole mission; seq 0 requested the legacy way.
    g.seen.clear();
    g.texts.clear();
    assert!(g
        .upload(MissionKind::Mission, &mission(false, (0, 0)))
        .await
        .is_ok());
    let req = requests(&g.seen);
    assert_eq!(req.first(), Some(&(true, 0)), "{imp:?}: {req:?}");
    assert!(
        req[1..].iter().all(|(legacy, _)| !legacy),
        "{imp:?}: {req:?}"
    );
    g.wait(Duration::from_millis(300), |_| false).await;
    assert!(
        g.text_starting("First waypoint too far away: "),
        "{imp:?}: {:?}",
        g.texts
    );
    assert_eq!(
        g.command(MavCmd::MAV_CMD_MISSION_START, [0.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_DENIED
    );
    assert!(
        g.text_starting("Mission start denied! No valid mission"),
        "{imp:?}: {:?}",
        g.texts
    );
    // A valid mission reads back as sent but for the active item; the fence in PX4's form.
    let fence = fence();
    steps::px4_plan_ids(g, imp, sent, &fence).await;
    let read = g.download(MissionKind::Mission).await;
    assert_eq!(
        readback::compare(Family::Px4, MissionKind::Mission, sent, &read),
        Ok(()),
        "{imp:?}"
    );
    assert_eq!(
        (read[0].current, read[0].frame),
        (1, 6),
        "{imp:?}: active item current, frame 6 kept"
    );
    let rf = g.download(MissionKind::Fence).await;
    assert!(
        rf.iter().all(|it| it.frame == 5 && it.autocontinue == 0),
        "{imp:?}: {rf:?}"
    );
    assert_eq!(
        rf.iter().map(|it| it.current).collect::<Vec<_>>(),
        vec![1, 0, 0],
        "{imp:?}"
    );
    assert_eq!(
        readback::compare(Family::Px4, MissionKind::Fence, &fence, &rf),
        Ok(())
    );
    assert_ne!(rf, fence, "not byte-identical");
    steps::clear_empties_the_plan(g, imp, MissionKind::Fence).await;
    assert_eq!(
        g.command(MavCmd::MAV_CMD_DO_SET_MISSION_CURRENT, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_UNSUPPORTED,
        "{imp:?}"
    );
}

/// MISSION_SET_CURRENT (DO_SET_MISSION_CURRENT is unsupported), a legacy request answered,
/// SYSTEM_TIME.
async fn px4_set_current(g: &mut Gcs, imp: Implementation) {
    // The MISSION_SET_CURRENT message works: MISSION_CURRENT and the active item move.
    #[allow(deprecated)]
    let set_current = |seq| {
        Msg::MISSION_SET_CURRENT(dialect::MISSION_SET_CURRENT_DATA {
            seq,
            target_system: SYSTEM,
            target_component: 1,
        })
    };
    g.link.send(Some(SYSTEM), set_current(2));
    let moved = g
        .wait(
            Duration::from_secs(3),
            |m| matches!(m, Msg::MISSION_CURRENT(c) if c.seq == 2),
        )
        .await;
    assert!(moved.is_some(), "{imp:?}: MISSION_CURRENT 2");
    let read = g.download(MissionKind::Mission).await;
    assert_eq!(
        read.iter().map(|it| it.current).collect::<Vec<_>>(),
        vec![0, 0, 1, 0, 0, 0],
        "{imp:?}"
    );
    g.texts.clear();
    g.link.send(Some(SYSTEM), set_current(99));
    g.wait(Duration::from_secs(3), |m| matches!(m, Msg::STATUSTEXT(_)))
        .await;
    assert!(
        g.text_starting("WPM: WP CURR CMD: Not in list"),
        "{imp:?}: {:?}",
        g.texts
    );
    steps::legacy_request_is_answered(g, imp, 1).await;
    // SYSTEM_TIME at 1 Hz, counting up.
    let mut boot_ms = Vec::new();
    while boot_ms.len() < 2 {
        match g
            .wait(Duration::from_secs(3), |m| matches!(m, Msg::SYSTEM_TIME(_)))
            .await
        {
            Some(Msg::SYSTEM_TIME(t)) => boot_ms.push(t.time_boot_ms),
            other => panic!("{imp:?}: no SYSTEM_TIME ({other:?})"),
        }
    }
    assert!(boot_ms[1] > boot_ms[0], "{imp:?}: {boot_ms:?}");
}

/// Flight: disarmed after 10 s on the ground, then started at the waypoint at its own 5 m/s,
/// the items reached in order and the last repeated.
async fn px4_flight(g: &mut Gcs, imp: Implementation, sent: &[MissionItem]) {
    let hold = [1.0, px4_mode::MAIN_AUTO as f32, px4_mode::SUB_LOITER as f32];
    assert_eq!(
        g.command(MavCmd::MAV_CMD_DO_SET_MODE, hold).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let disarmed = g
        .wait(Duration::from_secs(6), |m| {
            matches!(m, Msg::HEARTBEAT(h) if !h.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED))
        })
        .await;
    assert!(disarmed.is_some(), "{imp:?}: disarmed again");
    assert!(
        g.text_starting("Disarmed by auto preflight disarming"),
        "{imp:?}: {:?}",
        g.texts
    );
    // Armed again and started with the first-item parameter at the waypoint (past the speed
    // change): AUTO/MISSION at its own 5 m/s, items reached from there, the last one repeated.
    assert_eq!(
        g.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        g.command(MavCmd::MAV_CMD_MISSION_START, [2.0, 0.0, 0.0])
            .await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let mission_mode = px4_mode::custom_mode(px4_mode::MAIN_AUTO, px4_mode::SUB_MISSION);
    let m = g
        .wait(
            Duration::from_secs(3),
            |m| matches!(m, Msg::HEARTBEAT(h) if h.custom_mode == mission_mode),
        )
        .await;
    assert!(m.is_some(), "{imp:?}: AUTO/MISSION");
    g.seen.clear();
    let first = g
        .wait(Duration::from_secs(10), |m| {
            matches!(m, Msg::MISSION_ITEM_REACHED(_))
        })
        .await;
    assert!(
        matches!(&first, Some(Msg::MISSION_ITEM_REACHED(r)) if r.seq == 2),
        "{imp:?}: {first:?}"
    );
    let fastest = g
        .seen
        .iter()
        .filter_map(|m| match m {
            Msg::GLOBAL_POSITION_INT(p) => Some(
                (f64::from(p.vx).powi(2) + f64::from(p.vy).powi(2) + f64::from(p.vz).powi(2))
                    .sqrt(),
            ),
            _ => None,
        })
        .fold(0.0, f64::max);
    assert!(
        (490.0..=501.0).contains(&fastest),
        "{imp:?}: PX4 cruises at 5 m/s, {fastest} cm/s"
    );
    // The loiter, the delay and the RTL follow; the RTL, last reached, is repeated.
    let rtl = (sent.len() - 1) as u16;
    for _ in 0..2 {
        let again = g
            .wait(
                Duration::from_secs(10),
                |m| matches!(m, Msg::MISSION_ITEM_REACHED(r) if r.seq == rtl),
            )
            .await;
        assert!(again.is_some(), "{imp:?}: MISSION_ITEM_REACHED {rtl} twice");
    }
    let mut reached: Vec<u16> = g
        .seen
        .iter()
        .filter_map(|m| match m {
            Msg::MISSION_ITEM_REACHED(r) => Some(r.seq),
            _ => None,
        })
        .collect();
    reached.dedup();
    assert_eq!(reached, vec![2, 3, 4, rtl], "{imp:?}: from seq 2, in order");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_rust_sim_reproduces_ardupilot_on_the_wire() {
    ardupilot_checklist(Implementation::Rust).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_pymavlink_sim_reproduces_ardupilot_on_the_wire() {
    ardupilot_checklist(Implementation::Pymavlink).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_rust_sim_reproduces_px4_on_the_wire() {
    px4_checklist(Implementation::Rust).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_pymavlink_sim_reproduces_px4_on_the_wire() {
    px4_checklist(Implementation::Pymavlink).await;
}
