//! `mavfleet bench` and its variants `--soak`, `--fuzz`, `--tiers` and `--scale`: the
//! benchmark commands of the binary (the scale cases run in child processes of this same
//! binary, `bench --case`).

use std::path::{Path, PathBuf};

use anyhow::Context;

use mavfleet::io::scenario_file::{self, Placed, Source};
use mavfleet::plan::{CostMethod, PlanOptions};

use crate::{plan_or_input_error, terminal_progress, InputError, DEMO_SCENARIO};

/// The shipped scenarios the benchmark tabulates (README's results table).
const SHIPPED: [(&str, &str); 5] = [
    ("basic_3x4", include_str!("../../configs/basic_3x4.toml")),
    (
        "heterogeneous_3x4",
        include_str!("../../configs/heterogeneous_3x4.toml"),
    ),
    ("timing_3x4", include_str!("../../configs/timing_3x4.toml")),
    ("paper_6x12", DEMO_SCENARIO),
    (
        "crossing_2x2",
        include_str!("../../configs/crossing_2x2.toml"),
    ),
];

// The arguments of `mavfleet bench` (a plain comment: a doc comment would replace the
// subcommand's help text).
#[derive(clap::Args)]
pub(crate) struct BenchArgs {
    /// Fewer repetitions and smaller instances.
    #[arg(long)]
    quick: bool,
    /// Also benchmark the bridge over loopback (replan latency, 50 vehicles on one port).
    #[arg(long)]
    bridge: bool,
    /// Instead: only the replanning tiers table of `--bridge` (pure planning, no sockets).
    #[arg(long, conflicts_with_all = ["bridge", "scale"])]
    tiers: bool,
    /// Instead: planning at scale against OR-Tools and the mTSPLib best-known values.
    #[arg(long)]
    scale: bool,
    /// The shared benchmark data (mtsp/tsplib/*.tsp, mtsp/mtsplib_minmax_summary.csv).
    #[arg(long, value_name = "DIR", default_value = "../shared/bench-data")]
    data: PathBuf,
    /// Time limits of the scale benchmark, seconds, comma-separated.
    #[arg(
        long,
        value_name = "S,S",
        default_value = "1,10",
        value_delimiter = ','
    )]
    seconds: Vec<f64>,
    /// Only the scale cases whose label contains one of these (e.g. eil51,20x100).
    #[arg(long, value_name = "TEXT,TEXT", value_delimiter = ',')]
    only: Vec<String>,
    /// Instead, fuzz every input-facing part (decoder, protocol engines, config parser,
    /// bridge core) and print inputs, panics, outcomes, peak memory and time per target.
    #[arg(long, conflicts_with_all = ["quick", "bridge", "scale", "tiers"])]
    fuzz: bool,
    /// Inputs per fuzz target.
    #[arg(long, requires = "fuzz", default_value_t = 1_000_000)]
    inputs: u64,
    /// Seed of the fuzz run.
    #[arg(long, requires = "fuzz", default_value_t = 1)]
    seed: u64,
    /// Instead: the bridge's soak for this many minutes (50 simulated vehicles, 10% loss,
    /// silences, operator fences and targets, one kill and resume from the journal).
    #[arg(long, value_name = "MINUTES", conflicts_with_all = ["quick", "bridge", "scale", "tiers", "fuzz"])]
    soak: Option<f64>,
    /// Instead: N vehicles on links of 250 (2 N targets in a 3 km square, 10% killed at once
    /// mid-mission), the bridge as its own process, side by side with the same run at 200.
    #[arg(long, value_name = "N", num_args = 0..=1, default_missing_value = "1000",
          value_parser = clap::value_parser!(u32).range(1..=10_000),
          conflicts_with_all = ["quick", "bridge", "scale", "tiers", "fuzz", "soak"])]
    fleet: Option<u32>,
}

/// `mavfleet bench`: `--fuzz`, `--soak`, `--tiers` and `--scale` each run instead of the
/// planner tables (in that order of precedence where clap lets two through).
pub(crate) fn bench_command(args: BenchArgs) -> anyhow::Result<()> {
    if args.fuzz {
        return fuzz_bench(args.inputs, args.seed);
    }
    if let Some(minutes) = args.soak {
        return soak_bench(minutes);
    }
    if let Some(n) = args.fleet {
        return fleet_bench(n as usize);
    }
    if args.tiers {
        print!(
            "{}",
            mavfleet::bench::tiers::run(if args.quick { 1 } else { 3 })
        );
        return Ok(());
    }
    if args.scale {
        return bench_scale(args.quick, &args.data, &args.seconds, &args.only);
    }
    bench_tables(args.quick, args.bridge)
}

