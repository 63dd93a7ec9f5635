//! [`SimModel`]: one compiled MuJoCo model (robot + terrain) shared by every environment, with the
//! indices the environments need resolved once.

use std::sync::Arc;

use mujoco_rs::prelude::*;
use stride_robot::RobotSpec;

use crate::config::SimConfig;
use crate::error::SimError;
use crate::mjcf::{GROUND_GEOM, ROOT_JOINT, build_mjcf};
use crate::terrain::Terrain;

/// A compiled model and everything derived from it; immutable and shared (`Arc`) across threads.
#[derive(Debug)]
pub struct SimModel {
    pub(crate) mj: Arc<MjModel>,
    /// The robot.
    pub spec: RobotSpec,
    /// The validated simulation settings.
    pub sim: SimConfig,
    /// The generated terrain.
    pub terrain: Terrain,
    /// The MJCF text MuJoCo compiled.
    pub mjcf: String,
    pub(crate) idx: Indices,
}

/// Model addresses resolved once, so the step loop does no name lookups.
#[derive(Debug, Clone)]
pub(crate) struct Indices {
    /// Actuated joints.
    pub n: usize,
    pub qpos_adr: Vec<usize>,
    pub dof_adr: Vec<usize>,
    pub ground_geom: usize,
    /// Per geom: the foot it belongs to, or -1.
    pub geom_foot: Vec<i8>,
    /// Per foot: the geom whose centre is the foot position.
    pub foot_geom: Vec<usize>,
    /// Per foot: height of the foot geom centre above its sole in the default pose \[m\].
    pub sole_offset: Vec<f64>,
    /// Base height above flat ground when the lowest point of the robot in the default pose touches it \[m\].
    pub standing_base_height: f64,
}

impl SimModel {
    /// Builds and compiles the model for a robot on a terrain. Validates `sim` first.
    pub fn new(spec: RobotSpec, sim: SimConfig) -> Result<Arc<SimModel>, SimError> {
        sim.validate()?;
        let terrain = Terrain::generate(&sim.terrain);
        let mjcf = build_mjcf(&spec, &terrain, &sim);
        let mj = MjModel::from_xml_string(&mjcf).map_err(|e| SimError::Model {
            robot: spec.robot.name.clone(),
            message: e.to_string(),
        })?;
        let idx = resolve(&mj, &spec)?;
        Ok(Arc::new(SimModel {
            mj: Arc::new(mj),
            spec,
            sim,
            terrain,
            mjcf,
            idx,
        }))
    }

    /// The underlying MuJoCo model (read-only).
    pub fn mujoco(&self) -> &MjModel {
        &self.mj
    }

    /// Shared handle to the MuJoCo model, for code that creates its own `MjData`.
    pub fn mujoco_arc(&self) -> Arc<MjModel> {
        self.mj.clone()
    }

    /// Number of actuated joints (= action size).
    pub fn num_actions(&self) -> usize {
        self.idx.n
    }

    /// Size of the observation vector.
    pub fn num_observations(&self) -> usize {
        crate::obs::observation_size(self.idx.n)
    }

    /// Base height above flat ground in the default pose \[m\].
    pub fn standing_base_height(&self) -> f64 {
        self.idx.standing_base_height
    }

    /// Body names in MuJoCo order (index 0 is the world), as used by recordings.
    pub fn body_names(&self) -> Vec<String> {
        (0..self.mj.nbody() as usize)
            .map(|i| {
                self.mj
                    .id_to_name(MjtObjBase::mjOBJ_BODY, i)
                    .unwrap_or("world")
                    .to_string()
            })
            .collect()
    }

