//! The scenario TOML format (a contract other tools rely on) and its validation into a
//! [`Scenario`]. Every error names the file, the entry and the reason.
//!
//! Defaults: `n_max` = all waypoints, no `t_max`, `margin` = 0, `every_vehicle_used` = false,
//! `return_to_start` = false, `mip_gap` = 1e-6, `time_limit_s` = 30, `arc_step_deg` = 15.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::geometry::{Point, Polygon};
use crate::scenario::{PlannerConfig, Scenario, Vehicle, Waypoint, Zone};

/// Default relative MIP gap: small enough that "optimal" means optimal for our sizes.
pub const DEFAULT_MIP_GAP: f64 = 1e-6;
/// Default wall-clock limit of one MILP solve.
pub const DEFAULT_TIME_LIMIT_S: f64 = 30.0;
/// Default chord angle for rounded corners of inflated zones.
pub const DEFAULT_ARC_STEP_DEG: f64 = 15.0;

/// A scenario file that cannot be used, with where and why.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Syntax { path: PathBuf, message: String },
    #[error("{path}: {entry}: {reason}")]
    Invalid {
        path: PathBuf,
        entry: String,
        reason: String,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioDoc {
    planner: Option<PlannerDoc>,
    #[serde(default)]
    vehicle: Vec<VehicleDoc>,
    #[serde(default)]
    waypoint: Vec<WaypointDoc>,
    #[serde(default)]
    nfz: Vec<ZoneDoc>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlannerDoc {
    alpha: f64,
    n_max: Option<i64>,
    t_max: Option<f64>,
    margin: Option<f64>,
    every_vehicle_used: Option<bool>,
    return_to_start: Option<bool>,
    mip_gap: Option<f64>,
    time_limit_s: Option<f64>,
    arc_step_deg: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct VehicleDoc {
    id: String,
    start: [f64; 2],
    speed: f64,
    capabilities: Option<Vec<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WaypointDoc {
    id: String,
    pos: [f64; 2],
    #[serde(rename = "type")]
    kind: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ZoneDoc {
    id: String,
    rect: Option<[f64; 4]>,
    polygon: Option<Vec<[f64; 2]>>,
}

/// Reads and validates a scenario file.
pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
        path: path.to_owned(),
        source,
    })?;
    parse(&text, path)
}

/// Parses and validates scenario text; `path` is only used in error messages.
pub fn parse(text: &str, path: &Path) -> Result<Scenario, ScenarioError> {
    let doc: ScenarioDoc = toml::from_str(text).map_err(|e| ScenarioError::Syntax {
        path: path.to_owned(),
        message: e.to_string().trim_end().to_owned(),
    })?;
    let invalid = |entry: String, reason: String| ScenarioError::Invalid {
        path: path.to_owned(),
        entry,
        reason,
    };
    let planner_doc = doc.planner.ok_or_else(|| {
        invalid(
            "[planner]".into(),
            "missing table (it needs at least `alpha`)".into(),
        )
    })?;
    let planner = planner_config(planner_doc)
        .map_err(|(key, reason)| invalid(format!("[planner] {key}"), reason))?;

    if doc.vehicle.is_empty() {
        return Err(invalid(
            "[[vehicle]]".into(),
            "the scenario has no vehicle".into(),
        ));
    }
    let mut seen = HashSet::new();
    let mut vehicles = Vec::new();
    for (i, v) in doc.vehicle.into_iter().enumerate() {
        let entry = format!("vehicle '{}' (entry {})", v.id, i + 1);
        check_id(&v.id, "vehicle", &mut seen).map_err(|r| invalid(entry.clone(), r))?;
        let start = point(v.start)
            .ok_or_else(|| invalid(entry.clone(), "start is not a finite number".into()))?;
        if !(v.speed.is_finite() && v.speed > 0.0) {
            return Err(invalid(
                entry,
                format!("speed must be a positive number, got {}", v.speed),
            ));
        }
        vehicles.push(Vehicle {
            id: v.id,
            start,
            speed: v.speed,
            capabilities: v.capabilities,
        });
    }

    let mut waypoints = Vec::new();
    for (i, w) in doc.waypoint.into_iter().enumerate() {
        let entry = format!("waypoint '{}' (entry {})", w.id, i + 1);
        check_id(&w.id, "waypoint", &mut seen).map_err(|r| invalid(entry.clone(), r))?;
        let pos = point(w.pos)
            .ok_or_else(|| invalid(entry.clone(), "pos is not a finite number".into()))?;
        let wp = Waypoint {
            id: w.id,
            pos,
            kind: w.kind,
        };
        if !vehicles.iter().any(|v| v.can_serve(&wp)) {
            let kind = wp.kind.clone().unwrap_or_default();
            return Err(invalid(
                entry,
                format!("no vehicle has the capability '{kind}'"),
            ));
        }
        waypoints.push(wp);
    }

    let mut zones = Vec::new();
    for (i, z) in doc.nfz.into_iter().enumerate() {
        let entry = format!("nfz '{}' (entry {})", z.id, i + 1);
        check_id(&z.id, "nfz", &mut seen).map_err(|r| invalid(entry.clone(), r))?;
        let polygon = match (z.rect, z.polygon) {
            (Some(r), None) => {
                if r.iter().any(|x| !x.is_finite()) {
                    return Err(invalid(entry, "rect is not a finite number".into()));
                }
                if !(r[0] < r[2] && r[1] < r[3]) {
                    return Err(invalid(
                        entry,
                        format!("rect needs x_min < x_max and y_min < y_max, got {r:?}"),
                    ));
                }
                Polygon::rect(r[0], r[1], r[2], r[3])
            }
            (None, Some(vs)) => {
                Polygon::new(vs.into_iter().map(|[x, y]| Point::new(x, y)).collect())
            }
            _ => {
                return Err(invalid(
                    entry,
                    "give exactly one of `rect` or `polygon`".into(),
                ))
            }
        }
        .map_err(|e| invalid(entry.clone(), e.to_string()))?;
        zones.push(Zone { id: z.id, polygon });
    }

    Ok(Scenario {
        planner,
        vehicles,
        waypoints,
        zones,
    })
}

fn planner_config(p: PlannerDoc) -> Result<PlannerConfig, (&'static str, String)> {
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
    })
}

