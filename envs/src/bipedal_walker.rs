//! BipedalWalker-v3 on rapier2d, built to Gymnasium's `bipedal_walker.py` definition: its
//! constants, bodies, joints, terrain, lidar, observation and reward. The physics engine is
//! rapier's, not Box2D's, so its behaviour is shown by tests (the classic heuristic walks).

use rapier2d::prelude::*;

use crate::{Env, EnvSpec, Part, Scene, Shape, SplitMix64, Step};

/// Gymnasium's constants of the walker, in the double precision its Python computes them in
/// (each engine rounds them to its own floats where they enter it).
pub mod definition {
    /// Simulation steps per second.
    pub const FPS: f64 = 50.0;
    /// Pixels per metre.
    pub const SCALE: f64 = 30.0;
    /// Largest torque of each joint motor.
    pub const MOTORS_TORQUE: f64 = 80.0;
    /// Motor speed of the hips at a nonzero action.
    pub const SPEED_HIP: f64 = 4.0;
    /// Motor speed of the knees at a nonzero action.
    pub const SPEED_KNEE: f64 = 6.0;
    /// Length of each lidar ray.
    pub const LIDAR_RANGE: f64 = 160.0 / SCALE;
    /// Bound of the hull's horizontal push at reset.
    pub const INITIAL_RANDOM: f64 = 5.0;
    /// The hull's polygon, in pixels.
    pub const HULL_POLY: [(f64, f64); 5] = [(-30.0, 9.0), (6.0, 9.0), (34.0, 1.0), (34.0, -8.0), (-30.0, -8.0)];
    /// The hips' height below the hull's origin (negative).
    pub const LEG_DOWN: f64 = -8.0 / SCALE;
    /// Width of the upper leg.
    pub const LEG_W: f64 = 8.0 / SCALE;
    /// Length of each leg segment.
    pub const LEG_H: f64 = 34.0 / SCALE;
    /// The view's width in pixels.
    pub const VIEWPORT_W: f64 = 600.0;
    /// The view's height in pixels.
    pub const VIEWPORT_H: f64 = 400.0;
    /// Distance between ground vertices.
    pub const TERRAIN_STEP: f64 = 14.0 / SCALE;
    /// Ground vertices of a course.
    pub const TERRAIN_LENGTH: usize = 200;
    /// The start pad's height.
    pub const TERRAIN_HEIGHT: f64 = VIEWPORT_H / SCALE / 4.0;
    /// Longest stretch of grass between obstacles, in vertices.
    pub const TERRAIN_GRASS: usize = 10;
    /// Vertices of the flat start pad.
    pub const TERRAIN_STARTPAD: usize = 20;
    /// Friction of the ground and the obstacles.
    pub const FRICTION: f64 = 2.5;
    /// Density of the hull.
    pub const HULL_DENSITY: f64 = 5.0;
    /// Friction of the hull.
    pub const HULL_FRICTION: f64 = 0.1;
    /// Density of each leg segment.
    pub const LEG_DENSITY: f64 = 1.0;
    /// Box2D's default fixture friction, which the legs keep.
    pub const LEG_FRICTION: f64 = 0.2;
    /// Gravity along y.
    pub const GRAVITY: f64 = -10.0;
    /// The forward position beyond which the course is finished.
    pub const FINISH_X: f64 = (TERRAIN_LENGTH - TERRAIN_GRASS) as f64 * TERRAIN_STEP;
}

use definition as gym;

// ---- The same constants in rapier's single precision ------------------------------------------

const FPS: f32 = gym::FPS as f32;
const SCALE: f32 = gym::SCALE as f32;
const MOTORS_TORQUE: f32 = gym::MOTORS_TORQUE as f32;
const SPEED_HIP: f32 = gym::SPEED_HIP as f32;
const SPEED_KNEE: f32 = gym::SPEED_KNEE as f32;
const LIDAR_RANGE: f32 = gym::LIDAR_RANGE as f32;
const HULL_POLY: [(f32, f32); 5] = {
    let p = gym::HULL_POLY;
    [
        (p[0].0 as f32, p[0].1 as f32),
        (p[1].0 as f32, p[1].1 as f32),
        (p[2].0 as f32, p[2].1 as f32),
        (p[3].0 as f32, p[3].1 as f32),
        (p[4].0 as f32, p[4].1 as f32),
    ]
};
const LEG_DOWN: f32 = gym::LEG_DOWN as f32;
const LEG_W: f32 = gym::LEG_W as f32;
const LEG_H: f32 = gym::LEG_H as f32;
const TERRAIN_STEP: f32 = gym::TERRAIN_STEP as f32;
const TERRAIN_LENGTH: usize = gym::TERRAIN_LENGTH;
const TERRAIN_GRASS: usize = gym::TERRAIN_GRASS;
const TERRAIN_STARTPAD: usize = gym::TERRAIN_STARTPAD;
const FRICTION: f32 = gym::FRICTION as f32;
const HULL_DENSITY: f32 = gym::HULL_DENSITY as f32;
const HULL_FRICTION: f32 = gym::HULL_FRICTION as f32;
const LEG_DENSITY: f32 = gym::LEG_DENSITY as f32;
const LEG_FRICTION: f32 = gym::LEG_FRICTION as f32;
const GRAVITY: f32 = gym::GRAVITY as f32;

/// rapier solver substeps per step.
const SOLVER_ITERATIONS: usize = 16;
/// Contacts closer than this count as touching (Box2D's polygon skin is 0.01).
const TOUCH_DISTANCE: f32 = 0.01;
/// Damping of rapier's velocity motors: large, so the motor holds its target speed like Box2D's
/// (a hard velocity constraint whose impulse is bounded by the torque).
const MOTOR_DAMPING: f32 = 1.0e4;

