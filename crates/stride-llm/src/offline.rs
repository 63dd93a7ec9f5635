//! The offline proposer: the default backend when no LLM endpoint is configured, always labelled
//! `offline-proposer`. It is a real, deterministic (per seed and sample index) search over a library
//! of locomotion reward terms — the standard legged_gym / humanoid-gym terms plus sprint
//! biomechanics — that answers in the same form as an LLM (a short analysis and one fenced block),
//! so the rest of the pipeline cannot tell the difference.
//!
//! First request: pick terms from the task text, then K diverse candidates by sampling optional
//! terms and jittering weights. Reflection request: parse the previous best candidate (its own
//! `t.add("name", W * …)` lines) and the statistics lines of the feedback, and revise with the STRIDE
//! rules — rescale dominant terms, retune or drop near-constant ones, drop terms uncorrelated with
//! success, strengthen stability after falls, push speed when the robot is stable but slow — and,
//! in every sample but the first, one exploratory move on top, so the K revisions differ.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use crate::chat::{ChatBackend, ChatReply, ChatRequest, Role, Usage};
use crate::error::LlmError;
use crate::replay::request_key;

/// One term of the library: a named per-step value, its default weight (per second; multiplied
/// by dt, except one-off events) and the task words that call for it.
struct TermDef {
    name: &'static str,
    expr: &'static str,
    weight: f64,
    per_step: bool,
    core: bool,
    keywords: &'static [&'static str],
}

