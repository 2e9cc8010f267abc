//! The `mavfleet` command line: thin glue from arguments and files to the library.
//! The only place (with the other binaries) that uses anyhow and chooses exit codes:
//! 0 success, 2 CLI misuse or a bad scenario (including an infeasible one), 1 anything else.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};

use mavfleet::io::report;
use mavfleet::io::scenario_file::{self, Placed, Source};
use mavfleet::io::{geojson, plan_json, svg};
use mavfleet::plan::{self, CostMethod, Method, PlanOptions};
use mavfleet::scenario::Scenario;

mod cli;
use cli::bench::bench_case;
use cli::bridge::{start_live, start_tlog, write_qgc_dir};

/// The embedded default scenario (the paper-shaped 6 vehicle / 12 waypoint case).
const DEMO_SCENARIO: &str = include_str!("../configs/paper_6x12.toml");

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
    Plan(PlanArgs),
    /// The whole system: the bridge flies the embedded 6x12 scenario with six simulated
    /// vehicles over loopback UDP, loses one mid-mission, replans, and draws the flown tracks.
    Demo(DemoArgs),
    /// Run the bridge on a fleet file until Ctrl-C.
    Bridge(cli::bridge::BridgeArgs),
    /// Run simulated MAVLink vehicles, each on its own UDP socket, until Ctrl-C.
    Sim(cli::sim::SimArgs),
    /// Run the planner benchmarks and print their tables.
    Bench(cli::bench::BenchArgs),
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

// The arguments of `mavfleet plan` (a plain comment: a doc comment would replace the
// subcommand's help text).
#[derive(clap::Args)]
struct PlanArgs {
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
}

// The arguments of `mavfleet demo`.
#[derive(clap::Args)]
struct DemoArgs {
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
        Command::Plan(args) => plan_command(args),
        Command::Demo(args) => demo_command(args),
        Command::Bridge(args) => cli::bridge::bridge_command(args),
        Command::Sim(args) => cli::sim::run_sim(args),
        Command::Bench(args) => cli::bench::bench_command(args),
        Command::BenchCase {
            case,
            seconds,
            data,
            default_settings,
            iterations,
            seed,
        } => bench_case(&case, seconds, &data, default_settings, iterations, seed),
    }
}

/// `mavfleet plan`: plans the file (with the flags' overrides), prints the summary and writes
/// the requested outputs.
fn plan_command(args: PlanArgs) -> anyhow::Result<()> {
    let source = Source::file(&args.scenario).with_qgc_plan(args.qgc_plan.as_deref());
    let placed = scenario_file::place::<Placed>(source).map_err(|e| InputError(e.to_string()))?;
    print_notes(&placed.document);
    if args.qgc.is_some() && placed.frame.is_none() {
        return Err(InputError(format!(
            "--qgc: {} is in local metres without an [origin]; QGroundControl plans need \
             geodetic positions (add [origin] or use coordinates = \"wgs84\")",
            args.scenario.display()
        ))
        .into());
    }
    let s = with_planner_flags(placed.scenario.clone(), &args)?;
    let options = PlanOptions {
        method: s.planner.method,
        costs: match args.costs {
            CostsArg::Dp => CostMethod::Dp,
            CostsArg::Brute => CostMethod::Brute,
        },
    };
    let p = plan_with_spinner(&s, &options, &args.scenario)?;
    print!("{}", report::summary(&s, &p));
    write_plan_outputs(&args, &placed, &s, &p)
}

/// The scenario with `--seed`, `--time-limit` and `--method` replacing the file's settings.
fn with_planner_flags(mut s: Scenario, args: &PlanArgs) -> anyhow::Result<Scenario> {
    if let Some(seed) = args.seed {
        s.planner.seed = seed;
    }
    if let Some(t) = args.time_limit {
        if !(t.is_finite() && t > 0.0) {
            return Err(InputError(format!(
                "--time-limit {t}: must be a finite number of seconds > 0"
            ))
            .into());
        }
        s.planner.time_limit_s = t;
    }
    if let Some(m) = args.method {
        s.planner.method = m.method();
    }
    Ok(s)
}

/// `plan --json`, `--svg`, `--geojson` and `--qgc`, in that order.
fn write_plan_outputs(
    args: &PlanArgs,
    placed: &Placed,
    s: &Scenario,
    p: &plan::Plan,
) -> anyhow::Result<()> {
    if let Some(out) = &args.json {
        write(out, &plan_json::to_json(s, p))?;
    }
    if let Some(out) = &args.svg {
        write(out, &svg::render(s, p, &plan::obstacles(s)))?;
    }
    if let Some(out) = &args.geojson {
        write(out, &geojson::plan_features(s, p, placed.frame.as_ref()))?;
    }
    if let (Some(dir), Some(frame)) = (&args.qgc, placed.frame.as_ref()) {
        write_qgc_dir(dir, &placed.document, s, p, frame)?;
    }
    Ok(())
}

