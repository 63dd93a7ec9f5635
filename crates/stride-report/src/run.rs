//! Everything a report shows about one run, read from its directory: `summary.json`, the run
//! store (candidates, their code, replies, reflections) and each training's `metrics.jsonl`.

use std::path::{Path, PathBuf};

use stride_rl::METRICS_FILE;
use stride_search::job::TRAIN_DIR;
use stride_search::{CandidateKind, CandidateRecord, STORE_FILE, Status, Store, Summary};

use crate::RunReportError;
use crate::curves::Curves;
use crate::media::Media;

/// One row of the per-iteration table.
#[derive(Debug, Clone, PartialEq)]
pub struct IterationRow {
    /// Iteration.
    pub iteration: i64,
    /// Best held fitness of this iteration's trained candidates \[m/s\].
    pub best_fitness: Option<f64>,
    /// Mean held fitness of this iteration's trained candidates \[m/s\].
    pub mean_fitness: Option<f64>,
    /// Best held success rate of this iteration's trained candidates.
    pub best_success: Option<f64>,
    /// The best so far (this iteration included): id and fitness.
    pub best_so_far: Option<(String, f64)>,
    /// Replies of this iteration (repairs included) that trained, over those that finished.
    pub code_success: Option<f64>,
    /// LLM input + output tokens of this iteration's replies.
    pub tokens: u64,
    /// LLM cost of this iteration's replies \[USD\].
    pub cost_usd: f64,
}

/// The LLM reply a candidate came from.
#[derive(Debug, Clone)]
pub struct Reply {
    /// Its text.
    pub text: String,
    /// Input + output tokens.
    pub tokens: u64,
    /// Cost \[USD\].
    pub cost_usd: f64,
}

/// One candidate and its training.
#[derive(Debug, Clone)]
pub struct Candidate {
    /// Its record in the store.
    pub record: CandidateRecord,
    /// The LLM reply it came from (none for baselines and the final stage).
    pub reply: Option<Reply>,
    /// Its training's series.
    pub curves: Curves,
}

/// A reflection the LLM was given after an iteration.
#[derive(Debug, Clone)]
pub struct Reflection {
    /// Iteration it followed (-1: the human initialisation).
    pub iteration: i64,
    /// Population member it was about (0: the best).
    pub member: u32,
    /// The text.
    pub text: String,
    /// The human's remarks added to it.
    pub human: Option<String>,
}

/// A run's results on one terrain.
#[derive(Debug, Clone)]
pub struct TerrainRun {
    /// Terrain.
    pub terrain: String,
    /// The per-iteration table.
    pub rows: Vec<IterationRow>,
    /// Every candidate of the terrain: searched, baselines and final seeds.
    pub candidates: Vec<Candidate>,
    /// The reflections, in order.
    pub reflections: Vec<Reflection>,
    /// Id of the best reward (the last best so far).
    pub best: Option<String>,
    /// Id of the best before it changed to [`TerrainRun::best`].
    pub previous_best: Option<String>,
    /// The final policy's video and pose strip on each terrain it was evaluated on (or on this
    /// terrain when there was no final stage), in terrain order.
    pub media: Vec<(String, Media)>,
}

impl TerrainRun {
    /// The candidate with `id`.
    pub fn candidate(&self, id: &str) -> Option<&Candidate> {
        self.candidates.iter().find(|c| c.record.id.as_str() == id)
    }

    /// Searched candidates (LLM and human initialisation), in order.
    pub fn searched(&self) -> impl Iterator<Item = &Candidate> {
        self.candidates
            .iter()
            .filter(|c| c.record.kind.is_searched())
    }

    /// Final-stage seeds.
    pub fn finals(&self) -> impl Iterator<Item = &Candidate> {
        self.candidates
            .iter()
            .filter(|c| matches!(c.record.kind, CandidateKind::Final { .. }))
    }
}