    /// Writes the default standing pose into `data`'s qpos at base position `pos` and heading `yaw`.
    pub(crate) fn set_default_pose(
        &self,
        data: &mut MjData<Arc<MjModel>>,
        pos: [f64; 3],
        yaw: f64,
    ) {
        let qpos = data.qpos_mut();
        qpos[..3].copy_from_slice(&pos);
        qpos[3..7].copy_from_slice(&[(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()]);
        for (i, &a) in self.idx.qpos_adr.iter().enumerate() {
            qpos[a] = self.spec.config.default_pose[i];
        }
    }
}

fn resolve(mj: &MjModel, spec: &RobotSpec) -> Result<Indices, SimError> {
    let missing = |what: &str, name: &str| SimError::Model {
        robot: spec.robot.name.clone(),
        message: format!("the compiled model has no {what} `{name}`"),
    };
    let joint_id = |name: &str| {
        mj.name_to_id(MjtObjBase::mjOBJ_JOINT, name)
            .ok_or_else(|| missing("joint", name))
    };
    let body_id = |name: &str| {
        mj.name_to_id(MjtObjBase::mjOBJ_BODY, name)
            .ok_or_else(|| missing("body", name))
    };
    let root = joint_id(ROOT_JOINT)?;
    debug_assert_eq!(mj.jnt_qposadr()[root], 0, "the free joint comes first");
    let mut qpos_adr = Vec::new();
    let mut dof_adr = Vec::new();
    for j in spec.robot.actuated_joints() {
        let id = joint_id(&j.name)?;
        qpos_adr.push(mj.jnt_qposadr()[id] as usize);
        dof_adr.push(mj.jnt_dofadr()[id] as usize);
    }
    let ground_geom = mj
        .name_to_id(MjtObjBase::mjOBJ_GEOM, GROUND_GEOM)
        .ok_or_else(|| missing("geom", GROUND_GEOM))?;
    let ngeom = mj.ngeom() as usize;
    let mut geom_foot = vec![-1i8; ngeom];
    let mut foot_geom = Vec::new();
    for (f, name) in spec.config.feet.iter().enumerate() {
        let b = body_id(name)?;
        let adr = mj.body_geomadr()[b];
        let num = mj.body_geomnum()[b];
        if adr < 0 || num == 0 {
            return Err(missing("collision geom on foot", name));
        }
        geom_foot[adr as usize..(adr + num) as usize].fill(f as i8);
        foot_geom.push(adr as usize);
    }
    body_id(&spec.config.base_link)?;

    // Place the robot in its default pose at the origin and measure where its lowest point is.
    let mut data = MjData::new(mj);
    {
        let qpos = data.qpos_mut();
        qpos[..7].copy_from_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        for (i, &a) in qpos_adr.iter().enumerate() {
            qpos[a] = spec.config.default_pose[i];
        }
    }
    data.kinematics();
    let lowest = |g: usize| -> f64 {
        let aabb = mj.geom_aabb()[g];
        let m = data.geom_xmat()[g];
        let p = data.geom_xpos()[g];
        // Row 2 of the geom's rotation maps local offsets to world z.
        let centre_z = p[2] + m[6] * aabb[0] + m[7] * aabb[1] + m[8] * aabb[2];
        centre_z - (m[6].abs() * aabb[3] + m[7].abs() * aabb[4] + m[8].abs() * aabb[5])
    };
    let robot_geoms: Vec<usize> = (0..ngeom).filter(|&g| g != ground_geom).collect();
    let min_z = robot_geoms
        .iter()
        .map(|&g| lowest(g))
        .fold(f64::INFINITY, f64::min);
    let sole_offset = spec
        .config
        .feet
        .iter()
        .enumerate()
        .map(|(f, _)| {
            let sole = (0..ngeom)
                .filter(|&g| geom_foot[g] == f as i8)
                .map(lowest)
                .fold(f64::INFINITY, f64::min);
            data.geom_xpos()[foot_geom[f]][2] - sole
        })
        .collect();
    Ok(Indices {
        n: qpos_adr.len(),
        qpos_adr,
        dof_adr,
        ground_geom,
        geom_foot,
        foot_geom,
        sole_offset,
        standing_base_height: -min_z,
    })
}
