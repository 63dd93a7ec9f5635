//! What the run tells as it goes: the stage it is in, the summary rewritten after every step
//! (with the time spent across sessions), and the caveats the summary must carry.

use stride_llm::Method;
use stride_sim::TerrainKind;

use super::Runner;
use crate::error::SearchError;
use crate::events::Event;
use crate::summary::{Summary, SummaryHead};

impl Runner<'_> {
    pub(super) fn stage(&self, terrain: TerrainKind, what: String) -> Result<(), SearchError> {
        self.observer.event(&Event::Stage {
            terrain: terrain.name(),
            what: what.clone(),
        });
        self.write_summary(Some(&format!("{terrain}: {what}")), false)
            .map(|_| ())
    }

    pub(super) fn write_summary(
        &self,
        stage: Option<&str>,
        finished: bool,
    ) -> Result<Summary, SearchError> {
        let mut current = self.summary_lock.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(s) = stage {
            *current = s.to_string();
        }
        let elapsed = self.elapsed_before + self.started.elapsed().as_secs_f64();
        let b = &self.cfg.budget;
        let head = SummaryHead {
            run_dir: &self.dir,
            method: self.cfg.method.name(),
            backend: &self.backend.label(),
            task: &self.task.name,
            terrains: &self
                .terrains
                .iter()
                .map(|t| t.name().to_string())
                .collect::<Vec<_>>(),
            iterations: self.cfg.iterations,
            samples: self.cfg.samples,
            budget: serde_json::json!({
                "iterations": self.cfg.iterations,
                "samples": self.cfg.samples,
                "runs": self.cfg.runs,
                "jobs": self.cfg.jobs,
                "threads_per_job": self.cfg.worker_threads(),
                "candidate_minutes": b.candidate_minutes,
                "candidate_steps": b.candidate_steps,
                "final_minutes": b.final_minutes,
                "final_steps": b.final_steps,
                "eval_episodes": b.eval_episodes,
                "repair_retries": b.repair_retries,
            }),
            caveats: self.caveats(),
        };
        let summary = Summary::build(&head, &self.store, elapsed, &current, finished)?;
        summary.write(&self.dir)?;
        self.store.set_meta("elapsed_s", &format!("{elapsed}"))?;
        self.observer.event(&Event::Summary(&summary));
        Ok(summary)
    }

    /// What the summary must say about this configuration before anyone compares its figures.
    pub(super) fn caveats(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.cfg.llm.backend == "offline" {
            out.push(match self.method {
                Method::Stride => "rewards came from the offline proposer (a deterministic search over a term library), not an LLM".to_string(),
                Method::Eureka => "rewards came from the offline proposer, whose revision rules read the fall rate, success rate and correlations of STRIDE's reflection; Eureka's feedback carries none of them, so a STRIDE-vs-Eureka comparison through it measures the proposer's parser, not the methods".to_string(),
            });
        }
        out
    }
}
