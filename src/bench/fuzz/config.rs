//! The configuration parser on mutations of the shipped scenarios and of two fleet files
//! (numbers swapped for NaN, infinities, extremes, negatives and overflowing integers; strings
//! for empty, unknown, huge or non-ASCII ones; lines deleted, duplicated, swapped, inserted
//! with known keys; truncation; junk) and on random text.
//!
//! Invariants: no panic in `read`, `place::<Placed>` (the scenario and its local frame),
//! `FleetConfig::new` or, for a fleet file that passes, `Bridge::new` and its first timeout;
//! every error is typed and names the file, and an invalid entry names the entry and a reason.

use std::path::Path;
use std::time::Instant;

use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{check, Step};
use crate::bridge::core::Bridge;
use crate::fleet::{FleetConfig, FleetError};
use crate::io::scenario_file::{place, read, Placed, ScenarioError, Source};

/// The seeds: the shipped scenarios and two fleet files (local and wgs84, profiles, operators).
const SEEDS: [(&str, &str); 7] = [
    ("basic_3x4", include_str!("../../../configs/basic_3x4.toml")),
    (
        "heterogeneous_3x4",
        include_str!("../../../configs/heterogeneous_3x4.toml"),
    ),
    (
        "timing_3x4",
        include_str!("../../../configs/timing_3x4.toml"),
    ),
    (
        "paper_6x12",
        include_str!("../../../configs/paper_6x12.toml"),
    ),
    (
        "crossing_2x2",
        include_str!("../../../configs/crossing_2x2.toml"),
    ),
    ("fleet_local", FLEET_LOCAL),
    ("fleet_wgs84", FLEET_WGS84),
];

const FLEET_LOCAL: &str = r#"coordinates = "local"
[origin]
lat = -35.3632
lon = 149.1652
alt = 584.0
[bridge]
links = ["udpin:127.0.0.1:14550", "tcpout:localhost:5760"]
system_id = 245
heartbeat_timeout_s = 3.0
startup_timeout_s = 60.0
altitude_m = 20.0
on_finish = "loiter"
step_timeout_s = 0.5
retries = 5
attempts = 8
backoff_s = 0.5
arm_timeout_s = 60.0
arm_retry_s = 1.0
operators = [250, 251]
operator_may_clear = false
max_fence_vertices = 500
target_type = "recon"
[planner]
alpha = 0.1
trajectories = false
[[vehicle]]
id = "uav1"
system_id = 1
speed = 10.0
[[vehicle]]
id = "uav2"
system_id = 2
speed = 8.0
capabilities = ["recon"]
[[waypoint]]
id = "t1"
pos = [150.0, -20.0]
[[waypoint]]
id = "t2"
pos = [180.0, 40.0]
type = "recon"
[[nfz]]
id = "z1"
rect = [60.0, -10.0, 80.0, 30.0]
"#;

const FLEET_WGS84: &str = r#"coordinates = "wgs84"
[bridge]
links = ["udpin:0.0.0.0:14550"]
accept_unknown = "scout"
upload_fence = true
start = true
on_finish = "rtl"
[planner]
alpha = 0.1
n_max = 2
margin = 2.0
[[profile]]
id = "scout"
speed = 12.0
max_accel = 3.0
[[vehicle]]
id = "a"
system_id = 3
speed = 10.0
min_turn_radius = 25.0
[[waypoint]]
id = "w1"
pos = [-35.3620, 149.1660]
[[nfz]]
id = "poly"
polygon = [[-35.3625, 149.1655], [-35.3625, 149.1658], [-35.3622, 149.1658], [-35.3622, 149.1655]]
[[timing]]
first = "w1"
then = "w1"
gap = 0.0
"#;

const NUMBERS: [&str; 20] = [
    "nan",
    "inf",
    "-inf",
    "0",
    "-0.0",
    "-1",
    "1e300",
    "1e18",
    "1e10",
    "1e-300",
    "256",
    "-129",
    "65536",
    "4294967296",
    "9223372036854775807",
    "99999999999999999999",
    "0.5",
    "1",
    "3",
    "-35.3632",
];
const STRINGS: [&str; 12] = [
    "",
    "wgs84",
    "local",
    "uav1",
    "t1",
    "udpin:0.0.0.0:99999",
    "serial::",
    "tcpout:[::1]:1",
    "scout",
    "\u{1F681}\u{0301}",
    "rtl",
    "recon",
];
const KEYS: [&str; 16] = [
    "coordinates",
    "id",
    "speed",
    "pos",
    "rect",
    "polygon",
    "system_id",
    "start",
    "links",
    "operators",
    "alpha",
    "n_max",
    "max_fence_vertices",
    "step_timeout_s",
    "startup_timeout_s",
    "accept_unknown",
];