/// Hip and knee angles of legs 1 and 2 after Gymnasium's reset step (Box2D's first step pulls
/// the legs down and bends the knees), read off Gymnasium 1.4 / Box2D 2.3.10.
const START_JOINTS: [(f32, f32); 2] = [(0.09, -0.14), (0.03, -0.15)];

/// Observation: hull angle, angular velocity, x and y velocity, then per leg hip angle and speed,
/// knee angle and speed, ground contact; then 10 lidar fractions.
pub const OBS_DIM: usize = 24;
/// Action: hip and knee torques of leg 1, then of leg 2, each in [-1, 1].
pub const ACT_DIM: usize = 4;
/// The forward position beyond which the course is finished.
pub const FINISH_X: f32 = gym::FINISH_X as f32;

/// The random draws Gymnasium's walker makes at reset, from whichever generator a build uses:
/// NumPy's `Generator` (the Box2D walker, so that a seed gives Gymnasium's episode) or
/// [`SplitMix64`] (the rapier walker).
pub trait CourseRandom {
    /// A uniform number in `[low, high)`, as NumPy's `uniform(low, high)`.
    fn uniform(&mut self, low: f64, high: f64) -> f64;
    /// A uniform integer in `[low, high)`, as NumPy's `integers(low, high)`.
    fn integers(&mut self, low: i64, high: i64) -> i64;
    /// A uniform number in `[0, 1)`, as NumPy's `random()`.
    fn random(&mut self) -> f64;
}

impl CourseRandom for SplitMix64 {
    fn uniform(&mut self, low: f64, high: f64) -> f64 {
        SplitMix64::uniform(self, low, high)
    }
    fn integers(&mut self, low: i64, high: i64) -> i64 {
        low + (self.next_u64() % (high - low) as u64) as i64
    }
    fn random(&mut self) -> f64 {
        SplitMix64::uniform(self, 0.0, 1.0)
    }
}

impl CourseRandom for crate::numpy_rng::Pcg64 {
    fn uniform(&mut self, low: f64, high: f64) -> f64 {
        crate::numpy_rng::Pcg64::uniform(self, low, high)
    }
    fn integers(&mut self, low: i64, high: i64) -> i64 {
        crate::numpy_rng::Pcg64::integers(self, low, high)
    }
    fn random(&mut self) -> f64 {
        crate::numpy_rng::Pcg64::random(self)
    }
}

/// The course of one episode as Gymnasium's generator computes it, in double precision: the
/// ground polyline and, in hardcore mode, obstacle polygons (each engine rounds it to its own
/// floats).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Course {
    /// x of each ground vertex.
    pub x: Vec<f64>,
    /// y of each ground vertex.
    pub y: Vec<f64>,
    /// Stumps, stair steps and pit walls as quadrilaterals, in the order Gymnasium creates them.
    pub obstacles: Vec<[[f64; 2]; 4]>,
}

impl Course {
    /// Gymnasium's terrain generator: grass with a random walk of the height after the start pad,
    /// and with `hardcore`, stumps, stairs and pits between grass stretches. Draws from `rng`
    /// exactly what Gymnasium's `_generate_terrain` draws, in its order.
    pub fn generate(rng: &mut impl CourseRandom, hardcore: bool) -> Self {
        #[derive(Clone, Copy, PartialEq)]
        enum State {
            Grass,
            Stump,
            Stairs,
            Pit,
        }
        let (step, height) = (gym::TERRAIN_STEP, gym::TERRAIN_HEIGHT);
        let mut t = Course::default();
        let (mut state, mut velocity, mut y) = (State::Grass, 0.0f64, height);
        let (mut counter, mut oneshot) = (TERRAIN_STARTPAD as i64, false);
        let (mut stair_steps, mut stair_width, mut stair_height, mut original_y) = (0i64, 0i64, 0i64, 0.0f64);
        for i in 0..TERRAIN_LENGTH {
            let x = i as f64 * step;
            t.x.push(x);
            match (state, oneshot) {
                (State::Grass, false) => {
                    velocity = 0.8 * velocity + 0.01 * sign(height - y);
                    if i > TERRAIN_STARTPAD {
                        velocity += rng.uniform(-1.0, 1.0) / gym::SCALE;
                    }
                    y += velocity;
                }
                (State::Pit, true) => {
                    counter = rng.integers(3, 5);
                    let wall = [[x, y], [x + step, y], [x + step, y - 4.0 * step], [x, y - 4.0 * step]];
                    t.obstacles.push(wall);
                    t.obstacles.push(wall.map(|[a, b]| [a + step * counter as f64, b]));
                    counter += 2;
                    original_y = y;
                }
                (State::Pit, false) => {
                    y = original_y;
                    if counter > 1 {
                        y -= 4.0 * step;
                    }
                }
                (State::Stump, true) => {
                    counter = rng.integers(1, 3);
                    let w = counter as f64 * step;
                    t.obstacles.push([[x, y], [x + w, y], [x + w, y + w], [x, y + w]]);
                }
                (State::Stairs, true) => {
                    stair_height = if rng.random() > 0.5 { 1 } else { -1 };
                    stair_width = rng.integers(4, 5);
                    stair_steps = rng.integers(3, 5);
                    original_y = y;
                    for k in 0..stair_steps {
                        let (x0, x1) = (x + (k * stair_width) as f64 * step, x + ((1 + k) * stair_width) as f64 * step);
                        let (y0, y1) =
                            (y + (k * stair_height) as f64 * step, y + (-1 + k * stair_height) as f64 * step);
                        t.obstacles.push([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]);
                    }
                    counter = stair_steps * stair_width;
                }
                (State::Stairs, false) => {
                    let s = stair_steps * stair_width - counter - stair_height;
                    let n = s as f64 / stair_width as f64;
                    y = original_y + n * stair_height as f64 * step;
                }
                (State::Grass, true) | (State::Stump, false) => {}
            }
            oneshot = false;
            t.y.push(y);
            counter -= 1;
            if counter == 0 {
                counter = rng.integers(TERRAIN_GRASS as i64 / 2, TERRAIN_GRASS as i64);
                state = if state == State::Grass && hardcore {
                    [State::Stump, State::Stairs, State::Pit][(rng.integers(1, 4) - 1) as usize]
                } else {
                    State::Grass
                };
                oneshot = true;
            }
        }
        t
    }

