//! Other tools' formats: the hand-drawn QGroundControl plan in configs/area.plan plans inside
//! its operating area, exported `.plan` files re-import to the same targets, GeoJSON output is
//! read by `geojson` and `shapely` (independent Python libraries from the venv), GeoJSON zones
//! are read, and every bad file is refused with exit code 2 naming the file, entry and reason.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use mavfleet::geodesy::LocalFrame;
use mavfleet::geometry::{Location, ObstacleSet, Point, Polygon};
use mavfleet::io::qgc;
use mavfleet::io::scenario_file::{self, Placed, Source};
use mavfleet::plan::{self, PlanOptions};
use rand::{Rng, SeedableRng};

const MILP: PlanOptions = PlanOptions {
    method: plan::Method::Exact,
    costs: plan::CostMethod::Dp,
};

use crate::support::{check_plan, dist_to_segment, strictly_inside};

fn config(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(name)
}

fn mavfleet(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mavfleet"))
        .args(args)
        .output()
        .unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Distance from `p` to the polygon's boundary.
fn boundary_distance(poly: &[Point], p: Point) -> f64 {
    (0..poly.len())
        .map(|i| dist_to_segment(p, poly[i], poly[(i + 1) % poly.len()]))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn the_hand_drawn_qgc_plan_plans_inside_its_operating_area() {
    let placed = scenario_file::place::<Placed>(Source::file(&config("area.toml"))).unwrap();
    let s = &placed.scenario;
    assert_eq!(
        s.waypoints.len(),
        10,
        "ten mission waypoints become targets"
    );
    let ids: Vec<&str> = s.waypoints.iter().map(|w| w.id.as_str()).collect();
    assert_eq!(ids[0], "area-wp1");
    assert_eq!(ids[9], "area-wp10");
    let zone_ids: Vec<&str> = s.zones.iter().map(|z| z.id.as_str()).collect();
    assert_eq!(zone_ids, ["area-polygon1", "area-circle1"]);
    let area = s
        .area
        .as_ref()
        .expect("the inclusion polygon is the operating area");
    assert_eq!(area.vertices().len(), 6, "the L-shaped inclusion polygon");
    // The takeoff and return-to-launch items and the home position are reported, not used.
    let notes = placed.document.notes.join("\n");
    assert!(notes.contains("takeoff (mission.items[0])"), "{notes}");
    assert!(
        notes.contains("return to launch (mission.items[11])"),
        "{notes}"
    );

    // The exclusion circle (radius 50 m around 350 m east of the origin) is circumscribed.
    let circle = &s.zones[1].polygon;
    assert_eq!(circle.vertices().len(), 16);
    let centre = Point::new(350.0, 0.0);
    for (a, b) in circle.edges() {
        assert!(a.dist(centre) > 50.0, "vertex {a:?} outside the circle");
        let mid = a.lerp(b, 0.5);
        assert!(
            (mid.dist(centre) - 50.0).abs() < 0.5,
            "edge touches the circle"
        );
    }

    let p = plan::plan(s, plan::Request::new(MILP)).unwrap();
    check_plan(s, &p);
    assert!(p.vehicles.iter().map(|v| v.waypoints.len()).sum::<usize>() == 10);
    // Every leg stays inside the area, at least the margin from its edge, checked by dense
    // sampling against the raw polygon (independent of the planner's pieces).
    let ring = area.vertices();
    let margin = s.planner.margin;
    for vp in &p.vehicles {
        for leg in vp.path.windows(2) {
            for k in 0..=200 {
                let q = leg[0].lerp(leg[1], f64::from(k) / 200.0);
                assert!(strictly_inside(ring, q, 0.0), "{q:?} leaves the area");
                assert!(
                    boundary_distance(ring, q) >= margin - 1e-6,
                    "{q:?} within the margin"
                );
            }
        }
    }
}

/// A random point in the box around the test area.
fn random_point(rng: &mut rand_chacha::ChaCha8Rng) -> Point {
    Point::new(rng.gen_range(-2.0..12.0), rng.gen_range(-2.0..12.0))
}

#[test]
fn legs_are_free_exactly_when_they_stay_inside_the_area_and_its_margin() {
    // A non-convex area (a U, two reflex corners) and a zone touching its edge.
    let area = Polygon::new(
        [
            (0.0, 0.0),
            (10.0, 0.0),
            (10.0, 10.0),
            (7.0, 10.0),
            (7.0, 4.0),
            (3.0, 4.0),
            (3.0, 10.0),
            (0.0, 10.0),
        ]
        .iter()
        .map(|&(x, y)| Point::new(x, y))
        .collect(),
    )
    .unwrap();
    let ring = area.vertices().to_vec();
    let step = 15f64.to_radians();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
    for margin in [0.0, 0.5] {
        let set = ObstacleSet::new(Vec::new(), margin, step).with_area(Some(area.clone()));
        // The inner band rounds reflex corners with circumscribed chords: slightly wider.
        let outer = margin / (step / 2.0).cos();
        let (mut free, mut blocked) = (0, 0);
        for _ in 0..4000 {
            let (a, b) = (random_point(&mut rng), random_point(&mut rng));
            let samples: Vec<Point> = (0..=400).map(|k| a.lerp(b, f64::from(k) / 400.0)).collect();
            let inside = |q: &Point| strictly_inside(&ring, *q, -1.0);
            let outside = |q: &Point| !inside(q) && boundary_distance(&ring, *q) > 1e-6;
            let in_band = |q: &Point| inside(q) && boundary_distance(&ring, *q) < margin - 1e-6;
            let got = set.segment_is_free(a, b);
            if samples.iter().all(inside) && boundary_distance_of_leg(&ring, a, b) > outer + 1e-6 {
                assert!(
                    got,
                    "leg {a:?}-{b:?} stays clear but is blocked (margin {margin})"
                );
                free += 1;
            } else if samples.iter().any(|q| outside(q) || in_band(q)) {
                assert!(!got, "leg {a:?}-{b:?} leaves the area or enters its margin but is free (margin {margin})");
                blocked += 1;
            }
        }
        assert!(
            free > 50 && blocked > 1000,
            "both kinds were tried: {free} free, {blocked} blocked"
        );
        // Graph vertices are never outside the area or in its margin.
        for v in set.graph_vertices() {
            assert_ne!(area.locate(v), Location::Outside, "{v:?}");
            assert!(
                boundary_distance(&ring, v) >= margin - 1e-6,
                "{v:?} inside the margin"
            );
        }
    }
}

/// The smallest distance from a leg to the polygon's vertices and edges (exact for segments:
/// the minimum over vertex-to-leg and leg-endpoint-to-edge distances, when they do not cross).
fn boundary_distance_of_leg(ring: &[Point], a: Point, b: Point) -> f64 {
    let to_vertices = ring
        .iter()
        .map(|&v| dist_to_segment(v, a, b))
        .fold(f64::INFINITY, f64::min);
    to_vertices
        .min(boundary_distance(ring, a))
        .min(boundary_distance(ring, b))
}

#[test]
fn exported_plans_reimport_to_the_same_targets() {
    let placed = scenario_file::place::<Placed>(Source::file(&config("area.toml"))).unwrap();
    let s = &placed.scenario;
    let frame: &LocalFrame = placed.frame.as_ref().unwrap();
    let p = plan::plan(s, plan::Request::new(MILP)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = mavfleet(&[
        "plan",
        config("area.toml").to_str().unwrap(),
        "--qgc",
        dir.path().to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let fleet: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("fleet.json")).unwrap())
            .unwrap();
    let mut all = Vec::new();
    for (k, v) in s.vehicles.iter().enumerate() {
        let entry = &fleet["vehicles"][k];
        assert_eq!(entry["vehicle"], v.id.as_str());
        let file = dir.path().join(entry["file"].as_str().unwrap());
        let back = qgc::read(&file).unwrap();
        let ids: Vec<String> = back.targets.iter().map(|t| t.id.clone().unwrap()).collect();
        let json_ids: Vec<String> = entry["targets"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_str().unwrap().to_owned())
            .collect();
        assert_eq!(
            ids, json_ids,
            "{}: fleet.json lists the plan's targets",
            v.id
        );
        for t in &back.targets {
            let w = s
                .waypoints
                .iter()
                .find(|w| Some(&w.id) == t.id.as_ref())
                .unwrap();
            let g = frame.to_geodetic(nalgebra::Vector3::new(w.pos.x, w.pos.y, 0.0));
            // Positions survive as MAVLink's 1e-7 degrees (about a centimetre).
            assert!((g.lat_deg - t.lat).abs() < 2e-7 && (g.lon_deg - t.lon).abs() < 2e-7);
        }
        // The same order as planned, and the geofence goes with it.
        let planned: Vec<String> = p.vehicles[k]
            .waypoints
            .iter()
            .map(|&w| s.waypoints[w].id.clone())
            .collect();
        assert_eq!(ids, planned);
        assert_eq!(back.exclusions.len(), 2);
        assert_eq!(back.inclusions.len(), 1);
        all.extend(ids);
    }
    all.sort();
    let mut expected: Vec<String> = s.waypoints.iter().map(|w| w.id.clone()).collect();
    expected.sort();
    assert_eq!(all, expected, "nothing lost, nothing doubled");

    // A fleet file importing one vehicle's exported plan gets that vehicle's targets back, by
    // id; and once QGroundControl has saved it (dropping our `mavfleet` keys) the waypoints
    // still come back as targets, in order, at the same places.
    let first = dir
        .path()
        .join(fleet["vehicles"][0]["file"].as_str().unwrap());
    let toml = format!(
        "coordinates = \"local\"\n[origin]\nlat = -35.363261\nlon = 149.165230\nalt = 584.0\n[planner]\nalpha = 0.1\n\
         [import]\nqgc_plan = \"{}\"\n[[vehicle]]\nid = \"q\"\nstart = [-100.0, -150.0]\nspeed = 10.0\n",
        first.file_name().unwrap().to_str().unwrap()
    );
    std::fs::write(dir.path().join("again.toml"), toml).unwrap();
    let again = scenario_file::place::<Placed>(Source::file(&dir.path().join("again.toml")))
        .map(|p| p.scenario)
        .unwrap();
    let again_ids: Vec<&str> = again.waypoints.iter().map(|w| w.id.as_str()).collect();
    assert_eq!(
        again_ids,
        fleet["vehicles"][0]["targets"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| t.as_str().unwrap())
            .collect::<Vec<_>>()
    );
    let mut saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&first).unwrap()).unwrap();
    let items = saved["mission"]["items"].as_array_mut().unwrap();
    let corners = items
        .iter()
        .filter(|it| it["mavfleet"]["role"] == "corner")
        .count();
    items.retain(|it| it["mavfleet"]["role"] != "corner");
    for it in items.iter_mut() {
        it.as_object_mut().unwrap().remove("mavfleet");
    }
    std::fs::write(&first, serde_json::to_string_pretty(&saved).unwrap()).unwrap();
    let stripped = qgc::read(&first).unwrap();
    assert!(stripped.targets.iter().all(|t| t.id.is_none()));
    assert_eq!(
        stripped.targets.len(),
        again_ids.len(),
        "({corners} corners removed)"
    );
}

#[test]
fn geojson_output_is_read_by_shapely_and_geojson() {
    let dir = tempfile::tempdir().unwrap();
    let out_file = dir.path().join("area.geojson");
    let out = mavfleet(&[
        "plan",
        config("area.toml").to_str().unwrap(),
        "--geojson",
        out_file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let script = r#"
import json, sys
import geojson
from shapely.geometry import shape
doc = geojson.loads(open(sys.argv[1]).read())
assert doc.is_valid, doc.errors()
assert "crs" not in doc
feats = doc["features"]
kinds = [f["properties"]["kind"] for f in feats]
assert all(f["properties"]["frame"] == "wgs84" for f in feats)
zones = [shape(f["geometry"]) for f in feats if f["properties"]["kind"] == "zone"]
area = [shape(f["geometry"]) for f in feats if f["properties"]["kind"] == "area"][0]
assert area.is_valid and all(z.is_valid for z in zones)
# RFC 7946: exterior rings counter-clockwise.
assert area.exterior.is_ccw and all(z.exterior.is_ccw for z in zones)
for f in feats:
    g = shape(f["geometry"])
    if f["properties"]["kind"] in ("target", "start", "path"):
        assert area.covers(g), f["properties"]
    if f["properties"]["kind"] == "path":
        for z in zones:
            assert not g.intersects(z), (f["properties"]["vehicle"], z)
visited = sorted(t for f in feats if f["properties"]["kind"] == "path" for t in f["properties"]["targets"])
print(json.dumps({"zones": len(zones), "targets": kinds.count("target"), "paths": kinds.count("path"),
                  "trajectories": kinds.count("trajectory"), "visited": len(visited)}))
"#;
    let py = Command::new(crate::interop::python())
        .args(["-c", script, out_file.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        py.status.success(),
        "python (geojson, shapely from the venv; run scripts/setup.sh): {}",
        stderr(&py)
    );
    let got: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();
    assert_eq!(got["zones"], 2);
    assert_eq!(got["targets"], 10);
    assert_eq!(got["paths"], 3);
    assert_eq!(got["trajectories"], 3);
    assert_eq!(got["visited"], 10);
}

const ZONES_GEOJSON: &str = r#"{"type": "FeatureCollection", "features": [
 {"type": "Feature", "properties": {"name": "field"}, "geometry": {"type": "Polygon",
  "coordinates": [[[149.1660, -35.3640], [149.1670, -35.3640], [149.1670, -35.3635], [149.1660, -35.3640]]]}},
 {"type": "Feature", "properties": {}, "geometry": {"type": "MultiPolygon", "coordinates": [
  [[[149.1680, -35.3640], [149.1685, -35.3640], [149.1685, -35.3636], [149.1680, -35.3636], [149.1680, -35.3640]]],
  [[[149.1690, -35.3640], [149.1695, -35.3640], [149.1695, -35.3636], [149.1690, -35.3640]]]]}}
]}"#;

const FLEET_HEAD: &str = "coordinates = \"local\"\n[origin]\nlat = -35.363261\nlon = 149.165230\nalt = 584.0\n[planner]\nalpha = 0.1\n\
     [[vehicle]]\nid = \"q\"\nstart = [0.0, 0.0]\nspeed = 10.0\n";

#[test]
fn zones_are_read_from_geojson_and_holes_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("zones.geojson"), ZONES_GEOJSON).unwrap();
    let toml = format!(
        "{FLEET_HEAD}[[waypoint]]\nid = \"t\"\npos = [50.0, 50.0]\n[[nfz]]\nid = \"imported\"\ngeojson = \"zones.geojson\"\n"
    );
    std::fs::write(dir.path().join("fleet.toml"), &toml).unwrap();
    let s = scenario_file::place::<Placed>(Source::file(&dir.path().join("fleet.toml")))
        .map(|p| p.scenario)
        .unwrap();
    let ids: Vec<&str> = s.zones.iter().map(|z| z.id.as_str()).collect();
    assert_eq!(ids, ["field", "imported-2", "imported-3"]);
    // The square is about 45 m east-west by 44 m north-south.
    let (lo, hi) = s.zones[1].polygon.bbox();
    assert!(
        (hi.x - lo.x - 45.4).abs() < 0.5 && (hi.y - lo.y - 44.5).abs() < 0.5,
        "{lo:?} {hi:?}"
    );

    let holed = r#"{"type": "Polygon", "coordinates": [
      [[149.166, -35.364], [149.167, -35.364], [149.167, -35.363], [149.166, -35.364]],
      [[149.1665, -35.3638], [149.1666, -35.3638], [149.1666, -35.3637], [149.1665, -35.3638]]]}"#;
    std::fs::write(dir.path().join("zones.geojson"), holed).unwrap();
    let out = mavfleet(&["plan", dir.path().join("fleet.toml").to_str().unwrap()]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("zones.geojson") && err.contains("hole"),
        "{err}"
    );
}

