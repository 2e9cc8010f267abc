//! The `mavfleet` command line: thin glue from arguments and files to the library.
//! The only place (with the other binaries) that uses anyhow and chooses exit codes:
//! 0 success, 2 CLI misuse or a bad scenario (including an infeasible one), 1 anything else.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};

use mavfleet::io::{plan_json, scenario_file, svg};
use mavfleet::plan::{self, CostMethod, Method, PlanOptions};
use mavfleet::report;
use mavfleet::scenario::Scenario;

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
    Plan {
        scenario: PathBuf,
        #[arg(long, value_enum, default_value_t = MethodArg::Milp)]
        method: MethodArg,
        #[arg(long, value_enum, default_value_t = CostsArg::Dp)]
        costs: CostsArg,
        /// Write the plan as JSON.
        #[arg(long, value_name = "OUT.json")]
        json: Option<PathBuf>,
        /// Draw the plan as SVG.
        #[arg(long, value_name = "OUT.svg")]
        svg: Option<PathBuf>,
    },
    /// Plan the embedded 6x12 scenario with the MILP and the greedy baseline, and draw it.
    Demo {
        #[arg(long, value_name = "OUT.svg", default_value = "demo.svg")]
        svg: PathBuf,
    },
    /// Run the planner benchmarks and print their tables.
    Bench {
        /// Fewer repetitions and smaller instances.
        #[arg(long)]
        quick: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    Milp,
    Greedy,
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
            json,
            svg,
        } => {
            let s = scenario_file::load(&scenario).map_err(|e| InputError(e.to_string()))?;
            let options = PlanOptions {
                method: match method {
                    MethodArg::Milp => Method::Milp,
                    MethodArg::Greedy => Method::Greedy,
                },
                costs: match costs {
                    CostsArg::Dp => CostMethod::Dp,
                    CostsArg::Brute => CostMethod::Brute,
                },
            };
            let p = plan_or_input_error(&s, &options, &scenario)?;
            print!("{}", report::summary(&s, &p));
            if let Some(out) = json {
                write(&out, &plan_json::to_json(&s, &p))?;
            }
            if let Some(out) = svg {
                write(&out, &svg::render(&s, &p, &plan::obstacles(&s)))?;
            }
            Ok(())
        }
        Command::Demo { svg: out } => {
            let path = Path::new("configs/paper_6x12.toml (embedded)");
            let s =
                scenario_file::parse(DEMO_SCENARIO, path).map_err(|e| InputError(e.to_string()))?;
            let milp = plan_or_input_error(
                &s,
                &PlanOptions {
                    method: Method::Milp,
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
                "MILP allocation ({} vehicles, {} waypoints, {} zones):",
                s.vehicles.len(),
                s.waypoints.len(),
                s.zones.len()
            );
            print!("{}", report::summary(&s, &milp));
            println!("\ngreedy baseline:");
            print!("{}", report::summary(&s, &greedy));
            println!(
                "\nMILP J {:.3} vs greedy J {:.3}: greedy is {:.1}% worse",
                milp.objective,
                greedy.objective,
                100.0 * (greedy.objective - milp.objective) / milp.objective
            );
            write(&out, &svg::render(&s, &milp, &plan::obstacles(&s)))?;
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Bench { quick } => {
            let s = scenario_file::parse(DEMO_SCENARIO, Path::new("configs/paper_6x12.toml"))
                .map_err(|e| InputError(e.to_string()))?;
            print!("{}", mavfleet::bench::run(&s, quick));
            Ok(())
        }
    }
}

fn plan_or_input_error(
    s: &Scenario,
    options: &PlanOptions,
    path: &Path,
) -> anyhow::Result<plan::Plan> {
    plan::plan(s, options).map_err(|e| {
        if e.is_input_error() {
            anyhow::Error::new(InputError(format!("{}: {e}", path.display())))
        } else {
            anyhow::Error::new(e).context(format!("planning {}", path.display()))
        }
    })
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}