    /// Take the draws of Gymnasium's `_generate_clouds` (ten clouds of eleven uniform draws each),
    /// which come between the terrain and the hull's push; the clouds themselves are scenery.
    pub fn skip_clouds(rng: &mut impl CourseRandom) {
        for _ in 0..TERRAIN_LENGTH / 20 {
            rng.uniform(0.0, TERRAIN_LENGTH as f64);
            for _ in 0..10 {
                rng.uniform(0.0, 5.0 * gym::TERRAIN_STEP);
            }
        }
    }
}

/// The terrain of one episode for rapier: the ground polyline and, in hardcore mode, obstacle
/// polygons.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Terrain {
    /// x of each ground vertex.
    pub x: Vec<f32>,
    /// y of each ground vertex.
    pub y: Vec<f32>,
    /// Stumps, stair steps and pit walls as quadrilaterals.
    pub obstacles: Vec<[Vector; 4]>,
}

impl Terrain {
    /// Gymnasium's course (see [`Course::generate`]) in rapier's single precision.
    pub fn generate(rng: &mut SplitMix64, hardcore: bool) -> Self {
        let c = Course::generate(rng, hardcore);
        Terrain {
            x: c.x.iter().map(|&v| v as f32).collect(),
            y: c.y.iter().map(|&v| v as f32).collect(),
            obstacles: c.obstacles.iter().map(|q| q.map(|[a, b]| Vector::new(a as f32, b as f32))).collect(),
        }
    }

    /// The fraction along `p1 → p2` of the first hit on the ground or an obstacle (1 if none).
    pub fn ray_fraction(&self, p1: Vector, p2: Vector) -> f32 {
        let mut best = 1.0f32;
        let (lo, hi) = (p1.x.min(p2.x), p1.x.max(p2.x));
        // The ground is a graph over x: only segments overlapping the ray's x range can be hit.
        let first = self.x.partition_point(|&x| x < lo).saturating_sub(1);
        for i in first..self.x.len().saturating_sub(1) {
            if self.x[i] > hi {
                break;
            }
            let (a, b) = (Vector::new(self.x[i], self.y[i]), Vector::new(self.x[i + 1], self.y[i + 1]));
            if let Some(f) = segment_hit(p1, p2, a, b) {
                best = best.min(f);
            }
        }
        for q in &self.obstacles {
            for k in 0..4 {
                if let Some(f) = segment_hit(p1, p2, q[k], q[(k + 1) % 4]) {
                    best = best.min(f);
                }
            }
        }
        best
    }
}

