use std::sync::Arc;
use std::time::Instant;
fn main() {
    let path = std::path::PathBuf::from(std::env::args().nth(1).unwrap());
    for _ in 0..5 {
        let t0 = Instant::now();
        let sys = diffdrive::ssp::System::open(&path).unwrap();
        let t1 = Instant::now();
        let sim = diffdrive::master::Simulation::new(Arc::new(sys), Default::default()).unwrap();
        let t2 = Instant::now();
        drop(sim);
        let t3 = Instant::now();
        println!(
            "open {:.1} ms, load {:.1} ms, drop {:.1} ms",
            (t1 - t0).as_secs_f64() * 1e3,
            (t2 - t1).as_secs_f64() * 1e3,
            (t3 - t2).as_secs_f64() * 1e3
        );
    }
}
