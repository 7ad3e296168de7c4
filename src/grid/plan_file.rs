//! A grid read from a plan file: `[settings]` for every run, one `[[runs]]` table per kind of
//! run with its seeds (the paper's two tables are such files, under `paper/`).

use std::collections::BTreeMap;
use std::path::Path;

use super::{is_folder_name, Grid, GridRun, FORMAT};
use crate::config::{roles, TrainConfig};
use crate::error::{Error, Result};

impl Grid {
    /// The grid a plan file lists: each `[[runs]]` entry with its `seeds` is one run per seed,
    /// its settings those of `base` (the flags given, `given` naming them) under the plan's
    /// `[settings]` under the entry's own. Its folder is `<name>__seed-<seed>`, the name the
    /// entry's `name` or else its method. A plan may not set again what a flag gave.
    pub fn from_plan(path: &Path, base: &TrainConfig, given: &[String], runs_per_task: usize) -> Result<Self> {
        let bad = |why: String| Error::Config(format!("plan {}: {why}", path.display()));
        let text = crate::files::read_text(path).map_err(Error::io("read the plan", path))?;
        let plan: toml::Table =
            toml::from_str(&text).map_err(|e| bad(format!("not valid TOML: {}", crate::error::toml_reason(&e))))?;
        if let Some(key) = plan.keys().find(|k| !["settings", "runs", "description"].contains(&k.as_str())) {
            return Err(bad(format!("{key:?} is not a part of a plan (a plan has [settings] and [[runs]])")));
        }
        let settings = match plan.get("settings") {
            None => toml::Table::new(),
            Some(toml::Value::Table(t)) => t.clone(),
            Some(_) => return Err(bad("[settings] must be a table of settings".into())),
        };
        let entries = match plan.get("runs") {
            Some(toml::Value::Array(a)) if !a.is_empty() => a,
            None | Some(toml::Value::Array(_)) => {
                return Err(bad("it lists no runs: give one [[runs]] table for each".into()))
            }
            Some(toml::Value::Table(_)) => {
                return Err(bad("[runs] is a single table: write [[runs]], with two brackets, once for each kind of run".into()))
            }
            Some(other) => {
                return Err(bad(format!(
                    "runs holds a value of type {} where [[runs]] tables belong: give one [[runs]] table for each kind of run",
                    other.type_str()
                )))
            }
        };
        crate::bounds::check("--runs-per-task", runs_per_task as u64)?;
        // Every setting, those a config may leave out included; a fine-tune's source is made by
        // `grid --finetune`, not written in a plan.
        let known: Vec<&str> = roles::SETTINGS.iter().map(|s| s.name).filter(|&n| n != "finetune").collect();
        let check_keys = |t: &toml::Table, place: &str, extra: &[&str]| -> Result<()> {
            for key in t.keys() {
                if extra.contains(&key.as_str()) {
                    continue;
                }
                if ["seed", "runs", "out"].contains(&key.as_str()) {
                    return Err(bad(format!("{place} sets {key}, which a plan gives otherwise (seeds in each [[runs]], the grid folder by --out)")));
                }
                if !known.contains(&key.as_str()) {
                    return Err(bad(format!(
                        "{place} sets {key:?}, which is not a setting (`iterdiayn-gpu train --help` lists them)"
                    )));
                }
                if given.iter().any(|g| g == key) {
                    return Err(bad(format!(
                        "{place} sets {key}, which --{} on the command line gives too; give it in one place",
                        key.replace('_', "-")
                    )));
                }
            }
            Ok(())
        };
        check_keys(&settings, "[settings]", &[])?;
        let base = TrainConfig { runs: 1, out: None, ..base.clone() };
        let (mut runs, mut methods, mut seeds) = (Vec::new(), Vec::new(), Vec::new());
        for (i, entry) in entries.iter().enumerate() {
            let place = format!("run {}", i + 1);
            let toml::Value::Table(entry) = entry else { return Err(bad(format!("{place} is not a table"))) };
            check_keys(entry, &place, &["name", "seeds"])?;
            let run_seeds: Vec<u64> = match entry.get("seeds") {
                Some(toml::Value::Array(a)) if !a.is_empty() => a
                    .iter()
                    .map(|v| v.as_integer().and_then(|s| u64::try_from(s).ok()))
                    .collect::<Option<_>>()
                    .ok_or_else(|| bad(format!("{place}: seeds must be whole numbers from 0")))?,
                _ => return Err(bad(format!("{place} has no seeds: give seeds = [0, 1, 2]"))),
            };
            let mut t = base.to_table();
            t.extend(settings.clone());
            t.extend(
                entry
                    .iter()
                    .filter(|(k, _)| !["name", "seeds"].contains(&k.as_str()))
                    .map(|(k, v)| (k.clone(), v.clone())),
            );
            let name = match entry.get("name") {
                None => None,
                Some(toml::Value::String(s)) if is_folder_name(s) => Some(s.clone()),
                Some(_) => {
                    return Err(bad(format!(
                        "{place}: name must be text of letters, digits and . _ - + (it names the run's folder)"
                    )))
                }
            };
            for &seed in &run_seeds {
                t.insert("seed".into(), toml::Value::Integer(seed as i64));
                let config: TrainConfig = toml::Value::Table(t.clone())
                    .try_into()
                    .map_err(|e: toml::de::Error| bad(format!("{place}: {}", crate::error::toml_reason(&e))))?;
                let name = name.clone().unwrap_or_else(|| config.method.name().to_string());
                let dir = format!("{name}__seed-{seed}");
                config.validate().map_err(|e| bad(format!("{place} ({dir}): {e}")))?;
                if runs.iter().any(|r: &GridRun| r.dir == dir) {
                    return Err(bad(format!("two runs would share the folder {dir}: give one of them another name")));
                }
                if !methods.contains(&config.method) {
                    methods.push(config.method);
                }
                if !seeds.contains(&seed) {
                    seeds.push(seed);
                }
                runs.push(GridRun { dir, method: config.method, seed, swept: BTreeMap::new(), config });
            }
        }
        Ok(Self {
            format: FORMAT,
            methods,
            seeds,
            sweeps: Vec::new(),
            runs_per_task,
            plan: Some(path.display().to_string()),
            finetune_of: None,
            notes: Vec::new(),
            runs,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::DiscFeatures;

    /// A plan may set every setting a config.toml holds, the optional ones too, and not a
    /// fine-tune's source, which `grid --finetune` makes.
    #[test]
    fn a_plan_sets_any_setting_of_a_config_but_a_fine_tunes_source() {
        let tmp = tempfile::tempdir().unwrap();
        let plan = tmp.path().join("plan.toml");
        let run = "[[runs]]\nmethod = \"naive\"\nseeds = [0]\n";
        let settings =
            "[settings]\nenv = \"hopper\"\ndisc_features = \"all\"\nreset_noise = 0.0\nmax_episode_steps = 50\n";
        std::fs::write(&plan, format!("{settings}{run}")).unwrap();
        let grid = Grid::from_plan(&plan, &TrainConfig::default(), &[], 1).unwrap();
        let cfg = grid.first();
        assert_eq!((cfg.disc_features.clone(), cfg.max_episode_steps), (Some(DiscFeatures::All), Some(50)));
        std::fs::write(&plan, format!("{settings}finetune = {{ skill = 0 }}\n{run}")).unwrap();
        let e = Grid::from_plan(&plan, &TrainConfig::default(), &[], 1).err().unwrap().to_string();
        assert!(e.contains("\"finetune\", which is not a setting"), "{e}");
    }
}
