//! One environment: a MuJoCo `MjData` on a shared [`SimModel`], PD position control at the control
//! rate, the [`State`] rewards read, resets with randomised initial state, and termination.

use std::sync::Arc;

use glam::{DQuat, DVec3};
use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

use crate::model::SimModel;
use crate::obs::write_observation;
use crate::recording::{Frame, Recording};
use crate::state::{MAX_FEET, MAX_JOINTS, State};

/// How a control step ended.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepOutcome {
    /// The robot fell (or the physics diverged): the episode ends and must not be bootstrapped.
    pub terminated: bool,
    /// The episode reached its time limit: it ends, but the value of the last state is bootstrapped.
    pub truncated: bool,
    /// The physics produced non-finite or absurd values (counted as a fall).
    pub diverged: bool,
}

impl StepOutcome {
    /// Whether the episode is over.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Summary of a finished episode, for fitness and logging.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EpisodeSummary {
    /// Control steps taken.
    pub steps: u64,
    /// Episode duration \[s\].
    pub duration: f64,
    /// Base displacement along +x from the spawn point \[m\].
    pub distance_x: f64,
    /// Whether it ended with a fall.
    pub fell: bool,
}

/// One simulated robot.
pub struct Env {
    model: Arc<SimModel>,
    data: MjData<Arc<MjModel>>,
    rng: Pcg64,
    state: State,
    block: u32,
    level: u32,
    command_x: Option<[f64; 2]>,
    steps: u64,
    spawn_x: f64,
    last_episode: Option<EpisodeSummary>,
    recording: Option<Recording>,
    episodes: u32,
}

const UNLIMITED: f64 = 1e9;

impl Env {
    /// A new environment, reset, with its own random stream `seed`.
    pub fn new(model: Arc<SimModel>, seed: u64) -> Env {
        Env::in_block(model, seed, 0)
    }

    /// A new environment that runs in block `block` of a mixed terrain (clamped to its blocks).
    pub fn in_block(model: Arc<SimModel>, seed: u64, block: u32) -> Env {
        let data = MjData::new(model.mj.clone());
        let block = block.min(model.sim.terrain.blocks() - 1);
        let mut env = Env {
            data,
            rng: Pcg64::seed_from_u64(seed),
            state: constant_state(&model),
            model,
            block,
            level: 0,
            command_x: None,
            steps: 0,
            spawn_x: 0.0,
            last_episode: None,
            recording: None,
            episodes: 0,
        };
        env.reset();
        env
    }

    /// The shared model.
    pub fn model(&self) -> &Arc<SimModel> {
        &self.model
    }

    /// The current state.
    pub fn state(&self) -> &State {
        &self.state
    }

    /// The underlying MuJoCo data (read-only).
    pub fn data(&self) -> &MjData<Arc<MjModel>> {
        &self.data
    }

    /// Terrain level for the next reset (clamped to the terrain's levels).
    pub fn set_level(&mut self, level: u32) {
        self.level = level.min(self.model.sim.terrain.levels - 1);
    }

    /// The current terrain level.
    pub fn level(&self) -> u32 {
        self.level
    }

    /// The kind of ground this environment runs on (its block of a mixed terrain).
    pub fn terrain_kind(&self) -> crate::TerrainKind {
        self.model.sim.terrain.block_kind(self.block)
    }

    /// Forward speed command range for the next resets, replacing `sim.command.lin_vel_x` (a
    /// velocity curriculum widens it as training goes; `None` restores the configured range).
    pub fn set_command_x(&mut self, range: Option<[f64; 2]>) {
        self.command_x = range;
    }

    /// The summary of the last finished episode, if any.
    pub fn last_episode(&self) -> Option<EpisodeSummary> {
        self.last_episode
    }

    /// Starts recording body poses at every control step (from the current state on).
    pub fn start_recording(&mut self) {
        let m = &self.model;
        self.recording = Some(Recording {
            robot: m.spec.robot.name.clone(),
            bodies: m.body_names(),
            dt: m.sim.control_dt(),
            terrain: m.sim.terrain.clone(),
            frames: Vec::new(),
        });
        self.episodes = 0;
        self.record_frame();
    }

    /// Stops recording and returns what was recorded.
    pub fn take_recording(&mut self) -> Option<Recording> {
        self.recording.take()
    }

