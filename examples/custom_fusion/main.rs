//! A plugin crate's own `mmrl`: every subcommand, with the crate's plugins registered.
//!
//! In a crate of your own this file is two lines, `use my_plugins as _;` (linking the crate, or
//! its `inventory` registrations silently vanish) and the `main` below. Here the "crate" is the
//! module `gated_concat` beside this file. Try:
//!
//! ```sh
//! cargo run --release --example custom_fusion -- list                 # shows gated-concat
//! cargo run --release --example custom_fusion -- check gated-concat   # the compliance suite
//! cargo run --release --example custom_fusion -- run examples/custom_fusion/gated.toml --jobs 2
//! ```
//!
//! `run --jobs` and `slurm` re-invoke this same executable, so parallel runs see the plugin too.

mod gated_concat;

fn main() -> std::process::ExitCode {
    mmrl::cli::main()
}
