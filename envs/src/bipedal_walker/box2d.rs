//! BipedalWalker-v3 and BipedalWalkerHardcore-v3 on Box2D, the build of it that Gymnasium's
//! walker runs on: the `box2d` feature compiles the C++ source of PyPI's `box2d` package
//! (pybox2d's copy of Box2D 2.3, fetched by `scripts/setup-box2d.sh`) with a small C shim
//! (`envs/box2d/walker.cpp`) that this module drives.
//!
//! Built as Gymnasium's `bipedal_walker.py` builds it, with pybox2d's defaults: a fresh world,
//! then the obstacles and the ground's edges in the order the generator makes them, the hull and
//! its push, and each leg with its hip and knee joints (pybox2d takes the bodies' angle apart as
//! the joints' reference angle); the same fixtures, collision filters, joint limits and motors;
//! the same contact listener and lidar callback; 180 velocity and 60 position iterations a step.
//! `reset(seed)` draws from NumPy's `default_rng(seed)` exactly what Gymnasium draws (the course,
//! the clouds' positions, the push), so seed S is the episode of Gymnasium's `reset(seed=S)` on
//! a new environment.

use super::{definition as gym, draw, sign, spec, Course, Reading, ACT_DIM};
use crate::numpy_rng::Pcg64;
use crate::{Env, EnvSpec, Scene, Step};

/// The shim's functions (`envs/box2d/walker.cpp`); every pointer is one the shim returned for the
/// world it belongs to.
mod ffi {
    #[repr(C)]
    pub struct World {
        _private: [u8; 0],
    }
    #[repr(C)]
    pub struct Body {
        _private: [u8; 0],
    }
    #[repr(C)]
    pub struct Joint {
        _private: [u8; 0],
    }
    extern "C" {
        pub fn bw_new(gx: f32, gy: f32) -> *mut World;
        pub fn bw_free(w: *mut World);
        pub fn bw_body(w: *mut World, dynamic: i32, x: f32, y: f32, angle: f32) -> *mut Body;
        pub fn bw_polygon(b: *mut Body, xy: *const f32, n: i32, density: f32, friction: f32, category: u16, mask: u16);
        pub fn bw_box(b: *mut Body, hx: f32, hy: f32, density: f32, friction: f32, category: u16, mask: u16);
        pub fn bw_edge(b: *mut Body, x1: f32, y1: f32, x2: f32, y2: f32, friction: f32, category: u16);
        pub fn bw_force_to_center(b: *mut Body, fx: f32, fy: f32);
        pub fn bw_revolute(w: *mut World, a: *mut Body, b: *mut Body, def: *const f32) -> *mut Joint;
        pub fn bw_motor(j: *mut Joint, speed: f32, torque: f32);
        pub fn bw_joint(j: *const Joint, out: *mut f32);
        pub fn bw_state(b: *const Body, out: *mut f32);
        pub fn bw_watch(w: *mut World, hull: *mut Body, lower1: *mut Body, lower2: *mut Body);
        pub fn bw_contacts(w: *const World, out: *mut u8);
        pub fn bw_step(w: *mut World, dt: f32, velocity_iterations: i32, position_iterations: i32);
        pub fn bw_ray(w: *const World, x1: f32, y1: f32, x2: f32, y2: f32) -> f32;
    }
}

/// The ground's category (Box2D's default), and the walker's category and mask: it collides with
/// the ground only.
const GROUND: u16 = 0x0001;
const WALKER: u16 = 0x0020;

/// One episode's Box2D world, the walker's bodies and its joints.
struct World {
    world: *mut ffi::World,
    /// The hull, then upper and lower leg 1, upper and lower leg 2 (Gymnasium's `legs` order).
    bodies: [*mut ffi::Body; 5],
    /// Hip 1, knee 1, hip 2, knee 2.
    joints: [*mut ffi::Joint; 4],
}

// SAFETY: a `World` owns its Box2D world, and the pointers it holds point into that world alone;
// Box2D keeps no global state that building or stepping a world touches. Moving the whole of it
// to another thread is therefore sound, and it is never shared.
unsafe impl Send for World {}

impl Drop for World {
    fn drop(&mut self) {
        // SAFETY: the world came from bw_new and is freed once, here.
        unsafe { ffi::bw_free(self.world) }
    }
}