    /// Starts a new episode: default pose plus noise, spawned at the start of the current lane.
    pub fn reset(&mut self) {
        let m = self.model.clone();
        let r = &m.sim.reset;
        self.data.reset();
        let (sx, sy) = m.terrain.spawn_point(self.block, self.level);
        let y = sy + self.rng.random_range(-1.0..=1.0) * r.lateral;
        let yaw = self.rng.random_range(-1.0..=1.0) * r.yaw;
        let z = m.terrain.height(sx, y) + m.idx.standing_base_height + 0.01;
        m.set_default_pose(&mut self.data, [sx, y, z], yaw);
        for (i, j) in m.spec.robot.actuated_joints().enumerate() {
            let a = m.idx.qpos_adr[i];
            let q = self.data.qpos()[a] + self.rng.random_range(-1.0..=1.0) * r.joint_pos;
            self.data.qpos_mut()[a] = q.clamp(j.limits.lower, j.limits.upper);
            let v = self.rng.random_range(-1.0..=1.0) * r.joint_vel;
            self.data.qvel_mut()[m.idx.dof_adr[i]] = v;
        }
        for k in 0..3 {
            self.data.qvel_mut()[k] = self.rng.random_range(-1.0..=1.0) * r.base_lin_vel;
            self.data.qvel_mut()[3 + k] = self.rng.random_range(-1.0..=1.0) * r.base_ang_vel;
        }
        let c = &m.sim.command;
        let mut draw = |[lo, hi]: [f64; 2]| {
            if hi > lo {
                self.rng.random_range(lo..=hi)
            } else {
                lo
            }
        };
        let lin_vel_x = self.command_x.unwrap_or(c.lin_vel_x);
        self.state.command = [draw(lin_vel_x), draw(c.lin_vel_y), draw(c.yaw_rate)];
        for i in 0..m.idx.n {
            self.data.ctrl_mut()[i] = m.spec.config.default_pose[i];
        }
        self.data.forward();
        self.steps = 0;
        self.spawn_x = sx;
        self.state.action = [0.0; MAX_JOINTS];
        self.state.last_action = [0.0; MAX_JOINTS];
        self.state.foot_air_time = [0.0; MAX_FEET];
        self.state.foot_last_air_time = [0.0; MAX_FEET];
        self.state.foot_contact_time = [0.0; MAX_FEET];
        self.state.foot_contact = [false; MAX_FEET];
        self.state.terrain_level = self.level;
        self.state.fallen = false;
        self.update_state(true);
        if self.recording.is_some() {
            self.episodes += 1;
            self.record_frame();
        }
    }

    /// Applies one action (one value per joint, offsets from the default pose in units of
    /// `action_scale`), steps the physics `substeps` times and updates the state. Non-finite actions
    /// count as 0. Does not reset: call [`Env::reset`] when the outcome is done.
    pub fn step(&mut self, action: &[f32]) -> StepOutcome {
        let m = self.model.clone();
        let n = m.idx.n;
        self.state.last_action = self.state.action;
        for (i, j) in m.spec.robot.actuated_joints().enumerate() {
            let a = action.get(i).copied().unwrap_or(0.0) as f64;
            let a = if a.is_finite() { a } else { 0.0 };
            self.state.action[i] = a;
            let target = m.spec.config.default_pose[i] + m.spec.config.action_scale * a;
            self.data.ctrl_mut()[i] = target.clamp(j.limits.lower, j.limits.upper);
        }
        debug_assert!(n <= MAX_JOINTS);
        for _ in 0..m.sim.substeps {
            self.data.step();
        }
        // mj_step leaves body poses at the start of its last step; refresh them for the new qpos so
        // foot positions and recordings match base_pos. Contacts stay those of the last step.
        self.data.kinematics();
        self.steps += 1;
        let diverged = !self.update_state(false);
        let fallen = diverged
            || self.state.base_height < m.spec.config.fall_height
            || self.state.projected_gravity[2] > -m.sim.termination.max_tilt.cos();
        self.state.fallen = fallen;
        let truncated = !fallen && self.steps >= m.sim.max_episode_steps();
        if self.recording.is_some() {
            self.record_frame();
        }
        let outcome = StepOutcome {
            terminated: fallen,
            truncated,
            diverged,
        };
        if outcome.done() {
            self.last_episode = Some(EpisodeSummary {
                steps: self.steps,
                duration: self.state.episode_time,
                distance_x: self.state.base_pos[0] - self.spawn_x,
                fell: fallen,
            });
        }
        outcome
    }

    /// Writes the policy observation of the current state into `out`.
    pub fn observe(&self, out: &mut [f32]) {
        write_observation(&self.state, out);
    }

