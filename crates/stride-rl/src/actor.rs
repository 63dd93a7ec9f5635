//! The deterministic controller of a saved policy: normalise the observation, take the actor's mean,
//! clip it as training clipped what it sent to the environment. Evaluation and rendering run this,
//! so what a video shows is what the fitness scored.

use crate::checkpoint::Checkpoint;
use crate::normalizer::Normalizer;
use crate::policy::{CpuPolicy, PolicyNet};

/// Acts with the mean action of a checkpoint's actor.
pub struct Actor {
    net: CpuPolicy,
    normalizer: Normalizer,
    clip: f32,
    obs: Vec<f32>,
    value: Vec<f32>,
}

impl Actor {
    /// The actor of `ckpt`, on one thread.
    pub fn new(ckpt: &Checkpoint) -> Actor {
        Actor {
            net: CpuPolicy::new(ckpt.shape.clone(), ckpt.params.clone(), 1),
            normalizer: ckpt.normalizer.clone(),
            clip: ckpt.train.ppo.clip_actions,
            obs: Vec::new(),
            value: Vec::new(),
        }
    }

    /// Writes the actions for `batch` raw observations (row-major) into `actions`.
    pub fn act(&mut self, obs: &[f32], batch: usize, actions: &mut [f32]) {
        self.obs.clear();
        self.obs.extend_from_slice(obs);
        self.normalizer.normalize(&mut self.obs);
        self.value.resize(batch, 0.0);
        self.net.act(&self.obs, batch, actions, &mut self.value);
        let clip = self.clip;
        actions.iter_mut().for_each(|a| *a = a.clamp(-clip, clip));
    }
}
