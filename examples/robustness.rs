//! The robustness maps alone (the part of `diffdrive experiment` that sweeps both loops),
//! on the packaged systems: `cargo run --release --example robustness [OUT_DIR] [GRID]`.

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let out = std::path::PathBuf::from(args.next().unwrap_or_else(|| "results".into()));
    let grid: u64 = match args.next() {
        Some(g) => g.parse()?,
        None => diffdrive::experiment::robustness::GRID,
    };
    diffdrive::package::ensure_packaged()?;
    for path in diffdrive::experiment::robustness::robustness_with(&out, grid)? {
        println!("{}", path.display());
    }
    Ok(())
}
