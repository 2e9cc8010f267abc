//! The JSON the scale benchmark exchanges with its processes: the routing problem sent to the
//! OR-Tools peer (`scripts/ortools_peer.py`) and its answer, and the result line a
//! `mavfleet bench-case` child prints for its parent.

use serde::{Deserialize, Serialize};

use crate::bench_scale::{MavfleetRun, PeerProblem, PeerRun};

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