    /// Refreshes `state` from MuJoCo after a step or reset. Returns false if the physics diverged.
    fn update_state(&mut self, at_reset: bool) -> bool {
        let m = &*self.model;
        let s = &mut self.state;
        let d = &self.data;
        let dt = m.sim.control_dt();
        let qpos = d.qpos();
        let qvel = d.qvel();
        let finite = qpos
            .iter()
            .chain(qvel.iter())
            .all(|v| v.is_finite() && v.abs() < 1e4);

        s.base_pos = [qpos[0], qpos[1], qpos[2]];
        s.base_quat = [qpos[3], qpos[4], qpos[5], qpos[6]];
        let q = DQuat::from_xyzw(qpos[4], qpos[5], qpos[6], qpos[3]).normalize();
        s.base_rpy = quat_to_rpy(q);
        // Free joint: qvel[0..3] is the world-frame linear velocity, qvel[3..6] the body-frame angular one.
        let v_world = DVec3::new(qvel[0], qvel[1], qvel[2]);
        let w_body = DVec3::new(qvel[3], qvel[4], qvel[5]);
        s.base_lin_vel_world = v_world.to_array();
        s.base_ang_vel_world = (q * w_body).to_array();
        s.base_lin_vel = (q.inverse() * v_world).to_array();
        s.base_ang_vel = w_body.to_array();
        s.projected_gravity = (q.inverse() * DVec3::NEG_Z).to_array();
        s.base_height = qpos[2] - m.terrain.height(qpos[0], qpos[1]);

        let torque = d.actuator_force();
        for i in 0..m.idx.n {
            s.joint_pos[i] = qpos[m.idx.qpos_adr[i]];
            s.joint_vel[i] = qvel[m.idx.dof_adr[i]];
            s.joint_torque[i] = torque[i];
        }

        // Foot contacts and forces, from the contacts of the last physics step.
        let nf = m.spec.config.feet.len();
        let mut contact = [false; MAX_FEET];
        let mut force = [[0.0; 3]; MAX_FEET];
        let mut body_contact = false;
        let ground = m.idx.ground_geom as i32;
        for (ci, c) in d.contact().iter().enumerate() {
            let (g1, g2) = (c.geom1, c.geom2);
            let other = if g1 == ground {
                g2
            } else if g2 == ground {
                g1
            } else {
                continue;
            };
            let foot = m.idx.geom_foot[other as usize];
            if foot < 0 {
                body_contact = true;
                continue;
            }
            let f = d.contact_force(ci);
            let fr = &c.frame;
            // Contact frame rows are (normal, tangent1, tangent2); the force acts on geom2 from geom1.
            let mut w = [0.0; 3];
            for (k, wk) in w.iter_mut().enumerate() {
                *wk = fr[k] * f[0] + fr[3 + k] * f[1] + fr[6 + k] * f[2];
            }
            let sign = if other == g2 { 1.0 } else { -1.0 };
            let fi = foot as usize;
            contact[fi] = true;
            for k in 0..3 {
                force[fi][k] += sign * w[k];
            }
        }
        s.body_contact = body_contact;
        for f in 0..nf {
            let g = m.idx.foot_geom[f];
            let p = d.geom_xpos()[g];
            // Mean velocity over the control step: consistent with foot_pos and cheaper than
            // MuJoCo's velocity pass.
            s.foot_vel[f] = if at_reset {
                [0.0; 3]
            } else {
                std::array::from_fn(|k| (p[k] - s.foot_pos[f][k]) / dt)
            };
            s.foot_pos[f] = p;
            s.foot_height[f] = p[2] - m.terrain.height(p[0], p[1]) - m.idx.sole_offset[f];
            s.foot_force[f] = force[f];
            let was = s.foot_contact[f];
            s.foot_first_contact[f] = contact[f] && !was && !at_reset;
            if contact[f] {
                if !was && !at_reset {
                    s.foot_last_air_time[f] = s.foot_air_time[f] + dt;
                }
                s.foot_air_time[f] = 0.0;
                s.foot_contact_time[f] = if at_reset {
                    0.0
                } else {
                    s.foot_contact_time[f] + dt
                };
            } else {
                s.foot_air_time[f] = if at_reset {
                    0.0
                } else {
                    s.foot_air_time[f] + dt
                };
                s.foot_contact_time[f] = 0.0;
            }
            s.foot_contact[f] = contact[f];
        }
        s.episode_time = self.steps as f64 * dt;
        s.gait_phase = (s.episode_time / s.gait_period).fract();
        finite
    }

    fn record_frame(&mut self) {
        let Some(rec) = self.recording.as_mut() else {
            return;
        };
        let d = &self.data;
        rec.frames.push(Frame {
            episode: self.episodes,
            time: self.state.episode_time,
            pos: d
                .xpos()
                .iter()
                .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
                .collect(),
            quat: d
                .xquat()
                .iter()
                .map(|q| [q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32])
                .collect(),
        });
    }
}

/// The parts of the state that never change for a model.
fn constant_state(m: &SimModel) -> State {
    let mut s = State::ZERO;
    s.num_joints = m.idx.n as u32;
    s.num_feet = m.spec.config.feet.len() as u32;
    for (i, j) in m.spec.robot.actuated_joints().enumerate() {
        s.joint_pos_lower[i] = if j.limits.lower.is_finite() {
            j.limits.lower
        } else {
            -UNLIMITED
        };
        s.joint_pos_upper[i] = if j.limits.upper.is_finite() {
            j.limits.upper
        } else {
            UNLIMITED
        };
        s.joint_vel_limit[i] = j.limits.velocity;
        s.joint_effort_limit[i] = j.limits.effort;
        s.default_joint_pos[i] = m.spec.config.default_pose[i];
    }
    s.base_height_nominal = m.idx.standing_base_height;
    s.action_scale = m.spec.config.action_scale;
    s.episode_length = m.sim.episode_length;
    s.dt = m.sim.control_dt();
    s.gait_period = m.sim.gait_period;
    s
}

/// z-y-x Euler angles (roll, pitch, yaw) of a unit quaternion.
fn quat_to_rpy(q: DQuat) -> [f64; 3] {
    let (w, x, y, z) = (q.w, q.x, q.y, q.z);
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}
