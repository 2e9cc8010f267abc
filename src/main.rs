//! The `mavfleet` command line: thin glue from arguments and files to the library.
//! The only place (with the other binaries) that uses anyhow and chooses exit codes:
//! 0 success, 2 CLI misuse or a bad scenario (including an infeasible one), 1 anything else.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};

use mavfleet::io::{geojson, plan_json, qgc, scenario_file, svg};
use mavfleet::plan::{self, CostMethod, Method, PlanOptions};
use mavfleet::report;
use mavfleet::scenario::Scenario;

mod cli_bench;
mod cli_bridge;
mod cli_sim;
use cli_bench::{bench_case, bench_scale, fuzz_bench, soak_bench};
use cli_bridge::{open_state, start_live, start_tlog, write_bridge_plans, write_qgc_dir};

/// The embedded default scenario (the paper-shaped 6 vehicle / 12 waypoint case).
const DEMO_SCENARIO: &str = include_str!("../configs/paper_6x12.toml");
/// The shipped scenarios the benchmark tabulates (README's results table).
const SHIPPED: [(&str, &str); 5] = [
    ("basic_3x4", include_str!("../configs/basic_3x4.toml")),
    (
        "heterogeneous_3x4",
        include_str!("../configs/heterogeneous_3x4.toml"),
    ),
    ("timing_3x4", include_str!("../configs/timing_3x4.toml")),
    ("paper_6x12", DEMO_SCENARIO),
    ("crossing_2x2", include_str!("../configs/crossing_2x2.toml")),
];

#[derive(Parser)]
#[command(
    name = "mavfleet",
    version,
    about = "Cooperative multi-UAV task allocation and path planning"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Plan a scenario file and print the allocation.
    Plan {
        scenario: PathBuf,
        /// The engine: auto (exact when its columns fit max_columns, else lns), exact (subset
        /// columns + MILP; `milp` is accepted too), lns (large-scale search) or greedy.
        /// Default: the file's `[planner] method`, else auto.
        #[arg(long, value_enum)]
        method: Option<MethodArg>,
        #[arg(long, value_enum, default_value_t = CostsArg::Dp)]
        costs: CostsArg,
        /// Seed of the large-scale search (default: the file's `[planner] seed`, else 0).
        #[arg(long)]
        seed: Option<u64>,
        /// Seconds the whole plan may take (default: the file's `[planner] time_limit_s`,
        /// else 30).
        #[arg(long, value_name = "S")]
        time_limit: Option<f64>,
        /// Write the plan as JSON.
        #[arg(long, value_name = "OUT.json")]
        json: Option<PathBuf>,
        /// Draw the plan as SVG.
        #[arg(long, value_name = "OUT.svg")]
        svg: Option<PathBuf>,
        /// Take targets, zones and the operating area from a QGroundControl plan (replaces
        /// the file's `[import] qgc_plan`).
        #[arg(long, value_name = "AREA.plan")]
        qgc_plan: Option<PathBuf>,
        /// Write one QGroundControl `.plan` per vehicle and `fleet.json` into this directory
        /// (needs a geodetic scenario: wgs84, or an `[origin]`).
        #[arg(long, value_name = "DIR")]
        qgc: Option<PathBuf>,
        /// Write zones, area, targets, paths and trajectories as a GeoJSON FeatureCollection.
        #[arg(long, value_name = "OUT.geojson")]
        geojson: Option<PathBuf>,
    },
    /// The whole system: the bridge flies the embedded 6x12 scenario with six simulated
    /// vehicles over loopback UDP, loses one mid-mission, replans, and draws the flown tracks.
    Demo {
        #[arg(long, value_name = "OUT.svg", default_value = "demo.svg")]
        svg: PathBuf,
        /// Write the bridge's events as JSON lines.
        #[arg(long, value_name = "FILE")]
        events: Option<PathBuf>,
        /// Fly this scenario file instead (local metres around its `[origin]`, e.g.
        /// configs/area.toml, which imports a QGroundControl plan); flown at scale 1.
        #[arg(long, value_name = "FILE.toml")]
        scenario: Option<PathBuf>,
        /// Take targets and geofence from this QGroundControl plan (with --scenario).
        #[arg(long, value_name = "AREA.plan", requires = "scenario")]
        qgc_plan: Option<PathBuf>,
        /// The vehicle that goes silent after 3 targets (default multi1; with --scenario the
        /// file's first vehicle).
        #[arg(long, value_name = "VEHICLE")]
        lose: Option<String>,
        /// Record every frame in and out of the bridge as a .tlog.
        #[arg(long, value_name = "FILE.tlog")]
        tlog: Option<PathBuf>,
        /// Serve the live map here, e.g. 127.0.0.1:8080.
        #[arg(long, value_name = "ADDR")]
        http: Option<std::net::SocketAddr>,
        /// With --http: keep the page up this many seconds after the demo (Ctrl-C ends it).
        #[arg(long, value_name = "SECONDS", default_value_t = 60.0)]
        linger: f64,
    },
    /// Run the bridge on a fleet file until Ctrl-C.
    Bridge {
        #[arg(long, value_name = "FLEET.toml")]
        config: PathBuf,
        /// Write every event as a JSON line.
        #[arg(long, value_name = "FILE")]
        events: Option<PathBuf>,
        /// Record every frame in and out as a .tlog (replaces `[bridge] tlog`).
        #[arg(long, value_name = "FILE.tlog")]
        tlog: Option<PathBuf>,
        /// Serve the live map here, e.g. 127.0.0.1:8080 (off by default).
        #[arg(long, value_name = "ADDR")]
        http: Option<std::net::SocketAddr>,
        /// Continue the run recorded in `[bridge] state` (after a crash): visited targets stay
        /// visited, vehicles flying their journalled missions are kept on them.
        #[arg(long, conflicts_with = "fresh")]
        resume: bool,
        /// Discard the journal in `[bridge] state` and start a new run.
        #[arg(long)]
        fresh: bool,
        /// Write each vehicle's mission as uploaded as a QGroundControl .plan, and fleet.json,
        /// into this directory; rewritten after every plan's uploads.
        #[arg(long, value_name = "DIR")]
        qgc: Option<PathBuf>,
    },
    /// Run simulated MAVLink vehicles, each on its own UDP socket, until Ctrl-C.
    Sim(cli_sim::SimArgs),
    /// Run the planner benchmarks and print their tables.
    Bench {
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
    },
    /// One case of `bench --scale` in its own process (so its peak memory is its own).
    #[command(hide = true)]
    BenchCase {
        #[arg(long)]
        case: String,
        #[arg(long)]
        seconds: f64,
        #[arg(long, value_name = "DIR")]
        data: PathBuf,
        /// The file defaults (stall rule on, 30 s limit) instead of using exactly `seconds`.
        #[arg(long)]
        default_settings: bool,
        /// Bound the search by iterations too (reproducible runs).
        #[arg(long)]
        iterations: Option<u64>,
        /// Seed of the search (default 0).
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    Auto,
    #[value(alias = "milp")]
    Exact,
    Lns,
    Greedy,
}