/// numpy's sign: −1, 0 or 1.
pub(crate) fn sign<T: Into<f64> + Copy>(x: T) -> f64 {
    let x = x.into();
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Where along `p1 → p2` it crosses segment `a–b`, as a fraction in [0, 1].
fn segment_hit(p1: Vector, p2: Vector, a: Vector, b: Vector) -> Option<f32> {
    let (d, e) = (p2 - p1, b - a);
    let denom = d.x * e.y - d.y * e.x;
    if denom.abs() < 1e-12 {
        return None;
    }
    let w = a - p1;
    let t = (w.x * e.y - w.y * e.x) / denom;
    let u = (w.x * d.y - w.y * d.x) / denom;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then_some(t)
}

/// The walker's bodies, colliders and joints in one world.
struct Walker {
    world: PhysicsWorld,
    hull: RigidBodyHandle,
    hull_collider: ColliderHandle,
    /// Upper leg 1, lower leg 1, upper leg 2, lower leg 2 (Gymnasium's `legs` order).
    legs: [RigidBodyHandle; 4],
    lower_colliders: [ColliderHandle; 2],
    /// Hip 1, knee 1, hip 2, knee 2.
    joints: [ImpulseJointHandle; 4],
}

/// BipedalWalker-v3 (or its hardcore variant).
pub struct BipedalWalker {
    spec: EnvSpec,
    hardcore: bool,
    terrain: Terrain,
    walker: Option<Walker>,
    prev_shaping: Option<f64>,
    game_over: bool,
    ground_contact: [bool; 2],
    lidar: [f32; 10],
}

fn walker_groups() -> InteractionGroups {
    // Walker parts (category 0x20) collide with the terrain (category 0x1) only.
    InteractionGroups::new(Group::GROUP_6, Group::GROUP_1, InteractionTestMode::And)
}

fn terrain_groups() -> InteractionGroups {
    InteractionGroups::new(Group::GROUP_1, Group::ALL, InteractionTestMode::And)
}

impl BipedalWalker {
    /// The normal (`hardcore = false`) or hardcore course; reset before stepping.
    pub fn new(hardcore: bool) -> Self {
        Self {
            spec: spec(hardcore),
            hardcore,
            terrain: Terrain::default(),
            walker: None,
            prev_shaping: None,
            game_over: false,
            ground_contact: [false; 2],
            lidar: [1.0; 10],
        }
    }

    /// The current episode's terrain.
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// The hull's position.
    pub fn hull_position(&self) -> Vector {
        let w = self.walker.as_ref().expect("reset before use");
        w.world.bodies[w.hull].translation()
    }

    /// Replace the terrain by flat ground at `height` and rebuild the walker on it (tests).
    pub fn reset_on_flat_ground(&mut self, height: f32, seed: u64, obs: &mut [f32]) {
        let x: Vec<f32> = (0..TERRAIN_LENGTH).map(|i| i as f32 * TERRAIN_STEP).collect();
        let terrain = Terrain { y: vec![height; x.len()], x, obstacles: Vec::new() };
        self.build(terrain, seed, obs);
    }

    fn build(&mut self, terrain: Terrain, seed: u64, obs: &mut [f32]) {
        let mut rng = SplitMix64::new(seed ^ 0xB1BE_D000);
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, GRAVITY);
        world.integration_parameters.dt = 1.0 / FPS;
        // Box2D ran 180 velocity and 60 position iterations; 16 rapier substeps give joints and
        // contacts stiff enough for the heuristic gait (4, the default, do not).
        world.integration_parameters.num_solver_iterations = SOLVER_ITERATIONS;
        let ground: Vec<Vector> = terrain.x.iter().zip(&terrain.y).map(|(&x, &y)| Vector::new(x, y)).collect();
        let fixed = |b: ColliderBuilder| b.friction(FRICTION).restitution(0.0).collision_groups(terrain_groups());
        world.insert_collider(fixed(ColliderBuilder::polyline(ground, None)), None);
        for q in &terrain.obstacles {
            let c = ColliderBuilder::convex_hull(q).expect("obstacles are quadrilaterals");
            world.insert_collider(fixed(c), None);
        }
        // Box2D mixes frictions as √(f1·f2); rapier's geometric mean is the same rule.
        let part = |b: ColliderBuilder, density: f32, friction: f32| {
            b.density(density)
                .friction(friction)
                .friction_combine_rule(CoefficientCombineRule::GeometricMean)
                .restitution(0.0)
                .collision_groups(walker_groups())
        };
        let init_x = TERRAIN_STEP * TERRAIN_STARTPAD as f32 / 2.0;
        // The start pad's height (TERRAIN_HEIGHT on generated courses).
        let ground_y = terrain.y[0];
        let hull_pts: Vec<Vector> = HULL_POLY.iter().map(|&(x, y)| Vector::new(x / SCALE, y / SCALE)).collect();
        let hull_shape = ColliderBuilder::convex_hull(&hull_pts).expect("the hull polygon is convex");
        // Gymnasium creates the legs 2·|LEG_DOWN| above where the hips hold them, and Box2D's
        // first step (inside reset) pulls them down onto the ground, bending the knees. rapier
        // closes such a gap hard enough to throw the walker into the air, so the walker starts
        // in the pose that step reaches: hull level, joints at START_JOINTS, the hull as high
        // as puts the lower foot on the ground.
        let foot_drop = |(hip, knee): (f32, f32)| -LEG_DOWN + LEG_H * (hip.cos() + (hip + knee).cos());
        let hull_y = ground_y + foot_drop(START_JOINTS[0]).max(foot_drop(START_JOINTS[1]));
        let hip_y = hull_y + LEG_DOWN;
        // A leg segment hanging from `top` at `angle` (0 = straight down): its centre.
        let hang = |top: Vector, angle: f32| top + Vector::new(angle.sin(), -angle.cos()) * (LEG_H / 2.0);
        let body = |centre: Vector, angle: f32| RigidBodyBuilder::dynamic().translation(centre).rotation(angle);
        let (hull, hull_collider) =
            world.insert(body(Vector::new(init_x, hull_y), 0.0), part(hull_shape, HULL_DENSITY, HULL_FRICTION));
        // The hull's push at the start: a force for the first step only, as Box2D clears it.
        let push = rng.uniform(-gym::INITIAL_RANDOM, gym::INITIAL_RANDOM) as f32;
        world.bodies[hull].add_force(Vector::new(push, 0.0), true);
        let mut legs = Vec::new();
        let mut joints = Vec::new();
        let mut lower_colliders = Vec::new();
        for i in [-1.0f32, 1.0] {
            let (hip_angle, knee_angle) = START_JOINTS[usize::from(i > 0.0)];
            let hip_point = Vector::new(init_x, hip_y);
            let knee_point = hip_point + Vector::new(hip_angle.sin(), -hip_angle.cos()) * LEG_H;
            let (leg, _) = world.insert(
                body(hang(hip_point, hip_angle), hip_angle),
                part(ColliderBuilder::cuboid(LEG_W / 2.0, LEG_H / 2.0), LEG_DENSITY, LEG_FRICTION),
            );
            let hip = RevoluteJointBuilder::new()
                .local_anchor1(Vector::new(0.0, LEG_DOWN))
                .local_anchor2(Vector::new(0.0, LEG_H / 2.0))
                .limits([-0.8, 1.1])
                .motor_velocity(i, MOTOR_DAMPING)
                .motor_max_force(MOTORS_TORQUE)
                .contacts_enabled(false);
            joints.push(world.insert_impulse_joint(hull, leg, hip));
            let (lower, lower_collider) = world.insert(
                body(hang(knee_point, hip_angle + knee_angle), hip_angle + knee_angle),
                part(ColliderBuilder::cuboid(0.8 * LEG_W / 2.0, LEG_H / 2.0), LEG_DENSITY, LEG_FRICTION),
            );
            let knee = RevoluteJointBuilder::new()
                .local_anchor1(Vector::new(0.0, -LEG_H / 2.0))
                .local_anchor2(Vector::new(0.0, LEG_H / 2.0))
                .limits([-1.6, -0.1])
                .motor_velocity(1.0, MOTOR_DAMPING)
                .motor_max_force(MOTORS_TORQUE)
                .contacts_enabled(false);
            joints.push(world.insert_impulse_joint(leg, lower, knee));
            legs.extend([leg, lower]);
            lower_colliders.push(lower_collider);
        }
        self.walker = Some(Walker {
            world,
            hull,
            hull_collider,
            legs: [legs[0], legs[1], legs[2], legs[3]],
            lower_colliders: [lower_colliders[0], lower_colliders[1]],
            joints: [joints[0], joints[1], joints[2], joints[3]],
        });
        self.terrain = terrain;
        self.prev_shaping = None;
        self.game_over = false;
        self.ground_contact = [false; 2];
        // Gymnasium's reset returns the observation of one step with zero action.
        self.step(&[0.0; ACT_DIM], obs);
        let w = self.walker.as_mut().expect("built");
        w.world.bodies[w.hull].reset_forces(true);
    }

    fn touching(world: &PhysicsWorld, collider: ColliderHandle) -> bool {
        world
            .contact_pairs_with(collider)
            .any(|p| p.find_deepest_contact().is_some_and(|(_, c)| c.dist < TOUCH_DISTANCE))
    }
}

