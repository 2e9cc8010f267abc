//! The defaults are written once, as constants: README's TOML examples must show each one
//! (the example's value, or the `(default ...)` its comment gives), and writing a default out
//! in a file must change nothing (so the constant is what the code applies).

use super::*;
use crate::fleet::DEFAULT_BRIDGE_SYSTEM_ID;
use crate::plan::replan::ReplanConfig;

const README: &str = include_str!("../../../../README.md");

/// A key's default: a value a file may write, or what leaving the key out means.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Value {
    Float(f64),
    Int(i64),
    Bool(bool),
    Text(&'static str),
    Unset(&'static str),
}

use Value::{Bool, Float, Int, Text, Unset};

/// Every key with a default: its table as README's examples head it, the key, the default.
fn table() -> Vec<(&'static str, &'static str, Value)> {
    let replan = ReplanConfig::default();
    let planner = [
        ("n_max", Unset("all")),
        ("t_max", Unset("none")),
        ("margin", Float(DEFAULT_MARGIN)),
        ("every_vehicle_used", Bool(DEFAULT_EVERY_VEHICLE_USED)),
        ("return_to_start", Bool(DEFAULT_RETURN_TO_START)),
        ("mip_gap", Float(DEFAULT_MIP_GAP)),
        ("time_limit_s", Float(DEFAULT_TIME_LIMIT_S)),
        ("method", Text(DEFAULT_METHOD)),
        ("max_columns", Int(DEFAULT_MAX_COLUMNS as i64)),
        ("seed", Int(DEFAULT_SEED as i64)),
        ("iterations", Unset("no limit")),
        ("stall_iterations", Int(DEFAULT_STALL_ITERATIONS as i64)),
        ("pool_size", Int(DEFAULT_POOL_SIZE as i64)),
        ("polish", Bool(DEFAULT_POLISH)),
        ("arc_step_deg", Float(DEFAULT_ARC_STEP_DEG)),
        ("wait", Text(DEFAULT_WAIT)),
        ("trajectories", Bool(DEFAULT_TRAJECTORIES)),
        ("dt", Unset("longest estimate / 100")),
        ("separation", Unset("not checked")),
        ("deconflict", Text(DEFAULT_DECONFLICT)),
        ("altitude_step", Unset("separation")),
        ("replan_tolerance", Float(DEFAULT_REPLAN_TOLERANCE)),
        ("replan_candidates", Int(DEFAULT_REPLAN_CANDIDATES as i64)),
    ];
    let vehicle = [
        ("max_accel", Float(DEFAULT_MAX_ACCEL)),
        ("min_turn_radius", Unset("none")),
        ("link", Unset("none")),
    ];
    let bridge = [
        ("signing", Text(DEFAULT_SIGNING)),
        ("system_id", Int(i64::from(DEFAULT_BRIDGE_SYSTEM_ID))),
        ("heartbeat_timeout_s", Float(DEFAULT_HEARTBEAT_TIMEOUT_S)),
        ("unheard_flight_s", Float(DEFAULT_UNHEARD_FLIGHT_S)),
        ("withhold_s", Float(DEFAULT_WITHHOLD_S)),
        ("withhold_until", Text(DEFAULT_WITHHOLD_UNTIL)),
        ("replan_settle_s", Float(DEFAULT_REPLAN_SETTLE_S)),
        ("startup_plan_s", Unset("2 s + 3 ms per vehicle")),
        ("startup_timeout_s", Float(DEFAULT_STARTUP_TIMEOUT_S)),
        ("altitude_m", Float(DEFAULT_ALTITUDE_M)),
        ("on_finish", Text(DEFAULT_ON_FINISH)),
        ("start", Bool(DEFAULT_START)),
        ("upload_fence", Bool(DEFAULT_UPLOAD_FENCE)),
        ("step_timeout_s", Float(DEFAULT_STEP_TIMEOUT_S)),
        ("retries", Int(i64::from(DEFAULT_RETRIES))),
        ("attempts", Int(i64::from(DEFAULT_ATTEMPTS))),
        ("backoff_s", Float(DEFAULT_BACKOFF_S)),
        ("arm_timeout_s", Float(DEFAULT_ARM_TIMEOUT_S)),
        ("arm_retry_s", Float(DEFAULT_ARM_RETRY_S)),
        ("accept_unknown", Unset("ignored")),
        ("target_type", Unset("untyped")),
        ("operators", Unset("none")),
        ("operator_may_clear", Bool(DEFAULT_OPERATOR_MAY_CLEAR)),
        ("max_fence_vertices", Int(DEFAULT_MAX_FENCE_VERTICES)),
        ("link_stats_s", Float(DEFAULT_LINK_STATS_S)),
        ("replan", Text(DEFAULT_REPLAN)),
        ("replan_budget_s", Float(replan.budget_s)),
        ("replan_min_gain", Float(replan.min_gain)),
        ("replan_subteam", Int(replan.subteam_size as i64)),
        ("replan_subteam_share", Float(replan.subteam_share)),
        ("tlog", Unset("none")),
        ("state", Unset("none")),
    ];
    let rows = |table: &'static str, keys: &[(&'static str, Value)]| {
        keys.iter().map(|&(k, v)| (table, k, v)).collect::<Vec<_>>()
    };
    [
        rows("[planner]", &planner),
        rows("[[vehicle]]", &vehicle),
        rows("[bridge]", &bridge),
    ]
    .concat()
}