impl MethodArg {
    fn method(self) -> Method {
        match self {
            MethodArg::Auto => Method::Auto,
            MethodArg::Exact => Method::Exact,
            MethodArg::Lns => Method::Lns,
            MethodArg::Greedy => Method::Greedy,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum CostsArg {
    Dp,
    Brute,
}

/// An error the user caused (bad input): exit code 2.
#[derive(Debug)]
struct InputError(String);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            if err.chain().any(|e| e.is::<InputError>()) {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Plan {
            scenario,
            method,
            costs,
            seed,
            time_limit,
            json,
            svg,
            qgc_plan,
            qgc,
            geojson,
        } => {
            let placed = scenario_file::load_placed(&scenario, qgc_plan.as_deref())
                .map_err(|e| InputError(e.to_string()))?;
            for note in &placed.document.notes {
                eprintln!("note: {note}");
            }
            if qgc.is_some() && placed.frame.is_none() {
                return Err(InputError(format!(
                    "--qgc: {} is in local metres without an [origin]; QGroundControl plans need \
                     geodetic positions (add [origin] or use coordinates = \"wgs84\")",
                    scenario.display()
                ))
                .into());
            }
            let mut s = placed.scenario.clone();
            if let Some(seed) = seed {
                s.planner.seed = seed;
            }
            if let Some(t) = time_limit {
                if !(t.is_finite() && t > 0.0) {
                    return Err(InputError(format!(
                        "--time-limit {t}: must be a finite number of seconds > 0"
                    ))
                    .into());
                }
                s.planner.time_limit_s = t;
            }
            if let Some(m) = method {
                s.planner.method = m.method();
            }
            let options = PlanOptions {
                method: s.planner.method,
                costs: match costs {
                    CostsArg::Dp => CostMethod::Dp,
                    CostsArg::Brute => CostMethod::Brute,
                },
            };
            let p = plan_with_spinner(&s, &options, &scenario)?;
            print!("{}", report::summary(&s, &p));
            if let Some(out) = json {
                write(&out, &plan_json::to_json(&s, &p))?;
            }
            if let Some(out) = svg {
                write(&out, &svg::render(&s, &p, &plan::obstacles(&s)))?;
            }
            if let Some(out) = geojson {
                write(&out, &geojson::plan_features(&s, &p, placed.frame.as_ref()))?;
            }
            if let (Some(dir), Some(frame)) = (qgc, placed.frame.as_ref()) {
                write_qgc_dir(&dir, &placed.document, &s, &p, frame)?;
            }
            Ok(())
        }
        Command::Demo {
            svg: out,
            events,
            scenario,
            qgc_plan,
            lose,
            tlog,
            http,
            linger,
        } => {
            let rt = tokio::runtime::Runtime::new().context("starting the async runtime")?;
            let (s, mut opts, name) = demo_scenario(scenario.as_deref(), qgc_plan.as_deref())?;
            let path = Path::new(&name);
            if let Some(id) = lose {
                if !s.vehicles.iter().any(|v| v.id == id) {
                    return Err(
                        InputError(format!("--lose {id}: no such vehicle in {name}")).into(),
                    );
                }
                opts.lose = Some((id, 3));
            }
            if !(linger.is_finite() && linger >= 0.0) {
                return Err(InputError(format!("--linger {linger}: must be seconds >= 0")).into());
            }
            {
                let _inside = rt.enter();
                opts.tlog = start_tlog(tlog.as_deref())?;
            }
            if let Some(addr) = http {
                opts.live = Some(rt.block_on(start_live(addr))?);
            }
            let milp = plan_or_input_error(
                &s,
                &PlanOptions {
                    method: Method::Exact,
                    costs: CostMethod::Dp,
                },
                path,
            )?;
            let greedy = plan_or_input_error(
                &s,
                &PlanOptions {
                    method: Method::Greedy,
                    costs: CostMethod::Dp,
                },
                path,
            )?;
            println!(
                "offline plan of {name}: MILP J {:.3} ({} columns, {:.1} ms) vs greedy J {:.3} ({:+.1}%)",
                milp.objective,
                milp.stats.columns,
                milp.stats.total_ms,
                greedy.objective,
                100.0 * (greedy.objective - milp.objective) / milp.objective
            );
            println!(
                "flying it: {} simulated ArduPilot-like vehicles over loopback UDP, scale {} m, {} m/s, speed-up {}x; {} goes silent after {} targets\n",
                s.vehicles.len(),
                opts.scale,
                opts.speed_m_s,
                opts.speedup,
                opts.lose.as_ref().map_or("none", |l| l.0.as_str()),
                opts.lose.as_ref().map_or(0, |l| l.1)
            );
            let report = rt
                .block_on(mavfleet::demo::run(&s, opts))
                .context("running the demo")?;
            for e in &report.events {
                println!("{}", mavfleet::io::events::summary_line(e));
            }
            if let Some(file) = events {
                let lines: Vec<String> = report
                    .events
                    .iter()
                    .map(mavfleet::io::events::to_json_line)
                    .collect();
                write(&file, &(lines.join("\n") + "\n"))?;
            }
            let visited: Vec<(String, String)> = report
                .events
                .iter()
                .filter_map(|e| match &e.kind {
                    mavfleet::bridge::events::EventKind::TargetReached { vehicle, target } => {
                        Some((target.clone(), vehicle.clone()))
                    }
                    _ => None,
                })
                .collect();
            let title = format!(
                "mavfleet demo: {} of {} targets visited{}",
                visited.len(),
                report.scenario.waypoints.len(),
                report.lost.as_ref().map_or(String::new(), |(v, _)| format!(
                    ", {v} lost and its targets re-allocated"
                ))
            );
            write(
                &out,
                &svg::render_tracks(
                    &report.scenario,
                    &report.tracks,
                    report.lost.as_ref(),
                    &visited,
                    &title,
                ),
            )?;
            println!("\n{title}\nwrote {}", out.display());
            if http.is_some() {
                println!("the live map stays up for {linger} s; Ctrl-C ends it");
                rt.block_on(async {
                    tokio::select! {
                        _ = tokio::time::sleep(std::time::Duration::from_secs_f64(linger)) => {}
                        _ = tokio::signal::ctrl_c() => {}
                    }
                });
            }
            if report.all_visited {
                Ok(())
            } else {
                anyhow::bail!("the demo ended before every target was visited")
            }
        }
        Command::Bridge {
            config,
            events,
            tlog,
            http,
            resume,
            fresh,
            qgc,
        } => {
            let fleet =
                scenario_file::load_fleet(&config).map_err(|e| InputError(e.to_string()))?;
            let state = open_state(&fleet, &config, resume, fresh)?;
            let mut log = match &events {
                Some(p) => Some(
                    std::fs::File::create(p)
                        .with_context(|| format!("creating {}", p.display()))?,
                ),
                None => None,
            };
            let rt = tokio::runtime::Runtime::new().context("starting the async runtime")?;
            let raw = {
                let _inside = rt.enter();
                start_tlog(
                    tlog.as_ref()
                        .or(fleet.bridge.tlog.as_ref())
                        .map(PathBuf::as_path),
                )?
            };
            let (view, sink) = match http {
                Some(addr) => Some(rt.block_on(start_live(addr))?),
                None => None,
            }
            .unzip();
            // `--qgc` reads the bridge's picture too (the live map's, or one of its own).
            let view = match (&qgc, view) {
                (Some(_), None) => Some(
                    tokio::sync::watch::channel(mavfleet::bridge::core::FleetView::waiting()).0,
                ),
                (_, view) => view,
            };
            if let (Some(dir), Some(view)) = (&qgc, &view) {
                let out = qgc::QgcDir::create(dir).map_err(|e| InputError(e.to_string()))?;
                rt.spawn(write_bridge_plans(out, view.subscribe()));
            }
            let taps = mavfleet::bridge::run::Taps {
                raw,
                view,
                view_every: mavfleet::demo::LIVE_VIEW_EVERY,
            };
            let (ready_tx, ready_rx) = tokio::sync::oneshot::channel::<Vec<std::net::SocketAddr>>();
            rt.spawn(async move {
                if let Ok(addrs) = ready_rx.await {
                    let list: Vec<String> = addrs.iter().map(|a| a.to_string()).collect();
                    println!(
                        "bridge ready, links open on {}; Ctrl-C stops",
                        list.join(", ")
                    );
                }
            });
            let on_event = move |e: &mavfleet::bridge::events::Event| {
                if let Some(s) = &sink {
                    s.push(e);
                }
                println!("{}", mavfleet::io::events::summary_line(e));
                if let Some(f) = log.as_mut() {
                    use std::io::Write;
                    // A full disk must not stop the fleet: the event still went to stdout.
                    let _ = writeln!(f, "{}", mavfleet::io::events::to_json_line(e));
                }
            };
            let ctrl_c = async {
                let _ = tokio::signal::ctrl_c().await;
            };
            let summary = match state {
                None => rt.block_on(mavfleet::bridge::run::run_with(
                    fleet,
                    on_event,
                    ctrl_c,
                    false,
                    Some(ready_tx),
                    taps,
                )),
                Some((mut journal, start)) => rt
                    .block_on(mavfleet::bridge::run::run_journaled(
                        fleet,
                        start,
                        &mut journal,
                        on_event,
                        ctrl_c,
                        false,
                        Some(ready_tx),
                        taps,
                    ))
                    .map_err(|e| match e {
                        mavfleet::bridge::run::RunError::Resume(_) => {
                            anyhow::Error::new(InputError(format!("{}: {e}", config.display())))
                        }
                        e => anyhow::Error::new(e),
                    })?,
            };
            println!("stopped: {} targets visited", summary.visited.len());
            Ok(())
        }
        Command::Sim(args) => cli_sim::run_sim(args),
        Command::Bench {
            fuzz: true,
            inputs,
            seed,
            ..
        } => fuzz_bench(inputs, seed),
        Command::Bench {
            soak: Some(minutes),
            ..
        } => soak_bench(minutes),
        Command::Bench {
            quick, tiers: true, ..
        } => {
            print!("{}", mavfleet::bench_tiers::run(if quick { 1 } else { 3 }));
            Ok(())
        }
        Command::Bench {
            quick,
            scale: true,
            data,
            seconds,
            only,
            ..
        } => bench_scale(quick, &data, &seconds, &only),
        Command::BenchCase {
            case,
            seconds,
            data,
            default_settings,
            iterations,
            seed,
        } => bench_case(&case, seconds, &data, default_settings, iterations, seed),
        Command::Bench { quick, bridge, .. } => {
            let s = scenario_file::parse(DEMO_SCENARIO, Path::new("configs/paper_6x12.toml"))
                .map_err(|e| InputError(e.to_string()))?;
            let mut shipped = Vec::new();
            for (name, text) in SHIPPED {
                let path = format!("configs/{name}.toml");
                let scenario = scenario_file::parse(text, Path::new(&path))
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
                    let table =
                        rt.block_on(mavfleet::bench_bridge::run(&s, if quick { 1 } else { 3 }));
                    format!("\n{table}")
                });
            }
            bar.finish_and_clear();
            Ok(())
        }
    }
}

