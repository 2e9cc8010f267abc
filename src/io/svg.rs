//! A picture of a plan like the paper's figures: zones (and their clearance outline), vehicles
//! as circles, waypoints as crosses by type, each vehicle's path in its own colour, a legend
//! with capabilities, and the mission time. With a detailed stage: each trajectory (dashed),
//! timing constraints as purple arrows with their gaps, start delays and waits in the legend,
//! conflicts as red (left) or orange (resolved) circles of the separation's size, and an
//! animation that replays the timed trajectories in ten seconds (SMIL, any browser).
//! Hand-written SVG: no drawing dependency.

use std::fmt::Write;

use crate::geometry::{ObstacleSet, Point};
use crate::plan::detail::{DetailReport, Timeline};
use crate::plan::Plan;
use crate::scenario::{Scenario, TimingFirst};

const PALETTE: [&str; 10] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2",
    "#7f7f7f", "#bcbd22",
];
const TYPE_COLOURS: [&str; 6] = [
    "#000000", "#b8860b", "#008b8b", "#8b008b", "#556b2f", "#a52a2a",
];

/// The drawing area: fits `points` into `width` pixels (north up) below a 40 px title band.
struct Canvas {
    lo: Point,
    hi: Point,
    pad: f64,
    scale: f64,
    span: f64,
}

impl Canvas {
    /// `points` is never empty: every scenario has at least one vehicle start.
    fn fit(points: &[Point], width: f64) -> Self {
        let first = points.first().copied().unwrap_or(Point::new(0.0, 0.0));
        let (mut lo, mut hi) = (first, first);
        for p in points {
            lo = Point::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Point::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        let span = (hi.x - lo.x).max(hi.y - lo.y).max(1e-9);
        let pad = 0.06 * span;
        let scale = width / (hi.x - lo.x + 2.0 * pad).max(span * 0.2);
        Self {
            lo,
            hi,
            pad,
            scale,
            span,
        }
    }

    fn height(&self) -> f64 {
        (self.hi.y - self.lo.y + 2.0 * self.pad) * self.scale + 40.0
    }

    fn tx(&self, p: Point) -> (f64, f64) {
        (
            (p.x - self.lo.x + self.pad) * self.scale,
            (self.hi.y + self.pad - p.y) * self.scale + 40.0,
        )
    }

    /// An SVG points list for a polyline or polygon.
    fn points(&self, ps: &[Point]) -> String {
        ps.iter()
            .map(|&p| self.tx(p))
            .map(|(x, y)| format!("{x:.1},{y:.1}"))
            .collect::<Vec<_>>()
            .join(" ")
    }
}

/// Renders `plan` of `scenario` as an SVG document.
pub fn render(scenario: &Scenario, plan: &Plan, obstacles: &ObstacleSet) -> String {
    let mut pts: Vec<Point> = scenario.vehicles.iter().map(|v| v.start).collect();
    pts.extend(scenario.waypoints.iter().map(|w| w.pos));
    pts.extend(
        obstacles
            .pieces()
            .flat_map(|p| p.vertices().iter().copied()),
    );
    pts.extend(plan.vehicles.iter().flat_map(|v| v.path.iter().copied()));
    let (w_px, legend_px) = (720.0, 260.0);
    let canvas = Canvas::fit(&pts, w_px);

    let mut s = String::new();
    plan_header(&mut s, plan, w_px + legend_px, canvas.height().max(300.0));
    zone_layer(&mut s, &canvas, scenario, obstacles);
    for (i, vp) in plan.vehicles.iter().enumerate() {
        if vp.path.len() < 2 {
            continue;
        }
        let d = canvas.points(&vp.path);
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="2"/>"#,
            d,
            PALETTE[i % PALETTE.len()]
        );
    }
    if let Some(d) = &plan.detail {
        detail_layers(&mut s, &canvas, d);
    }
    timing_arrows(&mut s, &canvas, scenario);
    let kinds = kinds(scenario);
    markers(&mut s, &canvas, scenario, &kinds);
    let lx = w_px + 10.0;
    let ly = vehicle_legend(&mut s, lx, scenario, plan);
    type_legend(&mut s, lx, ly + 28.0, scenario, &kinds);
    s.push_str("</svg>\n");
    s
}

