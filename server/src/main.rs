//! `beeline`: the Beeline ground station command line (see `server::cli`).

fn main() -> std::process::ExitCode {
    server::cli::main()
}
