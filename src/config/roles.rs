//! What each setting is to the rest of the program, in one table: whether each run of a grid may
//! have its own, whether a resumed run may change it, and whether `table` tells runs apart by it.
//! The lists the grid, `train --resume` and `table` use are read off this table, and a test holds
//! it to the settings struct, field for field.

/// One setting (as `config.toml` names it) and its roles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Setting {
    /// The name in `config.toml`.
    pub name: &'static str,
    /// Each run of a grid may have its own: what a schedule or the run's own bookkeeping reads.
    /// Every other setting shapes the networks, the environment or the updates, which runs side
    /// by side share.
    pub per_run: bool,
    /// A resumed run may change it: it does not change what the run computes.
    pub changeable_on_resume: bool,
    /// `table` puts runs that differ in it on different rows. The others say nothing about what
    /// a run computes, or the table shows them in columns of their own.
    pub compared: bool,
}

impl Setting {
    /// A setting runs side by side share, fixed for a run's life, and compared.
    const fn shared(name: &'static str) -> Self {
        Self { name, per_run: false, changeable_on_resume: false, compared: true }
    }
    /// A setting each run of a grid may have of its own.
    const fn of_each_run(name: &'static str) -> Self {
        Self { name, per_run: true, changeable_on_resume: false, compared: true }
    }
    /// A resumed run may change it.
    const fn changeable_on_resume(self) -> Self {
        Self { changeable_on_resume: true, ..self }
    }
    /// `table` does not tell runs apart by it.
    const fn not_compared(self) -> Self {
        Self { compared: false, ..self }
    }
}

/// Every setting `config.toml` holds, in the settings struct's order (`--out`, the run's folder, is
/// not one of them).
pub const SETTINGS: &[Setting] = &[
    Setting::shared("env").not_compared(),
    Setting::shared("envs"),
    Setting::shared("env_threads").changeable_on_resume().not_compared(),
    Setting::of_each_run("method").not_compared(),
    Setting::of_each_run("rules").not_compared(),
    Setting::of_each_run("skills"),
    Setting::of_each_run("start_skills"),
    Setting::of_each_run("skill_increment"),
    Setting::shared("max_skills"),
    Setting::of_each_run("min_rounds"),
    Setting::of_each_run("min_rounds_mult"),
    Setting::of_each_run("interval"),
    Setting::of_each_run("window"),
    Setting::of_each_run("threshold"),
    Setting::shared("episodes").changeable_on_resume(),
    Setting::of_each_run("seed").not_compared(),
    Setting::shared("runs").not_compared(),
    Setting::shared("device").changeable_on_resume().not_compared(),
    Setting::shared("hidden"),
    Setting::shared("batch"),
    Setting::shared("lr"),
    Setting::shared("alpha"),
    Setting::shared("auto_alpha"),
    Setting::shared("gamma"),
    Setting::shared("tau"),
    Setting::shared("buffer_size"),
    Setting::shared("max_episode_steps"),
    Setting::shared("init"),
    Setting::shared("learner"),
    Setting::shared("disc_input"),
    Setting::shared("time_limit"),
    Setting::shared("replay_draw"),
    Setting::shared("reset_noise"),
    Setting::shared("exclude_current_positions"),
    Setting::shared("contact_forces"),
    Setting::shared("terminate_when_unhealthy"),
    Setting::shared("disc_features"),
    Setting::shared("updates_per_step"),
    Setting::shared("log_every").changeable_on_resume().not_compared(),
    Setting::shared("checkpoint_every").changeable_on_resume().not_compared(),
    Setting::shared("no_tensorboard").changeable_on_resume().not_compared(),
    // A fine-tune's source and skill differ by seed; its mode is in its label.
    Setting::shared("finetune").not_compared(),
];

/// The names of the settings `keep` picks, in the table's order.
fn named(keep: impl Fn(&Setting) -> bool) -> Vec<&'static str> {
    SETTINGS.iter().filter(|s| keep(s)).map(|s| s.name).collect()
}

/// The settings each run of a grid may have of its own.
pub fn per_run() -> Vec<&'static str> {
    named(|s| s.per_run)
}

/// The settings a resumed run may change.
pub fn changeable_on_resume() -> Vec<&'static str> {
    named(|s| s.changeable_on_resume)
}

