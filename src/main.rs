//! The `mmrl` command line: the library's CLI entry point (`mmrl::cli::main`).

fn main() -> std::process::ExitCode {
    mmrl::cli::main()
}
