//! Which part of the observation the discriminator sees (`--disc-features`): all of it, as
//! DIAYN's own experiments have it, or a chosen part, such as the x–y position (DIAYN with an
//! x–y prior, DADS, LSD). The actor and critics always see the whole observation.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::backend::Backend;

/// The discriminator's features, as `--disc-features` names them.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum DiscFeatures {
    /// The whole observation.
    #[default]
    All,
    /// Where the body stands on the plane: its x and y.
    Xy,
    /// Where the body stands along its direction of travel: its x.
    X,
    /// The observation's columns at these indices, in this order.
    Columns(Vec<usize>),
}

impl fmt::Display for DiscFeatures {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DiscFeatures::All => f.write_str("all"),
            DiscFeatures::Xy => f.write_str("xy"),
            DiscFeatures::X => f.write_str("x"),
            DiscFeatures::Columns(c) => f.write_str(&c.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(",")),
        }
    }
}

impl FromStr for DiscFeatures {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "all" => Ok(DiscFeatures::All),
            "xy" => Ok(DiscFeatures::Xy),
            "x" => Ok(DiscFeatures::X),
            list => {
                let column = |c: &str| {
                    let c = c.trim();
                    c.parse::<usize>().map_err(|_| {
                        let what = match c {
                            _ if c == s.trim() => format!("'{c}' is not an observation index"),
                            "" => format!("'{s}' holds an empty index, which is not an observation index"),
                            _ => format!("'{s}' holds '{c}', which is not an observation index"),
                        };
                        format!(
                            "{what}: give all, xy, x, or observation indices (whole numbers from 0) separated by commas (0,1,5)"
                        )
                    })
                };
                list.split(',').map(column).collect::<Result<Vec<usize>, String>>().map(DiscFeatures::Columns)
            }
        }
    }
}

impl Serialize for DiscFeatures {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for DiscFeatures {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?.parse().map_err(serde::de::Error::custom)
    }
}

impl DiscFeatures {
    /// The observation columns these features are for an environment whose observation is
    /// `obs_dim` wide and holds the body's position in `position_columns` (x, then y): empty for
    /// the whole observation. An error, in one sentence, when the environment's observation does
    /// not hold what is asked for.
    pub fn columns(&self, env: &str, obs_dim: usize, position_columns: &[usize]) -> Result<Vec<usize>, String> {
        let position = |want: usize, what: &str| {
            if position_columns.len() >= want {
                Ok(position_columns[..want].to_vec())
            } else if position_columns.len() == 1 {
                Err(format!("--disc-features {what}: {env} moves along x only; give --disc-features x"))
            } else {
                Err(format!(
                    "--disc-features {what} needs the body's position in {env}'s observation, which leaves it out: add --exclude-current-positions false (the MuJoCo environments), or give observation indices"
                ))
            }
        };
        match self {
            DiscFeatures::All => Ok(Vec::new()),
            DiscFeatures::Xy => position(2, "xy"),
            DiscFeatures::X => position(1, "x"),
            DiscFeatures::Columns(c) => {
                if let Some(bad) = c.iter().find(|&&i| i >= obs_dim) {
                    return Err(format!(
                        "--disc-features names observation index {bad}, but {env}'s observation has {obs_dim} (0 to {})",
                        obs_dim - 1
                    ));
                }
                let mut seen = c.clone();
                seen.sort_unstable();
                seen.dedup();
                if seen.len() != c.len() {
                    return Err(format!("--disc-features {self} names an index twice"));
                }
                Ok(c.clone())
            }
        }
    }
}

/// `columns` as runs of consecutive indices, (start, length) each, in order.
pub fn column_runs(columns: &[usize]) -> Vec<(usize, usize)> {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for &c in columns {
        match runs.last_mut() {
            Some((start, len)) if *start + *len == c => *len += 1,
            _ => runs.push((c, 1)),
        }
    }
    runs
}