impl Env for BipedalWalker {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        let mut rng = SplitMix64::new(seed);
        let terrain = Terrain::generate(&mut rng, self.hardcore);
        self.build(terrain, seed, obs);
    }

    fn step(&mut self, action: &[f32], obs: &mut [f32]) -> Step {
        let w = self.walker.as_mut().expect("reset before step");
        // Torque control: the motor drives towards ±its top speed with torque 80·|a|.
        for (j, (&a, speed)) in w.joints.iter().zip(action.iter().zip([SPEED_HIP, SPEED_KNEE, SPEED_HIP, SPEED_KNEE])) {
            let joint = &mut w.world.impulse_joints.get_mut(*j, true).expect("joint exists").data;
            joint.set_motor_velocity(JointAxis::AngX, speed * sign(a) as f32, MOTOR_DAMPING);
            joint.set_motor_max_force(JointAxis::AngX, MOTORS_TORQUE * a.abs().clamp(0.0, 1.0));
        }
        w.world.step();
        if Self::touching(&w.world, w.hull_collider) {
            self.game_over = true;
        }
        for k in 0..2 {
            self.ground_contact[k] = Self::touching(&w.world, w.lower_colliders[k]);
        }
        let bodies = &w.world.bodies;
        let hull = &bodies[w.hull];
        let pos = hull.translation();
        let vel = hull.linvel();
        for (i, f) in self.lidar.iter_mut().enumerate() {
            let a = 1.5 * i as f32 / 10.0;
            let p2 = Vector::new(pos.x + a.sin() * LIDAR_RANGE, pos.y - a.cos() * LIDAR_RANGE);
            *f = self.terrain.ray_fraction(pos, p2);
        }
        // Joint angle and speed: body B relative to body A (reference angle 0, as Gymnasium's).
        let pairs = [(w.hull, w.legs[0]), (w.legs[0], w.legs[1]), (w.hull, w.legs[2]), (w.legs[2], w.legs[3])];
        let joint = |k: usize| {
            let (a, b) = (&bodies[pairs[k].0], &bodies[pairs[k].1]);
            let angle = (*b.rotation() * a.rotation().inverse()).angle();
            (angle, b.angvel() - a.angvel())
        };
        let reading = Reading {
            hull_angle: hull.rotation().angle(),
            hull_angvel: hull.angvel(),
            hull_vel: [vel.x, vel.y],
            hull_x: pos.x,
            joints: [joint(0), joint(1), joint(2), joint(3)],
            contact: self.ground_contact,
            lidar: self.lidar,
        };
        reading.observe(action, &mut self.prev_shaping, self.game_over, obs)
    }

    fn forward_position(&self) -> f64 {
        self.hull_position().x as f64
    }

    /// The terrain, the lidar rays to what they hit, the far leg, the hull and the near leg,
    /// each body's polygon placed where the simulation has it; the view scrolls with the hull as
    /// Gymnasium's does (the hull a fifth of the way in).
    fn scene(&self) -> Scene {
        let w = self.walker.as_ref().expect("reset before use");
        let pose = |h: RigidBodyHandle| {
            let b = &w.world.bodies[h];
            [b.translation().x as f64, b.translation().y as f64, b.rotation().angle() as f64]
        };
        let t = &self.terrain;
        draw(
            t.x.iter().zip(&t.y).map(|(&x, &y)| [x as f64, y as f64]).collect(),
            t.obstacles.iter().map(|q| q.iter().map(|v| [v.x as f64, v.y as f64]).collect()).collect(),
            [pose(w.hull), pose(w.legs[0]), pose(w.legs[1]), pose(w.legs[2]), pose(w.legs[3])],
            &self.lidar,
        )
    }
}