/// The document's opening: its size, a white background, the title line with the plan's
/// method, status, mission time and objective, and the timing arrows' marker.
fn plan_header(s: &mut String, plan: &Plan, width: f64, height: f64) {
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" font-family="sans-serif" font-size="12">"#,
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let detailed = plan.detail.as_ref().map_or(String::new(), |d| {
        format!("; detailed {:.2}, J = {:.2}", d.mission_time, d.objective)
    });
    let _ = writeln!(
        s,
        r#"<text x="10" y="22" font-size="15">{} plan ({}): mission time {:.2}, J = {:.2}{detailed}</text>"#,
        plan.method.as_str(),
        plan.status.as_str(),
        plan.mission_time,
        plan.objective
    );
    let _ = writeln!(
        s,
        r##"<defs><marker id="arrow" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="7" markerHeight="7" orient="auto"><path d="M0,0L10,5L0,10z" fill="#7b2cbf"/></marker></defs>"##
    );
}

/// The zones with their names, over their clearance outlines (drawn only with a margin).
fn zone_layer(s: &mut String, canvas: &Canvas, scenario: &Scenario, obstacles: &ObstacleSet) {
    let poly = |s: &mut String, vs: &[Point], style: &str| {
        let d = canvas.points(vs);
        let _ = writeln!(s, r#"<polygon points="{}" {style}/>"#, d);
    };
    if scenario.planner.margin > 0.0 {
        for piece in obstacles.pieces() {
            poly(
                s,
                piece.vertices(),
                r##"fill="#eeeeee" stroke="#999999" stroke-dasharray="4 3""##,
            );
        }
    }
    for z in &scenario.zones {
        poly(
            s,
            z.polygon.vertices(),
            r##"fill="#c8c8c8" stroke="#555555""##,
        );
        let c = centroid(z.polygon.vertices());
        let (x, y) = canvas.tx(c);
        let _ = writeln!(
            s,
            r##"<text x="{x:.1}" y="{y:.1}" text-anchor="middle" fill="#333">{}</text>"##,
            esc(&z.id)
        );
    }
}

/// Waypoints as crosses coloured by type and vehicle starts as circles in their path's
/// colour, each labelled with its id; sized with the drawing (a 60th of its span).
fn markers(s: &mut String, canvas: &Canvas, scenario: &Scenario, kinds: &[String]) {
    let unit = canvas.span / 60.0 * canvas.scale;
    for w in &scenario.waypoints {
        let (x, y) = canvas.tx(w.pos);
        let colour = type_colour(kinds, w.kind.as_deref());
        let r = unit.clamp(4.0, 9.0);
        let _ = writeln!(
            s,
            r#"<path d="M{:.1},{:.1}L{:.1},{:.1}M{:.1},{:.1}L{:.1},{:.1}" stroke="{colour}" stroke-width="2.5"/>"#,
            x - r,
            y - r,
            x + r,
            y + r,
            x - r,
            y + r,
            x + r,
            y - r
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}">{}</text>"#,
            x + r + 2.0,
            y - r,
            esc(&w.id)
        );
    }
    for (i, v) in scenario.vehicles.iter().enumerate() {
        let (x, y) = canvas.tx(v.start);
        let _ = writeln!(
            s,
            r#"<circle cx="{x:.1}" cy="{y:.1}" r="{:.1}" fill="{}" stroke="black"/>"#,
            unit.clamp(5.0, 10.0),
            PALETTE[i % PALETTE.len()]
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}">{}</text>"#,
            x + 11.0,
            y + 14.0,
            esc(&v.id)
        );
    }
}

