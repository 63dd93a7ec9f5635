//! Training and held evaluation: a checked candidate trained in a sandboxed worker, its
//! statistics and policy read back, scored on held episodes (for a final training, the best
//! checkpoint, and on every terrain of the task), and the result recorded.

use std::path::{Path, PathBuf};
use std::time::Instant;

use stride_rl::{Checkpoint, EvalConfig};
use stride_sim::TerrainKind;

use super::{Runner, write};
use crate::error::{SearchError, io};
use crate::events::Event;
use crate::feedback::{Evaluation, TrainingStats};
use crate::store::{CandidateRecord, Status};
use crate::worker::{WorkerJob, run_training};

/// Seed offset of the held evaluation episodes, so they never replay a training episode.
const EVAL_SEED: u64 = 0x5EED_E7A1;

impl Runner<'_> {
    /// Trains a checked candidate in a worker and scores it on held episodes. `final_seed`:
    /// a final-stage training (longer, curriculum, its own seed).
    pub(super) fn train_and_evaluate(
        &self,
        rec: &mut CandidateRecord,
        final_seed: Option<u32>,
    ) -> Result<(), SearchError> {
        let b = &self.cfg.budget;
        self.store.training_started(&rec.id)?;
        self.observer.event(&Event::Candidate {
            id: &rec.id,
            state: "training",
            detail: String::new(),
        });
        let out = rec.dir.join("train");
        if out.exists() {
            // An interrupted training: start it again from nothing.
            std::fs::remove_dir_all(&out).map_err(io(&out))?;
        }
        let terrain: TerrainKind = rec
            .terrain
            .parse()
            .map_err(|e: stride_sim::SimError| SearchError::Setup(e.to_string()))?;
        let mut sim = self.sim.clone();
        sim.terrain.kind = terrain;
        sim.command.lin_vel_x = [self.task.command_speed; 2];
        let mut train = self.train.clone();
        train.threads = self.cfg.worker_threads();
        train.target_speed = self.task.target_speed;
        match final_seed {
            None => {
                train.max_minutes = Some(b.candidate_minutes);
                train.total_steps = b.candidate_steps;
                train.seed = self.cfg.seed;
                train.human_reference = true;
            }
            Some(r) => {
                // The R final trainings share the machine, not J candidates.
                train.threads = self.cfg.threads_for(self.cfg.runs);
                train.max_minutes = Some(b.final_minutes);
                train.total_steps = b.final_steps;
                train.seed = self.cfg.seed + 1 + r as u64;
                train.curriculum = Some(train.curriculum.clone().unwrap_or_default());
            }
        }
        let job = WorkerJob {
            source: rec.dir.join("reward.rs"),
            reward: rec.id.clone(),
            robot: self.cfg.robot.clone(),
            sim,
            train,
            out: out.clone(),
        };
        let id = rec.id.clone();
        let mut on_line = |line: &str| {
            if let Ok(m) = serde_json::from_str::<serde_json::Value>(line) {
                self.observer.event(&Event::Training {
                    id: &id,
                    fraction: m["progress"].as_f64().unwrap_or(0.0),
                    speed: m["mean_speed"].as_f64().unwrap_or(0.0),
                });
            }
        };
        let t0 = Instant::now();
        let result = run_training(
            &self.worker_exe,
            &self.checker.compiler,
            &self.spec,
            &job,
            &mut on_line,
        )
        .map_err(io(&out))?;
        rec.train_s = Some(t0.elapsed().as_secs_f64());
        match result {
            Err(f) => {
                rec.status = Status::Failed;
                rec.failure_class = Some(f.class.name().into());
                rec.message = f.message;
            }
            Ok(trained) => {
                self.observer.event(&Event::Candidate {
                    id: &rec.id,
                    state: "evaluating",
                    detail: String::new(),
                });
                let round = final_seed.unwrap_or(0);
                // The policy is read from where this orchestrator told the worker to write it,
                // never from a path the worker reports; statistics and weights that cannot be
                // read as bounded, valid data fail the candidate, not the run.
                let policy_file = out.join(stride_rl::POLICY_FILE);
                let checked = TrainingStats::load(&out.join("metrics.jsonl")).and_then(|s| {
                    let e = self.evaluate(&policy_file, terrain, round)?;
                    Ok((s, e))
                });
                let (stats, last) = match checked {
                    Ok(v) => v,
                    Err(e) => {
                        rec.status = Status::Failed;
                        rec.failure_class =
                            Some(stride_reward::FailureClass::TrainCrashed.name().into());
                        rec.message = format!("the training worker's output is unusable: {e}");
                        self.store.put_candidate(rec)?;
                        return self.finished(rec);
                    }
                };
                let mut report = serde_json::json!({
                    "terrain": rec.terrain,
                    "policy": policy_file,
                    "last_policy": eval_json(&last),
                });
                let mut e = last;
                if final_seed.is_some() {
                    // A long training can peak and then degrade (seen here once the command
                    // outgrew the policy): keep the checkpoint whose training episodes went
                    // fastest, as people pick checkpoints from their logs, and score it on the
                    // same held episodes.
                    let mut cps = checkpoints(&out.join("checkpoints"))?;
                    cps.push((stats.iterations.len() as u64, policy_file.clone()));
                    if let Some((n, path)) = stats.best_checkpoint(&cps, 100)
                        && path != &policy_file
                    {
                        e = self.evaluate(path, terrain, round)?;
                        report["policy"] = serde_json::json!(path);
                        report["selected_iteration"] = serde_json::json!(n);
                    }
                }
                report["selected"] = eval_json(&e);
                if final_seed.is_some() {
                    // The final policy also runs on every terrain of the task.
                    let policy = report["policy"]
                        .as_str()
                        .map(PathBuf::from)
                        .unwrap_or(policy_file.clone());
                    let mut across = serde_json::Map::new();
                    for name in &self.task.terrains {
                        let kind: TerrainKind = name
                            .parse()
                            .map_err(|e: stride_sim::SimError| SearchError::Setup(e.to_string()))?;
                        let other = if kind == terrain {
                            e
                        } else {
                            self.evaluate(&policy, kind, round)?
                        };
                        self.store.put_evaluation(&rec.id, name, &other)?;
                        across.insert(name.clone(), eval_json(&other));
                    }
                    report["terrains"] = serde_json::Value::Object(across);
                }
                write(
                    &rec.dir.join("eval.json"),
                    &serde_json::to_vec_pretty(&report).unwrap_or_default(),
                )?;
                rec.status = Status::Trained;
                rec.fitness = Some(e.mean_speed);
                rec.success_rate = Some(e.success_rate);
                rec.fall_rate = Some(e.fall_rate);
                rec.episode_length_s = Some(e.episode_length_s);
                rec.human_corr = stats.mean_human_corr();
                rec.env_steps = Some(trained.env_steps);
                rec.stopped_by_time = trained.stopped_by_time;
                rec.learning_auc = stats.learning_auc();
                rec.message = format!(
                    "trained {} iterations, {} env steps in {:.1} s",
                    trained.iterations, trained.env_steps, trained.elapsed_s
                );
                if trained.stopped_by_time {
                    rec.message.push_str(&format!(
                        "; stopped by the {} min time guard before its {} step budget, so this result depends on the machine's speed",
                        job.train.max_minutes.unwrap_or(0.0),
                        job.train.total_steps
                    ));
                }
            }
        }
        self.store.put_candidate(rec)?;
        self.finished(rec)
    }

    /// Held evaluation: deterministic actions on episodes seeded apart from training.
    pub(super) fn evaluate(
        &self,
        policy: &Path,
        terrain: TerrainKind,
        round: u32,
    ) -> Result<Evaluation, SearchError> {
        let err = |e: stride_rl::RlError| SearchError::Eval {
            policy: policy.to_path_buf(),
            reason: e.to_string(),
        };
        let ckpt = Checkpoint::load(policy).map_err(err)?;
        let cfg = EvalConfig {
            terrain,
            level: 0,
            episodes: self.cfg.budget.eval_episodes,
            episode_length: self.task.episode_length_s,
            seed: EVAL_SEED ^ self.cfg.seed.wrapping_add(round as u64),
            threads: self.cfg.worker_threads(),
            target_speed: self.task.target_speed,
            command: Some(self.task.command_speed),
            record: false,
        };
        let r = stride_rl::evaluate(&ckpt, self.spec.clone(), &cfg).map_err(err)?;
        Ok(Evaluation {
            episodes: r.fitness.episodes,
            mean_speed: r.fitness.mean_speed,
            success_rate: r.fitness.success_rate,
            fall_rate: r.fitness.fall_rate,
            episode_length_s: r.fitness.mean_episode_length_s,
        })
    }
}

fn eval_json(e: &Evaluation) -> serde_json::Value {
    serde_json::json!({
        "episodes": e.episodes,
        "mean_speed": e.mean_speed,
        "success_rate": e.success_rate,
        "fall_rate": e.fall_rate,
        "episode_length_s": e.episode_length_s,
    })
}

/// The checkpoints of a training (`iter_NNNNNN.json`: iterations done, path), in order.
fn checkpoints(dir: &Path) -> Result<Vec<(u64, PathBuf)>, SearchError> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(out);
    };
    for e in entries {
        let p = e.map_err(io(dir))?.path();
        let n = p
            .file_stem()
            .and_then(|s| s.to_str())
            .and_then(|s| s.strip_prefix("iter_"))
            .and_then(|s| s.parse::<u64>().ok());
        if let Some(n) = n {
            out.push((n, p));
        }
    }
    out.sort();
    Ok(out)
}
