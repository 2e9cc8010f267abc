//! The `[planner]` table: its document type and its validation into [`PlannerConfig`], with
//! the defaults of `defaults.rs`.

use serde::Deserialize;

use super::defaults::{
    DEFAULT_ARC_STEP_DEG, DEFAULT_DECONFLICT, DEFAULT_EVERY_VEHICLE_USED, DEFAULT_MARGIN,
    DEFAULT_MAX_COLUMNS, DEFAULT_METHOD, DEFAULT_MIP_GAP, DEFAULT_POLISH, DEFAULT_POOL_SIZE,
    DEFAULT_REPLAN_CANDIDATES, DEFAULT_REPLAN_TOLERANCE, DEFAULT_RETURN_TO_START, DEFAULT_SEED,
    DEFAULT_STALL_ITERATIONS, DEFAULT_TIME_LIMIT_S, DEFAULT_TRAJECTORIES, DEFAULT_WAIT,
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

/// The `[planner]` table with its defaults; the first invalid key (in the order below) is the
/// error.
pub(super) fn planner_config(p: PlannerDoc) -> Result<PlannerConfig, (&'static str, String)> {
    let n_max = match p.n_max {
        None => None,
        Some(n) if n >= 1 => Some(n as usize),
        Some(n) => return Err(("n_max", format!("must be at least 1, got {n}"))),
    };
    Ok(PlannerConfig {
        alpha: finite_nonneg("alpha", p.alpha)?,
        n_max,
        t_max: p.t_max.map(|t| positive("t_max", t)).transpose()?,
        margin: finite_nonneg("margin", p.margin.unwrap_or(DEFAULT_MARGIN))?,
        every_vehicle_used: p.every_vehicle_used.unwrap_or(DEFAULT_EVERY_VEHICLE_USED),
        return_to_start: p.return_to_start.unwrap_or(DEFAULT_RETURN_TO_START),
        mip_gap: finite_nonneg("mip_gap", p.mip_gap.unwrap_or(DEFAULT_MIP_GAP))?,
        time_limit_s: positive(
            "time_limit_s",
            p.time_limit_s.unwrap_or(DEFAULT_TIME_LIMIT_S),
        )?,
        arc_step_deg: match p.arc_step_deg.unwrap_or(DEFAULT_ARC_STEP_DEG) {
            a if a.is_finite() && a > 0.0 && a <= 90.0 => a,
            a => return Err(("arc_step_deg", format!("must be in (0, 90], got {a}"))),
        },
        wait: match p.wait.as_deref().unwrap_or(DEFAULT_WAIT) {
            "loiter" => WaitMode::Loiter,
            "start_delay" => WaitMode::StartDelay,
            other => {
                return Err((
                    "wait",
                    format!("must be \"loiter\" or \"start_delay\", got \"{other}\""),
                ))
            }
        },
        detail: detail_config(&p)?,
        method: {
            let name = p.method.as_deref().unwrap_or(DEFAULT_METHOD);
            parse_method(name).ok_or_else(|| {
                (
                    "method",
                    format!("must be auto, exact, lns or greedy, got \"{name}\""),
                )
            })?
        },
        max_columns: count("max_columns", p.max_columns, DEFAULT_MAX_COLUMNS as i64, 1)? as usize,
        seed: count("seed", p.seed, DEFAULT_SEED as i64, 0)? as u64,
        search: search_config(&p)?,
    })
}

/// The detailed stage's keys (`trajectories`, `dt`, `separation`, `deconflict`,
/// `altitude_step`, `replan_tolerance`, `replan_candidates`): none when it is off.
fn detail_config(p: &PlannerDoc) -> Result<Option<DetailConfig>, (&'static str, String)> {
    if !p.trajectories.unwrap_or(DEFAULT_TRAJECTORIES) {
        return Ok(None);
    }
    Ok(Some(DetailConfig {
        dt: p.dt.map(|d| positive("dt", d)).transpose()?,
        separation: p
            .separation
            .map(|d| positive("separation", d))
            .transpose()?,
        deconfliction: match p.deconflict.as_deref().unwrap_or(DEFAULT_DECONFLICT) {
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
        replan_candidates: match p
            .replan_candidates
            .unwrap_or(DEFAULT_REPLAN_CANDIDATES as i64)
        {
            n if (1..=50).contains(&n) => n as usize,
            n => return Err(("replan_candidates", format!("must be 1..50, got {n}"))),
        },
    }))
}

/// The large-scale search's keys (`iterations`, `stall_iterations`, `pool_size`, `polish`).
fn search_config(p: &PlannerDoc) -> Result<SearchConfig, (&'static str, String)> {
    Ok(SearchConfig {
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
        polish: p.polish.unwrap_or(DEFAULT_POLISH),
    })
}

/// A number that is finite and at least 0.
fn finite_nonneg(key: &'static str, x: f64) -> Result<f64, (&'static str, String)> {
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err((key, format!("must be a finite number >= 0, got {x}")))
    }
}

/// A number that is finite and above 0.
fn positive(key: &'static str, x: f64) -> Result<f64, (&'static str, String)> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err((key, format!("must be a finite number > 0, got {x}")))
    }
}

/// A method name as the file and the command line write it (`milp` is the old name of
/// `exact`, still accepted).
fn parse_method(name: &str) -> Option<Method> {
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