/// The columns `columns` of `obs` (`[P, rows, obs_dim]`), in order; None where `columns` is
/// empty (the whole observation).
pub fn select<B: Backend>(be: &B, obs: &B::Tensor, columns: &[usize]) -> Option<B::Tensor> {
    let mut parts: Vec<B::Tensor> =
        column_runs(columns).into_iter().map(|(start, len)| be.slice_cols(obs, start, len)).collect();
    match parts.len() {
        0 => None,
        1 => parts.pop(),
        _ => Some(be.concat_cols(&parts.iter().collect::<Vec<_>>())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::prelude::*;

    #[test]
    fn names_parse_and_print_back() {
        for text in ["all", "xy", "x", "0,1,5", "3"] {
            let f: DiscFeatures = text.parse().unwrap();
            assert_eq!(f.to_string(), text);
        }
        assert_eq!(" 2, 0 ".parse::<DiscFeatures>().unwrap(), DiscFeatures::Columns(vec![2, 0]));
        // Each refusal names the piece that is not an index, and a value of one piece is named
        // once.
        for (bad, said) in [
            ("", "'' is not an observation index"),
            ("y", "'y' is not an observation index"),
            ("1,,2", "'1,,2' holds an empty index, which is not"),
            ("-1", "'-1' is not an observation index"),
            ("1.5", "'1.5' is not an observation index"),
            ("0,x", "'0,x' holds 'x', which is not"),
        ] {
            let err = bad.parse::<DiscFeatures>().unwrap_err();
            assert!(err.contains("all, xy, x") && err.starts_with(said), "{bad}: {err}");
        }
        let err = "0,18446744073709551616".parse::<DiscFeatures>().unwrap_err();
        assert!(err.contains("'18446744073709551616', which is not"), "{err}");
    }

    #[test]
    fn positions_resolve_where_the_observation_holds_them() {
        assert_eq!(DiscFeatures::Xy.columns("ant", 29, &[0, 1]).unwrap(), vec![0, 1]);
        assert_eq!(DiscFeatures::X.columns("ant", 29, &[0, 1]).unwrap(), vec![0]);
        assert_eq!(DiscFeatures::X.columns("half-cheetah", 18, &[0]).unwrap(), vec![0]);
        assert!(DiscFeatures::All.columns("ant", 27, &[]).unwrap().is_empty());
        let err = DiscFeatures::Xy.columns("ant", 27, &[]).unwrap_err();
        assert!(err.contains("--exclude-current-positions false"), "{err}");
        let err = DiscFeatures::Xy.columns("half-cheetah", 18, &[0]).unwrap_err();
        assert!(err.contains("--disc-features x"), "{err}");
        let err = DiscFeatures::Columns(vec![3, 40]).columns("hopper", 11, &[]).unwrap_err();
        assert!(err.contains("index 40") && err.contains("0 to 10"), "{err}");
        assert!(DiscFeatures::Columns(vec![3, 3]).columns("hopper", 11, &[]).is_err());
    }

    #[test]
    fn consecutive_columns_make_one_run() {
        assert_eq!(column_runs(&[0, 1, 2, 5, 7, 8, 3]), vec![(0, 3), (5, 1), (7, 2), (3, 1)]);
        assert!(column_runs(&[]).is_empty());
    }

    #[test]
    fn selection_reads_exactly_the_chosen_columns() {
        let be = crate::backend::cpu::CpuBackend::<f32>::new();
        // Two runs of three rows, five columns: value = 100·run + 10·row + column.
        let data: Vec<f32> =
            (0..2).flat_map(|p| (0..3).flat_map(move |r| (0..5).map(move |c| (100 * p + 10 * r + c) as f32))).collect();
        let obs = be.upload(&data, [2, 3, 5]);
        let picked = select(&be, &obs, &[4, 0, 1]).unwrap();
        assert_eq!(be.shape(&picked), [2, 3, 3]);
        let want: Vec<f32> =
            (0..2).flat_map(|p| (0..3).flat_map(move |r| [4, 0, 1].map(|c| (100 * p + 10 * r + c) as f32))).collect();
        assert_eq!(be.download(&picked), want);
        assert!(select(&be, &obs, &[]).is_none());
    }
}