/// One run, as the report shows it.
#[derive(Debug, Clone)]
pub struct RunData {
    /// The run directory.
    pub dir: PathBuf,
    /// Its summary.
    pub summary: Summary,
    /// Per terrain searched.
    pub terrains: Vec<TerrainRun>,
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn max(v: impl Iterator<Item = f64>) -> Option<f64> {
    v.reduce(f64::max)
}

impl RunData {
    /// Reads the run in `dir`.
    pub fn load(dir: &Path) -> Result<RunData, RunReportError> {
        for f in ["summary.json", STORE_FILE] {
            if !dir.join(f).is_file() {
                return Err(RunReportError::Run {
                    path: dir.to_path_buf(),
                    reason: format!("not a stride run directory (no {f})"),
                });
            }
        }
        let summary = Summary::read(dir)?;
        let store = Store::open(dir)?;
        let terrains = summary
            .terrains
            .iter()
            .map(|t| terrain_run(dir, &summary, &store, t))
            .collect::<Result<_, _>>()?;
        Ok(RunData {
            dir: dir.to_path_buf(),
            summary,
            terrains,
        })
    }

    /// The results on `terrain`.
    pub fn terrain(&self, terrain: &str) -> Option<&TerrainRun> {
        self.terrains.iter().find(|t| t.terrain == terrain)
    }
}

fn terrain_run(
    dir: &Path,
    summary: &Summary,
    store: &Store,
    t: &str,
) -> Result<TerrainRun, RunReportError> {
    let mut candidates = Vec::new();
    for record in store.candidates(t)? {
        let reply = match record.place() {
            Some((iteration, sample, attempt)) => store
                .reply(t, iteration as i64, sample, attempt)?
                .map(|r| Reply {
                    tokens: r.reply.usage.input_tokens + r.reply.usage.output_tokens,
                    cost_usd: r.reply.cost_usd,
                    text: r.reply.text,
                }),
            None => None,
        };
        // Ids are the candidates' folders under the run directory, wherever it has moved since.
        let curves = Curves::load(
            &dir.join(record.id.as_str())
                .join(TRAIN_DIR)
                .join(METRICS_FILE),
        )?;
        candidates.push(Candidate {
            record,
            reply,
            curves,
        });
    }
    let mut rows = Vec::new();
    for it in summary.iterations.iter().filter(|i| i.terrain == t) {
        let of_it: Vec<&Candidate> = candidates
            .iter()
            .filter(|c| {
                c.record
                    .place()
                    .is_some_and(|(i, _, _)| i as i64 == it.iteration)
            })
            .collect();
        let trained: Vec<&CandidateRecord> = of_it
            .iter()
            .map(|c| &c.record)
            .filter(|r| r.status() == Status::Trained)
            .collect();
        let fitness: Vec<f64> = trained.iter().filter_map(|r| r.fitness()).collect();
        let finished = of_it
            .iter()
            .filter(|c| c.record.status().is_final())
            .count();
        let replies = || of_it.iter().filter_map(|c| c.reply.as_ref());
        rows.push(IterationRow {
            iteration: it.iteration,
            best_fitness: max(fitness.iter().copied()),
            mean_fitness: mean(&fitness),
            best_success: max(trained.iter().filter_map(|r| r.success_rate())),
            best_so_far: it.best_so_far.as_ref().map(|b| (b.id.clone(), b.fitness)),
            code_success: (finished > 0).then(|| trained.len() as f64 / finished as f64),
            tokens: replies().map(|r| r.tokens).sum(),
            cost_usd: replies().map(|r| r.cost_usd).sum(),
        });
    }
    let mut reflections = Vec::new();
    for iteration in -1..=rows.last().map_or(-1, |r| r.iteration) {
        for member in 0.. {
            let Some((text, human)) = store.feedback(t, iteration, member)? else {
                break;
            };
            reflections.push(Reflection {
                iteration,
                member,
                text,
                human,
            });
        }
    }
    let mut bests: Vec<&str> = rows
        .iter()
        .filter_map(|r| r.best_so_far.as_ref().map(|b| b.0.as_str()))
        .collect();
    bests.dedup();
    let mut shown: Vec<String> = summary
        .final_stage
        .get(t)
        .map(|f| f.per_terrain.keys().cloned().collect())
        .unwrap_or_default();
    if shown.is_empty() {
        shown.push(t.to_string());
    }
    let media = shown
        .into_iter()
        .map(|k| Media::load(&dir.join("media").join(&k)).map(|m| (k, m)))
        .collect::<Result<Vec<_>, _>>()?;
    let best = bests.last().map(|s| s.to_string());
    let previous_best = bests.iter().rev().nth(1).map(|s| s.to_string());
    Ok(TerrainRun {
        terrain: t.to_string(),
        rows,
        candidates,
        reflections,
        best,
        previous_best,
        media,
    })
}
