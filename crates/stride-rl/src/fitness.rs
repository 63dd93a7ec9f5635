//! The ground-truth task score of an episode, never shown to the reward: forward speed, counting no
//! progress after a fall, and success = no fall and the target speed reached.

use stride_sim::EpisodeSummary;

/// Mean forward speed of an episode \[m/s\]: distance along +x over the full episode length if the
/// robot fell (a fall stops progress, it does not shorten the clock), over its duration otherwise.
pub fn episode_speed(ep: &EpisodeSummary, episode_length: f64) -> f64 {
    let time = if ep.fell { episode_length } else { ep.duration };
    if time > 0.0 {
        ep.distance_x / time
    } else {
        0.0
    }
}

/// Whether the episode succeeded: no fall and mean speed ≥ `target_speed`.
pub fn episode_success(ep: &EpisodeSummary, episode_length: f64, target_speed: f64) -> bool {
    !ep.fell && episode_speed(ep, episode_length) >= target_speed
}

/// Mean forward speed with a fallen episode counting no progress at all \[m/s\]: a sprint that
/// ends on the ground scores nothing, so speed bought with falls does not count (0 for no episodes).
pub fn no_fall_speed(episodes: &[EpisodeSummary], episode_length: f64) -> f64 {
    let total: f64 = episodes
        .iter()
        .filter(|e| !e.fell)
        .map(|e| episode_speed(e, episode_length))
        .sum();
    if episodes.is_empty() {
        0.0
    } else {
        total / episodes.len() as f64
    }
}

/// Aggregate over episodes.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FitnessStats {
    /// Episodes counted.
    pub episodes: usize,
    /// Mean of [`episode_speed`] \[m/s\].
    pub mean_speed: f64,
    /// Share of successful episodes.
    pub success_rate: f64,
    /// Share of episodes that ended in a fall.
    pub fall_rate: f64,
    /// Mean episode duration \[s\].
    pub mean_episode_length_s: f64,
}

impl FitnessStats {
    /// Statistics of `episodes`.
    pub fn of(episodes: &[EpisodeSummary], episode_length: f64, target_speed: f64) -> FitnessStats {
        let n = episodes.len();
        if n == 0 {
            return FitnessStats::default();
        }
        let f = n as f64;
        FitnessStats {
            episodes: n,
            mean_speed: episodes
                .iter()
                .map(|e| episode_speed(e, episode_length))
                .sum::<f64>()
                / f,
            success_rate: episodes
                .iter()
                .filter(|e| episode_success(e, episode_length, target_speed))
                .count() as f64
                / f,
            fall_rate: episodes.iter().filter(|e| e.fell).count() as f64 / f,
            mean_episode_length_s: episodes.iter().map(|e| e.duration).sum::<f64>() / f,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(duration: f64, distance_x: f64, fell: bool) -> EpisodeSummary {
        EpisodeSummary {
            steps: (duration * 50.0) as u64,
            duration,
            distance_x,
            fell,
        }
    }

    #[test]
    fn a_fall_stops_progress_in_the_fitness_and_voids_the_episode_in_no_fall_speed() {
        // 10 m in 10 s upright; 9 m then a fall at 6 s; 2 m in 10 s upright.
        let eps = [
            ep(10.0, 10.0, false),
            ep(6.0, 9.0, true),
            ep(10.0, 2.0, false),
        ];
        let f = FitnessStats::of(&eps, 10.0, 1.0);
        assert!((f.mean_speed - (1.0 + 0.9 + 0.2) / 3.0).abs() < 1e-12);
        assert!((f.fall_rate - 1.0 / 3.0).abs() < 1e-12);
        assert!((f.success_rate - 1.0 / 3.0).abs() < 1e-12);
        assert!((no_fall_speed(&eps, 10.0) - (1.0 + 0.2) / 3.0).abs() < 1e-12);
        assert_eq!(no_fall_speed(&[], 10.0), 0.0);
        // A policy faster but falling more ranks below a slower one that stays up.
        let fast = [ep(10.0, 12.0, false), ep(8.0, 10.0, true)];
        let steady = [ep(10.0, 9.0, false), ep(10.0, 9.0, false)];
        assert!(FitnessStats::of(&fast, 10.0, 1.5).mean_speed > 0.9);
        assert!(no_fall_speed(&fast, 10.0) < no_fall_speed(&steady, 10.0));
    }
}
