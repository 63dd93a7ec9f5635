//! Prompt templates (files a user can override) and the environment-as-context builder.
//!
//! The context is the environment's own code, verbatim from the crate sources: the `State` struct,
//! the simulator function that fills it, the per-robot constants, the helper functions; plus the
//! URDF joint and link tables and the task.

use std::path::Path;

use stride_robot::RobotSpec;

use crate::chat::{Message, Role};
use crate::error::LlmError;
use crate::task::Task;

/// Which method's prompts to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// STRIDE: environment code, URDF facts, biomechanics-aware task, statistics-driven reflection.
    #[default]
    Stride,
    /// The Eureka baseline: environment code and task, Eureka-style policy feedback.
    Eureka,
}

impl Method {
    /// Its name in configs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Stride => "stride",
            Method::Eureka => "eureka",
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Method {
    type Err = LlmError;
    fn from_str(s: &str) -> Result<Method, LlmError> {
        match s {
            "stride" => Ok(Method::Stride),
            "eureka" => Ok(Method::Eureka),
            _ => Err(LlmError::Config(format!(
                "unknown method `{s}` (expected stride or eureka)"
            ))),
        }
    }
}

/// The four templates of a method.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Templates {
    /// System prompt.
    pub system: String,
    /// First user message.
    pub initial_user: String,
    /// Reflection message with `{feedback}`.
    pub reflection: String,
    /// Code-format tip, inserted as `{code_tip}`.
    pub code_tip: String,
    /// The rules of reward code, inserted as `{interface_rules}`. Shared by both methods: what
    /// compiles is a fact of the environment, not part of a method.
    pub rules: String,
}

const FILES: [&str; 5] = [
    "system.md",
    "initial_user.md",
    "reflection.md",
    "code_tip.md",
    "rules.md",
];

/// The shared rules template (`prompts/rules.md`).
const RULES: &str = include_str!("../../../prompts/rules.md");

impl Templates {
    /// The built-in templates (`prompts/<method>/`).
    pub fn builtin(method: Method) -> Templates {
        match method {
            Method::Stride => Templates {
                system: include_str!("../../../prompts/stride/system.md").into(),
                initial_user: include_str!("../../../prompts/stride/initial_user.md").into(),
                reflection: include_str!("../../../prompts/stride/reflection.md").into(),
                code_tip: include_str!("../../../prompts/stride/code_tip.md").into(),
                rules: RULES.into(),
            },
            Method::Eureka => Templates {
                system: include_str!("../../../prompts/eureka/system.md").into(),
                initial_user: include_str!("../../../prompts/eureka/initial_user.md").into(),
                reflection: include_str!("../../../prompts/eureka/reflection.md").into(),
                code_tip: include_str!("../../../prompts/eureka/code_tip.md").into(),
                rules: RULES.into(),
            },
        }
    }

    /// The built-in templates with any of `system.md`, `initial_user.md`, `reflection.md`,
    /// `code_tip.md`, `rules.md` found in `dir` replacing them.
    pub fn with_overrides(method: Method, dir: &Path) -> Result<Templates, LlmError> {
        let mut t = Templates::builtin(method);
        if !dir.is_dir() {
            return Err(LlmError::Config(format!(
                "{}: not a folder of prompt templates",
                dir.display()
            )));
        }
        for (name, slot) in FILES.iter().zip([
            &mut t.system,
            &mut t.initial_user,
            &mut t.reflection,
            &mut t.code_tip,
            &mut t.rules,
        ]) {
            let p = dir.join(name);
            if p.exists() {
                *slot = std::fs::read_to_string(&p)
                    .map_err(|e| LlmError::Config(format!("{}: {e}", p.display())))?;
            }
        }
        Ok(t)
    }
}

/// The simulator function that fills `State` after each step, verbatim.
pub fn state_fill_source() -> &'static str {
    let env = include_str!("../../stride-sim/src/env.rs");
    let start = env
        .find("    /// Refreshes `state` from MuJoCo")
        .unwrap_or(0);
    let end = env[start..]
        .find("    fn record_frame")
        .map_or(env.len(), |e| start + e);
    &env[start..end]
}

/// The rules template with the validator's own lists and limits filled in.
pub fn interface_rules(template: &str) -> String {
    fill(
        template,
        &[
            ("allowed_methods", stride_reward::rules_text().trim_end()),
            ("max_terms", &stride_reward::MAX_TERMS.to_string()),
            ("max_term_name", &stride_reward::MAX_TERM_NAME.to_string()),
            ("max_array_len", &stride_reward::MAX_ARRAY_LEN.to_string()),
        ],
    )
    .trim_end()
    .to_string()
}

/// Everything the templates can refer to.
pub struct Context<'a> {
    /// The task.
    pub task: &'a Task,
    /// The robot.
    pub spec: &'a RobotSpec,
    /// Control rate \[Hz\].
    pub control_hz: f64,
    /// The training every candidate gets.
    pub training: TrainingFacts,
}