/// Writes configs/area.plan with `edit` applied and plans the fleet file around it; returns
/// the refusal.
fn refused_plan(edit: impl FnOnce(&mut serde_json::Value)) -> String {
    let dir = tempfile::tempdir().unwrap();
    let mut plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(config("area.plan")).unwrap()).unwrap();
    edit(&mut plan);
    std::fs::write(dir.path().join("area.plan"), plan.to_string()).unwrap();
    let toml = std::fs::read_to_string(config("area.toml")).unwrap();
    std::fs::write(dir.path().join("area.toml"), toml).unwrap();
    let out = mavfleet(&["plan", dir.path().join("area.toml").to_str().unwrap()]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("area.plan"), "names the plan file: {err}");
    err
}

#[test]
fn bad_qgc_plans_are_refused_by_name() {
    let err = refused_plan(|p| p["fileType"] = "Mission".into());
    assert!(err.contains("fileType") && err.contains("Mission"), "{err}");
    let err = refused_plan(|p| p["version"] = 2.into());
    assert!(err.contains("plan file version 2"), "{err}");
    let err = refused_plan(|p| p["mission"]["version"] = 3.into());
    assert!(err.contains("mission version 3"), "{err}");
    let err = refused_plan(|p| {
        p["mission"]["items"][2] =
            serde_json::json!({"type": "ComplexItem", "complexItemType": "survey"})
    });
    assert!(
        err.contains("mission.items[2]") && err.contains("\"survey\""),
        "{err}"
    );
    let err = refused_plan(|p| p["mission"]["items"][3]["type"] = "FancyItem".into());
    assert!(
        err.contains("mission.items[3].type") && err.contains("FancyItem"),
        "{err}"
    );
    let err = refused_plan(|p| p["mission"]["items"][4]["command"] = 201.into());
    assert!(
        err.contains("mission.items[4].command") && err.contains("MAV_CMD 201"),
        "{err}"
    );
    let err = refused_plan(|p| p["geoFence"]["circles"][0]["version"] = 2.into());
    assert!(
        err.contains("geoFence.circles[0]") && err.contains("version 2"),
        "{err}"
    );
    // A waypoint outside the inclusion polygon (1 km north) is named.
    let err = refused_plan(|p| {
        let lat = p["mission"]["items"][5]["params"][4].as_f64().unwrap();
        p["mission"]["items"][5]["params"][4] = (lat + 0.01).into();
    });
    assert!(
        err.contains("area-wp5") && err.contains("outside the operating area"),
        "{err}"
    );
    // A vehicle start outside it: the inclusion polygon shrunk away from the starts.
    let err = refused_plan(|p| {
        let ring = p["geoFence"]["polygons"][1]["polygon"]
            .as_array_mut()
            .unwrap();
        for v in ring.iter_mut() {
            let lon = v[1].as_f64().unwrap();
            v[1] = lon.max(149.1652 + 0.0011).into();
        }
    });
    assert!(
        err.contains("vehicle 'quad1'") && err.contains("outside the operating area"),
        "{err}"
    );
}

