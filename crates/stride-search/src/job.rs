//! A training job as a node runs it (`stride worker job --spec FILE`): the candidate's source is
//! compiled there, trained in a sandboxed worker, and the policy it wrote is scored on held
//! episodes by this process, which never loads the candidate — so the numbers in `outcome.json`
//! come from trusted code, whatever the reward did. Every executor (local processes, Slurm, Ray)
//! runs this same job; a node needs the `stride` binary, MuJoCo and `rustc`.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use stride_reward::{Compiler, Failure, FailureClass};
use stride_rl::fitness::FitnessStats;
use stride_rl::{
    CHECKPOINT_DIR, Checkpoint, EvalConfig, METRICS_FILE, POLICY_FILE, TrainConfig,
    checkpoint_iteration,
};
use stride_robot::RobotSpec;
use stride_sim::{SimConfig, TerrainKind};

use crate::error::{SearchError, io};
use crate::feedback::TrainingStats;
use crate::worker::{Trained, WorkerJob, run_training};

/// The job's file inside its folder, written by the orchestrator.
pub const SPEC_FILE: &str = "job.json";
/// Mixed into the held seed for validation episodes, which then never replay a held one.
const VALIDATION_SEED: u64 = 0x7A11_DA7E_5EED;
/// The job's result inside its folder, written by the job runner when the job ends.
pub const OUTCOME_FILE: &str = "outcome.json";
/// The sandboxed training's folder inside the job's folder (the only place it may write).
pub const TRAIN_DIR: &str = "train";

/// Everything a node needs to train and score one candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobSpec {
    /// The candidate's id (names the job on a cluster).
    pub id: String,
    /// The candidate's reward source, compiled on the node.
    pub source: String,
    /// Robot folder (`None` = built-in); must be reachable on the node.
    pub robot: Option<PathBuf>,
    /// Simulation settings.
    pub sim: SimConfig,
    /// Training settings.
    pub train: TrainConfig,
    /// How the trained policy is scored.
    pub eval: EvalPlan,
    /// The job's folder, on storage the orchestrator and the node share.
    pub dir: PathBuf,
}

/// How a trained policy is scored on held episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalPlan {
    /// Held episodes per terrain.
    pub episodes: usize,
    /// Episode length \[s\].
    pub episode_length_s: f64,
    /// Seed of the held episodes (apart from every training seed).
    pub seed: u64,
    /// Success threshold \[m/s\].
    pub target_speed: f64,
    /// Forward command given to the policy \[m/s\].
    pub command: f64,
    /// Threads of the evaluation.
    pub threads: usize,
    /// Which of the training's weights are scored.
    pub choice: PolicyChoice,
    /// Terrains the selected policy is also scored on (a final training's).
    pub terrains: Vec<TerrainKind>,
}

/// Which of a training's weights a job scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicyChoice {
    /// The last weights: a search candidate is judged on what its budget taught.
    Last,
    /// Of every checkpoint and the last weights, the one that succeeds on the most validation
    /// episodes (the task's target speed without a fall; mean over the plan's terrains, or the
    /// training terrain), then the one whose worst terrain has the highest no-fall speed (mean
    /// speed with a fallen episode counting nothing, `stride_rl::fitness::no_fall_speed`), then
    /// the later one. Validation episodes are seeded apart from the held ones, so the held score
    /// of the choice is not selected on. A long training's falls swing from checkpoint to
    /// checkpoint (README, "Training: time to walk": 0 % and 88 % at checks 0.8 M steps apart);
    /// success counts a fall as a lost episode however fast the others run, where no-fall speed
    /// lets speed buy back falls (README, "The search", step 4, the rules compared).
    Validated,
}

/// The validation behind [`PolicyChoice::Validated`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Validation {
    /// Seed of the validation episodes (the held seed mixed with a constant).
    pub seed: u64,
    /// Every candidate policy, in training order, the last weights last.
    pub scores: Vec<ValidationScore>,
}

/// One policy's validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationScore {
    /// Training iterations done when it was written.
    pub iteration: u64,
    /// Its file.
    pub policy: PathBuf,
    /// Share of the episodes that reach the target speed without a fall, per terrain.
    pub success_rate: Vec<(TerrainKind, f64)>,
    /// Mean speed with a fallen episode counting nothing, per terrain \[m/s\].
    pub no_fall_speed: Vec<(TerrainKind, f64)>,
}