/// The notes an import left (what it held that is not used), on stderr.
fn print_notes(document: &mavfleet::fleet::Document) {
    for note in &document.notes {
        eprintln!("note: {note}");
    }
}

/// `mavfleet demo`: plans offline (MILP against greedy), flies the plan with simulated
/// vehicles, prints the events and draws the flown tracks. Exit 1 when a target was left.
fn demo_command(args: DemoArgs) -> anyhow::Result<()> {
    let rt = tokio::runtime::Runtime::new().context("starting the async runtime")?;
    let (s, mut opts, name) = demo_scenario(args.scenario.as_deref(), args.qgc_plan.as_deref())?;
    if let Some(id) = args.lose {
        if !s.vehicles.iter().any(|v| v.id == id) {
            return Err(InputError(format!("--lose {id}: no such vehicle in {name}")).into());
        }
        opts.lose = Some((id, 3));
    }
    let linger = args.linger;
    if !(linger.is_finite() && linger >= 0.0) {
        return Err(InputError(format!("--linger {linger}: must be seconds >= 0")).into());
    }
    {
        let _inside = rt.enter();
        opts.tlog = start_tlog(args.tlog.as_deref())?;
    }
    if let Some(addr) = args.http {
        opts.live = Some(rt.block_on(start_live(addr))?);
    }
    print_offline_plans(&s, &name)?;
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
        .block_on(mavfleet::bench::demo::run(&s, opts))
        .context("running the demo")?;
    print_and_write_events(&report.events, args.events.as_deref())?;
    let title = write_demo_tracks(&report, &args.svg)?;
    println!("\n{title}\nwrote {}", args.svg.display());
    if args.http.is_some() {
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

/// The demo's opening line: the exact plan's objective against greedy's.
fn print_offline_plans(s: &Scenario, name: &str) -> anyhow::Result<()> {
    let path = Path::new(name);
    let milp = plan_or_input_error(
        s,
        &PlanOptions {
            method: Method::Exact,
            costs: CostMethod::Dp,
        },
        path,
    )?;
    let greedy = plan_or_input_error(
        s,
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
    Ok(())
}

/// Each event's summary line on stdout, and (`--events FILE`) all of them as JSON lines.
fn print_and_write_events(
    events: &[mavfleet::bridge::events::Event],
    file: Option<&Path>,
) -> anyhow::Result<()> {
    for e in events {
        println!("{}", e);
    }
    if let Some(file) = file {
        let lines: Vec<String> = events
            .iter()
            .map(mavfleet::io::events::to_json_line)
            .collect();
        write(file, &(lines.join("\n") + "\n"))?;
    }
    Ok(())
}

/// Draws the flown tracks and the visited targets into `out`; returns the drawing's title.
fn write_demo_tracks(
    report: &mavfleet::bench::demo::DemoReport,
    out: &Path,
) -> anyhow::Result<String> {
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
        out,
        &svg::render_tracks(
            &report.scenario,
            &report.tracks,
            report.lost.as_ref(),
            &visited,
            &title,
        ),
    )?;
    Ok(title)
}

fn plan_or_input_error(
    s: &Scenario,
    options: &PlanOptions,
    path: &Path,
) -> anyhow::Result<plan::Plan> {
    input_or_plan_error(plan::plan(s, plan::Request::new(*options)), path)
}

/// A progress line on stderr for long work (`plan`, `bench`), drawn only when stderr is a
/// terminal: piped, redirected or JSON runs see nothing of it. `steps` 0 is a spinner.
pub(crate) fn terminal_progress(steps: u64) -> indicatif::ProgressBar {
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
    let mut show = |p: &plan::Progress| {
        let what = match p.best {
            Some(j) => format!(
                "{}: best J {j:.3}, {} iterations",
                p.engine.as_str(),
                p.iterations
            ),
            None => p.engine.as_str().to_owned(),
        };
        bar.set_message(format!("planning ({what})"));
    };
    let result = plan::plan(s, plan::Request::new(*options).progress(&mut show));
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
) -> anyhow::Result<(Scenario, mavfleet::bench::demo::DemoOptions, String)> {
    let mut opts = mavfleet::bench::demo::DemoOptions::default();
    let Some(file) = file else {
        let name = "configs/paper_6x12.toml (embedded)";
        let s = scenario_file::place::<Placed>(Source::text(DEMO_SCENARIO, Path::new(name)))
            .map(|p| p.scenario)
            .map_err(|e| InputError(e.to_string()))?;
        return Ok((s, opts, name.to_owned()));
    };
    let placed = scenario_file::place::<Placed>(Source::file(file).with_qgc_plan(qgc_plan))
        .map_err(|e| InputError(e.to_string()))?;
    print_notes(&placed.document);
    opts.scale = 1.0;
    if let Some(f) = &placed.frame {
        opts.origin = f.origin();
    }
    let first = placed.scenario.vehicles.first().map(|v| v.id.clone());
    opts.lose = first.map(|id| (id, 3));
    Ok((placed.scenario, opts, file.display().to_string()))
}
