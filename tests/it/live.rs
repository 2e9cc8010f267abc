//! The live map in a real browser: headless Chromium (Debian's `chromium` and
//! `chromium-driver`, which scripts/setup.sh installs) driven over ChromeDriver's WebDriver
//! HTTP API loads the page while the demo flies, and the test asserts on the DOM: six vehicle
//! markers, one of them lost, every target visited, and the lost vehicle's targets visited by
//! others. It also reads `/api/state` and `/api/events` as a script would.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use mavfleet::io::scenario_file::{place, Placed, Source};
use serde_json::{json, Value};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";

/// One HTTP/1.1 request with `Connection: close`; returns the status and the body.
fn http(addr: SocketAddr, method: &str, path: &str, body: Option<&Value>) -> (u16, String) {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let body = body.map(Value::to_string).unwrap_or_default();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    // Read the head, then exactly the body (ChromeDriver keeps the connection open).
    let mut raw = Vec::new();
    let mut buf = [0u8; 8192];
    let head_end = loop {
        if let Some(i) = raw.windows(4).position(|w| w == b"\r\n\r\n") {
            break i + 4;
        }
        let n = s.read(&mut buf).unwrap();
        assert!(n > 0, "connection closed before the response head");
        raw.extend_from_slice(&buf[..n]);
    };
    let head = String::from_utf8_lossy(&raw[..head_end]).to_ascii_lowercase();
    let status = head
        .split(' ')
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let length = head
        .lines()
        .find_map(|l| l.strip_prefix("content-length:"))
        .and_then(|v| v.trim().parse::<usize>().ok());
    let chunked = head.contains("transfer-encoding: chunked");
    loop {
        let have = raw.len() - head_end;
        let complete = match length {
            Some(n) => have >= n,
            None if chunked => raw.ends_with(b"0\r\n\r\n"),
            None => false,
        };
        if complete {
            break;
        }
        let n = s.read(&mut buf).unwrap();
        if n == 0 {
            break;
        }
        raw.extend_from_slice(&buf[..n]);
    }
    let rest = String::from_utf8_lossy(&raw[head_end..]).into_owned();
    let body = if chunked { dechunk(&rest) } else { rest };
    (status, body)
}

fn dechunk(mut rest: &str) -> String {
    let mut out = String::new();
    while let Some((size, tail)) = rest.split_once("\r\n") {
        let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
        if n == 0 {
            break;
        }
        out.push_str(&tail[..n]);
        rest = &tail[n + 2..];
    }
    out
}

/// ChromeDriver with one headless Chromium session; both end when this is dropped.
struct Browser {
    driver: Child,
    addr: SocketAddr,
    session: String,
    _profile: tempfile::TempDir,
}

impl Browser {
    fn start() -> Self {
        for bin in [CHROMIUM, CHROMEDRIVER] {
            assert!(
                Path::new(bin).exists(),
                "{bin} is missing: run scripts/setup.sh (it installs Debian's chromium and chromium-driver)"
            );
        }
        // A free port for ChromeDriver (it has no port 0).
        let port = TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let driver = Command::new(CHROMEDRIVER)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let addr: SocketAddr = ([127, 0, 0, 1], port).into();
        let deadline = Instant::now() + Duration::from_secs(30);
        while TcpStream::connect(addr).is_err() {
            assert!(Instant::now() < deadline, "chromedriver did not start");
            std::thread::sleep(Duration::from_millis(50));
        }
        let profile = tempfile::tempdir().unwrap();
        let args = json!([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            format!("--user-data-dir={}", profile.path().display()),
            "--window-size=1400,900"
        ]);
        let caps = json!({"capabilities": {"alwaysMatch": {
            "goog:chromeOptions": {"binary": CHROMIUM, "args": args}}}});
        let (status, body) = http(addr, "POST", "/session", Some(&caps));
        assert_eq!(status, 200, "new session: {body}");
        let v: Value = serde_json::from_str(&body).unwrap();
        let session = v["value"]["sessionId"].as_str().unwrap().to_owned();
        Self {
            driver,
            addr,
            session,
            _profile: profile,
        }
    }

    fn command(&self, method: &str, what: &str, body: Option<&Value>) -> Value {
        let path = format!("/session/{}/{what}", self.session);
        let (status, text) = http(self.addr, method, &path, body);
        assert_eq!(status, 200, "{what}: {text}");
        serde_json::from_str::<Value>(&text).unwrap()["value"].take()
    }

    fn open(&self, url: &str) {
        self.command("POST", "url", Some(&json!({ "url": url })));
    }

    /// Runs `script` (a function body returning a JSON-able value) in the page.
    fn eval(&self, script: &str) -> Value {
        self.command(
            "POST",
            "execute/sync",
            Some(&json!({"script": script, "args": []})),
        )
    }

