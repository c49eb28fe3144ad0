//! `shellflip`: the command line (see [`shellflip::cli`]).

#![deny(unsafe_code)]

fn main() -> std::process::ExitCode {
    shellflip::cli::main()
}
