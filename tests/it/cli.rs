//! The `mavfleet` binary: output files, summary, and exit code 2 with a precise message for
//! every kind of bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn mavfleet(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mavfleet"))
        .args(args)
        .output()
        .unwrap()
}

fn config(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(name)
        .display()
        .to_string()
}

const BASE: &str = r#"
[planner]
alpha = 0.1
[[vehicle]]
id = "uav1"
start = [0.0, 0.0]
speed = 1.0
capabilities = ["strike"]
[[vehicle]]
id = "uav2"
start = [0.0, 5.0]
speed = 2.0
[[waypoint]]
id = "wp1"
pos = [10.0, 4.0]
type = "strike"
[[waypoint]]
id = "wp2"
pos = [12.0, -3.0]
[[nfz]]
id = "z1"
rect = [4.0, 1.0, 7.0, 6.0]
"#;

fn write_scenario(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("scenario.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Runs `plan` on `text` and asserts exit code 2 and that stderr names everything in `needles`.
fn assert_rejected(text: &str, needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let p = write_scenario(dir.path(), text);
    let out = mavfleet(&["plan", p.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(err.contains("scenario.toml"), "names the file: {err}");
    for n in needles {
        assert!(err.contains(n), "expected {n:?} in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn plan_writes_json_and_svg_for_the_6x12_case() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("p.json");
    let svg = dir.path().join("p.svg");
    let out = mavfleet(&[
        "plan",
        &config("paper_6x12.toml"),
        "--json",
        json.to_str().unwrap(),
        "--svg",
        svg.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("mission time") && stdout.contains("striker1"),
        "{stdout}"
    );

    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(doc["method"], "exact");
    assert_eq!(doc["requested_method"], "auto");
    assert_eq!(doc["stats"]["engine"], "exact");
    assert!(
        doc["stats"]["lower_bound"].as_f64().unwrap() <= doc["objective"].as_f64().unwrap() + 1e-9
    );
    assert_eq!(doc["status"], "optimal");
    let vehicles = doc["vehicles"].as_array().unwrap();
    assert_eq!(vehicles.len(), 6);
    let mut all: Vec<String> = Vec::new();
    let mut max_finish: f64 = 0.0;
    for v in vehicles {
        let wps: Vec<String> = v["waypoints"]
            .as_array()
            .unwrap()
            .iter()
            .map(|w| w.as_str().unwrap().to_owned())
            .collect();
        let finish = v["finish_time"].as_f64().unwrap();
        max_finish = max_finish.max(finish);
        let path = v["path"].as_array().unwrap();
        if wps.is_empty() {
            assert!(path.is_empty());
            assert_eq!(finish, 0.0);
        } else {
            let arrivals = v["arrivals"].as_object().unwrap();
            assert_eq!(arrivals.len(), wps.len());
            let last = arrivals[wps.last().unwrap()].as_f64().unwrap();
            assert!(
                (last - finish).abs() < 1e-9,
                "no return: finish is the last arrival"
            );
        }
        all.extend(wps);
    }
    all.sort();
    assert_eq!(all.len(), 12);
    all.dedup();
    assert_eq!(all.len(), 12, "each waypoint exactly once");
    assert!((doc["mission_time"].as_f64().unwrap() - max_finish).abs() < 1e-9);
    for key in ["columns", "cost_ms", "solve_ms", "total_ms"] {
        assert!(doc["stats"][key].is_number(), "stats.{key}");
    }

    let picture = std::fs::read_to_string(&svg).unwrap();
    assert!(picture.starts_with("<svg"));
    assert!(
        picture.matches("<polyline").count() >= 5,
        "one path per used vehicle"
    );
    assert!(picture.contains("mission time"));
    assert!(
        picture.contains("striker1 (strike)"),
        "legend shows capabilities"
    );
}

#[test]
fn greedy_and_brute_options_work() {
    let out = mavfleet(&[
        "plan",
        &config("heterogeneous_3x4.toml"),
        "--method",
        "greedy",
    ]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("greedy (heuristic)"));
    let out = mavfleet(&[
        "plan",
        &config("heterogeneous_3x4.toml"),
        "--costs",
        "brute",
    ]);
    assert!(out.status.success());
}

#[test]
fn cli_misuse_exits_2() {
    assert_eq!(mavfleet(&["plan"]).status.code(), Some(2));
    assert_eq!(
        mavfleet(&["plan", &config("basic_3x4.toml"), "--method", "magic"])
            .status
            .code(),
        Some(2)
    );
    let out = mavfleet(&["plan", "/nonexistent/scenario.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/scenario.toml"));
}

#[test]
fn bad_scenarios_are_rejected_with_file_entry_and_reason() {
    assert_rejected(
        &BASE.replace("speed = 2.0", "speed = -1.0"),
        &["vehicle 'uav2'", "speed"],
    );
    assert_rejected(
        &BASE.replace("speed = 2.0", "speed = 2.0\nheading = 3"),
        &["unknown field `heading`"],
    );
    assert_rejected(
        &BASE.replace("id = \"wp2\"", "id = \"wp1\""),
        &["duplicate id 'wp1'"],
    );
    assert_rejected(
        &BASE.replace(
            "rect = [4.0, 1.0, 7.0, 6.0]",
            "polygon = [[4.0, 1.0], [7.0, 6.0], [7.0, 1.0], [4.0, 6.0]]",
        ),
        &["nfz 'z1'", "not simple"],
    );
    assert_rejected(
        &BASE.replace(
            "rect = [4.0, 1.0, 7.0, 6.0]",
            "polygon = [[4.0, 1.0], [5.0, 2.0], [6.0, 3.0]]",
        ),
        &["nfz 'z1'", "zero area"],
    );
    assert_rejected(
        &BASE.replace("pos = [10.0, 4.0]", "pos = [5.0, 3.0]"),
        &["waypoint 'wp1'", "inside no-fly zone 'z1'"],
    );
    assert_rejected(
        &BASE.replace("start = [0.0, 5.0]", "start = [6.0, 5.0]"),
        &["vehicle 'uav2'", "inside no-fly zone 'z1'"],
    );
    assert_rejected(
        &BASE
            .replace("alpha = 0.1", "alpha = 0.1\nmargin = 1.5")
            .replace("pos = [10.0, 4.0]", "pos = [8.0, 4.0]"),
        &["waypoint 'wp1'", "clearance margin"],
    );
    assert_rejected(
        &BASE
            .replace("type = \"strike\"", "type = \"jam\"")
            .replace("speed = 2.0", "speed = 2.0\ncapabilities = [\"recon\"]"),
        &["waypoint 'wp1'", "capability 'jam'"],
    );
    assert_rejected(
        &BASE.replace("speed = 2.0", "speed = nan"),
        &["vehicle 'uav2'"],
    );
    assert_rejected(
        &BASE.replace("pos = [12.0, -3.0]", "pos = [inf, -3.0]"),
        &["waypoint 'wp2'", "finite"],
    );
    assert_rejected("[planner\nalpha = 1", &["line 1"]);
    // Infeasible allocations say why.
    assert_rejected(
        &BASE
            .replace(
                "alpha = 0.1",
                "alpha = 0.1\nn_max = 1\nevery_vehicle_used = true",
            )
            .replace(
                "[[nfz]]",
                "[[waypoint]]\nid = \"wp3\"\npos = [20.0, 0.0]\n[[nfz]]",
            ),
        &["no feasible allocation", "n_max = 1 is too small"],
    );
    assert_rejected(
        &BASE.replace("alpha = 0.1", "alpha = 0.1\nt_max = 3.0"),
        &["no feasible allocation", "t_max = 3"],
    );
    // A waypoint walled in by zones.
    let walled = BASE.to_owned()
        + r#"
[[waypoint]]
id = "trapped"
pos = [50.0, 50.0]
[[nfz]]
id = "wall_s"
rect = [40.0, 40.0, 60.0, 42.0]
[[nfz]]
id = "wall_n"
rect = [40.0, 58.0, 60.0, 60.0]
[[nfz]]
id = "wall_w"
rect = [40.0, 40.0, 42.0, 60.0]
[[nfz]]
id = "wall_e"
rect = [58.0, 40.0, 60.0, 60.0]
"#;
    assert_rejected(&walled, &["waypoint 'trapped'", "unreachable"]);
}

#[test]
fn bridge_rejects_bad_fleet_files_with_exit_2_before_opening_links() {
    let dir = tempfile::tempdir().unwrap();
    let p = write_scenario(dir.path(), BASE);
    let out = mavfleet(&["bridge", "--config", p.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("[bridge] table"));
    let bad = BASE.replace(
        "[planner]",
        "[bridge]\nlinks = [\"udpin:0.0.0.0:99999\"]\n[planner]",
    );
    let p = write_scenario(dir.path(), &bad);
    let out = mavfleet(&["bridge", "--config", p.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("scenario.toml") && err.contains("[bridge] links"),
        "{err}"
    );
}

#[test]
fn bridge_stops_cleanly_on_ctrl_c() {
    let dir = tempfile::tempdir().unwrap();
    let text = BASE
        .replace(
            "[planner]",
            "[bridge]\nlinks = [\"udpin:127.0.0.1:0\"]\n[planner]",
        )
        .replace("id = \"uav1\"", "id = \"uav1\"\nsystem_id = 1")
        .replace("id = \"uav2\"", "id = \"uav2\"\nsystem_id = 2");
    let p = write_scenario(dir.path(), &text);
    let events = dir.path().join("events.jsonl");
    let mut child = Command::new(env!("CARGO_BIN_EXE_mavfleet"))
        .args([
            "bridge",
            "--config",
            p.to_str().unwrap(),
            "--events",
            events.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the bridge to say its links are open (its Ctrl-C handler is installed by then).
    use std::io::BufRead;
    let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        let n = stdout.read_line(&mut line).unwrap();
        assert!(n > 0, "the bridge ended before saying it was ready: {seen}");
        if line.starts_with("bridge ready") {
            break;
        }
        seen += &line;
    }
    // SAFETY: sending SIGINT to our own child process.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stdout, &mut rest).unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(rest.contains("stopped: 0 targets visited"), "{rest}");
}

#[test]
fn timing_case_reports_delays_and_loiters_in_json() {
    let dir = tempfile::tempdir().unwrap();
    // One vehicle must see w1 5 s before w2, which is 1 s further on: it waits 4 s at w1;
    // a second vehicle's w3 must come 3 s after w2, so it starts late.
    let text = r#"
[planner]
alpha = 0.1
n_max = 2
[[vehicle]]
id = "a"
start = [0.0, 0.0]
speed = 1.0
capabilities = ["x"]
[[vehicle]]
id = "b"
start = [0.0, 20.0]
speed = 1.0
capabilities = ["y"]
[[waypoint]]
id = "w1"
pos = [10.0, 0.0]
type = "x"
[[waypoint]]
id = "w2"
pos = [11.0, 0.0]
type = "x"
[[waypoint]]
id = "w3"
pos = [4.0, 20.0]
type = "y"
[[timing]]
first = "w1"
then = "w2"
gap = 5.0
[[timing]]
first = "w2"
then = "w3"
gap = 3.0
max_gap = 4.0
"#;
    let p = write_scenario(dir.path(), text);
    let json = dir.path().join("p.json");
    let out = mavfleet(&[
        "plan",
        p.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let v = &doc["vehicles"];
    let near = |x: &serde_json::Value, y: f64| (x.as_f64().unwrap() - y).abs() < 1e-6;
    assert!(near(&v[0]["start_delay"], 0.0));
    assert!(near(&v[0]["loiter"]["w1"], 4.0), "{}", v[0]);
    assert!(near(&v[0]["arrivals"]["w2"], 15.0));
    assert!(near(&v[0]["finish_time"], 15.0));
    assert!(near(&v[0]["travel_time"], 11.0));
    // w3 at 18 or later: b flies 4 s, so it starts 14 s late.
    assert!(near(&v[1]["start_delay"], 14.0), "{}", v[1]);
    assert!(near(&v[1]["arrivals"]["w3"], 18.0));
    assert!(v[1]["loiter"].as_object().unwrap().is_empty());
    // objective = max finish + alpha / N_V * sum of finish times.
    assert!(near(&doc["objective"], 18.0 + 0.05 * (15.0 + 18.0)));

    // The paper's formulation cannot wait between w1 and w2 on one vehicle.
    let strict = text.replace("n_max = 2", "n_max = 2\nwait = \"start_delay\"");
    assert_rejected(&strict, &["timing 1 (w1 -> w2)", "start_delay", "loiter"]);
}

#[test]
fn infeasible_or_malformed_timing_is_named() {
    let timing = |body: &str| format!("{BASE}\n[[timing]]\n{body}\n");
    assert_rejected(
        &format!(
            "{}\n[[timing]]\nfirst = \"wp2\"\nthen = \"wp1\"\ngap = 1.0\n",
            timing("first = \"wp1\"\nthen = \"wp2\"\ngap = 1.0")
        ),
        &["timing 1 (wp1 -> wp2)", "timing 2 (wp2 -> wp1)", "cycle"],
    );
    assert_rejected(
        &timing("first = \"wp1\"\nthen = \"wp9\"\ngap = 1.0"),
        &["[[timing]] entry 1", "'wp9' is not a waypoint id"],
    );
    assert_rejected(
        &timing("first = \"wp1\"\nthen = \"wp2\"\ngap = 3.0\nmax_gap = 1.0"),
        &["[[timing]] entry 1", "max_gap"],
    );
    assert_rejected(
        &timing("first = \"wp1\"\nthen = \"wp1\"\ngap = 3.0"),
        &["same waypoint"],
    );
    assert_rejected(
        &timing("first = \"wp1\"\nthen = \"wp2\"\ngap = 3.0\nslack = 1.0"),
        &["unknown field `slack`"],
    );
    assert_rejected(
        &BASE.replace("speed = 2.0", "speed = 2.0\nmax_accel = -1.0"),
        &["vehicle 'uav2'", "max_accel"],
    );
    assert_rejected(
        &BASE.replace("alpha = 0.1", "alpha = 0.1\nwait = \"hover\""),
        &["[planner] wait"],
    );
}

#[test]
fn svg_and_json_show_timing_delays_conflicts_and_trajectories() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, text: Option<&str>| {
        let src = match text {
            Some(t) => {
                let p = dir.path().join(format!("{name}.toml"));
                std::fs::write(&p, t).unwrap();
                p.display().to_string()
            }
            None => config(name),
        };
        let svg = dir.path().join(format!("{name}.svg"));
        let json = dir.path().join(format!("{name}.json"));
        let out = mavfleet(&[
            "plan",
            &src,
            "--svg",
            svg.to_str().unwrap(),
            "--json",
            json.to_str().unwrap(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let doc: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        (
            std::fs::read_to_string(&svg).unwrap(),
            doc,
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    };

    let (svg, doc, stdout) = run("timing_3x4.toml", None);
    assert!(svg.contains("≥ 5.0 before"), "the constraint is drawn");
    assert!(svg.contains("marker-end=\"url(#arrow)\""));
    assert!(
        svg.contains("stroke-dasharray=\"5 3\""),
        "trajectories are drawn"
    );
    assert!(svg.contains("animateMotion"));
    assert!(stdout.contains("detailed trajectories"));
    let d = &doc["detail"];
    assert!(d["mission_time"].as_f64().unwrap() >= doc["mission_time"].as_f64().unwrap());
    let states = d["vehicles"][0]["states"].as_array().unwrap();
    assert!(states.len() > 10 && states[0].as_array().unwrap().len() == 4);

    // Crossing paths without resolution: the conflict is drawn and listed.
    let text = std::fs::read_to_string(config("crossing_2x2.toml"))
        .unwrap()
        .replace("deconflict = \"delay\"", "deconflict = \"none\"");
    let (svg, doc, stdout) = run("crossing_none", Some(&text));
    assert!(svg.contains(">conflict t "), "a conflict circle is drawn");
    assert_eq!(doc["detail"]["conflicts"].as_array().unwrap().len(), 1);
    assert_eq!(doc["detail"]["conflicts"][0]["vehicles"][0], "uav1");
    assert!(stdout.contains("conflict uav1 / uav2"), "{stdout}");

    // Resolved by a delay: drawn as resolved, the delay is in the legend and the JSON.
    let (svg, doc, _) = run("crossing_2x2.toml", None);
    assert!(svg.contains(">resolved t "));
    assert!(svg.contains("start +"));
    assert!(doc["detail"]["conflicts"].as_array().unwrap().is_empty());
    assert!(doc["detail"]["cost_increase"].as_f64().unwrap() > 0.0);
    let delays: Vec<f64> = doc["detail"]["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["start_delay"].as_f64().unwrap())
        .collect();
    assert!(delays.iter().any(|&x| x > 0.0));
}

#[test]
fn planner_method_and_time_limit_are_validated() {
    assert_rejected(
        &BASE.replace("alpha = 0.1", "alpha = 0.1\ntime_limit_s = 0"),
        &["[planner] time_limit_s", "> 0"],
    );
    assert_rejected(
        &BASE.replace("alpha = 0.1", "alpha = 0.1\ntime_limit_s = -2.5"),
        &["[planner] time_limit_s"],
    );
    assert_rejected(
        &BASE.replace("alpha = 0.1", "alpha = 0.1\nmethod = \"magic\""),
        &["[planner] method", "auto, exact, lns or greedy", "magic"],
    );
    assert_rejected(
        &BASE.replace("alpha = 0.1", "alpha = 0.1\nmax_columns = 0"),
        &["[planner] max_columns"],
    );
    let dir = tempfile::tempdir().unwrap();
    let p = write_scenario(dir.path(), BASE);
    for bad in [
        ["--time-limit", "0"],
        ["--time-limit", "nan"],
        ["--method", "magic"],
    ] {
        let mut args = vec!["plan", p.to_str().unwrap()];
        args.extend(bad);
        let out = mavfleet(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad:?}: {err}");
        assert!(
            err.contains(bad[0]) || err.contains(bad[1]),
            "{bad:?}: {err}"
        );
    }
}

#[test]
fn every_method_plans_and_reports_its_engine() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("p.json");
    let scenario = config("heterogeneous_3x4.toml");
    for (method, engine, status) in [
        ("auto", "exact", "optimal"),
        ("exact", "exact", "optimal"),
        ("milp", "exact", "optimal"),
        ("lns", "lns", ""),
        ("greedy", "greedy", "heuristic"),
    ] {
        let out = mavfleet(&[
            "plan",
            &scenario,
            "--method",
            method,
            "--seed",
            "3",
            "--json",
            json.to_str().unwrap(),
        ]);
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{method}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let doc: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
        assert_eq!(doc["method"], engine, "{method}");
        assert_eq!(doc["stats"]["engine"], engine);
        assert_eq!(
            doc["requested_method"],
            if method == "milp" { "exact" } else { method }
        );
        if !status.is_empty() {
            assert_eq!(doc["status"], status, "{method}");
        }
        assert!(stdout.contains(&format!("method {engine} (")), "{stdout}");
        assert!(
            doc["stats"]["lower_bound"].as_f64().unwrap()
                <= doc["objective"].as_f64().unwrap() + 1e-9
        );
        if engine == "lns" {
            assert!(doc["stats"]["iterations"].as_u64().is_some());
            assert!(doc["stats"]["pool_columns"].as_u64().unwrap() > 0);
            assert!(stdout.contains("search: "), "{stdout}");
        }
    }
}

/// Progress goes to a terminal's stderr only (issue 13): through a pseudo-terminal (`script`
/// from util-linux, in every Debian) `plan` draws its spinner; with stderr piped, as in scripts,
/// nothing of it appears, and the JSON output is the plan alone.
#[test]
fn plan_shows_progress_on_a_terminal_and_none_when_piped() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("plan.json");
    let piped = mavfleet(&[
        "plan",
        &config("paper_6x12.toml"),
        "--json",
        json.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&piped.stderr);
    assert!(piped.status.success(), "{err}");
    assert!(!err.contains("planning") && !err.contains('\r'), "{err}");
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(doc["vehicles"].is_array());

    let cmd = format!(
        "{} plan {}",
        env!("CARGO_BIN_EXE_mavfleet"),
        config("paper_6x12.toml")
    );
    let tty = Command::new("script")
        .args(["-qec", &cmd, "/dev/null"])
        .env("TERM", "xterm")
        .output()
        .expect("script (util-linux) runs the command on a pseudo-terminal");
    let shown = String::from_utf8_lossy(&tty.stdout);
    assert!(tty.status.success(), "{shown}");
    assert!(
        shown.contains("planning ("),
        "a spinner on the terminal: {shown:?}"
    );
}