/// What every candidate's training looks like: facts of the set-up a reward designer needs to
/// size a reward (how much experience a policy gets, what an action does, the gait clock), none
/// of them about how the result is scored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainingFacts {
    /// Environment steps each candidate is trained for.
    pub env_steps: u64,
    /// Environments stepped in parallel.
    pub num_envs: usize,
    /// Control steps per environment between two PPO updates.
    pub rollout_steps: usize,
    /// Longest training episode \[s\].
    pub episode_s: f64,
    /// Period of the gait clock `State::gait_phase` \[s\].
    pub gait_period: f64,
}

impl TrainingFacts {
    /// The facts in words, for `{training_facts}`.
    fn text(&self, spec: &RobotSpec, control_hz: f64) -> String {
        let per_update = (self.num_envs * self.rollout_steps).max(1) as u64;
        let updates = self.env_steps.div_ceil(per_update);
        let per_env_s = self.env_steps as f64 / self.num_envs.max(1) as f64 / control_hz;
        format!(
            "Each candidate reward trains a new policy from scratch (PPO, {} environments in parallel, {} control steps per environment between updates) for {} environment steps: {} updates, about {:.0} s of experience per environment, in training episodes of up to {} s. Nothing carries over between candidates, so the reward has to teach the task to a random policy within this budget.\nAn action sets each joint's PD target to its default angle + {} rad × action. The gait clock `s.gait_phase` repeats every {} s (`s.gait_period`); a reward that wants another stepping rate can keep its own clock from `s.episode_time`.",
            self.num_envs,
            self.rollout_steps,
            self.env_steps,
            updates,
            per_env_s,
            self.episode_s,
            spec.config.action_scale,
            self.gait_period
        )
    }
}

fn fill(template: &str, vars: &[(&str, &str)]) -> String {
    let mut out = template.to_string();
    for (k, v) in vars {
        out = out.replace(&format!("{{{k}}}"), v);
    }
    out
}

impl Context<'_> {
    fn vars(&self, t: &Templates) -> Vec<(&'static str, String)> {
        let r = &self.spec.robot;
        vec![
            ("task_description", self.task.description.trim().to_string()),
            ("success_criterion", self.task.success_criterion()),
            (
                "robot_summary",
                format!(
                    "`{}`: {} actuated joints, {:.1} kg, {:.2} m tall standing, base link `{}`, feet {}.\n{}",
                    r.name,
                    r.num_dofs(),
                    r.total_mass(),
                    self.spec.standing_height(),
                    self.spec.config.base_link,
                    self.spec.config.feet.join(", "),
                    self.spec.config.notes
                ),
            ),
            ("joint_table", self.spec.joint_table()),
            ("link_table", self.spec.link_table()),
            ("control_hz", format!("{}", self.control_hz.round())),
            (
                "training_facts",
                self.training.text(self.spec, self.control_hz),
            ),
            (
                "state_source",
                stride_sim::STATE_SOURCE.trim_end().to_string(),
            ),
            (
                "state_fill_source",
                state_fill_source().trim_end().to_string(),
            ),
            (
                "robot_constants",
                stride_reward::prelude::robot_constants(self.spec)
                    .trim_end()
                    .to_string(),
            ),
            (
                "helpers_source",
                stride_reward::prelude::HELPERS_RS.trim_end().to_string(),
            ),
            ("code_tip", t.code_tip.trim().to_string()),
            ("interface_rules", interface_rules(&t.rules)),
            (
                "interface_source",
                format!(
                    "{}\n\n{}",
                    stride_reward::prelude::PROGRESS_RS.trim_end(),
                    stride_reward::prelude::TERMS_RS.trim_end()
                ),
            ),
        ]
    }

    /// System + first user message.
    pub fn initial_messages(&self, t: &Templates) -> Vec<Message> {
        let vars = self.vars(t);
        let v: Vec<(&str, &str)> = vars.iter().map(|(k, v)| (*k, v.as_str())).collect();
        vec![
            Message::new(Role::System, fill(&t.system, &v)),
            Message::new(Role::User, fill(&t.initial_user, &v)),
        ]
    }

    /// The reflection message for `feedback` (training statistics as text) and optional human feedback.
    pub fn reflection_message(
        &self,
        t: &Templates,
        feedback: &str,
        human: Option<&str>,
    ) -> Message {
        let mut vars = self.vars(t);
        vars.push(("feedback", feedback.trim().to_string()));
        vars.push((
            "human_feedback",
            human.map_or(String::new(), |h| {
                format!("\nA human watching the robot adds: {}\n", h.trim())
            }),
        ));
        let v: Vec<(&str, &str)> = vars.iter().map(|(k, v)| (*k, v.as_str())).collect();
        Message::new(Role::User, fill(&t.reflection, &v))
    }
}