/// The legend's vehicles from (`lx`, 50): colour, capabilities and finish time, with a line of
/// start delay, waits and the detailed stage's figures where there are any. Returns the last
/// line's y.
fn vehicle_legend(s: &mut String, lx: f64, scenario: &Scenario, plan: &Plan) -> f64 {
    let mut ly = 50.0;
    let _ = writeln!(
        s,
        r#"<text x="{lx}" y="{ly}" font-weight="bold">vehicles (capabilities)</text>"#
    );
    for (i, (v, vp)) in scenario.vehicles.iter().zip(&plan.vehicles).enumerate() {
        ly += 18.0;
        let caps = v
            .capabilities
            .as_ref()
            .map_or("all".to_owned(), |c| c.join(", "));
        let _ = writeln!(
            s,
            r#"<line x1="{lx}" y1="{:.0}" x2="{:.0}" y2="{:.0}" stroke="{}" stroke-width="3"/><text x="{:.0}" y="{ly}">{} ({}) {:.2}</text>"#,
            ly - 4.0,
            lx + 20.0,
            ly - 4.0,
            PALETTE[i % PALETTE.len()],
            lx + 26.0,
            esc(&v.id),
            esc(&caps),
            vp.finish_time
        );
        let d = plan.detail.as_ref().and_then(|d| d.vehicles[i].as_ref());
        let (delay, waits) = match d {
            Some(d) => (d.start_delay, d.loiter.iter().sum::<f64>()),
            None => (vp.start_delay, vp.loiter.iter().sum::<f64>()),
        };
        let mut notes = Vec::new();
        if delay > 0.0 {
            notes.push(format!("start +{delay:.2}"));
        }
        if waits > 0.0 {
            notes.push(format!("waits {waits:.2}"));
        }
        if let Some(d) = d {
            notes.push(format!("detailed {:.2}", d.finish_time));
            if d.altitude_offset > 0.0 {
                notes.push(format!("+{:.0} m", d.altitude_offset));
            }
        }
        if !notes.is_empty() {
            ly += 15.0;
            let _ = writeln!(
                s,
                r##"<text x="{:.0}" y="{ly}" font-size="11" fill="#444">{}</text>"##,
                lx + 26.0,
                esc(&notes.join(", "))
            );
        }
    }
    ly
}

/// The legend's waypoint types from (`lx`, `ly`), with "any" for untyped waypoints.
fn type_legend(s: &mut String, lx: f64, mut ly: f64, scenario: &Scenario, kinds: &[String]) {
    let _ = writeln!(
        s,
        r#"<text x="{lx}" y="{ly}" font-weight="bold">waypoint types</text>"#
    );
    let mut all = kinds.to_vec();
    if scenario.waypoints.iter().any(|w| w.kind.is_none()) {
        all.push(String::new());
    }
    for k in &all {
        ly += 18.0;
        let name = if k.is_empty() {
            "any".to_owned()
        } else {
            k.clone()
        };
        let colour = type_colour(kinds, (!k.is_empty()).then_some(k.as_str()));
        let _ = writeln!(
            s,
            r#"<text x="{lx}" y="{ly}" fill="{colour}" font-weight="bold">×</text><text x="{:.0}" y="{ly}">{}</text>"#,
            lx + 16.0,
            esc(&name)
        );
    }
}

