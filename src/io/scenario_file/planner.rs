//! The `[planner]` table: its document type and its validation into [`PlannerConfig`]
//! (defaults in the parent module's doc and constants).

use serde::Deserialize;

use super::{
    DEFAULT_ARC_STEP_DEG, DEFAULT_MAX_COLUMNS, DEFAULT_MIP_GAP, DEFAULT_POOL_SIZE,
    DEFAULT_REPLAN_TOLERANCE, DEFAULT_STALL_ITERATIONS, DEFAULT_TIME_LIMIT_S,
};
use crate::scenario::{Deconfliction, DetailConfig, Method, PlannerConfig, SearchConfig, WaitMode};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PlannerDoc {
    alpha: f64,
    n_max: Option<i64>,
    t_max: Option<f64>,
    margin: Option<f64>,
    every_vehicle_used: Option<bool>,
    return_to_start: Option<bool>,
    mip_gap: Option<f64>,
    time_limit_s: Option<f64>,
    arc_step_deg: Option<f64>,
    wait: Option<String>,
    trajectories: Option<bool>,
    dt: Option<f64>,
    separation: Option<f64>,
    deconflict: Option<String>,
    altitude_step: Option<f64>,
    replan_tolerance: Option<f64>,
    replan_candidates: Option<i64>,
    method: Option<String>,
    max_columns: Option<i64>,
    seed: Option<i64>,
    iterations: Option<i64>,
    stall_iterations: Option<i64>,
    pool_size: Option<i64>,
    polish: Option<bool>,
}

pub(super) fn planner_config(p: PlannerDoc) -> Result<PlannerConfig, (&'static str, String)> {
    let finite_nonneg = |key: &'static str, x: f64| {
        if x.is_finite() && x >= 0.0 {
            Ok(x)
        } else {
            Err((key, format!("must be a finite number >= 0, got {x}")))
        }
    };
    let positive = |key: &'static str, x: f64| {
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err((key, format!("must be a finite number > 0, got {x}")))
        }
    };
    let n_max = match p.n_max {
        None => None,
        Some(n) if n >= 1 => Some(n as usize),
        Some(n) => return Err(("n_max", format!("must be at least 1, got {n}"))),
    };
    Ok(PlannerConfig {
        alpha: finite_nonneg("alpha", p.alpha)?,
        n_max,
        t_max: p.t_max.map(|t| positive("t_max", t)).transpose()?,
        margin: finite_nonneg("margin", p.margin.unwrap_or(0.0))?,
        every_vehicle_used: p.every_vehicle_used.unwrap_or(false),
        return_to_start: p.return_to_start.unwrap_or(false),
        mip_gap: finite_nonneg("mip_gap", p.mip_gap.unwrap_or(DEFAULT_MIP_GAP))?,
        time_limit_s: positive(
            "time_limit_s",
            p.time_limit_s.unwrap_or(DEFAULT_TIME_LIMIT_S),
        )?,
        arc_step_deg: match p.arc_step_deg.unwrap_or(DEFAULT_ARC_STEP_DEG) {
            a if a.is_finite() && a > 0.0 && a <= 90.0 => a,
            a => return Err(("arc_step_deg", format!("must be in (0, 90], got {a}"))),
        },
        wait: match p.wait.as_deref().unwrap_or("loiter") {
            "loiter" => WaitMode::Loiter,
            "start_delay" => WaitMode::StartDelay,
            other => {
                return Err((
                    "wait",
                    format!("must be \"loiter\" or \"start_delay\", got \"{other}\""),
                ))
            }
        },
        detail: if p.trajectories.unwrap_or(true) {
            Some(DetailConfig {
                dt: p.dt.map(|d| positive("dt", d)).transpose()?,
                separation: p
                    .separation
                    .map(|d| positive("separation", d))
                    .transpose()?,
                deconfliction: match p.deconflict.as_deref().unwrap_or("delay") {
                    "delay" => Deconfliction::Delay,
                    "redesign" => Deconfliction::Redesign,
                    "altitude" => Deconfliction::Altitude,
                    "none" => Deconfliction::None,
                    other => {
                        return Err((
                            "deconflict",
                            format!("must be delay, redesign, altitude or none, got \"{other}\""),
                        ))
                    }
                },
                altitude_step: p
                    .altitude_step
                    .map(|d| positive("altitude_step", d))
                    .transpose()?,
                replan_tolerance: finite_nonneg(
                    "replan_tolerance",
                    p.replan_tolerance.unwrap_or(DEFAULT_REPLAN_TOLERANCE),
                )?,
                replan_candidates: match p.replan_candidates.unwrap_or(3) {
                    n if (1..=50).contains(&n) => n as usize,
                    n => return Err(("replan_candidates", format!("must be 1..50, got {n}"))),
                },
            })
        } else {
            None
        },
        method: match p.method.as_deref() {
            None => Method::Auto,
            Some(name) => parse_method(name).ok_or_else(|| {
                (
                    "method",
                    format!("must be auto, exact, lns or greedy, got \"{name}\""),
                )
            })?,
        },
        max_columns: count("max_columns", p.max_columns, DEFAULT_MAX_COLUMNS as i64, 1)? as usize,
        seed: count("seed", p.seed, 0, 0)? as u64,
        search: SearchConfig {
            iterations: p
                .iterations
                .map(|n| count("iterations", Some(n), 1, 1))
                .transpose()?
                .map(|n| n as u64),
            stall_iterations: match count(
                "stall_iterations",
                p.stall_iterations,
                DEFAULT_STALL_ITERATIONS as i64,
                0,
            )? {
                0 => None,
                n => Some(n as u64),
            },
            pool_size: count("pool_size", p.pool_size, DEFAULT_POOL_SIZE as i64, 1)? as usize,
            polish: p.polish.unwrap_or(true),
        },
    })
}

/// A method name as the file and the command line write it (`milp` is the old name of
/// `exact`, still accepted).
pub fn parse_method(name: &str) -> Option<Method> {
    match name {
        "auto" => Some(Method::Auto),
        "exact" | "milp" => Some(Method::Exact),
        "lns" => Some(Method::Lns),
        "greedy" => Some(Method::Greedy),
        _ => None,
    }
}

/// An integer key with its default, at least `min`.
fn count(
    key: &'static str,
    value: Option<i64>,
    default: i64,
    min: i64,
) -> Result<i64, (&'static str, String)> {
    match value.unwrap_or(default) {
        n if n >= min => Ok(n),
        n => Err((key, format!("must be an integer >= {min}, got {n}"))),
    }
}
