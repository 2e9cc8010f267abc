//! Vehicle identity by link and system id (issue 26, item 1): two vehicles with system id 1 on
//! two named links are two vehicles, each heard, tasked, lost and addressed on its own link;
//! a vehicle without a link is heard on whichever link it speaks.

use super::*;
use crate::geodesy::deg_to_e7;
use crate::mavlink::items::CMD_NAV_WAYPOINT;

/// Links radio1 and radio2; uav-a (system 1 on radio1), uav-b (system 1 on radio2) and uav-c
/// (system 2, no link: it speaks on radio2).
fn two_networks(targets: &[(f64, f64)]) -> String {
    let vehicles = "[[vehicle]]\nid = \"uav-a\"\nlink = \"radio1\"\nsystem_id = 1\nspeed = 10.0\n\
        [[vehicle]]\nid = \"uav-b\"\nlink = \"radio2\"\nsystem_id = 1\nspeed = 10.0\n\
        [[vehicle]]\nid = \"uav-c\"\nsystem_id = 2\nspeed = 10.0\n";
    fleet(0, targets, "", vehicles).replace(
        "links = [\"udpin:127.0.0.1:0\"]",
        "links = [{ address = \"udpin:127.0.0.1:0\", name = \"radio1\" }, \
         { address = \"udpin:127.0.0.1:0\", name = \"radio2\" }]",
    )
}

/// The harness's vehicles of `two_networks`: (system id, link) of uav-a, uav-b and uav-c.
const SLOTS: [(u8, usize); 3] = [(1, 0), (1, 1), (2, 1)];

/// One target near each vehicle's home (homes are 40 m apart northwards from (-50, 0)).
fn one_each() -> Vec<(f64, f64)> {
    vec![(100.0, -80.0), (100.0, 60.0), (100.0, 200.0)]
}

/// The targets (ids) whose waypoint vehicle slot `k` really flew over, from its own record.
fn flown_by(h: &Harness, k: usize) -> Vec<String> {
    let frame = LocalFrame::new(ORIGIN);
    let flown = h.sim(k).flown();
    h.bridge
        .targets
        .iter()
        .filter(|t| {
            let p = t.waypoint.pos;
            let g = frame.to_geodetic(Vector3::new(p.x, p.y, 0.0));
            let (lat, lon) = (deg_to_e7(g.lat_deg), deg_to_e7(g.lon_deg));
            flown.iter().any(|&(command, x, y)| {
                command == CMD_NAV_WAYPOINT && (x - lat).abs() <= 2 && (y - lon).abs() <= 2
            })
        })
        .map(|t| t.waypoint.id.clone())
        .collect()
}

fn targets_of(plan: &[(String, Vec<String>)], vehicle: &str) -> Vec<String> {
    plan.iter()
        .find(|(v, _)| v == vehicle)
        .map(|(_, t)| t.clone())
        .unwrap_or_default()
}

#[test]
fn two_vehicles_with_one_system_id_on_two_links_each_fly_their_own_mission() {
    let mut h = Harness::on_links(&two_networks(&one_each()), Flavour::ArduPilot, &SLOTS);
    assert!(
        h.run_until(150.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let discovered: Vec<(String, u8)> = h
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::VehicleDiscovered {
                vehicle, system, ..
            } => Some((vehicle.clone(), *system)),
            _ => None,
        })
        .collect();
    assert_eq!(discovered.len(), 3, "{discovered:?}");
    for v in [("uav-a", 1), ("uav-b", 1), ("uav-c", 2)] {
        assert!(discovered.contains(&(v.0.into(), v.1)), "{discovered:?}");
    }
    assert_eq!(h.count("plan"), 1, "one start-up plan: {:#?}", h.names());
    assert_eq!(h.count("vehicle_ignored") + h.count("vehicle_lost"), 0);
    // Each got its own target, and its own vehicle flew it: nothing went to the other link.
    let plan = h.last_plan();
    for (k, vehicle) in ["uav-a", "uav-b", "uav-c"].into_iter().enumerate() {
        let mine = targets_of(&plan, vehicle);
        assert_eq!(mine.len(), 1, "{vehicle}: {plan:?}");
        assert_eq!(flown_by(&h, k), mine, "{vehicle} flew its own target only");
        assert!(
            h.sim(k).mission().len() > 2,
            "{vehicle} holds a mission with its target"
        );
    }
    assert!(
        h.misrouted.is_empty(),
        "frames for a vehicle's system id on another link: {:?}",
        h.misrouted.iter().map(|(to, _)| to).collect::<Vec<_>>()
    );
    assert!(h.others.is_empty(), "frames for systems nobody is");
    assert_all_visited_once(&h, None);
}