/// The embedded paper_6x12 scenario, the benchmarks' reference.
fn paper_scenario() -> Result<mavfleet::scenario::Scenario, InputError> {
    let path = Path::new("configs/paper_6x12.toml");
    scenario_file::place::<Placed>(Source::text(DEMO_SCENARIO, path))
        .map(|p| p.scenario)
        .map_err(|e| InputError(e.to_string()))
}

/// The default `mavfleet bench`: the shipped scenarios, planner and detailed-stage tables, and
/// with `--bridge` the bridge over loopback, each printed above a progress line.
fn bench_tables(quick: bool, bridge: bool) -> anyhow::Result<()> {
    let s = paper_scenario()?;
    let mut shipped = Vec::new();
    for (name, text) in SHIPPED {
        let path = format!("configs/{name}.toml");
        let scenario = scenario_file::place::<Placed>(Source::text(text, Path::new(&path)))
            .map(|p| p.scenario)
            .map_err(|e| InputError(e.to_string()))?;
        shipped.push((name.to_owned(), scenario));
    }
    let bar = terminal_progress(3 + u64::from(bridge));
    // Each table is printed above the progress line as soon as it is done.
    let section = |name: &str, table: &dyn Fn() -> String| {
        bar.set_message(name.to_owned());
        let text = table();
        bar.suspend(|| print!("{text}"));
        bar.inc(1);
    };
    section("shipped scenarios", &|| {
        mavfleet::bench::scenarios_table(&shipped)
    });
    section("planner", &|| mavfleet::bench::run(&s, quick));
    section("detailed stage", &|| {
        mavfleet::bench::detail_bench(&shipped, quick)
    });
    if bridge {
        let rt = tokio::runtime::Runtime::new().context("starting the async runtime")?;
        section("bridge", &|| {
            let table = rt.block_on(mavfleet::bench::bridge::run(&s, if quick { 1 } else { 3 }));
            format!("\n{table}")
        });
    }
    bar.finish_and_clear();
    Ok(())
}

