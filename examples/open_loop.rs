//! Load the packaged WheelDrive FMU through the project's importer and print its step
//! response. Run `cargo run --release -- package` first, then
//! `cargo run --release --example open_loop`.

use diffdrive::importer::Fmu;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let fmu = Fmu::open(&diffdrive::package::fmu_path("WheelDrive"))?;
    let mut wheel = fmu.instantiate("wheel", false)?;
    let (u, omega, i) = (fmu.vr("u")?, fmu.vr("omega")?, fmu.vr("i")?);
    wheel.initialize(0.0, None)?;
    wheel.set_real(&[u], &[1.0])?;
    let h = 1e-3;
    for k in 0..1000 {
        wheel.do_step(k as f64 * h, h)?;
        if (k + 1) % 100 == 0 {
            let y = wheel.get_real(&[omega, i])?;
            println!(
                "t = {:.1} s  omega = {:7.3} rad/s  i = {:.4} A",
                (k + 1) as f64 * h,
                y[0],
                y[1]
            );
        }
    }
    wheel.terminate()?;
    Ok(())
}