/// Every one-line `key = value  # comment` of README's TOML examples: (table, key, value,
/// comment). Lines of values that go on (a multi-line array) are left out.
fn readme_lines() -> Vec<(String, String, toml::Value, String)> {
    let (mut lines, mut in_toml, mut table) = (Vec::new(), false, String::new());
    for line in README.lines() {
        if line.starts_with("```") {
            in_toml = line == "```toml";
            table.clear();
            continue;
        }
        let line = line.trim();
        if !in_toml || line.starts_with('#') {
            continue;
        }
        if line.starts_with('[') && line.ends_with(']') {
            line.clone_into(&mut table);
            continue;
        }
        let (code, comment) = line.split_once('#').unwrap_or((line, ""));
        if let Ok(parsed) = code.parse::<toml::Table>() {
            for (key, value) in parsed {
                lines.push((table.clone(), key, value, comment.to_owned()));
            }
        }
    }
    lines
}

/// How a default may be written in prose: `30.0` as `30` or `30.0`, `"auto"` as `auto`.
fn spellings(v: Value) -> Vec<String> {
    match v {
        Float(x) => vec![format!("{x}"), format!("{x:?}")],
        Int(n) => vec![n.to_string()],
        Bool(b) => vec![b.to_string()],
        Text(t) => vec![t.to_owned(), format!("\"{t}\"")],
        Unset(what) => vec![what.to_owned()],
    }
}

/// Whether `comment` gives `v` as the default: `default V`, `default: V` or `V (default)`, V
/// not followed by more of a number or word (`default 3` is not `default 30`).
fn states_default(comment: &str, v: Value) -> bool {
    let ends_at = |rest: &str| {
        !rest
            .chars()
            .next()
            .is_some_and(|c| c.is_alphanumeric() || c == '.')
    };
    spellings(v).iter().any(|s| {
        ["default ", "default: "].iter().any(|lead| {
            let needle = format!("{lead}{s}");
            comment
                .match_indices(&needle)
                .any(|(i, _)| ends_at(&comment[i + needle.len()..]))
        }) || comment.contains(&format!("{s} (default)"))
    })
}

/// Whether README's example value is the default.
fn is_default(value: &toml::Value, v: Value) -> bool {
    match (value, v) {
        (toml::Value::Float(a), Float(b)) => *a == b,
        (toml::Value::Integer(a), Float(b)) => *a as f64 == b,
        (toml::Value::Integer(a), Int(b)) => *a == b,
        (toml::Value::Boolean(a), Bool(b)) => *a == b,
        (toml::Value::String(a), Text(b)) => a == b,
        _ => false,
    }
}

#[test]
fn readme_shows_every_default_as_the_code_applies_it() {
    let lines = readme_lines();
    let rows = table();
    for &(table, key, v) in &rows {
        let shown: Vec<_> = lines
            .iter()
            .filter(|(t, k, _, _)| t == table && k == key)
            .collect();
        assert!(
            !shown.is_empty(),
            "README's examples leave out {table} {key}"
        );
        for (_, _, value, comment) in shown {
            if comment.contains("default") {
                assert!(
                    states_default(comment, v),
                    "README: {table} {key}: `{comment}` does not give the default {v:?}"
                );
            } else {
                assert!(
                    is_default(value, v),
                    "README: {table} {key} = {value} is not the default {v:?} (or say it)"
                );
            }
        }
    }
    for (table, key, _, comment) in &lines {
        let known = rows.iter().any(|(t, k, _)| t == table && k == key);
        assert!(
            known || !comment.contains("default"),
            "README gives a default for {table} {key} that no constant holds: {comment}"
        );
    }
}

/// A fleet file that can also be planned: every table a default is in.
const MINIMAL: &str = r#"
[bridge]
links = ["udpin:0.0.0.0:14550"]
[planner]
alpha = 0.1
[[vehicle]]
id = "uav1"
system_id = 1
start = [0.0, 0.0]
speed = 1.0
[[waypoint]]
id = "wp1"
pos = [10.0, 4.0]
"#;

/// A default as a file writes it.
fn toml_value(v: Value) -> Option<String> {
    match v {
        Float(x) => Some(format!("{x:?}")),
        Int(n) => Some(n.to_string()),
        Bool(b) => Some(b.to_string()),
        Text(t) => Some(format!("\"{t}\"")),
        Unset(_) => None,
    }
}

#[test]
fn writing_a_default_out_changes_nothing() {
    let path = Path::new("fleet.toml");
    let document = |text: &str| format!("{:?}", read(Source::text(text, path)).unwrap());
    let plain = document(MINIMAL);
    for (table, key, v) in table() {
        let Some(value) = toml_value(v) else {
            continue;
        };
        let header = format!("\n{table}\n");
        assert!(MINIMAL.contains(&header), "{table}");
        let text = MINIMAL.replacen(&header, &format!("{header}{key} = {value}\n"), 1);
        assert_eq!(document(&text), plain, "{table} {key} = {value}");
    }
}
