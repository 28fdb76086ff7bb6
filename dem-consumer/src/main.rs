//! `dem-consumer`: see `dem-consumer --help` and the crate README.

use clap::Parser;

fn main() {
    let cli = parse_args();
    match dem_consumer::cli::run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            protocol::stdio::report("dem-consumer", &e);
            // A signal while a FIFO waits for its other end is an
            // interruption, not bad input.
            let code = if protocol::interrupt::requested() {
                protocol::interrupt::exit_code()
            } else {
                2
            };
            std::process::exit(code);
        }
    }
}

/// The command line, or the exit after help, version or a usage error
/// printed by the parser.
fn parse_args() -> dem_consumer::cli::Cli {
    dem_consumer::cli::Cli::try_parse()
        .unwrap_or_else(|e| protocol::stdio::exit_after_parser_output(e.print(), e.exit_code()))
}
