//! A training curriculum in the legged_gym manner: the forward speed command widens linearly from
//! an easy range to the configured one, and each environment's terrain level moves up after an
//! episode that kept up with its command and down after a fall.

use serde::{Deserialize, Serialize};
use stride_sim::{EpisodeSummary, VecEnv};

use crate::config::check;
use crate::error::RlError;

/// Curriculum settings (`[curriculum]` in a training config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CurriculumConfig {
    /// Upper end of the forward command range at the start \[m/s\]; it grows linearly to the
    /// configured `sim.command.lin_vel_x` upper end. Default 0.8.
    pub command_start: f64,
    /// Share of the training budget over which the command range grows. Default 0.6.
    pub command_ramp: f64,
    /// Move environments between terrain levels by how well they did. Default true.
    pub terrain_levels: bool,
    /// An episode promotes its environment when it covered at least this share of the distance
    /// its command asked for, without falling. Default 0.5.
    pub promote_share: f64,
}

impl Default for CurriculumConfig {
    fn default() -> Self {
        CurriculumConfig {
            command_start: 0.8,
            command_ramp: 0.6,
            terrain_levels: true,
            promote_share: 0.5,
        }
    }
}

impl CurriculumConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), RlError> {
        check("curriculum.command_start", self.command_start, 0.0, 20.0)?;
        check("curriculum.command_ramp", self.command_ramp, 1e-3, 1.0)?;
        check("curriculum.promote_share", self.promote_share, 0.0, 10.0)?;
        Ok(())
    }

    /// The forward command range at `fraction` of training, given the configured final range.
    pub fn command_range(&self, fraction: f64, target: [f64; 2]) -> [f64; 2] {
        let t = (fraction / self.command_ramp).clamp(0.0, 1.0);
        let start = self.command_start.min(target[1]);
        let hi = start + (target[1] - start) * t;
        [target[0].min(hi), hi]
    }
}

/// Curriculum state carried through training.
pub struct Curriculum {
    cfg: CurriculumConfig,
    target: [f64; 2],
    commands: Vec<f64>,
}

impl Curriculum {
    /// A curriculum for `venv`, whose model's command range is the final one.
    pub fn new(cfg: CurriculumConfig, venv: &mut VecEnv) -> Curriculum {
        let target = venv.model().sim.command.lin_vel_x;
        let range = cfg.command_range(0.0, target);
        for e in venv.envs_mut() {
            e.set_command_x(Some(range));
            e.set_level(0);
        }
        venv.reset_all();
        let commands = venv.envs().iter().map(|e| e.state().command[0]).collect();
        Curriculum {
            cfg,
            target,
            commands,
        }
    }

    /// The command range at `fraction` of training.
    pub fn range(&self, fraction: f64) -> [f64; 2] {
        self.cfg.command_range(fraction, self.target)
    }

    /// Sets the command range for `fraction` of training.
    pub fn advance(&self, fraction: f64, venv: &mut VecEnv) {
        let range = self.range(fraction);
        for e in venv.envs_mut() {
            e.set_command_x(Some(range));
        }
    }

    /// Updates levels from the episodes that just ended (`finished[i]` for environment `i`) and
    /// remembers the commands of the episodes that just began. A new level applies from the
    /// environment's next reset, because the automatic reset has already happened.
    pub fn on_step(&mut self, finished: &[Option<EpisodeSummary>], venv: &mut VecEnv) {
        for (i, f) in finished.iter().enumerate() {
            let Some(ep) = f else { continue };
            let asked = self.commands[i] * ep.duration;
            let env = &mut venv.envs_mut()[i];
            if self.cfg.terrain_levels {
                let level = env.level();
                if !ep.fell && ep.distance_x >= self.cfg.promote_share * asked {
                    env.set_level(level + 1);
                } else if ep.fell {
                    env.set_level(level.saturating_sub(1));
                }
            }
            self.commands[i] = env.state().command[0];
        }
    }

    /// Mean terrain level of the environments.
    pub fn mean_level(venv: &VecEnv) -> f64 {
        let n = venv.len().max(1) as f64;
        venv.envs().iter().map(|e| e.level() as f64).sum::<f64>() / n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn command_range_grows_to_the_target() {
        let c = CurriculumConfig {
            command_start: 0.5,
            command_ramp: 0.5,
            ..Default::default()
        };
        assert_eq!(c.command_range(0.0, [0.0, 2.5]), [0.0, 0.5]);
        assert!((c.command_range(0.25, [0.0, 2.5])[1] - 1.5).abs() < 1e-12);
        assert_eq!(c.command_range(0.9, [0.0, 2.5]), [0.0, 2.5]);
        // A fixed command [2.5, 2.5] starts at the easy speed and widens upward.
        assert_eq!(c.command_range(0.0, [2.5, 2.5]), [0.5, 0.5]);
        assert_eq!(c.command_range(1.0, [2.5, 2.5]), [2.5, 2.5]);
    }
}
