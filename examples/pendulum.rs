//! Trains DDPG on Pendulum-v1 and prints the mean return of 10 deterministic
//! evaluation episodes as the last line (`mean_return <value>`).
//!
//! `cargo run --release --example pendulum -- --seed 0 --steps 20000`

use clap::Parser;

#[derive(Parser)]
struct Args {
    /// Seed for all streams.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Environment steps of training.
    #[arg(long, default_value_t = 20_000)]
    steps: usize,
}

fn main() {
    let args = Args::parse();
    let t0 = std::time::Instant::now();
    let ret = encircle::rl::pendulum::train_and_evaluate(args.seed, args.steps);
    eprintln!("seed {} steps {} trained+evaluated in {:.2}s", args.seed, args.steps, t0.elapsed().as_secs_f64());
    println!("mean_return {ret:.1}");
}
