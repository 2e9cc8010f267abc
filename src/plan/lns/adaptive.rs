//! The adaptive part of ALNS (Ropke and Pisinger 2006): destroy and repair operators are drawn
//! by roulette on weights that follow how well each did over the last segment of iterations,
//! and candidates are accepted by simulated annealing whose temperature falls geometrically
//! with the search's progress (iterations over the iteration budget, else time over the time
//! budget).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// How one iteration's candidate fared, for the operators' scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    NewBest,
    Better,
    Accepted,
    Rejected,
}

/// Roulette weights of one family of operators.
pub struct Wheel {
    weights: Vec<f64>,
    scores: Vec<f64>,
    uses: Vec<u32>,
}

/// Scores for a new best, a better and an accepted candidate (Ropke and Pisinger's 33, 9, 13).
const REWARD: [f64; 3] = [33.0, 9.0, 13.0];
/// How far a segment's average moves the weights.
const REACTION: f64 = 0.2;
/// Weights never fall below this, so every operator keeps being tried.
const FLOOR: f64 = 0.05;

impl Wheel {
    pub fn new(n: usize) -> Self {
        Self {
            weights: vec![1.0; n],
            scores: vec![0.0; n],
            uses: vec![0; n],
        }
    }

    pub fn pick(&self, rng: &mut ChaCha8Rng) -> usize {
        let total: f64 = self.weights.iter().sum();
        let mut x = rng.gen::<f64>() * total;
        for (i, w) in self.weights.iter().enumerate() {
            if x < *w {
                return i;
            }
            x -= w;
        }
        self.weights.len() - 1
    }

    pub fn reward(&mut self, i: usize, outcome: Outcome) {
        self.uses[i] += 1;
        self.scores[i] += match outcome {
            Outcome::NewBest => REWARD[0],
            Outcome::Better => REWARD[1],
            Outcome::Accepted => REWARD[2],
            Outcome::Rejected => 0.0,
        };
    }

    /// Ends a segment: weights move towards the average score per use.
    pub fn update(&mut self) {
        for i in 0..self.weights.len() {
            if self.uses[i] > 0 {
                let avg = self.scores[i] / f64::from(self.uses[i]);
                self.weights[i] = ((1.0 - REACTION) * self.weights[i] + REACTION * avg).max(FLOOR);
            }
            self.scores[i] = 0.0;
            self.uses[i] = 0;
        }
    }
}

/// Simulated-annealing acceptance.
pub struct Annealing {
    start: f64,
    ratio: f64,
}

impl Annealing {
    /// Starts where a candidate `start_fraction` worse than `scale` is accepted half the time
    /// and ends `end_ratio` times colder.
    pub fn new(scale: f64, start_fraction: f64, end_ratio: f64) -> Self {
        Self {
            start: start_fraction * scale.max(1e-12) / std::f64::consts::LN_2,
            ratio: end_ratio,
        }
    }

    /// Accepts a candidate `worse_by` (score) at `progress` in [0, 1].
    pub fn accept(&self, worse_by: f64, progress: f64, rng: &mut ChaCha8Rng) -> bool {
        if worse_by <= 0.0 {
            return true;
        }
        let t = self.start * self.ratio.powf(progress.clamp(0.0, 1.0));
        rng.gen::<f64>() < (-worse_by / t).exp()
    }
}