fn check_id(id: &str, _kind: &str, seen: &mut HashSet<String>) -> Result<(), String> {
    if id.trim().is_empty() {
        return Err("id must not be empty".into());
    }
    if !seen.insert(id.to_owned()) {
        return Err(format!(
            "duplicate id '{id}' (ids must be unique across vehicles, waypoints and zones)"
        ));
    }
    Ok(())
}

fn point([x, y]: [f64; 2]) -> Option<Point> {
    let p = Point::new(x, y);
    p.is_finite().then_some(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[planner]
alpha = 0.1
[[vehicle]]
id = "uav1"
start = [0.0, 0.0]
speed = 1.0
capabilities = ["strike"]
[[waypoint]]
id = "wp1"
pos = [10.0, 4.0]
type = "strike"
[[nfz]]
id = "z1"
rect = [2.0, 2.0, 4.0, 4.0]
"#;

    fn err(text: &str) -> String {
        parse(text, Path::new("s.toml")).unwrap_err().to_string()
    }

    #[test]
    fn good_file_parses_with_documented_defaults() {
        let s = parse(GOOD, Path::new("s.toml")).unwrap();
        assert_eq!(s.vehicles.len(), 1);
        assert_eq!(s.planner.n_max, None);
        assert_eq!(s.planner.margin, 0.0);
        assert_eq!(s.planner.mip_gap, DEFAULT_MIP_GAP);
        assert_eq!(s.zones[0].polygon.vertices().len(), 4);
    }

    #[test]
    fn errors_name_file_entry_and_reason() {
        let e = err(&GOOD.replace("speed = 1.0", "speed = 0.0"));
        assert!(
            e.contains("s.toml") && e.contains("vehicle 'uav1'") && e.contains("positive"),
            "{e}"
        );
        let e = err(&GOOD.replace("speed = 1.0", "speed = 1.0\ncolour = \"red\""));
        assert!(e.contains("unknown field `colour`"), "{e}");
        let e = err(&GOOD.replace("id = \"wp1\"", "id = \"uav1\""));
        assert!(e.contains("duplicate id 'uav1'"), "{e}");
        let e = err(&GOOD.replace("type = \"strike\"", "type = \"recon\""));
        assert!(e.contains("waypoint 'wp1'") && e.contains("'recon'"), "{e}");
        let e = err(&GOOD.replace(
            "rect = [2.0, 2.0, 4.0, 4.0]",
            "polygon = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]",
        ));
        assert!(e.contains("nfz 'z1'") && e.contains("not simple"), "{e}");
        let e = err(&GOOD.replace("pos = [10.0, 4.0]", "pos = [nan, 4.0]"));
        assert!(e.contains("waypoint 'wp1'") && e.contains("finite"), "{e}");
        let e = err(&GOOD.replace("alpha = 0.1", "alpha = inf"));
        assert!(e.contains("[planner] alpha"), "{e}");
        let e = err(&GOOD.replace("rect = [2.0, 2.0, 4.0, 4.0]", "rect = [4.0, 2.0, 2.0, 4.0]"));
        assert!(e.contains("x_min < x_max"), "{e}");
        let e = err(&GOOD.replace("alpha = 0.1", "alpha = 0.1\nn_max = 0"));
        assert!(e.contains("n_max"), "{e}");
    }
}
