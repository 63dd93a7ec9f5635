//! The compiled MuJoCo model carries exactly the URDF's joints, axes, limits, efforts and masses.

use mujoco_rs::prelude::*;
use stride_robot::RobotSpec;
use stride_sim::{SimConfig, SimModel};

#[test]
fn mujoco_model_matches_the_urdf() {
    let spec = RobotSpec::humanoid16();
    let model = SimModel::new(spec.clone(), SimConfig::default()).unwrap();
    let mj = model.mujoco();
    let robot = &spec.robot;
    assert_eq!(robot.num_dofs(), 16);
    // Free base (7 qpos, 6 dofs) + one hinge per actuated joint.
    assert_eq!(mj.nq() as usize, 7 + 16);
    assert_eq!(mj.nv() as usize, 6 + 16);
    assert_eq!(mj.nu() as usize, 16);
    for (i, j) in robot.actuated_joints().enumerate() {
        // MuJoCo numbers joints in tree order; actuators (= actions) follow the URDF order.
        let id = mj
            .name_to_id(MjtObjBase::mjOBJ_JOINT, &j.name)
            .unwrap_or_else(|| panic!("no joint {}", j.name));
        assert_eq!(mj.jnt_type()[id], MjtJoint::mjJNT_HINGE);
        let axis = mj.jnt_axis()[id];
        for k in 0..3 {
            assert!(
                (axis[k] - j.axis[k]).abs() < 1e-9,
                "{} axis {axis:?} vs {:?}",
                j.name,
                j.axis
            );
        }
        let range = mj.jnt_range()[id];
        assert!(
            (range[0] - j.limits.lower).abs() < 1e-9 && (range[1] - j.limits.upper).abs() < 1e-9,
            "{} range",
            j.name
        );
        // Actuator i drives joint i and its torque is clipped to the URDF effort.
        assert_eq!(
            mj.id_to_name(MjtObjBase::mjOBJ_ACTUATOR, i),
            Some(j.name.as_str()),
            "actuator order"
        );
        assert_eq!(mj.actuator_trnid()[i][0] as usize, id);
        let fr = mj.actuator_forcerange()[i];
        assert_eq!(fr, [-j.limits.effort, j.limits.effort], "{} effort", j.name);
        assert!(
            (mj.actuator_gainprm()[i][0] - spec.config.kp[i]).abs() < 1e-9,
            "{} kp",
            j.name
        );
    }
    for link in &robot.links {
        let b = mj
            .name_to_id(MjtObjBase::mjOBJ_BODY, &link.name)
            .unwrap_or_else(|| panic!("no body {}", link.name));
        let m = link.inertial.map_or(0.0, |i| i.mass);
        assert!(
            (mj.body_mass()[b] - m).abs() < 1e-9,
            "{} mass {} vs {m}",
            link.name,
            mj.body_mass()[b]
        );
        if let Some(i) = link.inertial {
            // Diagonal inertia: MuJoCo's principal moments are the URDF's (in some order).
            let mut ours = [i.inertia[0], i.inertia[1], i.inertia[2]];
            let mut theirs = mj.body_inertia()[b];
            ours.sort_by(f64::total_cmp);
            theirs.sort_by(f64::total_cmp);
            for k in 0..3 {
                assert!(
                    (ours[k] - theirs[k]).abs() < 1e-9,
                    "{} inertia {ours:?} vs {theirs:?}",
                    link.name
                );
            }
        }
    }
    let total: f64 = mj.body_mass().iter().sum();
    assert!((total - robot.total_mass()).abs() < 1e-9);
    assert!(
        (40.0..50.0).contains(&total),
        "plausible humanoid mass, got {total}"
    );
    let h = spec.standing_height();
    assert!((1.2..=1.5).contains(&h), "standing height {h} m");
}
