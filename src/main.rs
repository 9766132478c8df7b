use clap::Parser;

fn main() {
    let cli = encircle::cli::Cli::parse();
    if let Err(f) = encircle::cli::run(cli) {
        eprintln!("error: {:#}", f.error);
        std::process::exit(f.code);
    }
}
