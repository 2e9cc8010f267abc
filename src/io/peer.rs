//! The JSON the scale benchmark exchanges with its processes: the routing problem sent to the
//! OR-Tools peer (`scripts/ortools_peer.py`) and its answer, and the result line a
//! `mavfleet bench-case` child prints for its parent.

use serde::{Deserialize, Serialize};

/// The routing problem handed to the OR-Tools peer: lengths between key points (vehicle
/// starts, then waypoints), speeds, who may serve each waypoint, and the limits.
#[derive(Debug, Clone)]
pub struct PeerProblem {
    pub length: Vec<Vec<f64>>,
    pub speeds: Vec<f64>,
    pub waypoints: usize,
    /// Per waypoint, the vehicles that may serve it.
    pub allowed: Vec<Vec<usize>>,
    pub return_to_start: bool,
    pub n_max: Option<usize>,
    pub t_max: Option<f64>,
    pub every_vehicle_used: bool,
    /// Integer cost units per second of travel (OR-Tools' costs are integers).
    pub scale: f64,
    /// OR-Tools minimises span_coefficient * (longest route) + (sum of routes), which is
    /// proportional to J = max + alpha / N_V * sum when span_coefficient = N_V / alpha; with
    /// alpha = 0 it is 100 N_V, so the span dominates and the sum breaks ties.
    pub span_coefficient: u64,
    pub seconds: f64,
}

/// What a mavfleet child reported.
#[derive(Debug, Clone, PartialEq)]
pub struct MavfleetRun {
    pub routes: Vec<Vec<usize>>,
    /// J as the planner reported it (the table re-evaluates the routes).
    pub objective: f64,
    pub engine: String,
    pub status: String,
    pub iterations: Option<u64>,
    pub lower_bound: Option<f64>,
    pub total_ms: f64,
    pub peak_kb: u64,
}

/// What the OR-Tools peer reported (`routes` is `None` when it found no solution).
#[derive(Debug, Clone, PartialEq)]
pub struct PeerRun {
    pub routes: Option<Vec<Vec<usize>>>,
    pub solve_s: f64,
    pub peak_kb: u64,
}

#[derive(Serialize)]
struct ProblemDoc<'a> {
    /// Shortest-path lengths between key points: vehicle starts, then waypoints.
    length: Vec<Vec<Option<f64>>>,
    speeds: &'a [f64],
    waypoints: usize,
    allowed: &'a [Vec<usize>],
    return_to_start: bool,
    n_max: Option<usize>,
    t_max: Option<f64>,
    every_vehicle_used: bool,
    scale: f64,
    span_coefficient: u64,
    seconds: f64,
}

#[derive(Deserialize)]
struct PeerAnswerDoc {
    routes: Option<Vec<Vec<usize>>>,
    solve_s: f64,
    peak_kb: u64,
}

#[derive(Serialize, Deserialize)]
struct RunDoc {
    routes: Vec<Vec<usize>>,
    objective: f64,
    engine: String,
    status: String,
    iterations: Option<u64>,
    lower_bound: Option<f64>,
    total_ms: f64,
    peak_kb: u64,
}

/// The peer's input (unreachable pairs as null).
pub fn problem_json(p: &PeerProblem) -> String {
    let doc = ProblemDoc {
        length: p
            .length
            .iter()
            .map(|row| row.iter().map(|&l| l.is_finite().then_some(l)).collect())
            .collect(),
        speeds: &p.speeds,
        waypoints: p.waypoints,
        allowed: &p.allowed,
        return_to_start: p.return_to_start,
        n_max: p.n_max,
        t_max: p.t_max,
        every_vehicle_used: p.every_vehicle_used,
        scale: p.scale,
        span_coefficient: p.span_coefficient,
        seconds: p.seconds,
    };
    // Plain numbers and lists always serialise.
    serde_json::to_string(&doc).unwrap_or_default()
}

pub fn parse_peer_answer(text: &str) -> Result<PeerRun, String> {
    let d: PeerAnswerDoc =
        serde_json::from_str(text.trim()).map_err(|e| format!("bad peer answer: {e}"))?;
    Ok(PeerRun {
        routes: d.routes,
        solve_s: d.solve_s,
        peak_kb: d.peak_kb,
    })
}

/// A child's result as one JSON line.
pub fn run_json(r: &MavfleetRun) -> String {
    let doc = RunDoc {
        routes: r.routes.clone(),
        objective: r.objective,
        engine: r.engine.clone(),
        status: r.status.clone(),
        iterations: r.iterations,
        lower_bound: r.lower_bound,
        total_ms: r.total_ms,
        peak_kb: r.peak_kb,
    };
    serde_json::to_string(&doc).unwrap_or_default()
}

pub fn parse_run(text: &str) -> Result<MavfleetRun, String> {
    let line = text.lines().last().unwrap_or_default();
    let d: RunDoc = serde_json::from_str(line).map_err(|e| format!("bad child result: {e}"))?;
    Ok(MavfleetRun {
        routes: d.routes,
        objective: d.objective,
        engine: d.engine,
        status: d.status,
        iterations: d.iterations,
        lower_bound: d.lower_bound,
        total_ms: d.total_ms,
        peak_kb: d.peak_kb,
    })
}

/// Peak resident memory (kB) from the text of /proc/self/status (VmHWM).
pub fn peak_kb(status: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_round_trip_and_peaks_parse() {
        let r = MavfleetRun {
            routes: vec![vec![1, 0], vec![]],
            objective: 3.5,
            engine: "lns".into(),
            status: "heuristic".into(),
            iterations: Some(7),
            lower_bound: Some(1.5),
            total_ms: 12.0,
            peak_kb: 4096,
        };
        assert_eq!(parse_run(&format!("noise\n{}", run_json(&r))).unwrap(), r);
        assert_eq!(
            peak_kb("Name:\tx\nVmHWM:\t  123456 kB\nVmRSS: 1 kB\n"),
            Some(123456)
        );
        let a = parse_peer_answer(r#"{"routes": [[0], [1, 2]], "solve_s": 1.0, "peak_kb": 9}"#)
            .unwrap();
        assert_eq!(a.routes, Some(vec![vec![0], vec![1, 2]]));
    }
}
