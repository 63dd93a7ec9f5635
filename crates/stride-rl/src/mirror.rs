//! Left–right symmetry as data augmentation (rsl_rl's `use_data_augmentation`): every minibatch
//! also holds each sample's mirror image — mirrored observation and action, the same advantage and
//! return, and an importance weight for the policy that acted (`ppo.rs`) — so a policy learns both
//! sides of a gait from one side's experience. The maps come from the robot's joint names and axes ([`RobotSpec::mirror`]); the
//! reward must treat the two sides alike (the human reward does: its gait clock puts the left foot
//! in stance for the first half period, the right for the second, and the mirror shifts the clock
//! by half a period).
//!
//! The observation normaliser also sees every mirrored observation, so its statistics are
//! themselves symmetric and mirroring a normalised observation equals normalising the mirrored one.

use stride_robot::RobotSpec;

use crate::error::RlError;

/// Signed permutations of the observation and the action: entry `i` of a mirrored vector is
/// `sign · v[source]` for `(source, sign) = map[i]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mirror {
    /// Observation map.
    pub obs: Vec<(usize, f32)>,
    /// Action map (one entry per actuated joint).
    pub actions: Vec<(usize, f32)>,
}

impl Mirror {
    /// The maps of `spec`'s robot, or the reason it has no mirror image.
    pub fn of(spec: &RobotSpec) -> Result<Mirror, RlError> {
        let joints = spec.mirror().map_err(|e| RlError::Config {
            field: "ppo.mirror_augmentation".into(),
            reason: format!("{e} (set it to false for this robot)"),
        })?;
        Ok(Mirror {
            obs: stride_sim::obs::mirror_observation(&joints.joints),
            actions: joints.joints.iter().map(|&(k, s)| (k, s as f32)).collect(),
        })
    }

    /// Appends the mirror image of every row of `rows` (`[n × map.len()]`) to `out`.
    pub fn extend(map: &[(usize, f32)], rows: &[f32], out: &mut Vec<f32>) {
        for row in rows.chunks_exact(map.len()) {
            out.extend(map.iter().map(|&(k, s)| s * row[k]));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirroring_twice_gives_back_the_rows() {
        let m = Mirror::of(&RobotSpec::humanoid16()).unwrap();
        for map in [&m.obs, &m.actions] {
            let rows: Vec<f32> = (0..2 * map.len()).map(|i| i as f32 * 0.37 - 3.0).collect();
            let mut once = Vec::new();
            Mirror::extend(map, &rows, &mut once);
            assert_ne!(once, rows, "the mirror changes something");
            let mut twice = Vec::new();
            Mirror::extend(map, &once, &mut twice);
            assert_eq!(twice, rows);
        }
    }
}