impl ValidationScore {
    /// The success rate over every terrain's episodes (each terrain has as many; 0 with none).
    pub fn success(&self) -> f64 {
        let n = self.success_rate.len().max(1) as f64;
        self.success_rate.iter().map(|(_, v)| *v).sum::<f64>() / n
    }

    /// The worst terrain's no-fall speed (−∞ with no terrain).
    pub fn worst(&self) -> f64 {
        self.no_fall_speed
            .iter()
            .map(|(_, v)| *v)
            .reduce(f64::min)
            .unwrap_or(f64::NEG_INFINITY)
    }
}

impl Validation {
    /// The policy with the highest success over the terrains, then the highest worst-terrain
    /// no-fall speed; the later one of a tie.
    pub fn best(&self) -> Option<&ValidationScore> {
        let mut best: Option<&ValidationScore> = None;
        for s in &self.scores {
            if best.is_none_or(|b| (s.success(), s.worst()) >= (b.success(), b.worst())) {
                best = Some(s);
            }
        }
        best
    }
}

/// How a job ended, as its runner wrote it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum JobOutcome {
    /// Trained and scored.
    Trained(Box<TrainedJob>),
    /// The candidate failed (its class says where).
    Failed {
        /// Why.
        failure: Failure,
    },
}

/// A trained and scored job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainedJob {
    /// What the training reported.
    pub trained: Trained,
    /// The selected policy (the last weights, or the best checkpoint).
    pub policy: PathBuf,
    /// The iteration of the selected checkpoint, when it is not the last weights.
    pub selected_iteration: Option<u64>,
    /// Held evaluation of the last weights on the training terrain.
    pub last_policy: FitnessStats,
    /// Held evaluation of the selected policy on the training terrain: the fitness.
    pub evaluation: FitnessStats,
    /// Held evaluations of the selected policy on the plan's other terrains.
    pub terrains: Vec<(TerrainKind, FitnessStats)>,
    /// How validation chose the policy, when the plan asked for it.
    pub validation: Option<Validation>,
    /// Mean training-episode speed over the iterations \[m/s\].
    pub learning_auc: Option<f64>,
    /// Mean correlation with the human reward during training.
    pub human_corr: Option<f64>,
}

impl JobSpec {
    /// The folder the sandboxed training writes.
    pub fn train_dir(&self) -> PathBuf {
        self.dir.join(TRAIN_DIR)
    }

    /// Writes the spec as `dir/job.json`, replacing an older one and any outcome of it.
    pub fn write(&self) -> Result<PathBuf, SearchError> {
        std::fs::create_dir_all(&self.dir).map_err(io(&self.dir))?;
        let outcome = self.dir.join(OUTCOME_FILE);
        if outcome.exists() {
            std::fs::remove_file(&outcome).map_err(io(&outcome))?;
        }
        let path = self.dir.join(SPEC_FILE);
        write_json(&path, self)?;
        Ok(path)
    }
}