const LIBRARY: &[TermDef] = &[
    TermDef {
        name: "forward_speed",
        expr: "clamp(s.base_lin_vel_world[0], -1.0, 1.5 * s.command[0])",
        weight: 2.0,
        per_step: true,
        core: true,
        keywords: &[],
    },
    TermDef {
        name: "track_speed",
        expr: "exp_kernel(s.base_lin_vel_world[0] - s.command[0], 0.5)",
        weight: 1.0,
        per_step: true,
        core: true,
        keywords: &[],
    },
    TermDef {
        name: "upright",
        expr: "-(square(s.projected_gravity[0]) + square(s.projected_gravity[1]))",
        weight: 5.0,
        per_step: true,
        core: true,
        keywords: &[],
    },
    TermDef {
        name: "alive",
        expr: "1.0",
        weight: 2.0,
        per_step: true,
        core: true,
        keywords: &[],
    },
    TermDef {
        name: "termination",
        expr: "if s.fallen { -1.0 } else { 0.0 }",
        weight: 2.0,
        per_step: false,
        core: true,
        keywords: &[],
    },
    TermDef {
        name: "action_rate",
        expr: "-sum_sq_diff(&s.action, &s.last_action, s.num_joints as usize)",
        weight: 0.05,
        per_step: true,
        core: true,
        keywords: &[],
    },
    TermDef {
        name: "torque",
        expr: "-sum_sq(&s.joint_torque, s.num_joints as usize)",
        weight: 1e-5,
        per_step: true,
        core: true,
        keywords: &[],
    },
    TermDef {
        name: "gait_contact",
        expr: "gait_contact(s)",
        weight: 1.5,
        per_step: true,
        core: false,
        keywords: &["walk", "step", "alternat", "gait"],
    },
    TermDef {
        name: "feet_air_time",
        expr: "feet_air_time(s)",
        weight: 2.0,
        per_step: false,
        core: false,
        keywords: &["step", "swing", "walk", "run", "sprint"],
    },
    TermDef {
        name: "lateral_vel",
        expr: "-square(s.base_lin_vel_world[1] - s.command[1])",
        weight: 1.0,
        per_step: true,
        core: false,
        keywords: &["straight", "forward"],
    },
    TermDef {
        name: "yaw_rate",
        expr: "-square(s.base_ang_vel_world[2] - s.command[2])",
        weight: 0.5,
        per_step: true,
        core: false,
        keywords: &["twist", "straight"],
    },
    TermDef {
        name: "base_height",
        expr: "-square(s.base_height - s.base_height_nominal)",
        weight: 20.0,
        per_step: true,
        core: false,
        keywords: &["upright", "height"],
    },
    TermDef {
        name: "vertical_vel",
        expr: "-square(s.base_lin_vel_world[2])",
        weight: 0.5,
        per_step: true,
        core: false,
        keywords: &["smooth", "bounce"],
    },
    TermDef {
        name: "joint_limits",
        expr: "-joint_limits(s)",
        weight: 5.0,
        per_step: true,
        core: false,
        keywords: &["smooth", "joint"],
    },
    TermDef {
        name: "body_contact",
        expr: "if s.body_contact { -1.0 } else { 0.0 }",
        weight: 1.0,
        per_step: true,
        core: false,
        keywords: &["fall"],
    },
    TermDef {
        name: "flight_phase",
        expr: "if !s.foot_contact[LEFT_FOOT] && !s.foot_contact[RIGHT_FOOT] { 1.0 } else { 0.0 }",
        weight: 0.5,
        per_step: true,
        core: false,
        keywords: &["flight", "run", "sprint"],
    },
    TermDef {
        name: "hip_swing",
        expr: "(s.joint_pos[L_HIP_PITCH] - s.joint_pos[R_HIP_PITCH]).abs().min(1.5)",
        weight: 0.4,
        per_step: true,
        core: false,
        keywords: &["hip", "sprint", "stride"],
    },
    TermDef {
        name: "knee_flexion",
        expr: "tolerance(s.joint_pos[L_KNEE].max(s.joint_pos[R_KNEE]), 1.0, 1.6, 0.5)",
        weight: 0.3,
        per_step: true,
        core: false,
        keywords: &["knee", "fold"],
    },
    TermDef {
        name: "torso_lean",
        expr: "tolerance(s.base_rpy[1], 0.1, 0.25, 0.2)",
        weight: 0.3,
        per_step: true,
        core: false,
        keywords: &["lean", "torso"],
    },
    TermDef {
        name: "arm_leg_opposition",
        expr: "clamp(-(s.joint_pos[L_HIP_PITCH] - s.joint_pos[R_HIP_PITCH]) * (s.joint_pos[L_SHOULDER_PITCH] - s.joint_pos[R_SHOULDER_PITCH]), -0.5, 0.5)",
        weight: 0.3,
        per_step: true,
        core: false,
        keywords: &["arm", "opposit"],
    },
    TermDef {
        name: "elbow_bend",
        expr: "-((s.joint_pos[L_ELBOW] - 1.5).abs() + (s.joint_pos[R_ELBOW] - 1.5).abs())",
        weight: 0.1,
        per_step: true,
        core: false,
        keywords: &["elbow"],
    },
    TermDef {
        name: "no_knock_knees",
        expr: "-(0.12 - (s.foot_pos[LEFT_FOOT][1] - s.foot_pos[RIGHT_FOOT][1]).abs()).max(0.0)",
        weight: 2.0,
        per_step: true,
        core: false,
        keywords: &["knock", "inward", "hip width"],
    },
    TermDef {
        name: "step_length",
        expr: "(s.foot_pos[LEFT_FOOT][0] - s.foot_pos[RIGHT_FOOT][0]).abs().min(0.9)",
        weight: 0.3,
        per_step: true,
        core: false,
        keywords: &["step length", "steps of", "stride"],
    },
];

const HELPERS: &str = r#"fn gait_contact(s: &State) -> f64 {
    let mut g = 0.0;
    for f in 0..(s.num_feet as usize).min(2) {
        let stance = if f == LEFT_FOOT { s.gait_phase < 0.5 } else { s.gait_phase >= 0.5 };
        if s.foot_contact[f] == stance {
            g += 1.0;
        }
    }
    g
}

fn feet_air_time(s: &State) -> f64 {
    let mut a = 0.0;
    for f in 0..(s.num_feet as usize).min(2) {
        if s.foot_first_contact[f] {
            a += s.foot_last_air_time[f].min(0.5) - 0.2;
        }
    }
    a
}

fn joint_limits(s: &State) -> f64 {
    let mut v = 0.0;
    for i in 0..s.num_joints as usize {
        v += limit_violation(s.joint_pos[i], s.joint_pos_lower[i], s.joint_pos_upper[i], 0.05);
    }
    v
}
"#;

impl TermDef {
    /// Whether the (lower-cased) task text asks for this term.
    fn asked_by(&self, text: &str) -> bool {
        self.keywords.iter().any(|k| text.contains(k))
    }
}