/// The settings a resumed run may not change that differ between `was` and `now`, each as
/// `--flag (show(was, now))`, a side without the setting shown as unset.
pub fn fixed_changes(
    was: &super::TrainConfig,
    now: &super::TrainConfig,
    show: impl Fn(&str, &str) -> String,
) -> Vec<String> {
    let (was, now) = (was.to_table(), now.to_table());
    let changeable = changeable_on_resume();
    let value = |t: &toml::Table, k: &str| t.get(k).map_or_else(|| "unset".to_string(), |v| v.to_string());
    let keys: std::collections::BTreeSet<&String> = was.keys().chain(now.keys()).collect();
    keys.into_iter()
        .filter(|k| !changeable.contains(&k.as_str()) && was.get(*k) != now.get(*k))
        .map(|k| format!("--{} ({})", k.replace('_', "-"), show(&value(&was, k), &value(&now, k))))
        .collect()
}

/// The settings `table` does not tell runs apart by.
pub fn not_compared() -> Vec<&'static str> {
    named(|s| !s.compared)
}

/// The schedules' own settings: a run's own and compared (a fine-tune reads none of them).
pub fn schedule_settings() -> Vec<&'static str> {
    named(|s| s.per_run && s.compared)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Critics, DiscFeatures, FineTune, Method, TrainConfig};

    #[test]
    fn the_table_names_every_setting_of_the_struct_once_in_its_order() {
        // Every optional setting given, so that each is written.
        let full = TrainConfig {
            reset_noise: Some(0.1),
            exclude_current_positions: Some(false),
            contact_forces: Some(true),
            terminate_when_unhealthy: Some(false),
            disc_features: Some(DiscFeatures::All),
            finetune: Some(FineTune {
                source: "runs/source".into(),
                source_method: Method::Baseline,
                skill: 0,
                critics: Critics::Fresh,
                source_alpha: true,
                from_scratch: false,
                select_episodes: 5,
                actor_delay: 10,
                selection: vec![1.0],
            }),
            max_episode_steps: Some(1),
            ..TrainConfig::default().in_force()
        };
        let written: Vec<String> = full.to_table().keys().cloned().collect();
        let mut listed: Vec<&str> = SETTINGS.iter().map(|s| s.name).collect();
        let mut sorted = written.clone();
        sorted.sort();
        listed.sort();
        assert_eq!(listed, sorted, "the roles table and the settings struct name different settings");
        let mut names: Vec<&str> = SETTINGS.iter().map(|s| s.name).collect();
        names.dedup();
        assert_eq!(names.len(), SETTINGS.len());
    }

    #[test]
    fn the_lists_are_the_roles() {
        assert_eq!(
            per_run(),
            [
                "method",
                "rules",
                "skills",
                "start_skills",
                "skill_increment",
                "min_rounds",
                "min_rounds_mult",
                "interval",
                "window",
                "threshold",
                "seed"
            ]
        );
        assert_eq!(
            changeable_on_resume(),
            ["env_threads", "episodes", "device", "log_every", "checkpoint_every", "no_tensorboard"]
        );
        assert!(schedule_settings().iter().all(|s| per_run().contains(s) && !not_compared().contains(s)));
        assert!(!schedule_settings().contains(&"method") && schedule_settings().contains(&"skills"));
    }

    #[test]
    fn runs_side_by_side_share_every_setting_but_their_own() {
        let cfg = TrainConfig {
            method: Method::Diverse2,
            rules: crate::config::Rules::Reference,
            skills: 9,
            start_skills: 3,
            skill_increment: 2,
            min_rounds: 7,
            min_rounds_mult: 1.5,
            interval: 11,
            window: Some(4),
            threshold: Some(0.3),
            seed: 8,
            hidden: 32,
            ..TrainConfig::default()
        };
        let (own, shared, default) = (cfg.to_table(), cfg.shared_part().to_table(), TrainConfig::default().to_table());
        for s in per_run() {
            assert_ne!(own.get(s), default.get(s), "the test leaves {s} at its default");
            assert_eq!(shared.get(s), default.get(s), "{s} is a run's own, but runs side by side share it");
        }
        assert_eq!(shared.get("hidden"), own.get("hidden"));
    }
}