/// `mavfleet bench --fleet N`: the run at 200 vehicles, then at N, printed side by side.
fn fleet_bench(n: usize) -> anyhow::Result<()> {
    let exe = std::env::current_exe().context("finding the mavfleet binary")?;
    let dir = std::env::temp_dir().join(format!("mavfleet-fleet-{}", std::process::id()));
    let sizes: Vec<usize> = if n == 200 { vec![200] } else { vec![200, n] };
    let rt = tokio::runtime::Runtime::new().context("starting the async runtime")?;
    let mut runs = Vec::new();
    let mut options = None;
    for size in sizes {
        let o = mavfleet::bench::fleet::FleetOptions::new(
            size,
            exe.clone(),
            dir.join(size.to_string()),
        );
        eprintln!("fleet bench: {size} vehicles ...");
        runs.push(rt.block_on(mavfleet::bench::fleet::run(&o))?);
        options = Some(o);
    }
    if let Some(o) = options {
        print!("{}", mavfleet::bench::fleet::render(&o, &runs, &machine()));
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

/// The machine's CPU model and core count, for the benchmarks' headings.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cpu}, {cores} cores")
}

/// `mavfleet bench --soak MINUTES`: the journalled bridge under chaos; the journal lives in a
/// temporary directory. Exit 1 when a target was lost or flown twice.
fn soak_bench(minutes: f64) -> anyhow::Result<()> {
    if !(minutes.is_finite() && minutes > 0.0) {
        return Err(InputError(format!(
            "--soak {minutes}: must be a positive number of minutes"
        ))
        .into());
    }
    let dir = std::env::temp_dir().join(format!("mavfleet-soak-{}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let options = mavfleet::bench::soak::SoakOptions {
        minutes,
        vehicles: 50,
        loss: 0.1,
        speedup: 10.0,
        operator_every_s: 5.0,
        silence_every_s: 4.0,
        // Below the soak bridge's 3 s heartbeat timeout, above two of its 1 Hz heartbeats: one
        // heartbeat lost (10% of them are) does not send a vehicle home, two in a row do.
        fs_gcs_timeout_s: Some(2.5),
        seed: 1,
        dir: dir.clone(),
    };
    let rt = tokio::runtime::Runtime::new().context("starting the async runtime")?;
    let report = rt.block_on(mavfleet::bench::soak::run(&options))?;
    print!(
        "{}",
        mavfleet::bench::soak::render(&options, &report, &machine())
    );
    // The journal stays for inspection with the sqlite3 CLI.
    println!(
        "
journal: {}",
        dir.join("soak-state.db").display()
    );
    println!("events: {}", dir.join("soak-events.jsonl").display());
    if report.lost.is_empty() && report.twice.is_empty() {
        Ok(())
    } else {
        anyhow::bail!("the soak lost or re-flew targets")
    }
}

/// `mavfleet bench --fuzz`: every target in turn, with the peak resident memory (VmHWM)
/// before and after it; exit 1 when anything panicked or broke an invariant.
fn fuzz_bench(inputs: u64, seed: u64) -> anyhow::Result<()> {
    use mavfleet::bench::fuzz;
    println!("fuzzing, {inputs} inputs per target, seed {seed}");
    println!("| target | inputs | episodes | panics | violations | distinct outcomes | peak memory before → after | time |");
    println!("|---|---|---|---|---|---|---|---|");
    // Panics are caught and counted per input; the default hook would print each one.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut failures = Vec::new();
    for target in fuzz::Target::ALL {
        let before = peak_memory_kib();
        let r = fuzz::run(target, inputs, seed);
        let after = peak_memory_kib();
        println!(
            "| {} | {} | {} | {} | {} | {} | {} → {} | {:.1} s |",
            target.name(),
            r.inputs,
            r.episodes,
            r.panics,
            r.violations,
            r.outcomes.len(),
            mib(before),
            mib(after),
            r.elapsed.as_secs_f64()
        );
        failures.extend(r.failures.iter().map(|f| (target, f.clone())));
    }
    std::panic::set_hook(hook);
    for (target, f) in &failures {
        println!(
            "{}: episode seed {} input {}: {}",
            target.name(),
            f.episode_seed,
            f.input,
            f.what
        );
    }
    if failures.is_empty() {
        Ok(())
    } else {
        anyhow::bail!("{} fuzz failures", failures.len())
    }
}

fn peak_memory_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn mib(kib: Option<u64>) -> String {
    kib.map_or("?".into(), |k| format!("{:.1} MiB", k as f64 / 1024.0))
}

/// `mavfleet bench --scale`: the cases run in child processes, OR-Tools in its peer script.
fn bench_scale(quick: bool, data: &Path, seconds: &[f64], only: &[String]) -> anyhow::Result<()> {
    use mavfleet::bench::scale::{Setup, MTSP_INSTANCES};
    use mavfleet::io::tsplib;
    if seconds.is_empty() || seconds.iter().any(|t| !(t.is_finite() && *t > 0.0)) {
        return Err(InputError("--seconds: give positive numbers, e.g. 1,10".into()).into());
    }
    let paper = paper_scenario()?;
    let mut instances = Vec::new();
    for name in MTSP_INSTANCES {
        match tsplib::load(&data.join("mtsp/tsplib").join(format!("{name}.tsp"))) {
            Ok(t) => instances.push(t),
            Err(e) => println!("skipping {name}: {e}"),
        }
    }
    let best_known = tsplib::load_best_known(&data.join("mtsp/mtsplib_minmax_summary.csv"))
        .unwrap_or_else(|e| {
            println!("no best-known values: {e}");
            Vec::new()
        });
    let exe = std::env::current_exe().context("locating the mavfleet binary")?;
    let mut runner = ProcessRunner {
        exe,
        data: data.to_owned(),
        python: PathBuf::from(".venv/bin/python"),
        script: PathBuf::from("scripts/ortools_peer.py"),
    };
    println!(
        "machine: {}; release build: {}",
        machine(),
        !cfg!(debug_assertions)
    );
    let setup = Setup {
        paper: &paper,
        instances: &instances,
        best_known: &best_known,
        seconds,
        random_seeds: &[1],
        only,
    };
    print!(
        "{}",
        mavfleet::bench::scale::run(&setup, &mut runner, quick)
    );
    Ok(())
}

/// Starts `mavfleet bench-case` children and the OR-Tools peer.
struct ProcessRunner {
    exe: PathBuf,
    data: PathBuf,
    python: PathBuf,
    script: PathBuf,
}

impl mavfleet::bench::scale::Runner for ProcessRunner {
    fn mavfleet(
        &mut self,
        case: &mavfleet::bench::scale::Case,
        seconds: f64,
    ) -> Result<mavfleet::bench::scale::MavfleetRun, String> {
        let out = std::process::Command::new(&self.exe)
            .arg("bench-case")
            .args(["--case", &case.to_arg(), "--seconds", &seconds.to_string()])
            .arg("--data")
            .arg(&self.data)
            .output()
            .map_err(|e| format!("cannot run {}: {e}", self.exe.display()))?;
        if !out.status.success() {
            return Err(String::from_utf8_lossy(&out.stderr).trim().to_owned());
        }
        mavfleet::io::peer::parse_run(&String::from_utf8_lossy(&out.stdout))
    }

    fn ortools(
        &mut self,
        problem: &mavfleet::bench::scale::PeerProblem,
    ) -> Result<mavfleet::bench::scale::PeerRun, String> {
        use std::io::Write;
        if !self.python.exists() {
            return Err("no .venv: run scripts/setup.sh".into());
        }
        let mut child = std::process::Command::new(&self.python)
            .arg(&self.script)
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot run {}: {e}", self.script.display()))?;
        let input = mavfleet::io::peer::problem_json(problem);
        if let Some(mut stdin) = child.stdin.take() {
            stdin
                .write_all(input.as_bytes())
                .map_err(|e| format!("writing to the peer: {e}"))?;
        }
        let out = child
            .wait_with_output()
            .map_err(|e| format!("waiting for the peer: {e}"))?;
        if !out.status.success() {
            let err = String::from_utf8_lossy(&out.stderr);
            let last = err.lines().last().unwrap_or("failed").to_owned();
            return Err(if last.contains("No module named 'ortools'") {
                "ortools is not installed in .venv: run scripts/setup.sh".into()
            } else {
                last
            });
        }
        mavfleet::io::peer::parse_peer_answer(&String::from_utf8_lossy(&out.stdout))
    }
}

/// One scale case, planned in this process; prints the result as one JSON line.
pub(crate) fn bench_case(
    case: &str,
    seconds: f64,
    data: &Path,
    default_settings: bool,
    iterations: Option<u64>,
    seed: u64,
) -> anyhow::Result<()> {
    use mavfleet::bench::scale::{self, Case};
    let case = Case::parse(case).ok_or_else(|| InputError(format!("--case {case}: unknown")))?;
    let paper = paper_scenario()?;
    let tsp = match &case {
        Case::Mtsp { instance, .. } => Some(
            mavfleet::io::tsplib::load(&data.join("mtsp/tsplib").join(format!("{instance}.tsp")))
                .map_err(|e| InputError(e.to_string()))?,
        ),
        _ => None,
    };
    let mut s = scale::scenario(&case, &paper, tsp.as_ref(), seconds).map_err(InputError)?;
    if default_settings {
        let defaults = mavfleet::scenario::random::open_config(s.planner.alpha);
        s.planner.time_limit_s = defaults.time_limit_s;
        s.planner.search = defaults.search;
    }
    if iterations.is_some() {
        s.planner.search.iterations = iterations;
    }
    s.planner.seed = seed;
    let options = PlanOptions {
        method: s.planner.method,
        costs: CostMethod::Dp,
    };
    let mut p = plan_or_input_error(&s, &options, Path::new(&case.label()))?;
    if case == Case::Paper {
        let mut totals = vec![p.stats.total_ms];
        for _ in 1..scale::PAPER_RUNS {
            p = plan_or_input_error(&s, &options, Path::new(&case.label()))?;
            totals.push(p.stats.total_ms);
        }
        totals.sort_by(f64::total_cmp);
        p.stats.total_ms = totals[totals.len() / 2];
    }
    let peak_kb = std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|t| mavfleet::io::peer::peak_kb(&t))
        .unwrap_or(0);
    let run = scale::MavfleetRun {
        routes: p.vehicles.iter().map(|v| v.waypoints.clone()).collect(),
        objective: p.objective,
        engine: p.method.as_str().to_owned(),
        status: p.status.as_str().to_owned(),
        iterations: p.stats.search.as_ref().map(|x| x.iterations),
        lower_bound: p.stats.lower_bound,
        total_ms: p.stats.total_ms,
        peak_kb,
    };
    println!("{}", mavfleet::io::peer::run_json(&run));
    Ok(())
}