#[test]
fn a_vehicle_lost_on_its_link_is_lost_alone_while_its_namesake_flies_on() {
    let mut h = Harness::on_links(&two_networks(&one_each()), Flavour::ArduPilot, &SLOTS);
    assert!(h.run_until(40.0, |h| h.count("mission_started") == 3));
    // uav-a (system 1 on radio1) falls silent; system 1 keeps speaking on radio2.
    h.slots[0].silent = true;
    assert!(
        h.run_until(200.0, |h| h.bridge.is_done()),
        "{:#?}",
        h.names()
    );
    let lost: Vec<&String> = h
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::VehicleLost { vehicle, .. } => Some(vehicle),
            _ => None,
        })
        .collect();
    assert_eq!(lost, ["uav-a"], "{:#?}", h.names());
    assert_all_visited_once(&h, Some("uav-a"));
    assert!(h.misrouted.is_empty() && h.others.is_empty());
}

#[test]
fn a_suspect_frame_counts_against_the_vehicle_of_its_own_link() {
    let mut h = Harness::on_links(&two_networks(&one_each()), Flavour::ArduPilot, &SLOTS);
    assert!(h.run_until(10.0, |h| h.count("vehicle_discovered") == 3));
    let beat = Msg::HEARTBEAT(crate::mavlink::dialect::HEARTBEAT_DATA::default());
    let now = h.now;
    h.bridge
        .handle_suspect_frame(1, 1, 1, &beat, ("10.0.0.9:5", "10.0.0.2:5"), now);
    h.exchange();
    let suspected: Vec<(String, usize)> = h
        .events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::SpoofSuspected { vehicle, link, .. } => Some((vehicle.clone(), *link)),
            _ => None,
        })
        .collect();
    assert_eq!(suspected, [("uav-b".to_string(), 1)]);
}

#[test]
fn unknown_systems_accepted_on_named_links_are_vehicles_of_their_link() {
    let text = two_networks(&one_each())
        .replace("[planner]", "accept_unknown = \"scout\"\n[planner]")
        + "[[profile]]\nid = \"scout\"\nspeed = 8.0\n";
    let doc = read(Source::text(&text, std::path::Path::new("fleet.toml"))).unwrap();
    let t0 = Instant::now();
    let mut b = Bridge::new(crate::fleet::FleetConfig::new(doc).unwrap(), t0);
    let beat = Msg::HEARTBEAT(crate::mavlink::dialect::HEARTBEAT_DATA {
        mavtype: crate::mavlink::dialect::MavType::MAV_TYPE_QUADROTOR,
        autopilot: crate::mavlink::dialect::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        ..Default::default()
    });
    // System 5 on each link; system 2 on radio1 is uav-c, which has no link of its own.
    for (link, system) in [(0, 5), (1, 5), (0, 2)] {
        b.handle_frame(system, COMP_AUTOPILOT, link, &beat, t0);
    }
    let discovered: Vec<String> = std::iter::from_fn(|| b.poll_event())
        .filter_map(|e| match e.kind {
            EventKind::VehicleDiscovered { vehicle, .. } => Some(vehicle),
            _ => None,
        })
        .collect();
    assert_eq!(discovered, ["scout-radio1-5", "scout-radio2-5", "uav-c"]);
    let to: Vec<Address> = std::iter::from_fn(|| b.poll_transmit())
        .map(|(to, _)| to)
        .collect();
    for (link, system) in [(0, 5), (1, 5), (0, 2)] {
        assert!(to.contains(&Address::new(link, system)), "{to:?}");
    }
    assert_eq!(
        to.len(),
        3,
        "one position request each, on its own link: {to:?}"
    );
    // After a restart the journal's name says which link an accepted vehicle was on.
    let mut b = Bridge::new(
        crate::fleet::FleetConfig::new(read(Source::text(&text, "fleet.toml".as_ref())).unwrap())
            .unwrap(),
        t0,
    );
    let i = b.accept_as("scout-radio2-5", 5).unwrap();
    assert_eq!(b.vehicles[i].id, "scout-radio2-5");
    assert_eq!(b.roster.find(Address::new(1, 5)), Some(i));
    assert_eq!(b.roster.find(Address::new(0, 5)), None);
    assert!(b.accept_as("scout-radio2-5", 5).is_none(), "taken already");
}
