//! The media of a finished run: its final policy drawn on every terrain of the task, where the run
//! report looks for them (`RUN_DIR/media/<terrain>/`).

use std::path::{Path, PathBuf};

use stride_rl::{Checkpoint, POLICY_FILE, checkpoint_path};
use stride_robot::RobotSpec;
use stride_search::job::TRAIN_DIR;
use stride_search::{Store, Summary};

use crate::clip::{ClipCamera, ClipConfig, ClipStats};
use crate::error::RenderError;
use crate::media::{MediaPaths, media_paths, render_media};

/// Folder of a run's media under its run directory.
pub const MEDIA_DIR: &str = "media";
/// Times of the pose strip \[s\]: one stride of a sprint, as the STRIDE paper shows it.
pub const SNAPSHOT_TIMES: [f64; 3] = [1.0, 1.5, 2.0];

/// What was drawn for one terrain.
#[derive(Debug)]
pub struct TerrainMedia {
    /// The terrain drawn on.
    pub terrain: String,
    /// The policy drawn.
    pub policy: PathBuf,
    /// Where the files are.
    pub paths: MediaPaths,
    /// What the clip showed, or why it could not be drawn.
    pub outcome: Result<ClipStats, RenderError>,
}

/// Draws, for every terrain the final policies were evaluated on, `seconds` of the best final
/// policy (highest held fitness over the seeds) trained for that terrain, or for the first searched
/// terrain when none was: the checkpoint its held evaluation scored. Returns one entry per
/// terrain; a terrain that fails does not stop the others.
pub fn render_run_media(run_dir: &Path, summary: &Summary, seconds: f64) -> Vec<TerrainMedia> {
    let store = Store::open(run_dir).ok();
    let best_policy = |search_terrain: &str| -> Option<PathBuf> {
        let f = summary.final_stage.get(search_terrain)?;
        let (_, best) = f
            .seeds
            .iter()
            .filter_map(|s| s.fitness.map(|v| (v, s)))
            .max_by(|a, b| a.0.total_cmp(&b.0))?;
        // A candidate's id is its folder, wherever the run directory has moved since; its worker
        // trains into `train/` there, and its record says which checkpoint was selected.
        let selected = store
            .as_ref()
            .and_then(|s| s.candidate(&best.id).ok().flatten())
            .and_then(|r| r.statistics()?.selected_iteration);
        let train = run_dir.join(&best.id).join(TRAIN_DIR);
        Some(match selected {
            Some(n) => checkpoint_path(&train, n),
            None => train.join(POLICY_FILE),
        })
    };
    let first = summary.final_stage.keys().next().cloned();
    let mut terrains: Vec<String> = summary
        .final_stage
        .values()
        .flat_map(|f| f.per_terrain.keys().cloned())
        .collect();
    terrains.sort();
    terrains.dedup();
    let mut out = Vec::new();
    for terrain in terrains {
        let Some(policy) = best_policy(&terrain).or_else(|| first.as_deref().and_then(best_policy))
        else {
            continue;
        };
        let paths = media_paths(&run_dir.join(MEDIA_DIR), &terrain);
        let outcome = draw(&policy, &terrain, seconds, &paths);
        out.push(TerrainMedia {
            terrain,
            policy,
            paths,
            outcome,
        });
    }
    out
}

fn draw(
    policy: &Path,
    terrain: &str,
    seconds: f64,
    paths: &MediaPaths,
) -> Result<ClipStats, RenderError> {
    let ckpt = Checkpoint::load(policy)?;
    let spec = match &ckpt.robot {
        Some(dir) => {
            RobotSpec::load(dir).map_err(|e| RenderError::config("robot", e.to_string()))?
        }
        None => RobotSpec::humanoid16(),
    };
    let cfg = ClipConfig {
        terrain: terrain.parse()?,
        level: 0,
        seconds,
        width: 640,
        height: 480,
        fps: 25.0,
        seed: 1,
        command: None,
        camera: ClipCamera::Track,
    };
    render_media(&ckpt, spec, &cfg, &SNAPSHOT_TIMES, paths)
}
