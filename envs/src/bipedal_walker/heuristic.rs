//! Gymnasium's heuristic walking controller.

use super::ACT_DIM;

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