fn plan_or_input_error(
    s: &Scenario,
    options: &PlanOptions,
    path: &Path,
) -> anyhow::Result<plan::Plan> {
    input_or_plan_error(plan::plan(s, options), path)
}

/// A progress line on stderr for long work (`plan`, `bench`), drawn only when stderr is a
/// terminal: piped, redirected or JSON runs see nothing of it. `steps` 0 is a spinner.
fn terminal_progress(steps: u64) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let (bar, template) = match steps {
        0 => (
            indicatif::ProgressBar::new_spinner(),
            "{spinner} {msg} {elapsed}",
        ),
        n => (
            indicatif::ProgressBar::new(n),
            "{spinner} [{bar:20}] {pos}/{len} {msg} {elapsed}",
        ),
    };
    // The templates are constants that parse; the default style is only a fallback.
    let style = indicatif::ProgressStyle::with_template(template)
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner())
        .progress_chars("=> ");
    bar.set_style(style);
    bar.enable_steady_tick(std::time::Duration::from_millis(100));
    bar
}

/// Plans with a spinner on a terminal's stderr: the engine, the best J so far and the elapsed
/// time; the line is erased at the end.
fn plan_with_spinner(
    s: &Scenario,
    options: &PlanOptions,
    path: &Path,
) -> anyhow::Result<plan::Plan> {
    let bar = terminal_progress(0);
    if bar.is_hidden() {
        return plan_or_input_error(s, options, path);
    }
    bar.set_message("planning (preparing)");
    let result = plan::plan_with_progress(s, options, &mut |p| {
        let what = match p.best {
            Some(j) => format!(
                "{}: best J {j:.3}, {} iterations",
                p.engine.as_str(),
                p.iterations
            ),
            None => p.engine.as_str().to_owned(),
        };
        bar.set_message(format!("planning ({what})"));
    });
    bar.finish_and_clear();
    input_or_plan_error(result, path)
}

