//! Progress: a bar on a terminal, plain lines otherwise.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Reports training progress to stderr.
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: u64,
    /// " over P runs" when the rounds are counted over several runs.
    whose: String,
    last_line: Instant,
    start: Instant,
}

impl Progress {
    /// Progress over `total` rounds, counted over all of `runs` runs side by side; a bar when
    /// stderr is a terminal.
    pub fn new(total: usize, runs: usize) -> Self {
        let whose = if runs > 1 { format!(" over {runs} runs") } else { String::new() };
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            let template =
                format!("{{bar:30}} {{pos}}/{{len}} rounds{whose} [{{elapsed_precise}}<{{eta_precise}}] {{msg}}");
            bar.set_style(indicatif::ProgressStyle::with_template(&template).expect("a valid template"));
            bar
        });
        Self { bar, total: total as u64, whose, last_line: Instant::now(), start: Instant::now() }
    }

    /// Rounds done so far and a short status.
    pub fn update(&mut self, rounds: usize, status: &str) {
        match &self.bar {
            Some(bar) => {
                bar.set_position(rounds as u64);
                bar.set_message(status.to_string());
            }
            None => {
                if self.last_line.elapsed() >= Duration::from_secs(10) || rounds as u64 >= self.total {
                    self.last_line = Instant::now();
                    let (t, total, whose) = (self.start.elapsed().as_secs_f64(), self.total, &self.whose);
                    eprintln!("[{t:>7.1}s] round {rounds}/{total}{whose} {status}");
                }
            }
        }
    }

    /// Print a message above the bar.
    pub fn println(&self, msg: &str) {
        match &self.bar {
            Some(bar) => bar.println(msg),
            None => eprintln!("{msg}"),
        }
    }

    /// Close the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish();
        }
    }
}