/// A value of Gymnasium's double-precision geometry as Box2D stores it.
fn f(v: f64) -> f32 {
    v as f32
}

impl World {
    /// Gymnasium's `reset` up to its first step: the course, then the walker.
    fn build(course: &Course, push: f64) -> Self {
        // SAFETY: every call gets the world just made or a body or joint the shim made in it.
        unsafe {
            let world = ffi::bw_new(0.0, f(gym::GRAVITY));
            let friction = f(gym::FRICTION);
            // The obstacles are made while the course is generated, the edges after it.
            for q in &course.obstacles {
                let xy: Vec<f32> = q.iter().flat_map(|&[x, y]| [f(x), f(y)]).collect();
                let body = ffi::bw_body(world, 0, 0.0, 0.0, 0.0);
                ffi::bw_polygon(body, xy.as_ptr(), 4, 0.0, friction, GROUND, 0xFFFF);
            }
            for i in 0..course.x.len() - 1 {
                let body = ffi::bw_body(world, 0, 0.0, 0.0, 0.0);
                let (x1, y1, x2, y2) = (course.x[i], course.y[i], course.x[i + 1], course.y[i + 1]);
                ffi::bw_edge(body, f(x1), f(y1), f(x2), f(y2), friction, GROUND);
            }

            let init_x = gym::TERRAIN_STEP * gym::TERRAIN_STARTPAD as f64 / 2.0;
            let init_y = gym::TERRAIN_HEIGHT + 2.0 * gym::LEG_H;
            let hull = ffi::bw_body(world, 1, f(init_x), f(init_y), 0.0);
            let hull_xy: Vec<f32> =
                gym::HULL_POLY.iter().flat_map(|&(x, y)| [f(x / gym::SCALE), f(y / gym::SCALE)]).collect();
            let (hull_density, hull_friction) = (f(gym::HULL_DENSITY), f(gym::HULL_FRICTION));
            ffi::bw_polygon(hull, hull_xy.as_ptr(), 5, hull_density, hull_friction, WALKER, GROUND);
            ffi::bw_force_to_center(hull, f(push), 0.0);

            let (density, leg_friction) = (f(gym::LEG_DENSITY), f(gym::LEG_FRICTION));
            let angle = |b: *mut ffi::Body| {
                let mut s = [0.0f32; 6];
                ffi::bw_state(b, s.as_mut_ptr());
                s[2]
            };
            let revolute = |a, b, anchor_a: f64, speed: f64, (lower, upper): (f64, f64)| {
                let def = [
                    0.0,
                    f(anchor_a),
                    0.0,
                    f(gym::LEG_H / 2.0),
                    angle(b) - angle(a),
                    f(lower),
                    f(upper),
                    f(gym::MOTORS_TORQUE),
                    f(speed),
                ];
                ffi::bw_revolute(world, a, b, def.as_ptr())
            };
            let mut bodies = vec![hull];
            let mut joints = Vec::new();
            for i in [-1.0f64, 1.0] {
                let y = init_y - gym::LEG_H / 2.0 - gym::LEG_DOWN;
                let upper = ffi::bw_body(world, 1, f(init_x), f(y), f(i * 0.05));
                ffi::bw_box(upper, f(gym::LEG_W / 2.0), f(gym::LEG_H / 2.0), density, leg_friction, WALKER, GROUND);
                joints.push(revolute(hull, upper, gym::LEG_DOWN, i, (-0.8, 1.1)));
                let y = init_y - gym::LEG_H * 3.0 / 2.0 - gym::LEG_DOWN;
                let lower = ffi::bw_body(world, 1, f(init_x), f(y), f(i * 0.05));
                let half_w = f(0.8 * gym::LEG_W / 2.0);
                ffi::bw_box(lower, half_w, f(gym::LEG_H / 2.0), density, leg_friction, WALKER, GROUND);
                joints.push(revolute(upper, lower, -gym::LEG_H / 2.0, 1.0, (-1.6, -0.1)));
                bodies.extend([upper, lower]);
            }
            // Contacts begin and end only inside a step, so the listener can come last.
            ffi::bw_watch(world, hull, bodies[2], bodies[4]);
            Self {
                world,
                bodies: [bodies[0], bodies[1], bodies[2], bodies[3], bodies[4]],
                joints: [joints[0], joints[1], joints[2], joints[3]],
            }
        }
    }