/// The terms that reward the task itself (forward progress at the commanded speed).
const PROGRESS: &[&str] = &["forward_speed", "track_speed"];

fn term(name: &str) -> Option<&'static TermDef> {
    LIBRARY.iter().find(|t| t.name == name)
}

/// A candidate: terms with weights.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// (term name, weight), in library order.
    pub terms: Vec<(String, f64)>,
}

impl Candidate {
    /// Rust source in the format the parser below reads back.
    pub fn render(&self) -> String {
        let mut body = String::new();
        for (name, w) in &self.terms {
            let Some(d) = term(name) else { continue };
            let dt = if d.per_step { " * s.dt" } else { "" };
            body.push_str(&format!(
                "    total += t.add(\"{name}\", {w:.6e} * ({}){dt});\n",
                d.expr
            ));
        }
        format!(
            "{HELPERS}\npub fn compute_reward(s: &State, p: &Progress, t: &mut Terms) -> f64 {{\n    let mut total = 0.0;\n{body}    total\n}}\n"
        )
    }

    /// Reads a candidate back from source this proposer rendered.
    pub fn parse(source: &str) -> Option<Candidate> {
        let mut terms = Vec::new();
        for line in source.lines() {
            let Some(rest) = line.trim().strip_prefix("total += t.add(\"") else {
                continue;
            };
            let (name, rest) = rest.split_once("\", ")?;
            let w: f64 = rest.split(" * ").next()?.trim().parse().ok()?;
            if term(name).is_some() {
                terms.push((name.to_string(), w));
            }
        }
        (!terms.is_empty()).then_some(Candidate { terms })
    }

    /// The weight of term `name`, if the candidate has it.
    pub fn weight(&self, name: &str) -> Option<f64> {
        self.terms.iter().find(|(n, _)| n == name).map(|(_, w)| *w)
    }

    fn weight_mut(&mut self, name: &str) -> Option<&mut f64> {
        self.terms
            .iter_mut()
            .find(|(n, _)| n == name)
            .map(|(_, w)| w)
    }
}

/// Statistics of one component, as the reflection text lists them.
#[derive(Debug, Clone, PartialEq)]
pub struct ComponentStats {
    /// Component name.
    pub name: String,
    /// Largest per-iteration mean.
    pub max: f64,
    /// Mean over training.
    pub mean: f64,
    /// Smallest per-iteration mean.
    pub min: f64,
    /// Correlation with success.
    pub corr: Option<f64>,
}

/// Parses lines like `component forward_speed: max 0.03 mean 0.01 min 0.00 corr 0.42` and
/// `success_rate 0.25`, `fall_rate 0.5`, `mean_speed 0.8` from reflection feedback.
pub fn parse_feedback(
    text: &str,
) -> (Vec<ComponentStats>, std::collections::BTreeMap<String, f64>) {
    let mut comps = Vec::new();
    let mut scalars = std::collections::BTreeMap::new();
    for line in text.lines() {
        let l = line.trim();
        if let Some(rest) = l.strip_prefix("component ") {
            let Some((name, nums)) = rest.split_once(':') else {
                continue;
            };
            let toks: Vec<&str> = nums.split_whitespace().collect();
            let get = |k: &str| {
                toks.windows(2)
                    .find(|w| w[0] == k)
                    .and_then(|w| w[1].parse::<f64>().ok())
            };
            if let (Some(max), Some(mean), Some(min)) = (get("max"), get("mean"), get("min")) {
                comps.push(ComponentStats {
                    name: name.trim().to_string(),
                    max,
                    mean,
                    min,
                    corr: get("corr"),
                });
            }
        } else if let Some((k, v)) = l.split_once(' ')
            && let Ok(v) = v.trim().parse::<f64>()
        {
            scalars.insert(k.trim_end_matches(':').to_string(), v);
        }
    }
    (comps, scalars)
}

