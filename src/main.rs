use std::process::ExitCode;

fn main() -> ExitCode {
    rrfit::cli::main()
}
