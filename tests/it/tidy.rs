//! Architecture invariants from ARCHITECTURE.md, checked by scanning the sources (rust-analyzer
//! runs its tidy checks the same way): which modules may name which crates, and what each
//! folder's module doc must say.

use std::path::{Path, PathBuf};

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
    out
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Files under src/ (relative, with '/') that mention `needle` outside comments.
fn files_naming(needle: &str) -> Vec<String> {
    let root = src();
    let mut hits = Vec::new();
    for f in rust_files(&root) {
        let text = std::fs::read_to_string(&f).unwrap();
        let code: String = text
            .lines()
            .filter(|l| !l.trim_start().starts_with("//"))
            .collect::<Vec<_>>()
            .join("\n");
        if code.contains(needle) {
            hits.push(
                f.strip_prefix(&root)
                    .unwrap()
                    .to_string_lossy()
                    .replace('\\', "/"),
            );
        }
    }
    hits.sort();
    hits
}

#[test]
fn only_the_allocation_model_names_highs() {
    assert_eq!(files_naming("highs::"), vec!["plan/exact/milp.rs"]);
}

#[test]
fn only_the_trajectory_model_names_clarabel() {
    assert_eq!(
        files_naming("clarabel::"),
        vec!["plan/detail/trajectory.rs"]
    );
}

#[test]
fn serde_stays_in_the_io_layer() {
    for f in files_naming("serde") {
        assert!(f.starts_with("io/"), "{f} uses serde");
    }
}

#[test]
fn rust_mavlink_types_stay_in_the_mavlink_layer() {
    for f in files_naming("mavlink::") {
        // Our own module paths (crate::mavlink::...) are fine everywhere; the crate itself is not.
        let text = std::fs::read_to_string(src().join(&f)).unwrap();
        let names_crate = text.lines().any(|l| {
            let l = l.trim_start();
            !l.starts_with("//")
                && (l.contains(" mavlink::")
                    || l.starts_with("mavlink::")
                    || l.contains("(mavlink::"))
                && !l.contains("crate::mavlink::")
        });
        assert!(
            !names_crate || f.starts_with("mavlink/"),
            "{f} names the mavlink crate"
        );
    }
}

#[test]
fn the_core_does_no_io_and_knows_no_anyhow() {
    for needle in ["std::fs", "std::net", "tokio", "anyhow", "println!"] {
        for f in files_naming(needle) {
            // The edges: the binary, file formats, transports, the live map's HTTP server and
            // the simulator's socket runner.
            let allowed = is_edge(&f);
            assert!(allowed, "{f} uses {needle}");
        }
    }
}

/// The edges: the binary, file formats, transports, the live map's HTTP server, the
/// simulator's socket runner, the bridge's runner, and the harnesses that run them (the demo,
/// the bridge benchmark, the soak and the fleet bench).
fn is_edge(f: &str) -> bool {
    f == "main.rs"
        || f.starts_with("cli/")
        || f.starts_with("io/")
        || f.starts_with("link/")
        || f.starts_with("live/")
        || f == "sim/run.rs"
        || f == "bridge/run.rs"
        || f == "bench/demo.rs"
        || f == "bench/bridge.rs"
        || f == "bench/soak.rs"
        || f == "bench/fleet.rs"
}