/// One exploratory change to `c` that the statistics do not dictate; returns its note.
fn explore_move(c: &mut Candidate, task_text: &str, rng: &mut Pcg64) -> String {
    let text = task_text.to_lowercase();
    let missing: Vec<&TermDef> = LIBRARY
        .iter()
        .filter(|d| !c.terms.iter().any(|(n, _)| n == d.name))
        .collect();
    let asked: Vec<&TermDef> = missing
        .iter()
        .copied()
        .filter(|d| d.asked_by(&text))
        .collect();
    let optional: Vec<String> = c
        .terms
        .iter()
        .filter(|(n, _)| term(n).is_some_and(|d| !d.core))
        .map(|(n, _)| n.clone())
        .collect();
    let tunable: Vec<usize> = (0..c.terms.len())
        .filter(|&i| c.terms[i].0 != "alive")
        .collect();
    let roll = rng.random_range(0..4u32);
    if roll == 0 && !missing.is_empty() {
        let pool = if asked.is_empty() { &missing } else { &asked };
        let d = pool[rng.random_range(0..pool.len())];
        c.terms.push((d.name.to_string(), d.weight));
        return format!("exploring: added `{}`", d.name);
    }
    if roll == 1 && optional.len() > 1 {
        let name = &optional[rng.random_range(0..optional.len())];
        c.terms.retain(|(n, _)| n != name);
        return format!("exploring: dropped `{name}`");
    }
    if tunable.is_empty() {
        return "exploring: nothing to change".into();
    }
    let (name, w) = &mut c.terms[tunable[rng.random_range(0..tunable.len())]];
    let f = if rng.random_bool(0.5) { 2.0 } else { 0.5 };
    *w *= f;
    format!("exploring: `{name}` weighted {f}×")
}

/// The offline proposer.
pub struct OfflineProposer {
    seed: u64,
}

impl OfflineProposer {
    /// A proposer whose choices are a function of `seed`, the request and the sample index.
    pub fn new(seed: u64) -> OfflineProposer {
        OfflineProposer { seed }
    }

    fn rng(&self, request: &ChatRequest, index: usize) -> Pcg64 {
        let key = request_key(request, index);
        let h = u64::from_str_radix(&key[..16], 16).unwrap_or(0);
        Pcg64::seed_from_u64(self.seed ^ h)
    }

    /// K-diverse initial candidates from the task text.
    pub fn initial(&self, task_text: &str, rng: &mut Pcg64) -> Candidate {
        let text = task_text.to_lowercase();
        let mut terms = Vec::new();
        for d in LIBRARY {
            let wanted = d.core || d.asked_by(&text);
            // Optional terms the task does not ask for still appear sometimes, for diversity.
            let keep = wanted || rng.random_bool(0.2);
            if keep {
                let jitter = if d.core && d.name == "alive" {
                    1.0
                } else {
                    (rng.random_range(-0.7f64..0.7)).exp()
                };
                terms.push((d.name.to_string(), d.weight * jitter));
            }
        }
        Candidate { terms }
    }

