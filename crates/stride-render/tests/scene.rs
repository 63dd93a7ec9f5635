//! Headless MuJoCo rendering through EGL (Mesa's software rasteriser on a machine without a GPU):
//! the image shows the robot where its base is.

use stride_render::{CameraView, Scene};
use stride_robot::RobotSpec;
use stride_sim::{Env, SimConfig, SimModel};

const W: u32 = 320;
const H: u32 = 240;

/// Robot pixels: the model paints every robot geom orange, ground and sky are grey-blue.
fn robot_pixels(rgb: &[u8]) -> Vec<(usize, usize)> {
    rgb.chunks(3)
        .enumerate()
        .filter(|(_, p)| p[0] as i32 - p[2] as i32 > 60)
        .map(|(i, _)| (i % W as usize, i / W as usize))
        .collect()
}

fn centroid(px: &[(usize, usize)]) -> (f64, f64) {
    let n = px.len() as f64;
    let sx: usize = px.iter().map(|p| p.0).sum();
    let sy: usize = px.iter().map(|p| p.1).sum();
    (sx as f64 / n, sy as f64 / n)
}

fn standing_qpos(model: &std::sync::Arc<SimModel>) -> Vec<f64> {
    let mut env = Env::new(model.clone(), 0);
    env.reset();
    env.data().qpos().to_vec()
}

#[test]
fn the_robot_appears_where_its_base_is() {
    let model = SimModel::new(RobotSpec::humanoid16(), SimConfig::default()).unwrap();
    let q0 = standing_qpos(&model);
    let lookat = [q0[0], q0[1], 0.8];
    let mut fixed = Scene::new(&model, W, H, CameraView::Fixed { lookat }).unwrap();
    let at_start = fixed.draw(&q0).unwrap().to_vec();
    let mut q1 = q0.clone();
    q1[0] += 0.6;
    let moved = fixed.draw(&q1).unwrap().to_vec();

    let (a, b) = (robot_pixels(&at_start), robot_pixels(&moved));
    assert!(a.len() > 500, "robot covers {} pixels", a.len());
    assert!(b.len() > 500, "robot covers {} pixels", b.len());
    let (ca, cb) = (centroid(&a), centroid(&b));
    // Seen from its left side (looking along +y), +x runs left to right in the image. At 3.5 m a
    // 320-px image with MuJoCo's 45° field of view spans 2 × 3.5 × tan(22.5°) ≈ 2.9 m, so 0.6 m is
    // about 66 px (less with perspective and elevation).
    let shift = cb.0 - ca.0;
    assert!(
        (40.0..90.0).contains(&shift),
        "robot moved {shift:.1} px right for 0.6 m (from {ca:?} to {cb:?})"
    );
    assert!(
        (cb.1 - ca.1).abs() < 10.0,
        "and not up or down: {ca:?} → {cb:?}"
    );

    // The tracking camera keeps it in the middle.
    let mut track = Scene::new(&model, W, H, CameraView::Track).unwrap();
    for q in [&q0, &q1] {
        let c = centroid(&robot_pixels(track.draw(q).unwrap()));
        assert!(
            (c.0 - W as f64 / 2.0).abs() < 20.0,
            "tracked robot at x = {:.1} px of {W}",
            c.0
        );
    }
}

#[test]
fn bad_sizes_are_clear_errors() {
    let model = SimModel::new(RobotSpec::humanoid16(), SimConfig::default()).unwrap();
    let e = Scene::new(&model, 321, 240, CameraView::Track)
        .err()
        .unwrap();
    assert_eq!(e.to_string(), "width: 321 must be even and in 2..=1920");
    let e = Scene::new(&model, 320, 4000, CameraView::Track)
        .err()
        .unwrap();
    assert_eq!(e.to_string(), "height: 4000 must be even and in 2..=1080");
}