fn input_or_plan_error(
    result: Result<plan::Plan, plan::PlanError>,
    path: &Path,
) -> anyhow::Result<plan::Plan> {
    result.map_err(|e| {
        if e.is_input_error() {
            anyhow::Error::new(InputError(format!("{}: {e}", path.display())))
        } else {
            anyhow::Error::new(e).context(format!("planning {}", path.display()))
        }
    })
}

pub(crate) fn parse_home(s: &str) -> anyhow::Result<mavfleet::geodesy::LatLonAlt> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| InputError(format!("--home {s}: expected LAT,LON,ALT")))?;
    match v[..] {
        [lat, lon, alt]
            if (-90.0..=90.0).contains(&lat)
                && (-180.0..=180.0).contains(&lon)
                && alt.is_finite() =>
        {
            Ok(mavfleet::geodesy::LatLonAlt::new(lat, lon, alt))
        }
        _ => Err(InputError(format!(
            "--home {s}: expected LAT,LON,ALT with a valid latitude and longitude"
        ))
        .into()),
    }
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// The demo's scenario, options and name: the embedded 6x12 scaled around the SITL home, or a
/// scenario file flown at scale 1 around its own origin.
fn demo_scenario(
    file: Option<&Path>,
    qgc_plan: Option<&Path>,
) -> anyhow::Result<(Scenario, mavfleet::demo::DemoOptions, String)> {
    let mut opts = mavfleet::demo::DemoOptions::default();
    let Some(file) = file else {
        let name = "configs/paper_6x12.toml (embedded)";
        let s = scenario_file::parse(DEMO_SCENARIO, Path::new(name))
            .map_err(|e| InputError(e.to_string()))?;
        return Ok((s, opts, name.to_owned()));
    };
    let placed =
        scenario_file::load_placed(file, qgc_plan).map_err(|e| InputError(e.to_string()))?;
    for note in &placed.document.notes {
        eprintln!("note: {note}");
    }
    opts.scale = 1.0;
    if let Some(f) = &placed.frame {
        opts.origin = f.origin();
    }
    let first = placed.scenario.vehicles.first().map(|v| v.id.clone());
    opts.lose = first.map(|id| (id, 3));
    Ok((placed.scenario, opts, file.display().to_string()))
}
