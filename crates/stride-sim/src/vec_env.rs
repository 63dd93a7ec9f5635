//! [`VecEnv`]: N environments stepped in lock-step on a thread pool, with automatic resets.
//!
//! Each environment owns its `MjData` and its random stream (seeded from the run seed and its index),
//! so the result of a step does not depend on which thread ran it: a seed gives the same trajectory
//! for any thread count.

use std::sync::Arc;

use rayon::prelude::*;

use crate::env::{Env, EpisodeSummary, StepOutcome};
use crate::error::SimError;
use crate::model::SimModel;
use crate::state::State;

/// One environment's share of a parallel step: (env, actions), (observation, outcome), (finished, extra).
type WorkItem<'a, E> = (
    (
        (&'a mut Env, &'a [f32]),
        (&'a mut [f32], &'a mut StepOutcome),
    ),
    (&'a mut Option<EpisodeSummary>, &'a mut E),
);

/// A batch of environments sharing one model.
pub struct VecEnv {
    model: Arc<SimModel>,
    envs: Vec<Env>,
    pool: Option<rayon::ThreadPool>,
    obs: Vec<f32>,
    outcomes: Vec<StepOutcome>,
    finished: Vec<Option<EpisodeSummary>>,
}

impl VecEnv {
    /// `num_envs` environments on `threads` threads (1 = run on the calling thread). Env `i` draws
    /// from a stream seeded with `seed` and `i`.
    pub fn new(
        model: Arc<SimModel>,
        num_envs: usize,
        threads: usize,
        seed: u64,
    ) -> Result<VecEnv, SimError> {
        if num_envs == 0 {
            return Err(SimError::Config {
                field: "envs".into(),
                reason: "must be at least 1".into(),
            });
        }
        if threads == 0 {
            return Err(SimError::Config {
                field: "threads".into(),
                reason: "must be at least 1".into(),
            });
        }
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| SimError::Config {
                        field: "threads".into(),
                        reason: format!("cannot start {threads} threads: {e}"),
                    })?,
            )
        } else {
            None
        };
        let mut envs: Vec<Env> = Vec::with_capacity(num_envs);
        let blocks = model.sim.terrain.blocks() as usize;
        let make = |i: usize| Env::in_block(model.clone(), env_seed(seed, i), (i % blocks) as u32);
        match &pool {
            Some(p) => p.install(|| {
                (0..num_envs)
                    .into_par_iter()
                    .map(make)
                    .collect_into_vec(&mut envs)
            }),
            None => envs.extend((0..num_envs).map(make)),
        }
        let d = model.num_observations();
        let mut v = VecEnv {
            obs: vec![0.0; num_envs * d],
            outcomes: vec![StepOutcome::default(); num_envs],
            finished: vec![None; num_envs],
            model,
            envs,
            pool,
        };
        v.refresh_observations();
        Ok(v)
    }

    /// The shared model.
    pub fn model(&self) -> &Arc<SimModel> {
        &self.model
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Always false: a `VecEnv` has at least one environment.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Observations of all environments, `num_envs × num_observations`, row-major.
    pub fn observations(&self) -> &[f32] {
        &self.obs
    }

    /// How each environment's last step ended.
    pub fn outcomes(&self) -> &[StepOutcome] {
        &self.outcomes
    }

    /// For each environment whose episode ended in the last step: its summary.
    pub fn finished(&self) -> &[Option<EpisodeSummary>] {
        &self.finished
    }

    /// The environments, for inspection or curriculum changes.
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }

    /// Mutable access to the environments (set levels, record, reset).
    pub fn envs_mut(&mut self) -> &mut [Env] {
        &mut self.envs
    }

    /// Resets every environment and refreshes the observations.
    pub fn reset_all(&mut self) {
        self.run(|e| e.reset());
        self.refresh_observations();
    }

    /// Steps every environment with its slice of `actions` (`num_envs × num_actions`).
    pub fn step(&mut self, actions: &[f32]) -> Result<(), SimError> {
        let mut unit = vec![(); self.envs.len()];
        self.step_with(actions, &mut unit, |_, _, _| {})
    }

    /// Steps every environment, then calls `on_state(state, outcome, extra)` with the state right
    /// after the step (before any automatic reset) and that environment's slot in `extras`, in
    /// parallel; then resets the environments whose episode ended and writes all observations.
    /// This is where rewards are computed, so they see the terminal state of an episode.
    pub fn step_with<E, F>(
        &mut self,
        actions: &[f32],
        extras: &mut [E],
        on_state: F,
    ) -> Result<(), SimError>
    where
        E: Send,
        F: Fn(&State, &StepOutcome, &mut E) + Sync,
    {
        let n = self.envs.len();
        let na = self.model.num_actions();
        let d = self.model.num_observations();
        if actions.len() != n * na {
            return Err(SimError::ActionLength {
                expected: n * na,
                got: actions.len(),
            });
        }
        if extras.len() != n {
            return Err(SimError::Config {
                field: "extras".into(),
                reason: format!("needs {n} slots, got {}", extras.len()),
            });
        }
        let work = |(((env, a), (obs, out)), (fin, extra)): WorkItem<'_, E>| {
            let o = env.step(a);
            on_state(env.state(), &o, extra);
            *out = o;
            *fin = None;
            if o.done() {
                *fin = env.last_episode();
                env.reset();
            }
            env.observe(obs);
        };
        let envs = &mut self.envs;
        let obs = &mut self.obs;
        let outcomes = &mut self.outcomes;
        let finished = &mut self.finished;
        match &self.pool {
            Some(p) => p.install(|| {
                envs.par_iter_mut()
                    .zip(actions.par_chunks(na))
                    .zip(obs.par_chunks_mut(d).zip(outcomes.par_iter_mut()))
                    .zip(finished.par_iter_mut().zip(extras.par_iter_mut()))
                    .for_each(work)
            }),
            None => envs
                .iter_mut()
                .zip(actions.chunks(na))
                .zip(obs.chunks_mut(d).zip(outcomes.iter_mut()))
                .zip(finished.iter_mut().zip(extras.iter_mut()))
                .for_each(work),
        }
        Ok(())
    }

    fn run(&mut self, f: impl Fn(&mut Env) + Sync) {
        match &self.pool {
            Some(p) => p.install(|| self.envs.par_iter_mut().for_each(&f)),
            None => self.envs.iter_mut().for_each(f),
        }
    }

    fn refresh_observations(&mut self) {
        let d = self.model.num_observations();
        for (e, o) in self.envs.iter().zip(self.obs.chunks_mut(d)) {
            e.observe(o);
        }
    }
}

/// The seed of environment `i` of a run seeded with `seed` (SplitMix64 mixing, so neighbouring
/// indices get unrelated streams).
pub fn env_seed(seed: u64, i: usize) -> u64 {
    let mut z = seed
        ^ (i as u64)
            .wrapping_add(1)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