/// The code of a file without its tests, comments dropped: an inline `mod tests { .. }`
/// ends the code, and any other `#[cfg(test)]` item (a `mod tests;`, a test-only method) is
/// left out up to the line that closes it at its own indentation (rustfmt's layout).
fn non_test_code(f: &str) -> String {
    let text = std::fs::read_to_string(src().join(f)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    let mut k = 0;
    while k < lines.len() {
        let l = lines[k];
        if l.trim_start().starts_with("#[cfg(test)]") {
            let Some(item) = lines.get(k + 1) else { break };
            if item.trim_start().starts_with("mod tests {") {
                break;
            }
            let indent = &item[..item.len() - item.trim_start().len()];
            k += 1;
            if !item.trim_end().ends_with(';') {
                while k < lines.len() && lines[k] != format!("{indent}}}") {
                    k += 1;
                }
            }
            k += 1;
            continue;
        }
        if !l.trim_start().starts_with("//") {
            out.push(l);
        }
        k += 1;
    }
    out.join("\n")
}

#[test]
fn no_clock_is_read_outside_the_edges() {
    // The core is fed `now`. The planner reads the clock only to report its timings and end
    // at its deadline (`plan/`, and `PlanJob::solve`, which the runner calls off the loop); the
    // harnesses time what they measure.
    for needle in ["Instant::now", "SystemTime"] {
        for f in files_naming(needle) {
            let test = f.ends_with("tests.rs") || f.contains("/tests/");
            if test || !non_test_code(&f).contains(needle) {
                continue;
            }
            let allowed = is_edge(&f)
                || f.starts_with("bench/")
                || f.starts_with("plan/")
                || f == "bridge/core/planning/job.rs";
            assert!(allowed, "{f} reads the clock ({needle})");
        }
    }
}

#[test]
fn no_import_runs_back_up_a_layer() {
    // The harnesses (bench/) and the command line (cli/, binary only) sit on top: the domain
    // never names them.
    for needle in ["crate::bench", "crate::cli", "mavfleet::"] {
        for f in files_naming(needle) {
            let top = f.starts_with("bench/") || f.starts_with("cli/") || f == "main.rs";
            assert!(top, "{f} names {needle}");
        }
    }
}

#[test]
fn the_source_root_holds_at_most_seven_files() {
    let mut files: Vec<String> = std::fs::read_dir(src())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert!(files.len() <= 7, "{files:?}");
}

#[test]
fn the_bridge_asks_the_autopilot_table_instead_of_testing_the_autopilot() {
    // Start sequences, mode numbers and mission layouts per family live in mavlink/autopilot.rs.
    for needle in [
        "MAV_AUTOPILOT_ARDUPILOTMEGA",
        "MAV_AUTOPILOT_PX4",
        "MAV_CMD_DO_SET_MODE",
        "MAV_CMD_MISSION_START",
        "MAV_CMD_DO_SET_MISSION_CURRENT",
    ] {
        for f in files_naming(needle) {
            let test = f.ends_with("tests.rs") || f.contains("/tests/");
            assert!(!f.starts_with("bridge/") || test, "{f} names {needle}");
        }
    }
}

#[test]
fn no_cycle_through_the_file_format_and_no_transport_in_the_planning_problem() {
    // io/ depends on the bridge's events and the fleet's types; the bridge must not depend on
    // io/ (the fleet document is plain data in fleet.rs). Tests may use the file format.
    for f in files_naming("crate::io::") {
        let test = f.ends_with("tests.rs") || f.contains("/tests/");
        assert!(
            !f.starts_with("bridge/") || test,
            "{f} depends on the file format"
        );
    }
    for f in files_naming("link::") {
        assert!(
            !f.starts_with("scenario/") && !f.starts_with("plan/") && !f.starts_with("geometry/"),
            "{f} names a transport type"
        );
    }
}

#[test]
fn only_the_journal_file_names_sqlite() {
    // The journal's storage is an edge: the bridge sees `JournalSink` and plain records.
    assert_eq!(files_naming("rusqlite"), vec!["io/journal.rs"]);
}

#[test]
fn the_runner_commits_the_journal_before_it_sends_a_step_s_frames() {
    // ARCHITECTURE.md, "records before frames": in the event loop the commit of the pending
    // records comes before the first frame is handed to a link.
    let run = std::fs::read_to_string(src().join("bridge/run.rs")).unwrap();
    let commit = run
        .find("commit(&mut bridge")
        .expect("the loop commits the journal");
    let send = run
        .find("bridge.poll_transmit()")
        .expect("the loop sends frames");
    assert!(
        commit < send,
        "bridge/run.rs sends frames before it commits the journal"
    );
}

#[test]
fn one_test_layout_and_no_path_attributes() {
    // Unit tests live in `foo/tests.rs` or `foo/tests/*.rs` (or an inline `mod tests`), found
    // by the module tree itself.
    assert_eq!(files_naming("#[path"), Vec::<String>::new());
}

/// Library functions over 100 lines, each with the reason it stays whole (the tidy test below
/// keeps this list exact: a function that is split leaves it, a new long one must join it).
const LONG_FUNCTIONS: &[(&str, &str, &str)] = &[
    (
        "bridge/run.rs",
        "run_inner",
        "the runner's select loop over links, plans, journal and signals",
    ),
    (
        "bridge/events.rs",
        "describe",
        "one arm per event kind: its name and fields, the one description of each as data",
    ),
    (
        "bridge/events.rs",
        "fmt",
        "the summary text: one arm per event kind, the one description of each for people",
    ),
    (
        "plan/exact/costs.rs",
        "held_karp",
        "the dynamic programme's loops over subsets, kept together",
    ),
    (
        "plan/detail/trajectory.rs",
        "solve_at",
        "builds one Clarabel problem's matrices",
    ),
];

/// Every library function (outside tests) longer than `limit` lines of code and doc (plain
/// comments not counted): (file, name, lines).
/// rustfmt's layout makes this exact enough: a function ends at the first line that closes
/// it at its own indentation.
fn long_functions(limit: usize) -> Vec<(String, String, usize)> {
    let root = src();
    let mut out = Vec::new();
    for f in rust_files(&root) {
        let rel = f
            .strip_prefix(&root)
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        if rel == "main.rs"
            || rel.starts_with("cli/")
            || rel.ends_with("tests.rs")
            || rel.contains("/tests/")
        {
            continue;
        }
        let code = non_test_code(&rel);
        let lines: Vec<&str> = code.lines().collect();
        for (k, l) in lines.iter().enumerate() {
            let t = l.trim_start();
            let indent = &l[..l.len() - t.len()];
            let t = t
                .trim_start_matches("pub(crate) ")
                .trim_start_matches("pub(super) ");
            let t = t
                .trim_start_matches("pub ")
                .trim_start_matches("async ")
                .trim_start_matches("const ");
            let Some(rest) = t.strip_prefix("fn ") else {
                continue;
            };
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            let close = format!("{indent}}}");
            let end = lines[k..].iter().position(|x| {
                *x == close || x.ends_with(';') && x.starts_with(&format!("{indent}fn"))
            });
            if let Some(n) = end.map(|e| e + 1).filter(|&n| n > limit) {
                out.push((rel.clone(), name, n));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn library_functions_stay_under_a_hundred_lines_or_are_listed_with_a_reason() {
    let found: Vec<(String, String)> = long_functions(100)
        .into_iter()
        .map(|(f, n, _)| (f, n))
        .collect();
    let mut listed: Vec<(String, String)> = LONG_FUNCTIONS
        .iter()
        .map(|(f, n, _)| (f.to_string(), n.to_string()))
        .collect();
    listed.sort();
    assert_eq!(
        found, listed,
        "split the function, or list it with a reason"
    );
}

/// Module folders whose doc does not yet say what the module owns and may not touch (the tidy
/// test below keeps this list exact: a folder whose doc gains the paragraph leaves it).
const MISSING_OWNERSHIP: &[&str] = &[];

/// Every module folder under `dir` (relative to src/, with '/'), test folders (`foo/tests/`,
/// the unit tests of `foo`) left out.
fn module_folders(dir: &Path, out: &mut Vec<String>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() && p.file_name().is_some_and(|n| n != "tests") {
            out.push(
                p.strip_prefix(src())
                    .unwrap()
                    .to_string_lossy()
                    .replace('\\', "/"),
            );
            module_folders(&p, out);
        }
    }
}

/// The module doc (`//!` lines, on one line) of folder `rel`: that of `rel/mod.rs`, or of
/// `rel.rs` beside the folder.
fn folder_doc(rel: &str) -> String {
    let mod_rs = src().join(rel).join("mod.rs");
    let file = if mod_rs.exists() {
        mod_rs
    } else {
        src().join(format!("{rel}.rs"))
    };
    let text = std::fs::read_to_string(&file)
        .unwrap_or_else(|e| panic!("{rel}: no mod.rs and no {rel}.rs ({e})"));
    text.lines()
        .take_while(|l| l.starts_with("//!"))
        .map(|l| l.trim_start_matches("//!").trim())
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn every_folder_module_says_what_it_owns_and_may_not_touch() {
    // ARCHITECTURE.md, "each folder says what it owns": a paragraph of its module doc with
    // "Owns ..." and "May not touch ...".
    let mut folders = Vec::new();
    module_folders(&src(), &mut folders);
    folders.sort();
    let missing: Vec<String> = folders
        .into_iter()
        .filter(|f| {
            let doc = folder_doc(f).to_lowercase();
            !(doc.contains("owns") && doc.contains("may not touch"))
        })
        .collect();
    assert_eq!(
        missing, MISSING_OWNERSHIP,
        "say in the folder's module doc what it owns and what it may not touch"
    );
}

/// Fields of the bridge core written from more than one file of `bridge/core/`, with why.
const SHARED_WRITES: &[(&str, &str, &str)] = &[
    (
        "Bridge",
        "frame",
        "set once: from the first position (planning) or the journal's origin (resume)",
    ),
    (
        "VehicleState",
        "home",
        "set once: where it was first planned (planning) or the journal's home (resume)",
    ),
];

/// The named fields of `struct <name> {` in `text`.
fn struct_fields(text: &str, name: &str) -> Vec<String> {
    let start = text
        .find(&format!("struct {name} {{"))
        .unwrap_or_else(|| panic!("struct {name} is in bridge/core.rs"));
    let body = &text[start..];
    let body = &body[..body.find("\n}\n").unwrap()];
    body.lines()
        .filter_map(|l| {
            let f = l.strip_prefix("    ")?.split(':').next()?;
            (!f.starts_with(' ') && !f.starts_with('/') && !f.starts_with('#') && !f.is_empty())
                .then(|| f.trim().to_owned())
        })
        .collect()
}

/// The files of `bridge/core/` with an `impl Bridge` block whose non-test code writes field
/// `f` through one of `receivers` (assignment, or a mutating call on it).
fn files_writing(receivers: &[&str], f: &str) -> Vec<String> {
    let core = src().join("bridge/core");
    let mut files: Vec<PathBuf> = rust_files(&core)
        .into_iter()
        .filter(|p| !p.components().any(|c| c.as_os_str() == "tests"))
        .collect();
    files.push(src().join("bridge/core.rs"));
    let mut out = Vec::new();
    for p in files {
        let rel = p
            .strip_prefix(src())
            .unwrap()
            .to_string_lossy()
            .replace('\\', "/");
        let code = non_test_code(&rel);
        if !code.contains("impl Bridge") {
            continue;
        }
        // A constructor builds its struct as a literal (`field: value`), which is no write.
        let writes = receivers.iter().any(|r| {
            let at = format!("{r}{f}");
            [" = ", " += ", " -= "]
                .iter()
                .any(|op| code.contains(&format!("{at}{op}")))
                || [
                    "take(",
                    "replace(",
                    "get_or_insert",
                    "push(",
                    "clear(",
                    "insert(",
                    "retain(",
                    "take_if(",
                    "as_mut(",
                    "iter_mut(",
                ]
                .iter()
                .any(|m| code.contains(&format!("{at}.{m}")))
                || code.contains(&format!("&mut {at}"))
        });
        if writes {
            out.push(rel);
        }
    }
    out.sort();
    out
}

#[test]
fn each_field_of_the_bridge_core_is_written_from_one_file() {
    let text = std::fs::read_to_string(src().join("bridge/core.rs")).unwrap();
    let mut shared = Vec::new();
    for (name, receivers) in [
        ("Bridge", &["self.", "b."][..]),
        ("VehicleState", &["v.", "].", "vs."][..]),
    ] {
        let fields = struct_fields(&text, name);
        assert!(fields.len() > 10, "{name}'s fields are read: {fields:?}");
        for f in fields {
            // The vehicles' vector: its elements' fields are checked one by one.
            if f == "vehicles" {
                continue;
            }
            let writers = files_writing(receivers, &f);
            if writers.len() > 1 {
                shared.push((name.to_owned(), f, writers));
            }
        }
    }
    let listed: Vec<(String, String)> = SHARED_WRITES
        .iter()
        .map(|(s, f, _)| (s.to_string(), f.to_string()))
        .collect();
    let found: Vec<(String, String)> = shared
        .iter()
        .map(|(s, f, _)| (s.clone(), f.clone()))
        .collect();
    assert_eq!(
        found, listed,
        "give the field one owner (a part with methods), or list it with a reason: {shared:?}"
    );
}
