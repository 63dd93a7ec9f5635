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
