//! Taking waypoints out of a solution (the "destroy" half of LNS): at random, the ones whose
//! removal saves most (worst), a seed and its nearest neighbours (related, Shaw's removal),
//! a whole route, strings of consecutive waypoints in the routes around a seed (as in slack
//! induction by string removals), or a string of the longest route and its neighbourhood
//! (critical: min-max improves only there). Removed waypoints go to `unassigned`.

use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::instance::Instance;
use super::solution::Solution;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Destroy {
    Random,
    Worst,
    Related,
    Route,
    Strings,
    Critical,
}

pub const ALL: [Destroy; 6] = [
    Destroy::Random,
    Destroy::Worst,
    Destroy::Related,
    Destroy::Route,
    Destroy::Strings,
    Destroy::Critical,
];

/// Determinism of the ranked removals (Ropke and Pisinger's p): the k-th ranked candidate is
/// taken at index floor(y^p * n) for a uniform y.
const WORST_P: i32 = 3;
const RELATED_P: i32 = 6;

/// Marks of the waypoints being removed, with their count.
struct Removal {
    marked: Vec<bool>,
    count: usize,
}

impl Removal {
    fn mark(&mut self, w: usize) {
        if !self.marked[w] {
            self.marked[w] = true;
            self.count += 1;
        }
    }
}

/// Removes about `q` waypoints (at least one when any is placed).
pub fn destroy(inst: &Instance, sol: &mut Solution, how: Destroy, q: usize, rng: &mut ChaCha8Rng) {
    let placed: Vec<usize> = sol.routes.iter().flatten().copied().collect();
    if placed.is_empty() {
        return;
    }
    let q = q.clamp(1, placed.len());
    let mut rm = Removal {
        marked: vec![false; inst.nw],
        count: 0,
    };
    match how {
        Destroy::Random => {
            for &w in placed.choose_multiple(rng, q) {
                rm.mark(w);
            }
        }
        Destroy::Worst => worst(inst, sol, q, rng, &mut rm),
        Destroy::Related => {
            let seed = placed[rng.gen_range(0..placed.len())];
            rm.mark(seed);
            related(inst, sol, q, rng, &mut rm);
        }
        Destroy::Route => {
            let v = if rng.gen_bool(0.5) {
                sol.critical()
            } else {
                let used: Vec<usize> = (0..inst.nv)
                    .filter(|&v| !sol.routes[v].is_empty())
                    .collect();
                used[rng.gen_range(0..used.len())]
            };
            for &w in &sol.routes[v] {
                rm.mark(w);
            }
            related(inst, sol, q, rng, &mut rm);
        }
        Destroy::Strings => strings(
            inst,
            sol,
            q,
            placed[rng.gen_range(0..placed.len())],
            rng,
            &mut rm,
        ),
        Destroy::Critical => {
            let v = sol.critical();
            let route = &sol.routes[v];
            if !route.is_empty() {
                let len = rng.gen_range(1..=route.len().min(q.div_ceil(2)).max(1));
                let start = rng.gen_range(0..=route.len() - len);
                for &w in &route[start..start + len] {
                    rm.mark(w);
                }
            }
            related(inst, sol, q, rng, &mut rm);
        }
    }
    apply(inst, sol, &rm.marked);
}

/// Takes the marked waypoints out of their routes.
fn apply(inst: &Instance, sol: &mut Solution, marked: &[bool]) {
    for v in 0..inst.nv {
        if sol.routes[v].iter().any(|&w| marked[w]) {
            let (out, keep): (Vec<usize>, Vec<usize>) =
                sol.routes[v].iter().partition(|&&w| marked[w]);
            sol.unassigned.extend(out);
            sol.routes[v] = keep;
            sol.refresh(inst, v);
        }
    }
}

/// Ranked by the time their removal saves, more on the longer routes.
fn worst(inst: &Instance, sol: &Solution, q: usize, rng: &mut ChaCha8Rng, rm: &mut Removal) {
    let max = sol.finish.iter().copied().fold(0.0, f64::max).max(1e-12);
    let mut ranked: Vec<(f64, usize)> = Vec::new();
    for v in 0..inst.nv {
        let weight = (sol.finish[v] / max).powi(2);
        for i in 0..sol.routes[v].len() {
            let saving = inst.removal_saving(v, &sol.routes[v], i) * inst.inv_speed[v];
            ranked.push((saving * weight, sol.routes[v][i]));
        }
    }
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    while rm.count < q && !ranked.is_empty() {
        let i = ((rng.gen::<f64>().powi(WORST_P)) * ranked.len() as f64) as usize;
        rm.mark(ranked.remove(i.min(ranked.len() - 1)).1);
    }
}

/// Grows the marked set with near neighbours of marked waypoints until it has q.
fn related(inst: &Instance, sol: &Solution, q: usize, rng: &mut ChaCha8Rng, rm: &mut Removal) {
    let placed: Vec<bool> = {
        let mut p = vec![false; inst.nw];
        for &w in sol.routes.iter().flatten() {
            p[w] = true;
        }
        p
    };
    // Marked waypoints that may still have unmarked placed neighbours.
    let mut live: Vec<usize> = (0..inst.nw).filter(|&w| rm.marked[w]).collect();
    while rm.count < q && !live.is_empty() {
        let k = rng.gen_range(0..live.len());
        let options: Vec<usize> = inst.near[live[k]]
            .iter()
            .map(|&w| w as usize)
            .filter(|&w| placed[w] && !rm.marked[w])
            .take(2 * q)
            .collect();
        if options.is_empty() {
            live.swap_remove(k);
            continue;
        }
        let i = (rng.gen::<f64>().powi(RELATED_P) * options.len() as f64) as usize;
        let w = options[i.min(options.len() - 1)];
        rm.mark(w);
        live.push(w);
    }
}

/// Strings of consecutive waypoints from the routes nearest to `seed`.
fn strings(
    inst: &Instance,
    sol: &Solution,
    q: usize,
    seed: usize,
    rng: &mut ChaCha8Rng,
    rm: &mut Removal,
) {
    let mut route_of = vec![(usize::MAX, 0usize); inst.nw];
    for (v, r) in sol.routes.iter().enumerate() {
        for (i, &w) in r.iter().enumerate() {
            route_of[w] = (v, i);
        }
    }
    let longest = q.div_ceil(2).max(2);
    let mut ruined = vec![false; inst.nv];
    let neighbours = std::iter::once(seed).chain(inst.near[seed].iter().map(|&w| w as usize));
    for w in neighbours {
        if rm.count >= q {
            break;
        }
        let (v, i) = route_of[w];
        if v == usize::MAX || ruined[v] {
            continue;
        }
        ruined[v] = true;
        let route = &sol.routes[v];
        let len = rng.gen_range(1..=route.len().min(longest).min(q - rm.count).max(1));
        // A string of `len` containing position i.
        let lo = i.saturating_sub(len - 1);
        let hi = i.min(route.len() - len);
        let start = rng.gen_range(lo..=hi.max(lo));
        for &x in &route[start..(start + len).min(route.len())] {
            rm.mark(x);
        }
    }
}
