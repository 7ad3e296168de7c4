//! The subcommands, one module each: the glue between the command line's arguments and the
//! library that does the work.

pub mod bench;
mod devices;
pub mod grid;
pub mod rollout;
mod table;
mod train;

pub use devices::devices;
pub use table::table;
pub use train::train;
