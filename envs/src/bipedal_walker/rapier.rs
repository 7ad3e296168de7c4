//! The walker on rapier2d: Gymnasium's bodies, joints, motors and terrain in rapier's world. The
//! physics engine is rapier's, not Box2D's, so its behaviour is shown by tests (the classic
//! heuristic walks).

use rapier2d::prelude::*;

use super::definition as gym;
use super::{draw, sign, spec, Course, Reading, ACT_DIM};
use crate::{Env, EnvSpec, Scene, SplitMix64, Step};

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

#[cfg(test)]
mod tests;
