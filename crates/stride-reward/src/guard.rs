//! Runtime checks of a candidate reward during training. The smoke test sees 640 ordinary
//! states; training reaches body contact, late episode times and higher terrain levels, where a
//! reward may hang, panic, turn NaN in one term or cost milliseconds per call. [`GuardedReward`]
//! watches every call (a start time per thread, the time spent, the totals and every term) and a
//! watchdog thread turns the first fault into a [`Failure`] with its class within a fraction of
//! a second, instead of letting it burn the candidate's whole budget.
//!
//! The timing limits are wall-clock guards, so they are set far from any honest reward: a
//! typical LLM reward costs 0.1–2 µs per call, a control step of the simulator about 50–100 µs.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering::Relaxed};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use stride_sim::State;

use crate::failure::{Failure, FailureClass};
use crate::loader::LoadedReward;
use crate::progress::Progress;
use crate::reward::Reward;
use crate::terms::Terms;

/// One call running longer than this is a hang.
pub const HANG_LIMIT: Duration = Duration::from_secs(3);
/// Time per call beyond which a call is slow \[µs\]: 50 × the slowest honest reward measured,
/// and already as much as a simulator step. A reward is too slow when most calls of a watchdog
/// window are slow: the typical call, not the mean, because on a loaded machine a thread
/// descheduled inside one call adds milliseconds to that call alone (a mean over the window
/// failed good rewards that way, with ten searches sharing two cores).
pub const SLOW_LIMIT_US: f64 = 100.0;
/// Calls a window needs before it is judged.
const MIN_WINDOW_CALLS: u64 = 200;
/// How often the watchdog looks.
const TICK: Duration = Duration::from_millis(50);
/// Length of a window for the mean.
const WINDOW: Duration = Duration::from_secs(1);
/// Threads with a slot of their own; more share slots (the hang check may then miss one).
const SLOTS: usize = 64;

/// Whether a window of `calls` calls, `slow` of them over [`SLOW_LIMIT_US`], shows a reward
/// too slow to train: enough calls to judge, and most of them slow.
fn too_slow(calls: u64, slow: u64) -> bool {
    calls >= MIN_WINDOW_CALLS && 2 * slow > calls
}

/// What the watchdog and the calls share.
struct Watch {
    epoch: Instant,
    /// Per slot: when the running call started \[ns since `epoch`, +1\]; 0 when idle.
    started: [AtomicU64; SLOTS],
    busy_ns: [AtomicU64; SLOTS],
    calls: [AtomicU64; SLOTS],
    slow_calls: [AtomicU64; SLOTS],
    fault: OnceLock<Failure>,
    done: AtomicBool,
}

impl Watch {
    fn now_ns(&self) -> u64 {
        self.epoch.elapsed().as_nanos() as u64 + 1
    }

    fn fault(&self, class: FailureClass, message: String) {
        let _ = self.fault.set(Failure::new(class, message));
    }
}

fn slot() -> usize {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    thread_local! {
        static SLOT: usize = NEXT.fetch_add(1, Relaxed) % SLOTS;
    }
    SLOT.with(|s| *s)
}

/// Where in an episode a fault happened, for the message the LLM reads.
fn situation(s: &State) -> String {
    format!(
        "at t = {:.2} s of the episode (base height {:.2} m, body contact {}, terrain level {})",
        s.episode_time, s.base_height, s.body_contact, s.terrain_level
    )
}

/// A loaded candidate whose every call is checked. Build it, start [`GuardedReward::watch`],
/// train, then [`GuardedReward::finish`].
pub struct GuardedReward {
    inner: LoadedReward,
    watch: Arc<Watch>,
}

impl GuardedReward {
    /// Guards `inner`.
    pub fn new(inner: LoadedReward) -> GuardedReward {
        GuardedReward {
            inner,
            watch: Arc::new(Watch {
                epoch: Instant::now(),
                started: std::array::from_fn(|_| AtomicU64::new(0)),
                busy_ns: std::array::from_fn(|_| AtomicU64::new(0)),
                calls: std::array::from_fn(|_| AtomicU64::new(0)),
                slow_calls: std::array::from_fn(|_| AtomicU64::new(0)),
                fault: OnceLock::new(),
                done: AtomicBool::new(false),
            }),
        }
    }