/// BipedalWalker-v3's (or with `hardcore`, BipedalWalkerHardcore-v3's) spec, whichever engine
/// runs it.
pub(crate) fn spec(hardcore: bool) -> EnvSpec {
    let (name, id) = if hardcore {
        ("bipedal-walker-hardcore", "BipedalWalkerHardcore-v3")
    } else {
        ("bipedal-walker", "BipedalWalker-v3")
    };
    let pi = std::f32::consts::PI;
    let mut obs_low = vec![-pi, -5.0, -5.0, -5.0, -pi, -5.0, -pi, -5.0, -0.0, -pi, -5.0, -pi, -5.0, -0.0];
    let mut obs_high = vec![pi, 5.0, 5.0, 5.0, pi, 5.0, pi, 5.0, 5.0, pi, 5.0, pi, 5.0, 5.0];
    obs_low.extend([-1.0; 10]);
    obs_high.extend([1.0; 10]);
    EnvSpec {
        name,
        id,
        obs_low,
        obs_high,
        act_low: vec![-1.0; ACT_DIM],
        act_high: vec![1.0; ACT_DIM],
        max_episode_steps: if hardcore { 2000 } else { 1600 },
        position_columns: Vec::new(),
    }
}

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

impl crate::Controller for Heuristic {
    fn act(&mut self, obs: &[f32], action: &mut [f32]) {
        action.copy_from_slice(&Heuristic::act(self, obs));
    }
}

/// The three-state walking controller that Gymnasium ships with BipedalWalker (its gains and
/// targets): stand on one leg and swing the other forward, put it down, push off, swap.
#[derive(Debug, Clone)]
pub struct Heuristic {
    state: u8,
    moving_leg: usize,
    supporting_knee_angle: f32,
}

impl Default for Heuristic {
    fn default() -> Self {
        Self { state: Self::STAY_ON_ONE_LEG, moving_leg: 0, supporting_knee_angle: Self::SUPPORT_KNEE_ANGLE }
    }
}

impl Heuristic {
    const STAY_ON_ONE_LEG: u8 = 1;
    const PUT_OTHER_DOWN: u8 = 2;
    const PUSH_OFF: u8 = 3;
    const SPEED: f32 = 0.29;
    const SUPPORT_KNEE_ANGLE: f32 = 0.1;

