//! The smoke test: evaluate a reward on a batch of real states before any training. Runs inside
//! the worker process; non-finite or absurd values and panics are failures here, hangs and crashes
//! are classified by the parent from the outside.

use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use stride_robot::RobotSpec;
use stride_sim::{SimConfig, SimModel, State, TerrainKind, VecEnv};

use crate::failure::{Failure, FailureClass};
use crate::loader::Panicked;
use crate::progress::Progress;
use crate::terms::Terms;

/// Rewards beyond this magnitude per step are absurd (a sum over an episode would overflow any
/// sensible value scale).
pub const MAX_ABS_REWARD: f64 = 1e6;

/// What the smoke test saw on the states it tried.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SmokeReport {
    /// States evaluated.
    pub states: usize,
    /// Smallest reward.
    pub min: f64,
    /// Largest reward.
    pub max: f64,
    /// Mean reward.
    pub mean: f64,
    /// Names of the terms the reward recorded.
    pub terms: Vec<String>,
}

/// Control steps of each smoke rollout: 1.6 s, long enough for the random actions to topple
/// robots on level ground (at 40 steps, seed 7's rollouts had no fall once the terrain's border
/// stopped robots from leaving the ground; `smoke_states_include_falls_on_every_terrain`).
const SMOKE_STEPS: usize = 80;

/// Robots per smoke rollout.
const SMOKE_ENVS: usize = 8;

/// The grounds of the smoke rollouts, one rollout each: level and rough.
const SMOKE_TERRAINS: [TerrainKind; 2] = [TerrainKind::Flat, TerrainKind::RandomUniform];

/// Real states: a few seconds of random-action rollouts on flat and rough ground, including falls
/// and resets, so rewards meet upright, tilted, fallen and airborne robots.
pub fn smoke_states(spec: &RobotSpec, seed: u64) -> Result<Vec<State>, String> {
    let mut states = Vec::new();
    for (k, kind) in SMOKE_TERRAINS.into_iter().enumerate() {
        let mut sim = SimConfig::default();
        sim.terrain.kind = kind;
        sim.terrain.length = 12.0;
        let model = SimModel::new(spec.clone(), sim).map_err(|e| e.to_string())?;
        let mut venv = VecEnv::new(model.clone(), SMOKE_ENVS, 1, seed + k as u64)
            .map_err(|e| e.to_string())?;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut actions = vec![0.0f32; SMOKE_ENVS * model.num_actions()];
        for step in 0..SMOKE_STEPS {
            let noise = if step < 10 { 0.2 } else { 2.0 };
            actions
                .iter_mut()
                .for_each(|a| *a = rng.random_range(-noise..=noise));
            let mut slots = vec![State::ZERO; SMOKE_ENVS];
            venv.step_with(&actions, &mut slots, |s, _, slot| *slot = *s)
                .map_err(|e| e.to_string())?;
            states.extend(slots);
        }
    }
    Ok(states)
}

/// Evaluates a reward (`Err(Panicked)` = it panicked) on `states` with a spread of progress values.
pub fn smoke_test(
    reward: impl Fn(&State, &Progress, &mut Terms) -> Result<f64, Panicked>,
    states: &[State],
) -> Result<SmokeReport, Failure> {
    let (mut min, mut max, mut sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    let mut names: Vec<String> = Vec::new();
    for (i, s) in states.iter().enumerate() {
        let progress = Progress {
            fraction: (i % 11) as f64 / 10.0,
            success_rate: (i % 7) as f64 / 6.0,
            iteration: i as u32,
        };
        let mut t = Terms::EMPTY;
        let Ok(r) = reward(s, &progress, &mut t) else {
            return Err(Failure::new(
                FailureClass::SmokePanic,
                format!(
                    "the reward panicked on a real state (base height {:.2} m, fallen {}): check indices and unwraps",
                    s.base_height, s.fallen
                ),
            ));
        };
        if !r.is_finite() {
            let bad: Vec<String> = (0..t.len())
                .filter(|&k| !t.value(k).is_finite())
                .map(|k| t.name(k).to_string())
                .collect();
            let which = if bad.is_empty() {
                String::new()
            } else {
                format!(" (non-finite terms: {})", bad.join(", "))
            };
            return Err(Failure::new(
                FailureClass::SmokeNonFinite,
                format!(
                    "the reward returned {r} on a real state{which} (base height {:.2} m, fallen {}): guard divisions and logarithms, clamp inputs to exp",
                    s.base_height, s.fallen
                ),
            ));
        }
        if r.abs() > MAX_ABS_REWARD {
            return Err(Failure::new(
                FailureClass::SmokeNonFinite,
                format!(
                    "the reward returned {r:e} on a real state: keep per-step rewards within ±{MAX_ABS_REWARD:e}, scale terms down"
                ),
            ));
        }
        min = min.min(r);
        max = max.max(r);
        sum += r;
        for k in 0..t.len() {
            if !names.iter().any(|n| n == t.name(k)) {
                names.push(t.name(k).to_string());
            }
        }
    }
    Ok(SmokeReport {
        states: states.len(),
        min,
        max,
        mean: sum / states.len().max(1) as f64,
        terms: names,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rewards must meet fallen robots on each terrain, with the seeds the worker (7) and
    /// `stride bench reward` (3) use.
    #[test]
    fn smoke_states_include_falls_on_every_terrain() {
        for seed in [7, 3] {
            let states = smoke_states(&RobotSpec::humanoid16(), seed).unwrap();
            let per_terrain = SMOKE_STEPS * SMOKE_ENVS;
            assert_eq!(states.len(), SMOKE_TERRAINS.len() * per_terrain);
            for (k, rollout) in states.chunks(per_terrain).enumerate() {
                let falls = rollout.iter().filter(|s| s.fallen).count();
                assert!(
                    falls >= 2,
                    "seed {seed}, terrain {k}: {falls} fallen states"
                );
            }
        }
    }
}
