//! `iterdiayn-gpu`: parses the command line and dispatches; the work lives in the library.

use std::process::ExitCode;

use iterdiayn_gpu::cli::{self, Command};
use iterdiayn_gpu::commands;
use iterdiayn_gpu::error::Result;

fn main() -> ExitCode {
    #[cfg(feature = "gpu")]
    iterdiayn_gpu::backend::gpu::quiet_vulkan_layers();
    let cli = match cli::parse(std::env::args_os()) {
        Ok(cli) => cli,
        Err(cli::Refused::Input(e)) => return fail(e),
        Err(cli::Refused::Flags(e)) => e.exit(),
    };
    let result: Result<()> = match cli.command {
        None => commands::train(&cli.train),
        Some(Command::Train(args)) => commands::train(&args),
        Some(Command::Bench(args)) => commands::bench::run(&args),
        Some(Command::Table(args)) => commands::table(&args),
        Some(Command::Devices) => commands::devices(),
        Some(Command::Grid(args)) => commands::grid::grid(&args),
        Some(Command::Plot(args)) => commands::plot(&args),
        Some(Command::Render(args)) => commands::render::render(&args),
        Some(Command::Report(args)) => commands::report(&args),
        Some(Command::Finetune(args)) => commands::finetune(&args),
        Some(Command::Rollout(args)) => commands::rollout::run(&args).map(|_| ()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail(e),
    }
}

fn fail(e: iterdiayn_gpu::error::Error) -> ExitCode {
    if let iterdiayn_gpu::error::Error::Stopped { signal, message } = &e {
        // The shell's convention: 128 + the signal (130 for SIGINT, 143 for SIGTERM).
        eprintln!("{message}");
        return ExitCode::from((128 + signal) as u8);
    }
    eprintln!("error: {e}");
    ExitCode::FAILURE
}
