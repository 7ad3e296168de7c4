//! What an engine reads off its walker, the observation and reward Gymnasium computes from it, and
//! the frame drawn from the bodies' poses: shared by both engines.

use super::definition as gym;
use crate::{Part, Scene, Shape, Step};

/// What an engine reads off its walker after a step, in the engine's single precision.
pub(crate) struct Reading {
    pub hull_angle: f32,
    pub hull_angvel: f32,
    pub hull_vel: [f32; 2],
    pub hull_x: f32,
    /// Angle and speed of hip 1, knee 1, hip 2 and knee 2 (body B relative to body A).
    pub joints: [(f32, f32); 4],
    /// Whether each lower leg touches the ground.
    pub contact: [bool; 2],
    /// The lidar's fractions.
    pub lidar: [f32; 10],
}

impl Reading {
    /// Gymnasium's observation (into `obs`) and reward after `action`, in the precisions its
    /// Python computes them in: the observation in double precision and then rounded to float32;
    /// the shaping in double precision; the torque cost in float32, which under NumPy 2 also
    /// makes the reward a float32 (a Python float times a float32 action is a float32).
    pub fn observe(&self, action: &[f32], prev_shaping: &mut Option<f64>, game_over: bool, obs: &mut [f32]) -> Step {
        let f = |v: f32| v as f64;
        let contact = |k: usize| if self.contact[k] { 1.0 } else { 0.0 };
        let [(hip1, hip1_speed), (knee1, knee1_speed), (hip2, hip2_speed), (knee2, knee2_speed)] = self.joints;
        let state: [f64; 14] = [
            f(self.hull_angle),
            2.0 * f(self.hull_angvel) / gym::FPS,
            0.3 * f(self.hull_vel[0]) * (gym::VIEWPORT_W / gym::SCALE) / gym::FPS,
            0.3 * f(self.hull_vel[1]) * (gym::VIEWPORT_H / gym::SCALE) / gym::FPS,
            f(hip1),
            f(hip1_speed) / gym::SPEED_HIP,
            f(knee1) + 1.0,
            f(knee1_speed) / gym::SPEED_KNEE,
            contact(0),
            f(hip2),
            f(hip2_speed) / gym::SPEED_HIP,
            f(knee2) + 1.0,
            f(knee2_speed) / gym::SPEED_KNEE,
            contact(1),
        ];
        for (o, v) in obs.iter_mut().zip(state) {
            *o = v as f32;
        }
        obs[14..].copy_from_slice(&self.lidar);

        // Reward: forward progress (300 over the course) and a straight hull, less torque.
        let x = f(self.hull_x);
        let shaping = 130.0 * x / gym::SCALE - 5.0 * state[0].abs();
        let progress = prev_shaping.map_or(0.0, |p| shaping - p);
        *prev_shaping = Some(shaping);
        let cost = (0.00035 * gym::MOTORS_TORQUE) as f32;
        let mut reward = progress as f32;
        for &a in action {
            reward -= cost * a.abs().clamp(0.0, 1.0);
        }
        let mut reward = reward as f64;
        let mut terminated = false;
        if game_over || x < 0.0 {
            reward = -100.0;
            terminated = true;
        }
        if x > gym::FINISH_X {
            terminated = true;
        }
        Step { reward, terminated, truncated: false }
    }
}

/// A frame of the walker: the terrain, the lidar rays to what they hit, the far leg, the hull and
/// the near leg, each body's polygon placed at its pose (x, y, angle; hull, then upper and lower
/// leg 1, upper and lower leg 2); the view scrolls with the hull as Gymnasium's does (the hull a
/// fifth of the way in).
pub(crate) fn draw(
    ground: Vec<[f64; 2]>,
    obstacles: Vec<Vec<[f64; 2]>>,
    poses: [[f64; 3]; 5],
    lidar: &[f32; 10],
) -> Scene {
    let placed = |[px, py, angle]: [f64; 3], local: &[(f64, f64)]| -> Shape {
        let (s, c) = angle.sin_cos();
        Shape::Polygon(local.iter().map(|&(x, y)| [px + c * x - s * y, py + s * x + c * y]).collect())
    };
    let half_h = gym::LEG_H / 2.0;
    let rect = |half_w: f64| [(-half_w, -half_h), (half_w, -half_h), (half_w, half_h), (-half_w, half_h)];
    let leg = |k: usize| {
        [placed(poses[1 + 2 * k], &rect(gym::LEG_W / 2.0)), placed(poses[2 + 2 * k], &rect(0.8 * gym::LEG_W / 2.0))]
    };
    let hull: Vec<(f64, f64)> = gym::HULL_POLY.iter().map(|&(x, y)| (x / gym::SCALE, y / gym::SCALE)).collect();
    let mut shapes = vec![(Part::Ground, Shape::Ground(ground))];
    shapes.extend(obstacles.into_iter().map(|q| (Part::Obstacle, Shape::Polygon(q))));
    let [x, y, _] = poses[0];
    for (i, f) in lidar.iter().enumerate() {
        let a = 1.5 * i as f64 / 10.0;
        let r = gym::LIDAR_RANGE * *f as f64;
        shapes.push((Part::Ray, Shape::Line { a: [x, y], b: [x + a.sin() * r, y - a.cos() * r] }));
    }
    shapes.extend(leg(1).map(|s| (Part::FarLimb, s)));
    shapes.push((Part::Body, placed(poses[0], &hull)));
    shapes.extend(leg(0).map(|s| (Part::Limb, s)));
    let (width, height) = (gym::VIEWPORT_W / gym::SCALE, gym::VIEWPORT_H / gym::SCALE);
    Scene { shapes, view: [x - width / 5.0, 0.0, width, height], step_seconds: 1.0 / gym::FPS }
}