    /// x, y, angle, x and y velocity and angular velocity of body `k` (see `bodies`).
    fn state(&self, k: usize) -> [f32; 6] {
        let mut s = [0.0f32; 6];
        // SAFETY: the body belongs to this world; `s` holds the six values written.
        unsafe { ffi::bw_state(self.bodies[k], s.as_mut_ptr()) };
        s
    }

    /// Position and angle of body `k`.
    fn pose(&self, k: usize) -> [f64; 3] {
        let s = self.state(k);
        [s[0] as f64, s[1] as f64, s[2] as f64]
    }
}

/// BipedalWalker-v3 (or its hardcore variant) on Box2D.
pub struct BipedalWalker {
    spec: EnvSpec,
    hardcore: bool,
    course: Course,
    world: Option<World>,
    prev_shaping: Option<f64>,
    lidar: [f32; 10],
}

impl BipedalWalker {
    /// The normal (`hardcore = false`) or hardcore course; reset before stepping.
    pub fn new(hardcore: bool) -> Self {
        Self {
            spec: spec(hardcore),
            hardcore,
            course: Course::default(),
            world: None,
            prev_shaping: None,
            lidar: [1.0; 10],
        }
    }

    /// The current episode's course.
    pub fn course(&self) -> &Course {
        &self.course
    }

    fn world(&self) -> &World {
        self.world.as_ref().expect("reset before use")
    }
}

impl Env for BipedalWalker {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = Pcg64::from_seed(seed as u128);
        self.course = Course::generate(&mut rng, self.hardcore);
        Course::skip_clouds(&mut rng);
        let push = rng.uniform(-gym::INITIAL_RANDOM, gym::INITIAL_RANDOM);
        self.world = Some(World::build(&self.course, push));
        self.prev_shaping = None;
        // Gymnasium's reset returns the observation of one step with zero action.
        self.step(&[0.0; ACT_DIM], obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let w = self.world.as_mut().expect("reset before step");
        let joints = w.joints;
        // SAFETY: the joints and the world are this episode's (see `World`).
        let (joints, contacts, hull) = unsafe {
            // Torque control: the motor drives towards ±its top speed with torque 80·|a|.
            for (k, &a) in action.iter().enumerate() {
                let top = if k % 2 == 0 { gym::SPEED_HIP } else { gym::SPEED_KNEE };
                ffi::bw_motor(joints[k], (top * sign(a)) as f32, gym::MOTORS_TORQUE as f32 * a.abs().clamp(0.0, 1.0));
            }
            ffi::bw_step(w.world, (1.0 / gym::FPS) as f32, 6 * 30, 2 * 30);
            let hull = w.state(0);
            let [x, y, ..] = hull;
            for (i, fraction) in self.lidar.iter_mut().enumerate() {
                let a = 1.5 * i as f64 / 10.0;
                let (x2, y2) = (x as f64 + a.sin() * gym::LIDAR_RANGE, y as f64 - a.cos() * gym::LIDAR_RANGE);
                *fraction = ffi::bw_ray(w.world, x, y, f(x2), f(y2));
            }
            let joint = |k: usize| {
                let mut out = [0.0f32; 2];
                ffi::bw_joint(joints[k], out.as_mut_ptr());
                (out[0], out[1])
            };
            let mut contacts = [0u8; 3];
            ffi::bw_contacts(w.world, contacts.as_mut_ptr());
            ([joint(0), joint(1), joint(2), joint(3)], contacts, hull)
        };
        let [x, _, angle, vx, vy, angvel] = hull;
        let reading = Reading {
            hull_angle: angle,
            hull_angvel: angvel,
            hull_vel: [vx, vy],
            hull_x: x,
            joints,
            contact: [contacts[1] != 0, contacts[2] != 0],
            lidar: self.lidar,
        };
        reading.observe(action, &mut self.prev_shaping, contacts[0] != 0, obs)
    }

    fn forward_position(&self) -> f64 {
        self.world().pose(0)[0]
    }

    fn scene(&self) -> Scene {
        let w = self.world();
        draw(
            self.course.x.iter().zip(&self.course.y).map(|(&x, &y)| [x, y]).collect(),
            self.course.obstacles.iter().map(|q| q.to_vec()).collect(),
            [0, 1, 2, 3, 4].map(|k| w.pose(k)),
            &self.lidar,
        )
    }
}