    /// Revises `best` from the feedback statistics; returns the candidate and what was changed.
    ///
    /// Sample 0 applies every rule the statistics fire. The other samples (`explore`) are what
    /// sampling at temperature gives an LLM: each fired rule is taken with probability 3/4, and one
    /// move the statistics do not dictate is added — reweight one term 2× or ½×, add a library term
    /// the candidate lacks (task terms first), or drop an optional term. Without these moves the K
    /// revisions differed only by a ±20 % weight jitter, and in four default runs the third
    /// iteration never beat the second.
    pub fn revise(
        &self,
        best: &Candidate,
        feedback: &str,
        task_text: &str,
        explore: bool,
        rng: &mut Pcg64,
    ) -> (Candidate, Vec<String>) {
        let (comps, scalars) = parse_feedback(feedback);
        let mut c = best.clone();
        let mut notes = Vec::new();
        let magnitudes: Vec<f64> = comps
            .iter()
            .map(|s| s.mean.abs())
            .filter(|m| *m > 0.0)
            .collect();
        let mut sorted = magnitudes.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
        let fall_rate = scalars.get("fall_rate").copied().unwrap_or(0.0);
        let success = scalars.get("success_rate").copied().unwrap_or(0.0);
        let take = |rng: &mut Pcg64| !explore || rng.random_bool(0.75);
        for s in &comps {
            let core = term(&s.name).is_some_and(|d| d.core);
            if !take(rng) {
                continue;
            }
            let dominant = median > 0.0 && s.mean.abs() > 8.0 * median && s.name != "alive";
            // The term that pays for the task is meant to dominate while the robot is below the
            // target: cutting forward speed 3× is what made every third-iteration revision of a
            // default run stand still (0.585 → ≤ 0.002 m/s), while cutting dominant shaping
            // terms helped (0.049 → 0.585).
            if dominant && PROGRESS.contains(&s.name.as_str()) && success < 0.5 {
                notes.push(format!(
                    "`{}` dominates, but it pays for the task and the robot is below the target: kept",
                    s.name
                ));
            } else if dominant {
                if let Some(w) = c.weight_mut(&s.name) {
                    *w /= 3.0;
                    notes.push(format!(
                        "`{}` dominates (mean {:.3e} vs median {:.3e}): scaled down 3×",
                        s.name, s.mean, median
                    ));
                }
            } else if (s.max - s.min).abs() <= 0.05 * s.mean.abs() + 1e-9 && !core {
                c.terms.retain(|(n, _)| n != &s.name);
                notes.push(format!(
                    "`{}` is nearly constant ({:.3e}..{:.3e}): dropped",
                    s.name, s.min, s.max
                ));
            } else if s.corr.is_some_and(|r| r.abs() < 0.05) && !core {
                c.terms.retain(|(n, _)| n != &s.name);
                notes.push(format!(
                    "`{}` is uncorrelated with success: dropped",
                    s.name
                ));
            }
        }
        let fire = take(rng);
        if fall_rate > 0.2 && fire {
            for (name, f) in [("upright", 1.5), ("alive", 1.3), ("termination", 1.5)] {
                if let Some(w) = c.weight_mut(name) {
                    *w *= f;
                }
            }
            if c.weight_mut("body_contact").is_none() {
                c.terms.push(("body_contact".into(), 1.0));
            }
            notes.push(format!(
                "falls in {:.0} % of episodes: stability terms strengthened",
                100.0 * fall_rate
            ));
        } else if success < 0.5 && fire {
            if let Some(w) = c.weight_mut("forward_speed") {
                *w *= 1.5;
            }
            notes.push(format!(
                "stable but only {:.0} % successes: forward speed weighted up 1.5×",
                100.0 * success
            ));
        }
        if explore {
            notes.push(explore_move(&mut c, task_text, rng));
        }
        // A small random step on top.
        for (_, w) in c.terms.iter_mut() {
            *w *= rng.random_range(-0.2f64..0.2).exp();
        }
        c.terms.sort_by_key(|(n, _)| {
            LIBRARY
                .iter()
                .position(|d| d.name == n)
                .unwrap_or(usize::MAX)
        });
        (c, notes)
    }
}

impl ChatBackend for OfflineProposer {
    fn label(&self) -> String {
        "offline-proposer".into()
    }

    fn complete(&self, request: &ChatRequest) -> Result<ChatReply, LlmError> {
        self.complete_sample(request, 0)
    }

    fn complete_sample(&self, request: &ChatRequest, index: usize) -> Result<ChatReply, LlmError> {
        let mut rng = self.rng(request, index);
        let users: Vec<&str> = request
            .messages
            .iter()
            .filter(|m| m.role == Role::User)
            .map(|m| m.content.as_str())
            .collect();
        let previous = request
            .messages
            .iter()
            .rev()
            .find(|m| m.role == Role::Assistant)
            .and_then(|m| Candidate::parse(&m.content));
        let (candidate, analysis) = match (previous, users.last()) {
            (Some(best), Some(feedback)) if users.len() > 1 => {
                let task = users.first().copied().unwrap_or("");
                let (c, notes) = self.revise(&best, feedback, task, index > 0, &mut rng);
                let why = if notes.is_empty() {
                    "No rule fired; weights perturbed slightly.".to_string()
                } else {
                    notes.join("; ") + "."
                };
                (c, format!("Revision of the best reward so far. {why}"))
            }
            _ => {
                let task = users.first().copied().unwrap_or("");
                let c = self.initial(task, &mut rng);
                let names: Vec<String> = c.terms.iter().map(|(n, _)| n.clone()).collect();
                (
                    c,
                    format!("Terms chosen for the task: {}.", names.join(", ")),
                )
            }
        };
        let text = format!(
            "(offline proposer) {analysis}\n\n```rust\n{}```\n",
            candidate.render()
        );
        Ok(ChatReply {
            text,
            truncated: false,
            usage: Usage::default(),
            cost_usd: 0.0,
            backend: self.label(),
            attempts: 1,
        })
    }
}
