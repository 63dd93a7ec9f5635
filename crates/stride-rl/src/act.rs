//! The action a trained policy takes when deployed: normalise the observation, run the actor MLP,
//! clip to `ppo.clip_actions` — the deterministic mean, with no sampling. Evaluation acts through
//! this, and the ONNX export (`onnx.rs`) writes the same computation as a graph.

use crate::checkpoint::Checkpoint;
use crate::mlp::MlpWorkspace;

/// A checkpoint's deterministic actor, ready to act on raw observations.
pub struct DeterministicPolicy<'a> {
    ckpt: &'a Checkpoint,
    obs: Vec<f32>,
    ws: MlpWorkspace,
    actions: Vec<f32>,
}

impl<'a> DeterministicPolicy<'a> {
    /// The actor of `ckpt` (its shapes were checked by [`Checkpoint::load`]).
    pub fn new(ckpt: &'a Checkpoint) -> DeterministicPolicy<'a> {
        DeterministicPolicy {
            ckpt,
            obs: Vec::new(),
            ws: MlpWorkspace::default(),
            actions: Vec::new(),
        }
    }

    /// Actions `[batch × num_actions]` for raw observations `[batch × num_obs]`.
    ///
    /// # Panics
    /// If `obs` holds fewer than `batch` rows.
    pub fn act(&mut self, obs: &[f32], batch: usize) -> &[f32] {
        let c = self.ckpt;
        self.obs.clear();
        self.obs
            .extend_from_slice(&obs[..batch * c.shape.num_obs()]);
        c.normalizer.normalize(&mut self.obs);
        let [actor, _, _] = c.shape.ranges();
        let mean = c
            .shape
            .actor
            .forward(&c.params[actor], &self.obs, batch, &mut self.ws);
        let clip = c.train.ppo.clip_actions;
        self.actions.clear();
        self.actions
            .extend(mean.iter().map(|a| a.clamp(-clip, clip)));
        &self.actions
    }
}
