//! TensorBoard events of `stride run`: one folder per terrain, `RUN_DIR/tb/search/<terrain>/`,
//! so TensorBoard shows each terrain as a run and overlays them on the same tags. The step is
//! the iteration counted from 1 (0: the human initialisation).
//!
//! A resumed run reports every finished iteration again from its store, so the file this session
//! writes holds the whole search: the folder's earlier files are removed when it is opened, and
//! its first event is a session start at step 0, which makes a TensorBoard that had already
//! loaded them drop their points instead of drawing them twice.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use stride_rl::{EventWriter, LogError};
use stride_search::IterationReport;

/// Writes the search's iteration reports as TensorBoard events.
pub struct SearchBoard {
    root: PathBuf,
    writers: Mutex<HashMap<String, EventWriter>>,
}

impl SearchBoard {
    /// Events go under `run_dir/tb/search/`.
    pub fn new(run_dir: &Path) -> SearchBoard {
        SearchBoard {
            root: run_dir.join("tb").join("search"),
            writers: Mutex::new(HashMap::new()),
        }
    }

    /// Writes one iteration's scalars and texts, and flushes them.
    pub fn write(&self, r: &IterationReport) -> Result<(), LogError> {
        let mut writers = self.writers.lock().unwrap_or_else(|e| e.into_inner());
        let w = match writers.entry(r.terrain.clone()) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(e) => {
                e.insert(open(&self.root.join(&r.terrain))?)
            }
        };
        let s = r.step;
        let scalars = [
            ("best_so_far/fitness", r.best_fitness_so_far),
            ("best_so_far/success_rate", r.best_success_so_far),
            ("iteration/best_fitness", r.best_fitness),
            ("iteration/mean_fitness", r.mean_fitness),
            ("iteration/max_success_rate", r.max_success_rate),
            ("iteration/mean_success_rate", r.mean_success_rate),
            ("code/first_attempt_success", r.first_attempt_success),
            ("code/final_success", r.final_success),
            ("llm/input_tokens", Some(r.input_tokens as f64)),
            ("llm/output_tokens", Some(r.output_tokens as f64)),
        ];
        for (tag, v) in scalars {
            if let Some(v) = v {
                w.scalar(tag, s, v)?;
            }
        }
        for (label, source) in &r.rewards {
            w.text(&format!("reward_code/{label}"), s, &fenced("rust", source))?;
        }
        for (m, text) in r.reflections.iter().enumerate() {
            w.text(&format!("reflection/m{m}"), s, &fenced("text", text))?;
        }
        w.flush()
    }
}

fn open(dir: &Path) -> Result<EventWriter, LogError> {
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.file_name()
                .to_string_lossy()
                .starts_with("events.out.tfevents.")
            {
                std::fs::remove_file(e.path()).map_err(|err| LogError {
                    path: e.path(),
                    source: err,
                })?;
            }
        }
    }
    let mut w = EventWriter::create(dir)?;
    w.session_start(0)?;
    Ok(w)
}

/// `text` as a Markdown code block, so TensorBoard shows it as written; the fence is longer than
/// any run of backticks inside (a reflection quotes fenced code).
fn fenced(lang: &str, text: &str) -> String {
    let longest = text.split(|c| c != '`').map(str::len).max().unwrap_or(0);
    let fence = "`".repeat(longest.max(2) + 1);
    format!("{fence}{lang}\n{text}\n{fence}")
}

#[cfg(test)]
mod tests {
    use super::fenced;

    #[test]
    fn a_fence_outgrows_the_backticks_it_holds() {
        assert_eq!(fenced("rust", "fn f() {}"), "```rust\nfn f() {}\n```");
        assert_eq!(
            fenced("text", "see:\n```rust\nx\n```"),
            "````text\nsee:\n```rust\nx\n```\n````"
        );
    }
}
