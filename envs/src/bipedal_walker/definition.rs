//! Gymnasium's constants of the walker, in the double precision its Python computes them in
//! (each engine rounds them to its own floats where they enter it).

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