/// Trajectories (dashed), conflicts, and the replay animation.
fn detail_layers(s: &mut String, canvas: &Canvas, d: &DetailReport) {
    for (i, vd) in d.vehicles.iter().enumerate() {
        let Some(vd) = vd else { continue };
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="1.2" stroke-dasharray="5 3" opacity="0.8"/>"#,
            canvas.points(&vd.trajectory.positions),
            PALETTE[i % PALETTE.len()]
        );
    }
    let r = d.separation.unwrap_or(0.0) / 2.0 * canvas.scale;
    for (conflicts, colour, what) in [
        (&d.conflicts_found, "#ff9f1c", "resolved"),
        (&d.conflicts, "#d00000", "conflict"),
    ] {
        // A conflict left unresolved is drawn once, in red.
        let shown = conflicts
            .iter()
            .filter(|c| what == "conflict" || !d.conflicts.contains(c));
        for c in shown {
            let (x, y) = canvas.tx(c.position);
            let _ = writeln!(
                s,
                r#"<circle cx="{x:.1}" cy="{y:.1}" r="{:.1}" fill="none" stroke="{colour}" stroke-width="2"/><text x="{:.1}" y="{:.1}" fill="{colour}" font-size="11">{what} t {:.1}..{:.1}</text>"#,
                r.max(4.0),
                x + r.max(4.0) + 2.0,
                y,
                c.from,
                c.until
            );
        }
    }
    // Replay: one dot per vehicle, sampled uniformly in mission time so a linear animation
    // keeps the timing (delays and waits included).
    let end = d.mission_time.max(1e-9);
    const FRAMES: usize = 200;
    for (i, vd) in d.vehicles.iter().enumerate() {
        let Some(vd) = vd else { continue };
        let line = Timeline::of(vd);
        let values: Vec<String> = (0..=FRAMES)
            .map(|k| {
                let (x, y) = canvas.tx(line.at(end * k as f64 / FRAMES as f64));
                format!("{x:.1},{y:.1}")
            })
            .collect();
        let _ = writeln!(
            s,
            r#"<circle r="5" fill="{}" stroke="white" opacity="0"><set attributeName="opacity" to="1" begin="0s"/><animateMotion dur="10s" repeatCount="indefinite" calcMode="linear" values="{}"/></circle>"#,
            PALETTE[i % PALETTE.len()],
            values.join(";")
        );
    }
}

/// Each "first before then" constraint as an arrow from first to then, labelled with its gap.
fn timing_arrows(s: &mut String, canvas: &Canvas, scenario: &Scenario) {
    let pos = |id: &str| {
        scenario
            .waypoints
            .iter()
            .find(|w| w.id == id)
            .map(|w| w.pos)
    };
    for t in &scenario.timing {
        let (TimingFirst::Waypoint(first), Some(b)) = (&t.first, pos(&t.then)) else {
            continue;
        };
        let Some(a) = pos(first) else { continue };
        let ((x1, y1), (x2, y2)) = (canvas.tx(a), canvas.tx(b));
        let label = match t.max_gap {
            Some(m) => format!("{:.1}..{m:.1} before", t.gap),
            None => format!("≥ {:.1} before", t.gap),
        };
        let _ = writeln!(
            s,
            r##"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke="#7b2cbf" stroke-width="1.5" stroke-dasharray="2 3" marker-end="url(#arrow)"/><text x="{:.1}" y="{:.1}" fill="#7b2cbf" font-size="11">{}</text>"##,
            (x1 + x2) / 2.0 + 4.0,
            (y1 + y2) / 2.0 - 4.0,
            esc(&label)
        );
    }
}

fn kinds(scenario: &Scenario) -> Vec<String> {
    let mut k: Vec<String> = scenario
        .waypoints
        .iter()
        .filter_map(|w| w.kind.clone())
        .collect();
    k.sort();
    k.dedup();
    k
}

fn type_colour(kinds: &[String], kind: Option<&str>) -> &'static str {
    match kind {
        None => TYPE_COLOURS[0],
        Some(k) => {
            let i = kinds.iter().position(|x| x == k).unwrap_or(0);
            TYPE_COLOURS[1 + i % (TYPE_COLOURS.len() - 1)]
        }
    }
}

