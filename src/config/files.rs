//! A run's settings read from and written to its `config.toml`.

use std::path::Path;

use super::TrainConfig;
use crate::error::{Error, Result};

impl TrainConfig {
    /// Read a config file saved by a run (or written by hand). It must name every setting (a
    /// run's config.toml does), so that it repeats one run whatever the defaults become; the
    /// optional ones (`window`, `threshold`, `out`, …) may be left out.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::files::read_text(path).map_err(Error::io("read the config file", path))?;
        let invalid = |e: toml::de::Error| {
            let place = e.span().map_or(String::new(), |span| {
                let before = &text[..span.start.min(text.len())];
                let line = before.matches('\n').count() + 1;
                let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
                format!(" at line {line}, column {column}")
            });
            Error::Config(format!(
                "config file {} is not valid{place}: {}",
                path.display(),
                crate::error::toml_reason(&e)
            ))
        };
        let cfg: TrainConfig = toml::from_str(&text).map_err(invalid)?;
        let table: toml::Table = toml::from_str(&text).map_err(invalid)?;
        let required = TrainConfig::default().to_table();
        let missing: Vec<&str> = required.keys().filter(|k| !table.contains_key(*k)).map(String::as_str).collect();
        if !missing.is_empty() {
            return Err(Error::Config(format!(
                "config file {} lacks {} (a config names every setting, as a run's config.toml does)",
                path.display(),
                missing.join(", ")
            )));
        }
        Ok(cfg)
    }

    /// The config as TOML, every setting that `--rules` implies written as it is in force
    /// ([`TrainConfig::validate`] keeps every integer within TOML's range).
    pub fn to_toml(&self) -> String {
        toml::to_string(&self.in_force()).expect("a validated TrainConfig serialises")
    }

    /// The settings as the table of keys and values `config.toml` holds, as they are (not as in
    /// force).
    pub fn to_table(&self) -> toml::Table {
        match toml::Value::try_from(self) {
            Ok(toml::Value::Table(t)) => t,
            _ => unreachable!("a TrainConfig is a table"),
        }
    }
}
