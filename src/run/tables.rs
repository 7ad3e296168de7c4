//! The run directory's two tables: `metrics.csv`, a row per round, and `schedule.csv`, a row per
//! increment of the skill schedule. Their columns, the rows written, and one reader for both (and
//! for the published runs' `episodes.csv`, which has the same form).

use std::path::{Path, PathBuf};

use super::Round;
use crate::error::{Error, Result};
use crate::schedule::Increment;

/// `schedule.csv`'s header line: the round of each increment and the skills before and after.
pub const SCHEDULE_HEADER: &str = "episode,n_before,n_after\n";

/// Increment `inc` as a line of `schedule.csv`.
pub fn schedule_row(inc: &Increment) -> String {
    format!("{},{},{}\n", inc.episode, inc.from, inc.to)
}

/// The columns before each skill's best return (`max_return_<k>`, one per skill up to
/// `--max-skills`), in order.
pub const COLUMNS: [&str; 13] = [
    "episode",
    "copy",
    "skill",
    "n_skills",
    "env_return",
    "length",
    "log_q",
    "disc_accuracy",
    "diverse1",
    "diverse2",
    "running_log_q",
    "env_steps",
    "coverage",
];

/// The header line of a run with `max_skills` skills.
pub fn header(max_skills: usize) -> String {
    let skills = (0..max_skills).map(|k| format!(",{}", max_return(k))).collect::<String>();
    format!("{}{skills}\n", COLUMNS.join(","))
}

/// The column of skill `k`'s best return so far.
pub fn max_return(k: usize) -> String {
    format!("max_return_{k}")
}

/// Round `r` as a line of the file; `coverage` says whether the file has that column (one a run
/// began before the column existed has none, and keeps none when resumed).
pub fn row(r: &Round, coverage: bool) -> String {
    let optional = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
    let maxes: String = r.max_returns.iter().map(|m| format!(",{}", optional(*m))).collect();
    let coverage = if coverage { format!(",{}", r.coverage) } else { String::new() };
    format!(
        "{},{},{},{},{},{},{},{},{},{},{},{}{coverage}{maxes}\n",
        r.episode,
        r.copy,
        r.skill,
        r.n_skills,
        r.env_return,
        r.length,
        r.log_q,
        r.disc_accuracy,
        r.diverse1,
        optional(r.diverse2),
        optional(r.running_log_q),
        r.env_steps,
    )
}

/// A file of this form read back: its header and its rows, each as long as the header (blank
/// lines, a trailing one say, hold no row).
pub struct Table {
    path: PathBuf,
    kind: &'static str,
    /// The column names.
    pub header: Vec<String>,
    /// The rows, as text.
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// The file at `path`, whose errors call it `kind` ("a metrics file of this program").
    pub fn read(path: &Path, kind: &'static str) -> Result<Self> {
        let text = crate::files::read_text(path).map_err(Error::io("read", path))?;
        let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
        let mut t = Self { path: path.to_path_buf(), kind, header: Vec::new(), rows: Vec::new() };
        let Some((header, lines)) = lines.split_first() else { return Err(t.bad("it is empty")) };
        t.header = header.split(',').map(String::from).collect();
        for (i, line) in lines.iter().enumerate() {
            let row: Vec<String> = line.split(',').map(String::from).collect();
            if row.len() != t.header.len() {
                // A last row without its line end is what a write stopped part way leaves (a run
                // killed, a full disk): the rows before it are whole, and read.
                if i + 1 == lines.len() && !text.ends_with('\n') {
                    eprintln!(
                        "note: {}'s last row is cut short, as a stopped write leaves it; it is left out",
                        path.display()
                    );
                    break;
                }
                return Err(t.bad(format!("row {} is cut short", i + 1)));
            }
            t.rows.push(row);
        }
        Ok(t)
    }

    /// A run's `metrics.csv`.
    pub fn metrics(dir: &Path) -> Result<Self> {
        Self::read(&dir.join(super::names::METRICS), "a metrics file of this program")
    }

    /// A run's `schedule.csv`.
    pub fn schedule(dir: &Path) -> Result<Self> {
        Self::read(&dir.join(super::names::SCHEDULE), "a schedule file of this program")
    }

    /// The error that the file is not what it should be, and why.
    pub fn bad(&self, why: impl std::fmt::Display) -> Error {
        Error::Config(format!("{} is not {}: {why}", self.path.display(), self.kind))
    }

    /// The column `name`, or None where the file has none (one made before the column existed).
    pub fn find(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The column `name`, which the file must have.
    pub fn column(&self, name: &str) -> Result<usize> {
        self.find(name).ok_or_else(|| self.bad(format!("no {name} column")))
    }

    /// Row `i`'s value in column `j` as a finite number.
    pub fn number(&self, i: usize, j: usize) -> Result<f64> {
        let v = &self.rows[i][j];
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| self.bad(format!("row {}'s {} is {v:?}, not a finite number", i + 1, self.header[j])))
    }

    /// Column `j` of every row as finite numbers.
    pub fn numbers(&self, j: usize) -> Result<Vec<f64>> {
        (0..self.rows.len()).map(|i| self.number(i, j)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_written_round_reads_back_under_its_columns() {
        let round = Round {
            episode: 3,
            copy: 1,
            skill: 2,
            n_skills: 4,
            env_return: -1.5,
            length: 20,
            log_q: -0.25,
            disc_accuracy: 0.5,
            diverse1: 0.125,
            diverse2: None,
            running_log_q: Some(-0.75),
            env_steps: 60,
            coverage: 7,
            max_returns: vec![Some(1.0), None, Some(-1.5), None],
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.csv");
        std::fs::write(&path, format!("{}{}\n", header(4), row(&round, true))).unwrap();
        let t = Table::read(&path, "a test file").unwrap();
        let at = |name: &str| t.rows[0][t.column(name).unwrap()].clone();
        assert_eq!(
            (at("episode"), at("skill"), at("env_return"), at("coverage")),
            ("3".into(), "2".into(), "-1.5".into(), "7".into())
        );
        assert_eq!(
            (at("diverse2"), at("running_log_q"), at("max_return_1"), at("max_return_2")),
            ("".into(), "-0.75".into(), "".into(), "-1.5".into())
        );
        std::fs::write(&path, format!("{}3,1\n", header(4))).unwrap();
        let e = Table::read(&path, "a test file").err().unwrap().to_string();
        assert!(e.contains("is not a test file: row 1 is cut short"), "{e}");
        // Cut part way through its last row without a line end, as a killed run's write leaves
        // the file, it reads the whole rows before it; a short row before the last is refused.
        let whole = format!("{}{}", header(4), row(&round, true));
        for cut in [1, 10, row(&round, true).len() - 2] {
            std::fs::write(&path, format!("{whole}{}", &row(&round, true)[..cut])).unwrap();
            let t = Table::read(&path, "a test file").unwrap();
            assert_eq!(t.rows.len(), 1, "cut after {cut} characters");
        }
        std::fs::write(&path, format!("{}3,1\n{}", header(4), row(&round, true))).unwrap();
        let e = Table::read(&path, "a test file").err().unwrap().to_string();
        assert!(e.contains("row 1 is cut short"), "{e}");
    }
}
