//! A training curriculum in the legged_gym manner: the forward speed command starts easy and is
//! raised a step each iteration in which the policy kept up with it, up to the configured range;
//! each environment's terrain level moves up after an episode that kept up with its command and
//! down after a fall.

use serde::{Deserialize, Serialize};
use stride_sim::{EpisodeSummary, VecEnv};

use crate::config::check;
use crate::error::RlError;
use crate::fitness::FitnessStats;

/// Curriculum settings (`[curriculum]` in a training config).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CurriculumConfig {
    /// Upper end of the forward command range at the start \[m/s\]; it grows toward the
    /// configured `sim.command.lin_vel_x` upper end. Default 0.8.
    pub command_start: f64,
    /// How much the upper end grows after an iteration that kept up \[m/s\]. Default 0.01.
    pub command_step: f64,
    /// An iteration keeps up when its finished episodes averaged at least this share of the
    /// current upper command. Default 0.8.
    pub follow_share: f64,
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
            command_step: 0.01,
            follow_share: 0.8,
            terrain_levels: true,
            promote_share: 0.5,
        }
    }
}

impl CurriculumConfig {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), RlError> {
        check("curriculum.command_start", self.command_start, 0.0, 20.0)?;
        check("curriculum.command_step", self.command_step, 0.0, 10.0)?;
        check("curriculum.follow_share", self.follow_share, 0.0, 10.0)?;
        check("curriculum.promote_share", self.promote_share, 0.0, 10.0)?;
        Ok(())
    }
}

/// Curriculum state carried through training.
pub struct Curriculum {
    cfg: CurriculumConfig,
    target: [f64; 2],
    hi: f64,
    commands: Vec<f64>,
}

impl Curriculum {
    /// A curriculum for `venv`, whose model's command range is the final one.
    pub fn new(cfg: CurriculumConfig, venv: &mut VecEnv) -> Curriculum {
        let target = venv.model().sim.command.lin_vel_x;
        let hi = cfg.command_start.min(target[1]);
        let c = Curriculum {
            cfg,
            target,
            hi,
            commands: Vec::new(),
        };
        for e in venv.envs_mut() {
            e.set_command_x(Some(c.range()));
            e.set_level(0);
        }
        venv.reset_all();
        Curriculum {
            commands: venv.envs().iter().map(|e| e.state().command[0]).collect(),
            ..c
        }
    }

    /// The forward command range now.
    pub fn range(&self) -> [f64; 2] {
        [self.target[0].min(self.hi), self.hi]
    }

    /// Raises the command a step if the last iteration's finished episodes kept up with it.
    pub fn advance(&mut self, last: &FitnessStats, venv: &mut VecEnv) {
        if last.episodes > 0 && last.mean_speed >= self.cfg.follow_share * self.hi {
            self.hi = (self.hi + self.cfg.command_step).min(self.target[1]);
        }
        let range = self.range();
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
    use stride_robot::RobotSpec;
    use stride_sim::{SimConfig, SimModel};

    #[test]
    fn command_rises_only_while_the_policy_keeps_up() {
        let mut sim = SimConfig::default();
        sim.command.lin_vel_x = [2.5, 2.5];
        let model = SimModel::new(RobotSpec::humanoid16(), sim).unwrap();
        let mut venv = VecEnv::new(model, 2, 1, 0).unwrap();
        let cfg = CurriculumConfig {
            command_start: 0.5,
            command_step: 0.5,
            ..Default::default()
        };
        let mut c = Curriculum::new(cfg, &mut venv);
        assert_eq!(c.range(), [0.5, 0.5]);
        assert_eq!(venv.envs()[0].state().command[0], 0.5);
        let ran = |v: f64| FitnessStats {
            episodes: 4,
            mean_speed: v,
            ..Default::default()
        };
        c.advance(&ran(0.3), &mut venv); // 0.3 < 0.8 × 0.5: holds
        assert_eq!(c.range(), [0.5, 0.5]);
        c.advance(&FitnessStats::default(), &mut venv); // no episodes: holds
        assert_eq!(c.range(), [0.5, 0.5]);
        for _ in 0..10 {
            let hi = c.range()[1];
            c.advance(&ran(hi), &mut venv);
        }
        assert_eq!(c.range(), [2.5, 2.5]);
    }
}
