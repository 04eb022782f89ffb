//! Prints the cost of single FMI calls into the packaged FMUs (a quick profile, not a test).
use diffdrive::importer::Fmu;
use diffdrive::importer::description::Causality;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n = 200_000;
    for name in [
        "PiWheelController",
        "PostureNavigator",
        "LineReference",
        "DiffDriveRobot",
    ] {
        let fmu = Fmu::open(&diffdrive::package::fmu_path(name))?;
        let mut inst = fmu.instantiate("x", false)?;
        inst.initialize(0.0, None)?;
        let inputs: Vec<u32> = fmu
            .description
            .variables
            .iter()
            .filter(|v| v.causality == Causality::Input)
            .map(|v| v.value_reference)
            .collect();
        let outputs: Vec<u32> = fmu
            .description
            .variables
            .iter()
            .filter(|v| v.causality == Causality::Output)
            .map(|v| v.value_reference)
            .collect();
        let vals = vec![0.1; inputs.len()];
        let t = Instant::now();
        for _ in 0..n {
            inst.set_real(&inputs, &vals)?;
        }
        let set = t.elapsed().as_secs_f64() / n as f64 * 1e9;
        let t = Instant::now();
        for k in 0..n {
            if k % 2 == 0 {
                inst.set_real(&inputs[..1.min(inputs.len())], &vals[..1.min(inputs.len())])?;
            }
            inst.get_real(&outputs)?;
        }
        let get = t.elapsed().as_secs_f64() / n as f64 * 1e9;
        let t = Instant::now();
        let h = 1e-3;
        for k in 0..n {
            inst.do_step(k as f64 * h, h)?;
        }
        let step = t.elapsed().as_secs_f64() / n as f64 * 1e9;
        println!(
            "{name:20} set({}) {set:6.0} ns  get({}) {get:6.0} ns  do_step {step:6.0} ns",
            inputs.len(),
            outputs.len()
        );
    }
    Ok(())
}