/// Reads the outcome in a job folder, if its runner wrote one.
pub fn read_outcome(dir: &Path) -> Option<Result<JobOutcome, SearchError>> {
    let path = dir.join(OUTCOME_FILE);
    let bytes = std::fs::read(&path).ok()?;
    Some(serde_json::from_slice(&bytes).map_err(|e| SearchError::Io {
        path,
        reason: format!("not a job outcome: {e}"),
    }))
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), SearchError> {
    let bytes = serde_json::to_vec_pretty(value).map_err(|e| SearchError::Io {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    // Written whole and renamed, so a poller never reads half a file.
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, bytes).map_err(io(&tmp))?;
    std::fs::rename(&tmp, path).map_err(io(path))
}

/// Runs the job in `spec_path` to its end and writes its outcome; `worker_exe` is the `stride`
/// binary that runs the sandboxed training. The error is what keeps the job from running at all.
pub fn run_job(spec_path: &Path, worker_exe: &Path) -> Result<JobOutcome, SearchError> {
    let bytes = std::fs::read(spec_path).map_err(io(spec_path))?;
    let spec: JobSpec = serde_json::from_slice(&bytes).map_err(|e| SearchError::Io {
        path: spec_path.to_path_buf(),
        reason: format!("not a job spec: {e}"),
    })?;
    let robot = match &spec.robot {
        Some(d) => RobotSpec::load(d).map_err(|e| SearchError::Setup(e.to_string()))?,
        None => RobotSpec::humanoid16(),
    };
    let outcome = match train_and_score(&spec, &robot, worker_exe)? {
        Ok(t) => JobOutcome::Trained(Box::new(t)),
        Err(failure) => JobOutcome::Failed { failure },
    };
    write_json(&spec.dir.join(OUTCOME_FILE), &outcome)?;
    Ok(outcome)
}

fn train_and_score(
    spec: &JobSpec,
    robot: &RobotSpec,
    worker_exe: &Path,
) -> Result<Result<TrainedJob, Failure>, SearchError> {
    let out = spec.train_dir();
    if out.exists() {
        // An interrupted training: start again from nothing.
        std::fs::remove_dir_all(&out).map_err(io(&out))?;
    }
    std::fs::create_dir_all(&out).map_err(io(&out))?;
    let source = spec.dir.join("reward.rs");
    std::fs::write(&source, &spec.source).map_err(io(&source))?;
    let job = WorkerJob {
        source,
        reward: spec.id.clone(),
        robot: spec.robot.clone(),
        sim: spec.sim.clone(),
        train: spec.train.clone(),
        out: out.clone(),
    };
    // The progress lines also land in metrics.jsonl, which is what every executor tails.
    let trained = run_training(
        worker_exe,
        &Compiler::default(),
        robot,
        &job,
        &mut |_| {},
        &|| false,
    )
    .map_err(io(&out))?;
    let trained = match trained {
        Ok(t) => t,
        Err(f) => return Ok(Err(f)),
    };
    // The policy is read from where this runner told the worker to write it, never from a path
    // the worker reports; statistics and weights that cannot be read as bounded, valid data fail
    // the candidate, not the run.
    match score(spec, robot, &out, trained) {
        Ok(t) => Ok(Ok(t)),
        Err(e) => Ok(Err(Failure::new(
            FailureClass::TrainCrashed,
            format!("the training worker's output is unusable: {e}"),
        ))),
    }
}

fn score(
    spec: &JobSpec,
    robot: &RobotSpec,
    out: &Path,
    trained: Trained,
) -> Result<TrainedJob, SearchError> {
    let stats = TrainingStats::load(&out.join(METRICS_FILE))?;
    let last_file = out.join(POLICY_FILE);
    let terrain = spec.sim.terrain.kind;
    let held = spec.eval.seed;
    let last_policy = evaluate(spec, robot, &last_file, terrain, held)?.fitness;
    let (mut policy, mut selected_iteration, mut evaluation) =
        (last_file.clone(), None, last_policy);
    let mut validation = None;
    if spec.eval.choice == PolicyChoice::Validated {
        // The last weights stand for the checkpoint written with them at the end.
        let last = stats.iterations.len() as u64;
        let mut cps = checkpoints(&out.join(CHECKPOINT_DIR))?;
        cps.retain(|(n, _)| *n < last);
        cps.push((last, last_file.clone()));
        let v = validate(spec, robot, &cps)?;
        if let Some(best) = v.best()
            && best.policy != last_file
        {
            evaluation = evaluate(spec, robot, &best.policy, terrain, held)?.fitness;
            policy = best.policy.clone();
            selected_iteration = Some(best.iteration);
        }
        validation = Some(v);
    }
    let mut terrains = Vec::new();
    for &kind in &spec.eval.terrains {
        let e = if kind == terrain {
            evaluation
        } else {
            evaluate(spec, robot, &policy, kind, held)?.fitness
        };
        terrains.push((kind, e));
    }
    Ok(TrainedJob {
        trained,
        policy,
        selected_iteration,
        last_policy,
        evaluation,
        terrains,
        validation,
        learning_auc: stats.learning_auc(),
        human_corr: stats.mean_human_corr(),
    })
}

/// Scores every one of `checkpoints` (iterations done, file; in order) on validation episodes
/// of each terrain [`PolicyChoice::Validated`] names.
fn validate(
    spec: &JobSpec,
    robot: &RobotSpec,
    checkpoints: &[(u64, PathBuf)],
) -> Result<Validation, SearchError> {
    let terrains = if spec.eval.terrains.is_empty() {
        vec![spec.sim.terrain.kind]
    } else {
        spec.eval.terrains.clone()
    };
    let seed = spec.eval.seed ^ VALIDATION_SEED;
    let mut scores = Vec::new();
    for (iteration, policy) in checkpoints {
        let (mut success_rate, mut no_fall_speed) = (Vec::new(), Vec::new());
        for &kind in &terrains {
            let e = evaluate(spec, robot, policy, kind, seed)?;
            success_rate.push((kind, e.fitness.success_rate));
            no_fall_speed.push((kind, e.no_fall_speed));
        }
        let s = ValidationScore {
            iteration: *iteration,
            policy: policy.clone(),
            success_rate,
            no_fall_speed,
        };
        tracing::info!(
            iteration,
            success = s.success(),
            worst = s.worst(),
            "validated checkpoint"
        );
        scores.push(s);
    }
    Ok(Validation { seed, scores })
}

/// Deterministic actions on `episodes` of the plan seeded with `seed` (the held seed, or the
/// validation seed), which is apart from every training seed.
fn evaluate(
    spec: &JobSpec,
    robot: &RobotSpec,
    policy: &Path,
    terrain: TerrainKind,
    seed: u64,
) -> Result<stride_rl::EvalResult, SearchError> {
    let err = |e: stride_rl::RlError| SearchError::Eval {
        policy: policy.to_path_buf(),
        reason: e.to_string(),
    };
    let ckpt = Checkpoint::load(policy).map_err(err)?;
    let p = &spec.eval;
    let cfg = EvalConfig {
        terrain,
        level: 0,
        episodes: p.episodes,
        episode_length: p.episode_length_s,
        seed,
        threads: p.threads,
        target_speed: p.target_speed,
        command: Some(p.command),
        record: false,
    };
    stride_rl::evaluate(&ckpt, robot.clone(), &cfg).map_err(err)
}

/// The checkpoints of a training (`iter_NNNNNN.json`: iterations done, path), in order.
fn checkpoints(dir: &Path) -> Result<Vec<(u64, PathBuf)>, SearchError> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(out);
    };
    for e in entries {
        let p = e.map_err(io(dir))?.path();
        if let Some(n) = checkpoint_iteration(&p) {
            out.push((n, p));
        }
    }
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn score(iteration: u64, success: [f64; 2], no_fall_speed: [f64; 2]) -> ValidationScore {
        let t = [TerrainKind::Flat, TerrainKind::Wave];
        ValidationScore {
            iteration,
            policy: PathBuf::from(format!("iter_{iteration}.json")),
            success_rate: t.into_iter().zip(success).collect(),
            no_fall_speed: t.into_iter().zip(no_fall_speed).collect(),
        }
    }

    fn kept(scores: Vec<ValidationScore>) -> u64 {
        let v = Validation { seed: 0, scores };
        v.best().expect("scores to choose from").iteration
    }

    #[test]
    fn validation_keeps_the_most_success_then_the_best_worst_terrain_then_the_later() {
        // Speed does not buy back falls: 2 of 32 more wave episodes succeed at 1 300 than at the
        // end, whose no-fall speed is higher on every terrain (the default run's final stage).
        let fast = score(2605, [1.0, 0.875], [2.62, 1.90]);
        let steady = score(1300, [0.969, 0.938], [1.80, 1.80]);
        assert_eq!(kept(vec![steady, fast]), 1300);
        // Equal success: the worst terrain's no-fall speed decides, whichever terrain it is.
        let slow_wave = score(100, [0.5, 0.5], [2.0, 0.4]);
        let even = score(200, [0.5, 0.5], [0.9, 0.8]);
        assert_eq!(kept(vec![even, slow_wave]), 200);
        // A full tie keeps the later policy.
        assert_eq!(
            kept(vec![
                score(7, [0.0; 2], [0.3; 2]),
                score(9, [0.0; 2], [0.3; 2])
            ]),
            9
        );
        // Nothing succeeds: as before, the worst terrain's no-fall speed.
        assert_eq!(
            kept(vec![
                score(1, [0.0; 2], [1.2, 0.9]),
                score(2, [0.0; 2], [1.0, 0.6])
            ]),
            1
        );
        assert!(
            Validation {
                seed: 0,
                scores: vec![]
            }
            .best()
            .is_none()
        );
    }
}
