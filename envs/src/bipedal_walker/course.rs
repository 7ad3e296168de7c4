//! The course of an episode as Gymnasium's generator draws it, from either engine's generator.

use super::definition::{self as gym, TERRAIN_GRASS, TERRAIN_LENGTH, TERRAIN_STARTPAD};
use crate::SplitMix64;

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
