//! Loading a compiled reward library and calling it. Only the worker process does this: a reward
//! can crash or hang, and the orchestrator must outlive it.

use std::path::Path;

use stride_sim::State;

use crate::compile::{ENTRY_SYMBOL, LAYOUT_SYMBOL};
use crate::failure::{Failure, FailureClass};
use crate::progress::Progress;
use crate::reward::Reward;
use crate::terms::Terms;

type EntryFn = unsafe extern "C" fn(*const State, *const Progress, *mut Terms, *mut f64) -> i32;
type LayoutFn = unsafe extern "C" fn() -> u64;

/// The reward panicked during a call (the panic was caught inside the library).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Panicked;

/// A loaded candidate reward.
pub struct LoadedReward {
    name: String,
    entry: EntryFn,
    // Keeps the library mapped for as long as `entry` may be called.
    _lib: libloading::Library,
}

/// The layout word the library must report: sizes of State, Terms and Progress.
pub fn expected_layout() -> u64 {
    ((std::mem::size_of::<State>() as u64) << 32)
        | ((std::mem::size_of::<Terms>() as u64) << 16)
        | std::mem::size_of::<Progress>() as u64
}

impl LoadedReward {
    /// Loads `library` and checks its ABI layout.
    pub fn load(library: &Path, name: &str) -> Result<LoadedReward, Failure> {
        let fail = |m: String| Failure::new(FailureClass::Load, m);
        // SAFETY: loading runs the library's initialisers; the library is our own generated crate
        // (no #[ctor]-style code can pass the validator), and this happens only in the sandboxed worker.
        let lib = unsafe { libloading::Library::new(library) }
            .map_err(|e| fail(format!("cannot load {}: {e}", library.display())))?;
        // SAFETY: the symbols have the signatures the generated lib.rs declares.
        let (layout, entry) = unsafe {
            let layout: libloading::Symbol<LayoutFn> = lib
                .get(LAYOUT_SYMBOL.as_bytes())
                .map_err(|e| fail(format!("no layout symbol: {e}")))?;
            let entry: libloading::Symbol<EntryFn> = lib
                .get(ENTRY_SYMBOL.as_bytes())
                .map_err(|e| fail(format!("no entry point: {e}")))?;
            (layout(), *entry)
        };
        if layout != expected_layout() {
            return Err(fail(format!(
                "ABI mismatch: library layout {layout:#x}, host {:#x}",
                expected_layout()
            )));
        }
        Ok(LoadedReward {
            name: name.to_string(),
            entry,
            _lib: lib,
        })
    }

    /// Calls the reward; `Err(Panicked)` if it panicked.
    pub fn call(
        &self,
        state: &State,
        progress: &Progress,
        terms: &mut Terms,
    ) -> Result<f64, Panicked> {
        let mut out = f64::NAN;
        // SAFETY: valid references for the call's duration; the callee catches its own panics.
        let rc = unsafe { (self.entry)(state, progress, terms, &mut out) };
        if rc == 0 { Ok(out) } else { Err(Panicked) }
    }
}

impl Reward for LoadedReward {
    fn name(&self) -> &str {
        &self.name
    }

    /// A panic during training counts as a non-finite reward (the trainer replaces it by 0 and
    /// counts it); the smoke test has already rejected rewards that panic on ordinary states.
    fn evaluate(&self, state: &State, progress: &Progress, terms: &mut Terms) -> f64 {
        self.call(state, progress, terms).unwrap_or(f64::NAN)
    }
}
