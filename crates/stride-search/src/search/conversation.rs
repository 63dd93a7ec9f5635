//! The conversation with the LLM: the context its prompts describe, the messages of an
//! iteration (initial, or revising a reward with its reflection) and of a repair, and the
//! requests themselves, answered from the store when recorded and recorded at once when asked.

use stride_llm::{ChatReply, ChatRequest, Context, Message, Role, TrainingFacts, Turn};

use stride_sim::TerrainKind;

use super::{Runner, parallel, write};
use crate::candidate::{CandidateId, CandidateKind, CandidateRecord};
use crate::error::SearchError;
use crate::events::Event;

/// The id of an LLM reply's candidate.
fn reply_id(t: TerrainKind, it: i64, sample: u32, attempt: u32) -> CandidateId {
    let kind = CandidateKind::Llm {
        iteration: it.max(0) as u32,
        sample,
        attempt,
    };
    CandidateId::new(t, &kind)
}

/// A sample's reply, or why the LLM gave none.
type Answer = (u32, Result<ChatReply, String>);

fn fenced(source: &str) -> String {
    format!("```rust\n{}\n```\n", source.trim_end())
}

impl Runner<'_> {
    pub(super) fn context(&self) -> Context<'_> {
        Context {
            task: &self.task,
            spec: &self.spec,
            control_hz: 1.0 / self.sim.control_dt(),
            training: TrainingFacts {
                env_steps: self.cfg.budget.candidate_steps,
                num_envs: self.train.ppo.num_envs,
                rollout_steps: self.train.ppo.num_steps,
                episode_s: self.sim.episode_length,
                gait_period: self.sim.gait_period,
            },
        }
    }

    /// The conversation of iteration `it` revising population member `member`: the initial
    /// messages, then (once the reflection is recorded) the member reward as the assistant's
    /// answer and the reflection on it.
    pub(super) fn base_messages(
        &self,
        t: TerrainKind,
        it: i64,
        member: u32,
        basis: &CandidateRecord,
    ) -> Result<Vec<Message>, SearchError> {
        let ctx = self.context();
        let mut m = ctx.initial_messages(&self.templates);
        let Some((feedback, human)) = self.store.feedback(t.name(), it - 1, member)? else {
            return Ok(m);
        };
        let recorded = match basis.place() {
            Some((iteration, sample, attempt)) => {
                self.store
                    .reply(t.name(), iteration as i64, sample, attempt)?
            }
            None => None,
        };
        let answer = match recorded {
            Some(r) => r.reply.text,
            None => fenced(basis.source.as_deref().unwrap_or("")),
        };
        m.push(Message::new(Role::Assistant, answer));
        m.push(ctx.reflection_message(&self.templates, &feedback, human.as_deref()));
        Ok(m)
    }

    /// The conversation of a repair: the previous attempt's conversation, its reply, its error.
    pub(super) fn messages_for(
        &self,
        t: TerrainKind,
        it: i64,
        sample: u32,
        attempt: u32,
        base: &[Message],
    ) -> Result<Vec<Message>, SearchError> {
        if attempt == 0 {
            return Ok(base.to_vec());
        }
        let mut m = self.messages_for(t, it, sample, attempt - 1, base)?;
        let prev = self.store.reply(t.name(), it, sample, attempt - 1)?;
        let failed = self
            .store
            .candidate(reply_id(t, it, sample, attempt - 1).as_str())?;
        if let (Some(r), Some(c)) = (prev, failed) {
            m.push(Message::new(Role::Assistant, r.reply.text));
            m.push(Message::new(
                Role::User,
                format!(
                    "The reward function above failed ({}): {}\nFix it and write the complete reward function again. {}",
                    c.failure_class().map_or("error", |f| f.name()),
                    c.message().trim(),
                    self.templates.code_tip.trim()
                ),
            ));
        }
        Ok(m)
    }

    pub(super) fn request(&self, messages: Vec<Message>, turn: Turn) -> ChatRequest {
        ChatRequest {
            messages,
            temperature: self.cfg.llm.temperature,
            max_tokens: self.cfg.llm.max_tokens,
            turn: Some(turn),
        }
    }

    /// Replies for `places` (sample, conversation): recorded ones from the store, the others
    /// asked in parallel (bounded by `llm.concurrency`) and recorded at once.
    pub(super) fn ask(
        &self,
        t: TerrainKind,
        it: i64,
        attempt: u32,
        places: &[(u32, Vec<Message>)],
    ) -> Result<Vec<Answer>, SearchError> {
        let answers = parallel(self.cfg.llm.concurrency, places, |(sample, messages)| {
            let id = reply_id(t, it, *sample, attempt);
            if let Some(r) = self.store.reply(t.name(), it, *sample, attempt)? {
                return Ok((*sample, Ok(r.reply)));
            }
            self.observer.event(&Event::Candidate {
                id: id.as_str(),
                state: "asking",
                detail: self.backend.label(),
            });
            let req = self.request(
                messages.clone(),
                Turn {
                    terrain: t.name().to_string(),
                    iteration: it,
                    sample: *sample,
                    attempt,
                },
            );
            let key = stride_llm::request_key(&req, *sample as usize);
            match self.backend.complete_sample(&req, *sample as usize) {
                Ok(reply) => {
                    let msgs = serde_json::to_string_pretty(&req.messages).unwrap_or_default();
                    let dir = self.dir.join(id.as_str());
                    write(&dir.join("prompt.json"), msgs.as_bytes())?;
                    write(&dir.join("reply.md"), reply.text.as_bytes())?;
                    self.store
                        .put_reply(t.name(), it, *sample, attempt, &key, &msgs, &reply)?;
                    Ok((*sample, Ok(reply)))
                }
                Err(e) => Ok((*sample, Err(e.to_string()))),
            }
        });
        let answers: Vec<(u32, Result<ChatReply, String>)> =
            answers.into_iter().collect::<Result<_, SearchError>>()?;
        if attempt == 0
            && answers.iter().all(|(_, r)| r.is_err())
            && let Some((_, Err(e))) = answers.first()
        {
            // Nothing came back: stop here; `--resume` asks again.
            return Err(SearchError::Llm(format!(
                "every request of {t} iteration {it} failed, e.g.: {e}"
            )));
        }
        Ok(answers)
    }
}