/// One mutation of `text`.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    if lines.is_empty() {
        lines.push(String::new());
    }
    let k = rng.gen_range(0..lines.len());
    match rng.gen_range(0..10) {
        0 | 1 => lines[k] = replace_number(&lines[k], rng),
        2 => {
            lines.remove(k);
        }
        3 => {
            let l = lines[k].clone();
            lines.insert(rng.gen_range(0..=lines.len()), l);
        }
        4 => {
            let j = rng.gen_range(0..lines.len());
            lines.swap(k, j);
        }
        5 => {
            let key = KEYS.choose(rng).unwrap_or(&"id");
            let value = match rng.gen_range(0..4) {
                0 => NUMBERS.choose(rng).unwrap_or(&"0").to_string(),
                1 => format!("{:?}", STRINGS.choose(rng).unwrap_or(&"")),
                2 => "[]".into(),
                _ => format!(
                    "[{}, {}]",
                    NUMBERS.choose(rng).unwrap_or(&"0"),
                    NUMBERS.choose(rng).unwrap_or(&"0")
                ),
            };
            lines.insert(k, format!("{key} = {value}"));
        }
        6 => lines[k] = replace_string(&lines[k], rng),
        7 => {
            let junk: String = (0..rng.gen_range(1..8))
                .map(|_| *"[]{}=\"',.#\n\\x".as_bytes().choose(rng).unwrap_or(&b'x') as char)
                .collect();
            let at = char_boundary(&lines[k], rng.gen_range(0..=lines[k].len()));
            lines[k].insert_str(at, &junk);
        }
        8 => {
            let joined = lines.join("\n");
            let at = char_boundary(&joined, rng.gen_range(0..=joined.len()));
            return joined[..at].to_owned();
        }
        _ => {
            lines[k] = format!(
                "[[{}]]",
                ["vehicle", "waypoint", "nfz", "timing", "profile", "bridge"]
                    .choose(rng)
                    .unwrap_or(&"nfz")
            )
        }
    }
    lines.join("\n")
}

fn char_boundary(s: &str, mut at: usize) -> usize {
    while at > 0 && !s.is_char_boundary(at) {
        at -= 1;
    }
    at
}

/// The line with one of its numbers replaced.
fn replace_number(line: &str, rng: &mut ChaCha8Rng) -> String {
    let starts: Vec<usize> = line
        .char_indices()
        .filter(|&(i, c)| {
            (c.is_ascii_digit() || c == '-')
                && (i == 0 || !line.as_bytes()[i - 1].is_ascii_alphanumeric())
        })
        .map(|(i, _)| i)
        .collect();
    let Some(&s) = starts.choose(rng) else {
        return line.to_owned();
    };
    let len = line[s..]
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .unwrap_or(line.len() - s);
    format!(
        "{}{}{}",
        &line[..s],
        NUMBERS.choose(rng).unwrap_or(&"0"),
        &line[s + len..]
    )
}

/// The line with its first string value replaced.
fn replace_string(line: &str, rng: &mut ChaCha8Rng) -> String {
    let Some(a) = line.find('"') else {
        return line.to_owned();
    };
    let Some(b) = line[a + 1..].find('"') else {
        return line.to_owned();
    };
    let value = if rng.gen_bool(0.1) {
        "x".repeat(10_000)
    } else {
        STRINGS.choose(rng).unwrap_or(&"").to_string()
    };
    format!("{}{:?}{}", &line[..a], value, &line[a + 2 + b..])
}

/// The error names the file, and an invalid entry its entry and a reason; its label.
fn judge(e: &ScenarioError, path: &Path) -> Result<String, String> {
    let shown = e.to_string();
    check(shown.starts_with(&path.display().to_string()), || {
        format!("error without the file: {shown}")
    })?;
    match e {
        ScenarioError::Syntax { message, .. } => {
            check(!message.is_empty(), || {
                "syntax error without a message".into()
            })?;
            Ok("syntax".into())
        }
        ScenarioError::Invalid { entry, reason, .. } => {
            check(!entry.is_empty() && !reason.is_empty(), || {
                format!("invalid without entry or reason: {shown}")
            })?;
            let head: String = entry
                .split(['\'', '('])
                .next()
                .unwrap_or("")
                .chars()
                .filter(|c| !c.is_ascii_digit())
                .collect();
            Ok(format!("invalid {}", head.trim()))
        }
        ScenarioError::Read { .. } => Ok("read".into()),
    }
}

#[derive(Default)]
pub struct ConfigEpisode {
    text: String,
}

impl super::Episode for ConfigEpisode {
    fn context(&self) -> String {
        format!(" in the document:\n{}", self.text)
    }

    fn step(&mut self, rng: &mut ChaCha8Rng) -> Result<Step, String> {
        let &(name, seed) = SEEDS.choose(rng).unwrap_or(&SEEDS[0]);
        let text = if rng.gen_bool(0.03) {
            let bytes: Vec<u8> = (0..rng.gen_range(0..400)).map(|_| rng.gen()).collect();
            String::from_utf8_lossy(&bytes).into_owned()
        } else {
            let mut t = seed.to_owned();
            for _ in 0..rng.gen_range(1..5) {
                t = mutate(&t, rng);
            }
            t
        };
        self.text = text.clone();
        let file = format!("fuzz/{name}.toml");
        let path = Path::new(&file);
        if let Err(e) = place::<Placed>(Source::text(&text, path)) {
            judge(&e, path)?;
        }
        let doc = match read(Source::text(&text, path)) {
            Ok(doc) => doc,
            Err(e) => return judge(&e, path).map(Step::Ended),
        };
        if doc.bridge.is_none() {
            return Ok(Step::Ended("scenario ok".into()));
        }
        let config = match FleetConfig::new(doc) {
            Ok(c) => c,
            Err(e) => {
                let why = match e {
                    FleetError::NoBridgeTable => "no [bridge]",
                    FleetError::NoSystemId(_) => "no system_id",
                    FleetError::UnknownProfile(_) => "unknown profile",
                };
                return Ok(Step::Ended(format!("fleet refused: {why}")));
            }
        };
        let now = Instant::now();
        let mut bridge = Bridge::new(config, now);
        if let Some(t) = bridge.poll_timeout() {
            bridge.handle_timeout(t);
        }
        Ok(Step::Ended("fleet ok".into()))
    }
}
