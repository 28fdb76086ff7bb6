//! `dem-consumer`: see `dem-consumer --help` and the crate README.

use clap::Parser;

fn main() {
    let cli = dem_consumer::cli::Cli::parse();
    match dem_consumer::cli::run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("dem-consumer: {e}");
            std::process::exit(2);
        }
    }
}