fn centroid(vs: &[Point]) -> Point {
    let n = vs.len() as f64;
    Point::new(
        vs.iter().map(|p| p.x).sum::<f64>() / n,
        vs.iter().map(|p| p.y).sum::<f64>() / n,
    )
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Each target as a cross, labelled with who reached it (or "not reached").
fn draw_reached_targets(
    s: &mut String,
    canvas: &Canvas,
    scenario: &Scenario,
    visited: &[(String, String)],
) {
    for w in &scenario.waypoints {
        let (x, y) = canvas.tx(w.pos);
        let by = visited
            .iter()
            .find(|(t, _)| t == &w.id)
            .map_or("not reached", |(_, v)| v.as_str());
        let _ = writeln!(
            s,
            r#"<path d="M{:.1},{:.1}L{:.1},{:.1}M{:.1},{:.1}L{:.1},{:.1}" stroke="black" stroke-width="2.5"/>"#,
            x - 6.0,
            y - 6.0,
            x + 6.0,
            y + 6.0,
            x - 6.0,
            y + 6.0,
            x + 6.0,
            y - 6.0
        );
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}">{} ({})</text>"#,
            x + 8.0,
            y - 6.0,
            esc(&w.id),
            esc(by)
        );
    }
}

/// The demo's picture: zones, each vehicle's flown track in its colour, targets (with the
/// vehicle that reached them), and where the lost vehicle went silent.
pub fn render_tracks(
    scenario: &Scenario,
    tracks: &[(String, Vec<Point>)],
    lost: Option<&(String, Point)>,
    visited: &[(String, String)],
    title: &str,
) -> String {
    let mut pts: Vec<Point> = scenario.vehicles.iter().map(|v| v.start).collect();
    pts.extend(scenario.waypoints.iter().map(|w| w.pos));
    pts.extend(
        scenario
            .zones
            .iter()
            .flat_map(|z| z.polygon.vertices().iter().copied()),
    );
    pts.extend(tracks.iter().flat_map(|(_, t)| t.iter().copied()));
    let w_px = 720.0;
    let canvas = Canvas::fit(&pts, w_px);
    let h_px = canvas.height();
    let tx = |p: Point| canvas.tx(p);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" font-family="sans-serif" font-size="12">"#,
        w_px + 300.0,
        h_px.max(300.0)
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="10" y="22" font-size="15">{}</text>"#,
        esc(title)
    );
    for z in &scenario.zones {
        let d = canvas.points(z.polygon.vertices());
        let _ = writeln!(
            s,
            r##"<polygon points="{}" fill="#c8c8c8" stroke="#555555"/>"##,
            d
        );
    }
    for (i, (_, t)) in tracks.iter().enumerate() {
        if t.len() < 2 {
            continue;
        }
        let d = canvas.points(t);
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="2"/>"#,
            d,
            PALETTE[i % PALETTE.len()]
        );
    }
    draw_reached_targets(&mut s, &canvas, scenario, visited);
    for (i, v) in scenario.vehicles.iter().enumerate() {
        let (x, y) = tx(v.start);
        let _ = writeln!(
            s,
            r#"<circle cx="{x:.1}" cy="{y:.1}" r="7" fill="{}" stroke="black"/>"#,
            PALETTE[i % PALETTE.len()]
        );
    }
    if let Some((id, p)) = lost {
        let (x, y) = tx(*p);
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.1}" cy="{y:.1}" r="11" fill="none" stroke="#d00" stroke-width="3"/><text x="{:.1}" y="{:.1}" fill="#d00">{} lost here</text>"##,
            x + 13.0,
            y + 4.0,
            esc(id)
        );
    }
    let lx = w_px + 70.0;
    let _ = writeln!(
        s,
        r#"<text x="{lx}" y="50" font-weight="bold">flown tracks</text>"#
    );
    for (i, (id, _)) in tracks.iter().enumerate() {
        let ly = 68.0 + 18.0 * i as f64;
        let _ = writeln!(
            s,
            r#"<line x1="{lx}" y1="{:.0}" x2="{:.0}" y2="{:.0}" stroke="{}" stroke-width="3"/><text x="{:.0}" y="{ly}">{}</text>"#,
            ly - 4.0,
            lx + 20.0,
            ly - 4.0,
            PALETTE[i % PALETTE.len()],
            lx + 26.0,
            esc(id)
        );
    }
    s.push_str("</svg>\n");
    s
}
