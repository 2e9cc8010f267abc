//! Fleet files: the `[bridge]` table, links and signing, placement in the local frame.
#![cfg(test)]

use super::*;
use crate::fleet::OnFinish;
use crate::mavlink::signing::SigningKey;
use crate::plan::replan::{ReplanConfig, Tier, TierPolicy};

pub const FLEET: &str = r#"
coordinates = "wgs84"
[origin]
lat = -35.3632
lon = 149.1652
alt = 584.0

[bridge]
links = ["udpin:0.0.0.0:14550"]
system_id = 245
heartbeat_timeout_s = 3.0
startup_timeout_s = 20.0
altitude_m = 30.0
on_finish = "rtl"
start = true
upload_fence = true

[planner]
alpha = 0.1

[[vehicle]]
id = "uav1"
system_id = 1
speed = 10.0
capabilities = ["strike"]

[[waypoint]]
id = "t1"
pos = [-35.3610, 149.1690]
type = "strike"

[[nfz]]
id = "z1"
polygon = [[-35.3620, 149.1660], [-35.3620, 149.1675], [-35.3630, 149.1675], [-35.3630, 149.1660]]
"#;

#[test]
fn the_issues_fleet_file_parses_and_places_in_the_local_frame() {
    let d = read(Source::text(FLEET, Path::new("fleet.toml"))).unwrap();
    let b = d.bridge.clone().unwrap();
    assert_eq!(b.system_id, 245);
    assert_eq!(b.on_finish, OnFinish::Rtl);
    assert_eq!(d.vehicles[0].system_id, Some(1));
    assert_eq!(d.coordinates, Coordinates::Wgs84);
    let frame = LocalFrame::new(d.origin.unwrap());
    let s = d.scenario(Some(&frame), &[Point::new(0.0, 0.0)]);
    // t1 is about 340 m east and 245 m north of the origin.
    let t = s.waypoints[0].pos;
    assert!(
        (t.x - 336.0).abs() < 10.0 && (t.y - 244.0).abs() < 10.0,
        "{t:?}"
    );
    assert!(s.zones[0]
        .polygon
        .vertices()
        .iter()
        .all(|v| v.x.abs() < 300.0 && v.y.abs() < 300.0));
}