    /// Starts the watchdog thread: at the first fault (a hang, a slow window, a panic, a
    /// non-finite total or term) it calls `on_fault`, which is expected to end the process (a
    /// hung call cannot be interrupted any other way). Start it before the seal: it is a
    /// thread like the trainer's.
    pub fn watch(&self, on_fault: impl FnOnce(Failure) + Send + 'static) {
        let w = Arc::clone(&self.watch);
        std::thread::spawn(move || {
            let mut window = (Instant::now(), 0u64, 0u64, 0u64);
            while !w.done.load(Relaxed) {
                std::thread::sleep(TICK);
                if let Some(f) = w.fault.get() {
                    return on_fault(f.clone());
                }
                let now = w.now_ns();
                let hung = w
                    .started
                    .iter()
                    .map(|s| s.load(Relaxed))
                    .find(|&t| t != 0 && now.saturating_sub(t) > HANG_LIMIT.as_nanos() as u64);
                if let Some(t) = hung {
                    return on_fault(Failure::new(
                        FailureClass::TrainRewardSlow,
                        format!(
                            "a call of the reward has not returned after {:.1} s: an endless loop or far too much work on some state reached in training",
                            (now - t) as f64 * 1e-9
                        ),
                    ));
                }
                if window.0.elapsed() >= WINDOW {
                    let sum = |a: &[AtomicU64; SLOTS]| a.iter().map(|b| b.load(Relaxed)).sum();
                    let (busy, calls, slow): (u64, u64, u64) =
                        (sum(&w.busy_ns), sum(&w.calls), sum(&w.slow_calls));
                    let (db, dc, ds) = (busy - window.1, calls - window.2, slow - window.3);
                    if too_slow(dc, ds) {
                        let mean_us = db as f64 * 1e-3 / dc as f64;
                        return on_fault(Failure::new(
                            FailureClass::TrainRewardSlow,
                            format!(
                                "{ds} of {dc} calls of the reward in training took over {SLOW_LIMIT_US:.0} µs each ({mean_us:.0} µs per call on average; a reward should cost about a microsecond): remove loops and repeated work"
                            ),
                        ));
                    }
                    window = (Instant::now(), busy, calls, slow);
                }
            }
        });
    }

    /// Stops the watchdog; returns the fault, if one happened after its last look.
    pub fn finish(&self) -> Option<Failure> {
        self.watch.done.store(true, Relaxed);
        self.watch.fault.get().cloned()
    }
}

impl Reward for GuardedReward {
    fn name(&self) -> &str {
        self.inner.name()
    }

    /// Calls the candidate, timing the call; a panic or a non-finite total or term is recorded
    /// as the fault (the watchdog ends training with it) and returns NaN.
    fn evaluate(&self, state: &State, progress: &Progress, terms: &mut Terms) -> f64 {
        let w = &*self.watch;
        let i = slot();
        let t0 = w.now_ns();
        w.started[i].store(t0, Relaxed);
        let r = self.inner.call(state, progress, terms);
        let t1 = w.now_ns();
        w.started[i].store(0, Relaxed);
        w.busy_ns[i].fetch_add(t1 - t0, Relaxed);
        w.calls[i].fetch_add(1, Relaxed);
        if t1 - t0 > (SLOW_LIMIT_US * 1e3) as u64 {
            w.slow_calls[i].fetch_add(1, Relaxed);
        }
        let Ok(total) = r else {
            w.fault(
                FailureClass::TrainPanic,
                format!("the reward panicked {}", situation(state)),
            );
            return f64::NAN;
        };
        if let Some(k) = (0..terms.len()).find(|&k| !terms.value(k).is_finite()) {
            w.fault(
                FailureClass::TrainNonFinite,
                format!(
                    "term \"{}\" was {} {}: guard divisions, square roots, logarithms and exp",
                    terms.name(k),
                    terms.value(k),
                    situation(state)
                ),
            );
            return f64::NAN;
        }
        if !total.is_finite() {
            w.fault(
                FailureClass::TrainNonFinite,
                format!(
                    "the total was {total} {}: guard divisions, square roots, logarithms and exp",
                    situation(state)
                ),
            );
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_descheduled_call_does_not_make_a_fast_reward_slow() {
        // 300 calls of 1 µs in a window, one of them stretched to 200 ms by the scheduler: the
        // mean is 668 µs, over the limit, but only one call is slow.
        let mean_us = (299.0 * 1.0 + 200_000.0) / 300.0;
        assert!(mean_us > SLOW_LIMIT_US);
        assert!(!too_slow(300, 1));
        // A reward slow on most calls is caught; too few calls are not judged.
        assert!(too_slow(300, 151));
        assert!(!too_slow(300, 150));
        assert!(!too_slow(MIN_WINDOW_CALLS - 1, MIN_WINDOW_CALLS - 1));
    }
}