    /// Polls `script` until `done` holds of its value or the deadline passes.
    fn wait_for(&self, script: &str, what: &str, done: impl Fn(&Value) -> bool) -> Value {
        let deadline = Instant::now() + Duration::from_secs(90);
        loop {
            let v = self.eval(script);
            if done(&v) {
                return v;
            }
            assert!(Instant::now() < deadline, "{what}: last seen {v}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    fn screenshot(&self, to: &Path) {
        let b64 = self.command("GET", "screenshot", None);
        std::fs::write(to, base64_decode(b64.as_str().unwrap())).unwrap();
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = http(
            self.addr,
            "DELETE",
            &format!("/session/{}", self.session),
            None,
        );
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

fn base64_decode(s: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let digits: Vec<u8> = s
        .bytes()
        .filter(|c| *c != b'=' && !c.is_ascii_whitespace())
        .collect();
    let mut out = Vec::with_capacity(digits.len() * 3 / 4);
    for chunk in digits.chunks(4) {
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= u32::from(value(c)) << (18 - 6 * i);
        }
        out.extend(&acc.to_be_bytes()[1..chunk.len()]);
    }
    out
}

/// What the page shows, read from its DOM.
const DOM: &str = r##"
const q = s => Array.from(document.querySelectorAll(s));
return {
  vehicles: q("g.vehicle").map(g => g.getAttribute("data-id")),
  lost: q("g.vehicle.lost").map(g => g.getAttribute("data-id")),
  targets: q("circle.target").map(c => [c.getAttribute("data-id"), c.getAttribute("data-state"), c.getAttribute("data-vehicle")]),
  zones: q("polygon.zone").length,
  summary: document.getElementById("summary").textContent,
  replans: q("#replans tr").length,
  log: q("#log .ev").map(e => e.className),
};"##;

#[test]
fn the_live_map_shows_the_demo_and_its_vehicle_loss_in_headless_chromium() {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let (live, view) = mavfleet::live::Live::new();
    let sink = live.sink();
    let addr = rt.block_on(live.serve(([127, 0, 0, 1], 0).into())).unwrap();
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/paper_6x12.toml"
    ))
    .unwrap();
    let s = place::<Placed>(Source::text(&text, Path::new("paper_6x12.toml")))
        .map(|p| p.scenario)
        .unwrap();
    let zones = s.zones.len();
    let browser = Browser::start();
    let opts = mavfleet::bench::demo::DemoOptions {
        live: Some((view, sink)),
        ..Default::default()
    };
    let demo = rt.spawn(async move { mavfleet::bench::demo::run(&s, opts).await });
    browser.open(&format!("http://{addr}/"));

    // The vehicles appear while they fly.
    let seen = browser.wait_for(DOM, "six vehicle markers", |v| {
        v["vehicles"].as_array().is_some_and(|a| a.len() == 6)
    });
    assert_eq!(seen["zones"], zones, "{seen}");
    let report = rt.block_on(demo).unwrap().unwrap();
    assert!(report.all_visited);

    let end = browser.wait_for(DOM, "every target visited", |v| {
        v["summary"]
            .as_str()
            .is_some_and(|s| s.starts_with("12 of 12 targets visited"))
    });
    assert_eq!(end["lost"], json!(["multi1"]), "{end}");
    assert_eq!(end["vehicles"].as_array().unwrap().len(), 6);
    assert!(
        end["log"]
            .as_array()
            .unwrap()
            .iter()
            .any(|c| c == "ev ev-vehicle_lost"),
        "{end}"
    );
    assert!(
        end["replans"].as_u64().unwrap() >= 2,
        "the start-up plan and the replan: {end}"
    );
    // The lost vehicle's unvisited targets were visited by others.
    let lost_targets: Vec<String> = report
        .events
        .iter()
        .find_map(|e| match &e.kind {
            mavfleet::bridge::events::EventKind::VehicleLost { unvisited, .. } => {
                Some(unvisited.clone())
            }
            _ => None,
        })
        .unwrap();
    assert!(!lost_targets.is_empty());
    for t in end["targets"].as_array().unwrap() {
        assert_eq!(t[1], "visited", "{t}");
        if lost_targets.iter().any(|l| t[0] == l.as_str()) {
            assert_ne!(t[2], "multi1", "{t} was re-allocated");
        }
    }
    let shot = std::env::var_os("MAVFLEET_SCREENSHOT").map_or_else(
        || std::env::temp_dir().join("mavfleet-live-map.png"),
        Into::into,
    );
    browser.screenshot(Path::new(&shot));
    assert!(
        std::fs::metadata(&shot).unwrap().len() > 10_000,
        "a real picture"
    );

    // The same for scripts.
    let (status, state) = http(addr, "GET", "/api/state", None);
    assert_eq!(status, 200);
    let state: Value = serde_json::from_str(&state).unwrap();
    assert_eq!(state["vehicles"].as_array().unwrap().len(), 6);
    assert_eq!(state["phase"], "done");
    let (_, events) = http(addr, "GET", "/api/events", None);
    let events: Value = serde_json::from_str(&events).unwrap();
    assert!(events
        .as_array()
        .unwrap()
        .iter()
        .any(|e| e["event"] == "vehicle_lost"));
}
