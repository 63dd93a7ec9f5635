//! One offscreen MuJoCo scene: a model, its own `MjData` to pose, a camera and an RGB buffer.

use std::sync::Arc;

use mujoco_rs::prelude::*;
use mujoco_rs::renderer::{MjRenderer, RendererError};
use stride_sim::SimModel;

use crate::error::RenderError;

/// Where the camera looks from. Both views look at the robot's side (the walking direction, +x, runs
/// left to right in the image) from slightly above.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraView {
    /// Follows the base: the robot stays in the middle, the ground moves past.
    Track,
    /// Stays still, looking at `lookat` (world coordinates, m): the robot moves across the image.
    Fixed {
        /// The point the camera looks at.
        lookat: [f64; 3],
    },
}

/// Camera distance from what it looks at \[m\]; frames a 1–2 m humanoid with room for a stride.
const DISTANCE: f64 = 3.5;
/// Looking along +y: the side of a robot that walks along +x.
const AZIMUTH: f64 = 90.0;
/// Degrees below the horizon.
const ELEVATION: f64 = -12.0;

/// An offscreen renderer of one model.
pub struct Scene {
    renderer: MjRenderer,
    data: MjData<Arc<MjModel>>,
    width: usize,
    height: usize,
}

impl Scene {
    /// Opens an offscreen context of `width` × `height` pixels for `model`, seen from `view`.
    pub fn new(
        model: &SimModel,
        width: u32,
        height: u32,
        view: CameraView,
    ) -> Result<Scene, RenderError> {
        let mj = model.mujoco();
        let global = &mj.vis().global;
        let (max_w, max_h) = (global.offwidth as u32, global.offheight as u32);
        if width == 0 || width > max_w || !width.is_multiple_of(2) {
            return Err(RenderError::config(
                "width",
                format!("{width} must be even and in 2..={max_w}"),
            ));
        }
        if height == 0 || height > max_h || !height.is_multiple_of(2) {
            return Err(RenderError::config(
                "height",
                format!("{height} must be even and in 2..={max_h}"),
            ));
        }
        let mut camera = match view {
            CameraView::Track => {
                let base = mj
                    .name_to_id(MjtObjBase::mjOBJ_BODY, &model.spec.robot.root)
                    .ok_or_else(|| {
                        RenderError::config("robot", "the base body is not in the model")
                    })?;
                MjvCamera::new_tracking(base)
            }
            CameraView::Fixed { lookat } => {
                let mut c = MjvCamera::new_free(mj);
                c.lookat = lookat;
                c
            }
        };
        camera.distance = DISTANCE;
        camera.azimuth = AZIMUTH;
        camera.elevation = ELEVATION;
        let renderer = MjRenderer::builder()
            .width(width)
            .height(height)
            .camera(camera)
            .build(mj)
            .map_err(gl_error)?;
        Ok(Scene {
            renderer,
            data: MjData::new(model.mujoco_arc()),
            width: width as usize,
            height: height as usize,
        })
    }

    /// Image size in pixels (width, height).
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Draws the model in the generalised position `qpos` and returns the image: RGB, 3 bytes per
    /// pixel, rows top to bottom.
    pub fn draw(&mut self, qpos: &[f64]) -> Result<&[u8], RenderError> {
        let want = self.data.qpos().len();
        if qpos.len() != want {
            return Err(RenderError::config(
                "qpos",
                format!("{} values for a model with {want}", qpos.len()),
            ));
        }
        self.data.qpos_mut().copy_from_slice(qpos);
        // Positions only: the camera tracks the subtree centre of mass, which forward computes.
        self.data.forward();
        self.renderer
            .sync_data(&mut self.data)
            .map_err(|e| RenderError::Renderer(e.to_string()))?;
        self.renderer
            .render()
            .map_err(|e| RenderError::Renderer(e.to_string()))?;
        self.renderer
            .rgb_flat()
            .ok_or_else(|| RenderError::Renderer("RGB rendering is off".into()))
    }
}

fn gl_error(e: RendererError) -> RenderError {
    match e {
        RendererError::GlutinError(g) => RenderError::Gl {
            reason: g.to_string(),
        },
        other => RenderError::Renderer(other.to_string()),
    }
}
