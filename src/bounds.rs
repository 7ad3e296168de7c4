//! The one place that states how far each count may go: every subcommand's counts (train, grid,
//! bench, rollout, table, plot, render, report) pass through [`check`], so the same flag has the
//! same bounds everywhere, zero included, and a value out of them gets one sentence and exit 1
//! before anything is made, never a panic, an abort on allocation or hours of work on the first
//! step. The memory a run needs is estimated apart (by `train`'s memory check).

use crate::error::{Error, Result};

/// A count's least and greatest value, and what the greatest stands for.
#[derive(Debug, Clone, Copy)]
pub struct Bound {
    /// The flag, as the command line names it.
    pub flag: &'static str,
    /// The least value.
    pub min: u64,
    /// The greatest value.
    pub max: u64,
    /// Why the greatest is where it is.
    pub why: &'static str,
}

/// The largest integer a run's config.toml holds (TOML's integers stop at 2^63 − 1).
pub const TOML_MAX: u64 = i64::MAX as u64;

const MILLION: u64 = 1_000_000;
const BILLION: u64 = 1_000_000_000;

/// Every count's bounds.
pub const BOUNDS: &[Bound] = &[
    Bound { flag: "--envs", min: 1, max: 65_536, why: "environment copies one machine steps" },
    Bound { flag: "--env-threads", min: 0, max: 1024, why: "threads (0: one per core)" },
    Bound { flag: "--hidden", min: 1, max: 65_536, why: "units of a hidden layer" },
    Bound { flag: "--batch", min: 1, max: MILLION, why: "transitions a gradient update reads" },
    Bound { flag: "--buffer-size", min: 1, max: TOML_MAX, why: "transitions (the memory estimate bounds it further)" },
    Bound { flag: "--episodes", min: 1, max: BILLION, why: "episodes" },
    Bound { flag: "--runs", min: 1, max: 4096, why: "runs side by side" },
    // At least 2 where the method plays them (TrainConfig::validate says why).
    Bound { flag: "--skills", min: 1, max: 4096, why: "skills" },
    Bound { flag: "--start-skills", min: 1, max: 4096, why: "skills" },
    Bound { flag: "--max-skills", min: 1, max: 4096, why: "skills" },
    Bound { flag: "--skill-increment", min: 1, max: 4096, why: "skills" },
    Bound { flag: "--min-rounds", min: 0, max: BILLION, why: "rounds" },
    Bound { flag: "--interval", min: 1, max: BILLION, why: "rounds" },
    Bound { flag: "--window", min: 1, max: BILLION, why: "rounds" },
    Bound { flag: "--max-episode-steps", min: 1, max: BILLION, why: "steps of an episode" },
    Bound { flag: "--log-every", min: 1, max: TOML_MAX, why: "steps" },
    Bound { flag: "--checkpoint-every", min: 0, max: TOML_MAX, why: "rounds (0: only the last)" },
    Bound { flag: "--updates-per-step", min: 0, max: 1024, why: "gradient updates a step" },
    Bound { flag: "--eval-episodes", min: 1, max: 100_000, why: "episodes of each skill" },
    Bound { flag: "--select-episodes", min: 1, max: 100_000, why: "episodes of each skill" },
    Bound { flag: "--actor-delay", min: 0, max: TOML_MAX, why: "gradient updates" },
    Bound { flag: "--warmup-steps", min: 0, max: BILLION, why: "environment steps" },
    Bound { flag: "--smooth", min: 1, max: MILLION, why: "rounds of a trailing mean (1: none)" },
    Bound { flag: "--runs-per-task", min: 1, max: 4096, why: "runs of an array task" },
    Bound { flag: "--runs-per-pass", min: 1, max: 4096, why: "runs side by side" },
    Bound { flag: "--cpus-per-task", min: 1, max: 4096, why: "CPUs of an array task" },
    Bound { flag: "--gpus-per-task", min: 0, max: 64, why: "GPUs of an array task" },
];

/// The bounds of `flag`.
pub fn of(flag: &str) -> Bound {
    *BOUNDS.iter().find(|b| b.flag == flag).unwrap_or_else(|| unreachable!("{flag} has no bounds in BOUNDS"))
}

/// Check a count given for `flag`: one sentence naming the flag when it is out of its bounds.
pub fn check(flag: &str, value: u64) -> Result<()> {
    let b = of(flag);
    if value < b.min {
        return Err(Error::Config(format!("{flag} must be at least {}", b.min)));
    }
    if value > b.max {
        return Err(Error::Config(format!("{flag} {value} is above {}, the most it takes ({})", b.max, b.why)));
    }
    Ok(())
}

/// Check a seed given for `flag` (`--seed`, `--seeds`, or a longer name saying which seed):
/// config.toml holds integers as TOML's, which stop at 2^63 − 1.
pub fn check_seed(flag: &str, seed: u64) -> Result<()> {
    if seed > TOML_MAX {
        return Err(Error::Config(format!(
            "{flag} {seed} is above 9223372036854775807 (2^63 − 1), the largest integer a run's config.toml can hold"
        )));
    }
    Ok(())
}

/// A number as an error shows it: 1e300 as 1e300, not three hundred digits.
pub fn shown(value: f64) -> String {
    match value.abs() {
        a if a >= 1e6 || (a > 0.0 && a < 1e-4) => format!("{value:e}"),
        _ => value.to_string(),
    }
}

/// Check a number given for a count that may be fractional (`--updates-per-step`).
pub fn check_number(flag: &str, value: f64) -> Result<()> {
    let b = of(flag);
    if !(value.is_finite() && value >= b.min as f64) {
        return Err(Error::Config(format!("{flag} must be a number of at least {}, not {}", b.min, shown(value))));
    }
    if value > b.max as f64 {
        return Err(Error::Config(format!(
            "{flag} {} is above {}, the most it takes ({})",
            shown(value),
            b.max,
            b.why
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bound_holds_its_least_and_fits_a_config() {
        for b in BOUNDS {
            assert!(b.min <= b.max && b.max <= TOML_MAX, "{}", b.flag);
            assert!(check(b.flag, b.min).is_ok() && check(b.flag, b.max).is_ok(), "{}", b.flag);
            assert!(check(b.flag, b.max + 1).unwrap_err().to_string().contains("the most it takes"), "{}", b.flag);
            if b.min > 0 {
                assert!(check(b.flag, b.min - 1).unwrap_err().to_string().contains("must be at least"));
            }
        }
        assert!(check_number("--updates-per-step", 1e300).is_err());
        assert!(check_number("--updates-per-step", f64::NAN).is_err());
        assert!(check_number("--updates-per-step", 0.5).is_ok());
    }

    #[test]
    fn numbers_far_from_one_are_shown_with_an_exponent_and_others_as_written() {
        assert_eq!(shown(1e300), "1e300");
        assert_eq!(shown(-1e-50), "-1e-50");
        assert_eq!(shown(1e-300 * 1e-10), "1e-310");
        for (v, text) in [(0.1, "0.1"), (0.005, "0.005"), (2.0, "2"), (0.0, "0"), (-3.5, "-3.5"), (999999.0, "999999")]
        {
            assert_eq!(shown(v), text);
        }
        assert_eq!(shown(f64::NAN), "NaN");
        assert_eq!(shown(f64::NEG_INFINITY), "-inf");
    }
}
