//! The summary as a table for the terminal.

use super::Summary;

impl Summary {
    /// The summary as a table for the terminal.
    pub fn table(&self) -> String {
        let pct = |v: Option<f64>| v.map_or("—".to_string(), |x| format!("{:.0}%", 100.0 * x));
        let num = |v: Option<f64>| v.map_or("—".to_string(), |x| format!("{x:.3}"));
        let mut out = format!(
            "stride run — method {}, backend {}, task {}, {:.1} min\n",
            self.method,
            self.backend,
            self.task,
            self.elapsed_s / 60.0
        );
        for t in &self.terrains {
            out.push_str(&format!("\n[{t}]\n"));
            out.push_str(
                "iter | candidates: fitness m/s (held success)            | best so far\n",
            );
            for it in self.iterations.iter().filter(|i| &i.terrain == t) {
                let cells: Vec<String> = it
                    .candidates
                    .iter()
                    .map(|c| match c.failure_class {
                        None => format!("{} ({})", num(c.fitness), pct(c.success_rate)),
                        Some(f) => format!("✗{}", f.name()),
                    })
                    .collect();
                let best = it.best_so_far.as_ref().map_or("—".into(), |b| {
                    format!(
                        "{:.3} m/s ({}) {}",
                        b.fitness,
                        pct(Some(b.success_rate)),
                        b.id
                    )
                });
                out.push_str(&format!(
                    "{:>4} | {:<48} | {best}\n",
                    it.iteration,
                    cells.join("  ")
                ));
            }
            if let Some(b) = self.baselines.get(t) {
                for (k, c) in b {
                    out.push_str(&format!(
                        "baseline {k}: fitness {} m/s, success {}\n",
                        num(c.fitness),
                        pct(c.success_rate)
                    ));
                }
            }
            if let Some(sc) = self.scores.get(t) {
                let at = sc
                    .candidate_steps
                    .map_or(String::new(), |n| format!(" at {} k steps", n / 1000));
                out.push_str(&format!(
                    "max success score {}{at} | best fitness {} m/s | code success rate {} | human-normalised score {} | mean corr. with human reward {}\n",
                    pct(sc.max_success_score),
                    num(sc.best_fitness),
                    pct(sc.code_success_rate),
                    num(sc.human_normalised_score),
                    num(sc.mean_human_corr)
                ));
                if let Some(n) = &sc.human_normalised_note {
                    out.push_str(&format!("  (human-normalised score: {n})\n"));
                }
            }
            if let Some(f) = self.final_stage.get(t) {
                out.push_str(&format!(
                    "final ({} seed(s), reward {}): fitness {} m/s, success {} (best seed {})\n",
                    f.seeds.len(),
                    f.reward.as_deref().unwrap_or("—"),
                    num(f.mean_fitness),
                    pct(f.mean_success_rate),
                    pct(f.max_success_rate)
                ));
                for (k, r) in &f.per_terrain {
                    out.push_str(&format!(
                        "  final policy on {k}: fitness {:.3} m/s, success {}, falls {}\n",
                        r.mean_fitness,
                        pct(Some(r.mean_success_rate)),
                        pct(Some(r.mean_fall_rate))
                    ));
                }
            }
        }
        for c in &self.caveats {
            out.push_str(&format!("\nnote: {c}"));
        }
        if !self.caveats.is_empty() {
            out.push('\n');
        }
        out.push_str(&format!(
            "\nLLM: {} replies, {} + {} tokens, ${:.4}\nrun directory: {}\n",
            self.llm.replies,
            self.llm.input_tokens,
            self.llm.output_tokens,
            self.llm.cost_usd,
            self.run_dir.display()
        ));
        out
    }
}