#[test]
fn link_signing_is_read_per_link_with_bridge_defaults_and_bad_entries_named() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("fleet.key"), "a passphrase\n").unwrap();
    let path = dir.path().join("fleet.toml");
    let with = |links: &str, extra: &str| {
        FLEET.replace(
            "links = [\"udpin:0.0.0.0:14550\"]",
            &format!("links = {links}\n{extra}"),
        )
    };
    let text = with(
        r#"["udpin:0.0.0.0:14550", { address = "tcpin:0.0.0.0:5760", signing = "sign" }]"#,
        "signing = \"required\"\nsigning_key_file = \"fleet.key\"",
    );
    let b = read(Source::text(&text, &path)).unwrap().bridge.unwrap();
    let key = SigningKey::parse("a passphrase").unwrap();
    let modes: Vec<Option<(bool, bool)>> = b
        .links
        .iter()
        .map(|l| l.signing.as_ref().map(|s| (s.required, s.key == key)))
        .collect();
    assert_eq!(modes, [Some((true, true)), Some((false, true))]);
    let plain = read(Source::text(FLEET, &path)).unwrap().bridge.unwrap();
    assert!(
        plain.links.iter().all(|l| l.signing.is_none()),
        "off by default"
    );
    let e = |t: String| read(Source::text(&t, &path)).unwrap_err().to_string();
    let no_key = e(with(r#"["udpin:0.0.0.0:1"]"#, "signing = \"required\""));
    assert!(
        no_key.contains("[bridge] links[0]") && no_key.contains("signing_key_file"),
        "{no_key}"
    );
    let missing = e(with(
        r#"[{ address = "udpin:0.0.0.0:1", signing = "sign", signing_key_file = "nope.key" }]"#,
        "",
    ));
    assert!(missing.contains("nope.key"), "{missing}");
    let bad = e(with(r#"["udpin:0.0.0.0:1"]"#, "signing = \"maybe\""));
    assert!(bad.contains("off, sign or required"), "{bad}");
}

#[test]
fn bad_fleet_files_are_rejected_before_any_link_opens() {
    let e = |t: &str| {
        read(Source::text(t, Path::new("fleet.toml")))
            .unwrap_err()
            .to_string()
    };
    assert!(e(&FLEET.replace("udpin:0.0.0.0:14550", "udpin:nowhere")).contains("[bridge] links"));
    assert!(
        e(&FLEET.replace("on_finish = \"rtl\"", "on_finish = \"crash\"")).contains("on_finish")
    );
    assert!(e(&FLEET.replace("system_id = 1\n", "")).contains("needs a system_id"));
    let no_profile = FLEET.replace("start = true", "start = true\naccept_unknown = \"scout\"");
    assert!(
        e(&no_profile).contains("no [[profile]] with id 'scout'"),
        "{}",
        e(&no_profile)
    );
    let zero_window = FLEET.replace("start = true", "start = true\narm_timeout_s = 0.0");
    assert!(
        e(&zero_window).contains("[bridge] arm_timeout_s"),
        "{}",
        e(&zero_window)
    );
    let d = read(Source::text(
        &FLEET.replace("startup_timeout_s = 20.0\n", ""),
        Path::new("f"),
    ));
    let b = d.unwrap().bridge.unwrap();
    assert_eq!(
        (b.startup_timeout_s, b.arm_timeout_s, b.arm_retry_s),
        (60.0, 60.0, 1.0),
        "documented defaults"
    );
    assert_eq!((b.unheard_flight_s, b.withhold_s), (5.0, 30.0));
    let off = FLEET.replace(
        "start = true",
        "start = true\nwithhold_s = 0\nunheard_flight_s = 0",
    );
    let b = read(Source::text(&off, Path::new("f")))
        .unwrap()
        .bridge
        .unwrap();
    assert_eq!(
        (b.unheard_flight_s, b.withhold_s),
        (0.0, 0.0),
        "0 turns it off"
    );
    for bad in [
        "withhold_s = -1.0",
        "unheard_flight_s = nan",
        "withhold_s = 1e9",
    ] {
        let text = FLEET.replace("start = true", &format!("start = true\n{bad}"));
        let key = bad.split(' ').next().unwrap();
        assert!(
            e(&text).contains(&format!("[bridge] {key}")),
            "{}",
            e(&text)
        );
    }
    assert!(e(&FLEET.replace("system_id = 245", "system_id = 1")).contains("also a vehicle"));
    assert!(
        e(&FLEET.replace("coordinates = \"wgs84\"", "coordinates = \"utm\""))
            .contains("coordinates")
    );
    assert!(
        e(&FLEET.replace("[-35.3610, 149.1690]", "[149.1690, -35.3610]"))
            .contains("not a [lat, lon]")
    );
    assert!(
        e(&FLEET.replace("heartbeat_timeout_s = 3.0", "heartbeat_timeout_s = -1.0"))
            .contains("heartbeat_timeout_s")
    );
}

#[test]
fn replan_tiers_are_read_with_documented_defaults_and_bad_values_named() {
    let with = |extra: &str| {
        read(Source::text(
            &FLEET.replace("start = true", &format!("start = true\n{extra}")),
            Path::new("fleet.toml"),
        ))
    };
    let r = with("").unwrap().bridge.unwrap().replan;
    assert_eq!(r, ReplanConfig::default());
    assert_eq!(
        (
            r.policy,
            r.budget_s,
            r.min_gain,
            r.subteam_size,
            r.subteam_share
        ),
        (TierPolicy::Auto, 1.0, 0.01, 3, 0.05)
    );
    let r = with(
        "replan = \"subteam\"\nreplan_budget_s = 0.2\nreplan_min_gain = 0.05\nreplan_subteam_share = 0.5",
    )
        .unwrap()
        .bridge
        .unwrap()
        .replan;
    assert_eq!(r.policy, TierPolicy::Only(Tier::SubTeam));
    assert_eq!((r.budget_s, r.min_gain, r.subteam_share), (0.2, 0.05, 0.5));
    for (bad, key) in [
        ("replan = \"fast\"", "[bridge] replan"),
        ("replan_budget_s = 0.0", "[bridge] replan_budget_s"),
        ("replan_min_gain = 1.5", "[bridge] replan_min_gain"),
        ("replan_subteam = 0", "[bridge] replan_subteam"),
        (
            "replan_subteam_share = 0.0",
            "[bridge] replan_subteam_share",
        ),
        (
            "replan_subteam_share = 2.0",
            "[bridge] replan_subteam_share",
        ),
    ] {
        let err = with(bad).unwrap_err().to_string();
        assert!(
            err.contains(key) && err.contains("fleet.toml"),
            "{bad}: {err}"
        );
    }
}

#[test]
fn plan_accepts_a_geodetic_file_with_starts() {
    let text = FLEET.replace(
        "system_id = 1\n",
        "system_id = 1\nstart = [-35.3632, 149.1652]\n",
    );
    let s = place::<Placed>(Source::text(&text, Path::new("fleet.toml")))
        .unwrap()
        .scenario;
    assert!(
        s.vehicles[0].start.norm() < 1e-6,
        "the first start is at the origin"
    );
}

/// `FLEET` with links radio1 and radio2 and these `[[vehicle]]` tables instead of its own.
fn named_links(vehicles: &str) -> String {
    let links = r#"links = [{ address = "udpin:0.0.0.0:14550", name = "radio1" }, { address = "udpin:0.0.0.0:14551", name = "radio2" }, "udpin:0.0.0.0:14552"]"#;
    let own =
        "[[vehicle]]\nid = \"uav1\"\nsystem_id = 1\nspeed = 10.0\ncapabilities = [\"strike\"]\n";
    FLEET
        .replace("links = [\"udpin:0.0.0.0:14550\"]", links)
        .replace(own, vehicles)
}

fn vehicle(id: &str, link: Option<&str>, system_id: u8) -> String {
    let link = link.map_or(String::new(), |l| format!("link = \"{l}\"\n"));
    format!("[[vehicle]]\nid = \"{id}\"\n{link}system_id = {system_id}\nspeed = 10.0\n")
}

#[test]
fn named_links_each_have_their_own_system_ids() {
    let text = named_links(
        &[
            vehicle("a1", Some("radio1"), 1),
            vehicle("b1", Some("radio2"), 1),
            // Without a link: unique among the vehicles without one, heard on any link.
            vehicle("c1", None, 1),
            vehicle("c2", None, 2),
        ]
        .concat(),
    );
    let d = read(Source::text(&text, Path::new("fleet.toml"))).unwrap();
    let ids: Vec<(&str, Option<usize>, Option<u8>)> = d
        .vehicles
        .iter()
        .map(|v| (v.id.as_str(), v.link, v.system_id))
        .collect();
    assert_eq!(
        ids,
        [
            ("a1", Some(0), Some(1)),
            ("b1", Some(1), Some(1)),
            ("c1", None, Some(1)),
            ("c2", None, Some(2))
        ]
    );
    let names: Vec<Option<String>> = d
        .bridge
        .unwrap()
        .links
        .into_iter()
        .map(|l| l.name)
        .collect();
    assert_eq!(names, [Some("radio1".into()), Some("radio2".into()), None]);
    FleetConfig::new(read(Source::text(&text, Path::new("fleet.toml"))).unwrap())
        .expect("a fleet for the bridge");
}

#[test]
fn bad_link_names_and_system_ids_per_link_are_named() {
    let e = |t: &str| {
        read(Source::text(t, Path::new("fleet.toml")))
            .unwrap_err()
            .to_string()
    };
    let cases = [
        (
            named_links(&vehicle("a1", Some("radio9"), 1)),
            "fleet.toml: vehicle 'a1' (entry 1): link \"radio9\": no [bridge] links entry has \
             that name (named: radio1, radio2)",
        ),
        (
            named_links(&[vehicle("a1", Some("radio1"), 3), vehicle("a2", Some("radio1"), 3)].concat()),
            "fleet.toml: vehicle 'a2' (entry 2): duplicate system_id 3 on link \"radio1\" (also \
             vehicle 'a1' (entry 1))",
        ),
        (
            named_links(&[vehicle("c1", None, 3), vehicle("c2", None, 3)].concat()),
            "fleet.toml: vehicle 'c2' (entry 2): duplicate system_id 3 (also vehicle 'c1' (entry 1))",
        ),
        (
            FLEET.replace("system_id = 1\n", "link = \"radio1\"\nsystem_id = 1\n"),
            "fleet.toml: vehicle 'uav1' (entry 1): link \"radio1\": no [bridge] links entry has a \
             name (give it one: { address = \"...\", name = \"radio1\" })",
        ),
        (
            named_links(&[vehicle("c1", None, 7), vehicle("a1", Some("radio2"), 245)].concat()),
            "fleet.toml: [bridge] system_id: 245 is also a vehicle's system_id (vehicle 'a1' \
             (entry 2)); the bridge speaks as 245 on every link",
        ),
        (
            named_links(&vehicle("a1", None, 1)).replace("name = \"radio2\"", "name = \"radio1\""),
            "fleet.toml: [bridge] links[1]: duplicate link name \"radio1\" (also links[0])",
        ),
        (
            named_links(&vehicle("a1", None, 1)).replace("name = \"radio2\"", "name = \" \""),
            "fleet.toml: [bridge] links[1]: name must not be empty",
        ),
    ];
    for (text, want) in cases {
        assert_eq!(e(&text), want);
    }
    // A scenario without [bridge] has no links to name.
    let plan =
        "[planner]\nalpha = 0.1\n[[vehicle]]\nid = \"v\"\nlink = \"radio1\"\nstart = [0.0, 0.0]\n\
                speed = 1.0\n[[waypoint]]\nid = \"w\"\npos = [1.0, 1.0]\n";
    assert!(e(plan)
        .contains("vehicle 'v' (entry 1): link \"radio1\": no [bridge] links entry has a name"));
}