#[test]
fn qgc_export_needs_a_place_on_the_earth() {
    let dir = tempfile::tempdir().unwrap();
    let out = mavfleet(&[
        "plan",
        config("basic_3x4.toml").to_str().unwrap(),
        "--qgc",
        dir.path().to_str().unwrap(),
    ]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--qgc") && err.contains("[origin]"), "{err}");
}

/// Reads a .tlog with pymavlink: per (source system, message type) counts, and whether the
/// timestamps are in order and inside [t0, t1] (Unix seconds).
pub(crate) fn pymavlink_read(log: &Path, t0: f64, t1: f64) -> serde_json::Value {
    let script = r#"
import json, sys
from pymavlink import mavutil
m = mavutil.mavlink_connection(sys.argv[1], dialect="common")
t0, t1 = float(sys.argv[2]), float(sys.argv[3])
counts, last, ordered, inside, n, outside = {}, 0.0, True, True, 0, None
while True:
    msg = m.recv_match()
    if msg is None:
        break
    if msg.get_type() == "BAD_DATA":
        counts["BAD_DATA"] = counts.get("BAD_DATA", 0) + 1
        continue
    n += 1
    ts = msg._timestamp
    ordered = ordered and ts >= last
    if inside and not t0 <= ts <= t1:
        outside = {"record": n, "ts": ts, "type": msg.get_type(), "src": msg.get_srcSystem()}
    inside = inside and t0 <= ts <= t1
    last = ts
    key = "%d:%s" % (msg.get_srcSystem(), msg.get_type())
    counts[key] = counts.get(key, 0) + 1
print(json.dumps({"n": n, "ordered": ordered, "inside": inside, "first_outside": outside,
                  "t0": t0, "t1": t1, "last": last, "counts": counts}))
"#;
    let out = Command::new(crate::interop::python())
        .args([
            "-c",
            script,
            log.to_str().unwrap(),
            &t0.to_string(),
            &t1.to_string(),
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "pymavlink (run scripts/setup.sh): {}",
        stderr(&out)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

pub(crate) fn unix_now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_qgc_plan_flies_in_the_demo_with_a_loss_and_its_tlog_reads_back_in_pymavlink() {
    let placed = scenario_file::place::<Placed>(Source::file(&config("area.toml"))).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("demo.tlog");
    let t0 = unix_now() - 1.0;
    let opts = mavfleet::bench::demo::DemoOptions {
        scale: 1.0,
        origin: placed.frame.as_ref().unwrap().origin(),
        lose: Some(("quad2".into(), 3)),
        tlog: Some(mavfleet::io::tlog::start(&log).unwrap()),
        ..Default::default()
    };
    let report = mavfleet::bench::demo::run(&placed.scenario, opts)
        .await
        .unwrap();
    let kinds: Vec<String> = report.events.iter().map(ToString::to_string).collect();
    assert!(report.all_visited, "{kinds:#?}");
    assert!(report.lost.is_some(), "quad2 was silenced");
    let area = placed.scenario.area.as_ref().unwrap();
    for (vehicle, track) in &report.tracks {
        for q in track {
            // Flown positions keep to the area (the plan keeps 5 m; the autopilot's turns cut
            // corners by less).
            assert!(
                area.locate(*q) != Location::Outside
                    || boundary_distance(area.vertices(), *q) < 1.0,
                "{vehicle} flew outside the area at {q:?}"
            );
        }
    }

    // The log holds both directions: the vehicles' heartbeats and acknowledgements, the
    // bridge's (system 245) heartbeats and mission items. Frames still queued for the
    // recorder are written within moments: poll with a deadline.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(20);
    loop {
        let got = pymavlink_read(&log, t0, unix_now() + 1.0);
        let c = &got["counts"];
        let has = |k: &str| c[k].as_u64().unwrap_or(0) > 0;
        let complete = (1..=3)
            .all(|s| has(&format!("{s}:HEARTBEAT")) && has(&format!("{s}:MISSION_ACK")))
            && has("245:HEARTBEAT")
            && has("245:MISSION_ITEM_INT")
            && has("245:MISSION_COUNT");
        if complete {
            assert_eq!(got["ordered"], true, "timestamps in order: {got}");
            assert_eq!(
                got["inside"], true,
                "timestamps are the run's wall-clock time: {got}"
            );
            assert!(
                c.get("BAD_DATA").is_none(),
                "every record is a whole frame: {got}"
            );
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the tlog lacks frames: {got}"
        );
        tokio::time::sleep(std::time::Duration::from_millis(200)).await;
    }
}