    /// The action for observation `s` (the observation the previous action led to).
    pub fn act(&mut self, s: &[f32]) -> [f32; ACT_DIM] {
        let supporting_leg = 1 - self.moving_leg;
        let moving_base = 4 + 5 * self.moving_leg;
        let supporting_base = 4 + 5 * supporting_leg;
        let mut hip_targ: [Option<f32>; 2] = [None, None];
        let mut knee_targ: [Option<f32>; 2] = [None, None];
        if self.state == Self::STAY_ON_ONE_LEG {
            hip_targ[self.moving_leg] = Some(1.1);
            knee_targ[self.moving_leg] = Some(-0.6);
            self.supporting_knee_angle += 0.03;
            if s[2] > Self::SPEED {
                self.supporting_knee_angle += 0.03;
            }
            self.supporting_knee_angle = self.supporting_knee_angle.min(Self::SUPPORT_KNEE_ANGLE);
            knee_targ[supporting_leg] = Some(self.supporting_knee_angle);
            if s[supporting_base] < 0.10 {
                self.state = Self::PUT_OTHER_DOWN;
            }
        }
        if self.state == Self::PUT_OTHER_DOWN {
            hip_targ[self.moving_leg] = Some(0.1);
            knee_targ[self.moving_leg] = Some(Self::SUPPORT_KNEE_ANGLE);
            knee_targ[supporting_leg] = Some(self.supporting_knee_angle);
            if s[moving_base + 4] != 0.0 {
                self.state = Self::PUSH_OFF;
                self.supporting_knee_angle = s[moving_base + 2].min(Self::SUPPORT_KNEE_ANGLE);
            }
        }
        if self.state == Self::PUSH_OFF {
            knee_targ[self.moving_leg] = Some(self.supporting_knee_angle);
            knee_targ[supporting_leg] = Some(1.0);
            if s[supporting_base + 2] > 0.88 || s[2] > 1.2 * Self::SPEED {
                self.state = Self::STAY_ON_ONE_LEG;
                self.moving_leg = 1 - self.moving_leg;
            }
        }
        // Python tests these targets for truthiness: a target of exactly 0 is ignored too.
        let set = |t: Option<f32>| t.filter(|&v| v != 0.0);
        let mut hip_todo = [0.0f32; 2];
        let mut knee_todo = [0.0f32; 2];
        for leg in 0..2 {
            let b = 4 + 5 * leg;
            if let Some(t) = set(hip_targ[leg]) {
                hip_todo[leg] = 0.9 * (t - s[b]) - 0.25 * s[b + 1];
            }
            if let Some(t) = set(knee_targ[leg]) {
                knee_todo[leg] = 4.0 * (t - s[b + 2]) - 0.25 * s[b + 3];
            }
            // PID to keep the head straight; vertical speed to damp oscillations.
            hip_todo[leg] -= 0.9 * (0.0 - s[0]) - 1.5 * s[1];
            knee_todo[leg] -= 15.0 * s[3];
        }
        [hip_todo[0], knee_todo[0], hip_todo[1], knee_todo[1]].map(|a| (0.5 * a).clamp(-1.0, 1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TimeLimit;

    /// The heuristic for `steps` steps from `seed`: (return, steps taken, distance, fell).
    fn heuristic_run(seed: u64, steps: usize) -> (f64, usize, f32, bool) {
        let mut env = BipedalWalker::new(false);
        let mut obs = [0.0f32; OBS_DIM];
        env.reset(seed, &mut obs);
        let x0 = env.hull_position().x;
        let mut h = Heuristic::default();
        let mut total = 0.0;
        for t in 0..steps {
            let s = env.step(&h.act(&obs), &mut obs);
            total += s.reward;
            if s.terminated {
                return (total, t + 1, env.hull_position().x - x0, true);
            }
        }
        (total, steps, env.hull_position().x - x0, false)
    }

    fn stepped(
        env: &mut BipedalWalker,
        obs: &mut [f32; OBS_DIM],
        mut actions: impl FnMut(usize, &[f32]) -> [f32; 4],
        steps: usize,
    ) -> Vec<([f32; OBS_DIM], [f32; 4], Step, Vector)> {
        (0..steps)
            .map(|t| {
                let a = actions(t, obs);
                let s = env.step(&a, obs);
                (*obs, a, s, env.hull_position())
            })
            .collect()
    }

    #[test]
    fn observation_layout_and_bounds() {
        let mut env = BipedalWalker::new(false);
        assert_eq!((env.spec().obs_dim(), env.spec().act_dim()), (24, 4));
        assert_eq!(env.spec().max_episode_steps, 1600);
        let mut obs = [0.0f32; OBS_DIM];
        env.reset(3, &mut obs);
        // The walker starts standing: both lower legs on the ground, hull level, at rest.
        assert_eq!((obs[8], obs[13]), (1.0, 1.0), "{obs:?}");
        assert!(obs[0].abs() < 0.05 && obs[2].abs() < 0.05, "{obs:?}");
        let mut h = Heuristic::default();
        for (o, _, _, _) in stepped(&mut env, &mut obs, |_, s| h.act(s), 150) {
            assert!(o.iter().all(|v| v.is_finite()));
            // Joint angles stay within their limits (a little slack for the soft solver).
            for (hip, knee) in [(o[4], o[6]), (o[9], o[11])] {
                assert!((-0.85..=1.15).contains(&hip), "hip {hip}");
                assert!((-0.65..=0.95).contains(&knee), "knee + 1 = {knee}");
            }
            assert!(o[8] == 0.0 || o[8] == 1.0);
            assert!(o[13] == 0.0 || o[13] == 1.0);
            assert!(o[14..].iter().all(|&f| f > 0.0 && f <= 1.0));
            for (i, v) in o.iter().enumerate() {
                assert!(*v >= env.spec().obs_low[i] - 1e-3 && *v <= env.spec().obs_high[i] + 1e-3, "obs {i} = {v}");
            }
        }
    }

    #[test]
    fn lidar_reads_one_with_nothing_in_range_and_the_fraction_to_flat_ground() {
        let x: Vec<f32> = (0..50).map(|i| i as f32 * TERRAIN_STEP).collect();
        let flat = Terrain { y: vec![2.0; 50], x, obstacles: Vec::new() };
        let p1 = Vector::new(5.0, 4.5);
        for i in 0..10 {
            let a = 1.5 * i as f32 / 10.0;
            let p2 = Vector::new(p1.x + a.sin() * LIDAR_RANGE, p1.y - a.cos() * LIDAR_RANGE);
            // The ray reaches 2.5 below its start after 2.5 / cos(a) of its length.
            let expected = (2.5 / (a.cos() * LIDAR_RANGE)).min(1.0);
            assert!((flat.ray_fraction(p1, p2) - expected).abs() < 1e-5, "ray {i}");
        }
        assert_eq!(flat.ray_fraction(Vector::new(5.0, 20.0), Vector::new(5.0, 20.0 - LIDAR_RANGE)), 1.0);
        // The same through the environment on flat ground at a chosen height.
        let mut env = BipedalWalker::new(false);
        let mut obs = [0.0f32; OBS_DIM];
        env.reset_on_flat_ground(1.25, 0, &mut obs);
        let p = env.hull_position();
        let mut hits = 0;
        for i in 0..10 {
            let a = 1.5 * i as f32 / 10.0;
            let expected = ((p.y - 1.25) / (a.cos() * LIDAR_RANGE)).min(1.0);
            assert!((obs[14 + i] - expected).abs() < 1e-4, "lidar {i}: {} vs {expected}", obs[14 + i]);
            hits += usize::from(expected < 1.0);
        }
        assert!((3..10).contains(&hits), "both cases covered: {hits} rays hit");
    }

    #[test]
    fn reward_is_progress_and_straightness_less_torque() {
        // Every step: r = 130·Δx/SCALE − 5·Δ|θ| − 0.00035·80·Σ|a|, so a walker that stands
        // still pays the torque cost alone.
        let mut env = BipedalWalker::new(false);
        let mut obs = [0.0f32; OBS_DIM];
        env.reset(1, &mut obs);
        let (mut x, mut ang) = (env.hull_position().x as f64, obs[0] as f64);
        let mut h = Heuristic::default();
        let run = stepped(&mut env, &mut obs, |t, s| if t % 7 == 0 { [0.3, -0.2, 0.0, 0.9] } else { h.act(s) }, 150);
        let alive: Vec<_> = run.into_iter().take_while(|r| !r.2.terminated).collect();
        assert!(alive.len() >= 60, "the walker fell at step {}", alive.len());
        for (o, a, s, p) in alive {
            let shaping = 130.0 * (p.x as f64 - x) / 30.0 - 5.0 * ((o[0] as f64).abs() - ang.abs());
            let torque: f64 = a.iter().map(|v| 0.00035 * 80.0 * (v.abs() as f64).min(1.0)).sum();
            assert!((s.reward - (shaping - torque)).abs() < 1e-4, "{} vs {}", s.reward, shaping - torque);
            (x, ang) = (p.x as f64, o[0] as f64);
        }
    }

    #[test]
    fn hull_contact_ends_the_episode_with_minus_100() {
        // Hips forward and knees folded: the walker sits back onto its hull.
        let mut env = BipedalWalker::new(false);
        let mut obs = [0.0f32; OBS_DIM];
        env.reset(0, &mut obs);
        let run = stepped(&mut env, &mut obs, |_, _| [1.0, -1.0, 1.0, -1.0], 300);
        let end = run.iter().position(|r| r.2.terminated).expect("the walker falls");
        let (_, _, s, p) = run[end];
        assert_eq!(s.reward, -100.0);
        assert!(!s.truncated);
        assert!(p.x > 0.0 && p.x < FINISH_X, "ended by the hull touching ground, not by leaving the course");
        assert!(run[..end].iter().all(|r| r.2.reward > -100.0));
    }

    #[test]
    fn truncation_at_the_step_limit_is_not_termination() {
        let mut env = TimeLimit::new(Box::new(BipedalWalker::new(false)), Some(60));
        let mut obs = [0.0f32; OBS_DIM];
        env.reset(2, &mut obs);
        let mut h = Heuristic::default();
        for t in 1..=60 {
            let a = h.act(&obs);
            let s = env.step(&a, &mut obs);
            assert!(!s.terminated, "step {t}");
            assert_eq!(s.truncated, t == 60);
        }
    }

    /// Seeds and thresholds of the walking test.
    const WALK_SEEDS: [u64; 5] = [0, 1, 2, 3, 4];
    const WALK_STEPS: usize = 200;
    const WALK_DISTANCE: f32 = 3.5;

    #[test]
    fn the_heuristic_walks() {
        // From the flat start pad on normal terrain, 200 steps must carry the hull at least
        // 3.5 m forward without a fall and with a positive return, in at least 4 of 5 seeds.
        let results: Vec<_> = WALK_SEEDS.iter().map(|&s| heuristic_run(s, WALK_STEPS)).collect();
        let walked = results.iter().filter(|r| !r.3 && r.2 >= WALK_DISTANCE && r.0 > 0.0).count();
        assert!(walked >= 4, "{results:?}");
    }

    #[test]
    fn a_seed_gives_one_trajectory() {
        let trajectory = |seed| {
            let mut env = BipedalWalker::new(false);
            let mut obs = [0.0f32; OBS_DIM];
            env.reset(seed, &mut obs);
            let mut h = Heuristic::default();
            stepped(&mut env, &mut obs, |_, s| h.act(s), 80).into_iter().map(|r| (r.0, r.2.reward)).collect::<Vec<_>>()
        };
        assert_eq!(trajectory(5), trajectory(5));
        assert_ne!(trajectory(5), trajectory(6), "the start push depends on the seed");
    }

    #[test]
    fn terrain_follows_the_generator() {
        let t = Terrain::generate(&mut SplitMix64::new(4), false);
        assert_eq!(t.x.len(), TERRAIN_LENGTH);
        assert!(t.obstacles.is_empty());
        // The start pad is flat at TERRAIN_HEIGHT; grass beyond it wanders but stays near it.
        assert!(t.y[..=TERRAIN_STARTPAD].iter().all(|&y| y == gym::TERRAIN_HEIGHT as f32));
        assert!(t.y.iter().any(|&y| y != gym::TERRAIN_HEIGHT as f32));
        assert!(t.y.iter().all(|&y| (y - gym::TERRAIN_HEIGHT as f32).abs() < 3.0));
        for w in t.x.windows(2) {
            assert!((w[1] - w[0] - TERRAIN_STEP).abs() < 1e-5);
        }
        assert_eq!(t, Terrain::generate(&mut SplitMix64::new(4), false));
        let hard = Terrain::generate(&mut SplitMix64::new(4), true);
        assert!(!hard.obstacles.is_empty(), "hardcore courses have stumps, stairs or pits");
    }

    #[test]
    fn copies_in_parallel_match_copies_one_by_one() {
        let rapier = crate::EnvOptions { walker_engine: Some(crate::WalkerEngine::Rapier), ..Default::default() };
        let mut venv = crate::VecEnv::with_options("bipedal-walker", rapier, 4, Some(100), 2, 8).unwrap();
        let mut singles: Vec<_> = (0..4u64)
            .map(|i| {
                let mut env = TimeLimit::new(Box::new(BipedalWalker::new(false)), Some(100));
                let mut obs = vec![0.0; OBS_DIM];
                env.reset(crate::vec_env::episode_seed(8, i, 0), &mut obs);
                (env, obs)
            })
            .collect();
        let mut running = [true; 4];
        for t in 0..150 {
            let actions: Vec<f32> = (0..16).map(|i| ((t * 13 + i * 7) % 21) as f32 / 10.0 - 1.0).collect();
            let step = venv.step(&actions).clone();
            for (i, (env, obs)) in singles.iter_mut().enumerate() {
                if !running[i] {
                    continue;
                }
                let s = env.step(&actions[4 * i..4 * i + 4], obs);
                assert_eq!(&step.next_obs[OBS_DIM * i..OBS_DIM * (i + 1)], &obs[..]);
                assert_eq!((step.reward[i], step.terminated[i]), (s.reward, s.terminated));
                running[i] = !(s.terminated || s.truncated);
            }
        }
    }
}
