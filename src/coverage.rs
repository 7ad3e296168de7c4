//! State coverage, as METRA measures it: the number of distinct 1 m × 1 m cells of the ground
//! (x, y) that a body has stood in. A body that moves along x alone has y = 0, so its cells are
//! 1 m stretches of x.

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};

/// A cell's side in metres.
pub const CELL: f64 = 1.0;

/// The cells visited so far.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Cells(BTreeSet<(i64, i64)>);

impl Cells {
    /// No cell visited.
    pub fn new() -> Self {
        Self::default()
    }

    /// Count the cell that ground position `at` (x, y in metres) lies in; a position that is
    /// not finite (a simulation that blew up) lies in none.
    pub fn visit(&mut self, at: [f64; 2]) {
        if at.iter().all(|v| v.is_finite()) {
            let cell = |v: f64| (v / CELL).floor().clamp(i64::MIN as f64, i64::MAX as f64) as i64;
            self.0.insert((cell(at[0]), cell(at[1])));
        }
    }

    /// Distinct cells visited.
    pub fn count(&self) -> usize {
        self.0.len()
    }

    /// Add every cell `other` visited.
    pub fn extend(&mut self, other: &Cells) {
        self.0.extend(other.0.iter().copied());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hand_made_path_covers_the_cells_it_crosses() {
        let mut cells = Cells::new();
        // From (0.5, 0.5) east to (2.5, 0.5), then north to (2.5, 1.5), with a step back into
        // the first cell, a point on a cell's edge and one at negative coordinates.
        for at in [[0.5, 0.5], [1.2, 0.5], [1.9, 0.5], [2.5, 0.5], [2.5, 1.5], [0.1, 0.9], [3.0, 1.0], [-0.2, -0.1]] {
            cells.visit(at);
        }
        // (0,0), (1,0), (2,0), (2,1), (3,1), (-1,-1).
        assert_eq!(cells.count(), 6);
        cells.visit([f64::NAN, 0.0]);
        cells.visit([f64::INFINITY, 0.0]);
        assert_eq!(cells.count(), 6, "positions that are not finite count no cell");
        // Planar bodies (y = 0): 1 m stretches of x.
        let mut line = Cells::new();
        for x in [0.0, 0.4, 0.99, 1.0, 5.5, -3.2] {
            line.visit([x, 0.0]);
        }
        assert_eq!(line.count(), 4);
        let mut both = cells.clone();
        both.extend(&line);
        // (0,0) and (1,0) are in both.
        assert_eq!(both.count(), 6 + 4 - 2);
        let saved = serde_json::to_string(&both).unwrap();
        assert_eq!(serde_json::from_str::<Cells>(&saved).unwrap(), both);
    }
}
