//! Declared feedthrough is true, for every FMU of `fmu_models::ALL` through its C ABI: an output
//! must not move when an input it does not declare in `ModelStructure/Outputs` moves. A
//! master trusts that declaration to order its calls, so an undeclared dependency would be
//! a silent one-step delay in every master.

mod common;

use diffdrive::fmu_models::ALL;
use diffdrive::importer::description::{Causality, VarType};
use diffdrive::importer::{Fmu, Slave};

const H: f64 = 1e-3;
/// Enough 1 ms steps to cross sample instants of the 2, 5 and 10 ms controllers and the
/// points between them.
const STEPS: usize = 25;

/// An input's value at step `k`: inside every input's range, varied over time.
fn excitation(j: usize, k: usize) -> f64 {
    1.0 + 0.5 * (0.37 * k as f64 + j as f64).sin()
}

struct Ports {
    inputs: Vec<u32>,
    outputs: Vec<u32>,
    /// `declared[o][i]`: output `o` declares input `i`.
    declared: Vec<Vec<bool>>,
}

fn ports(fmu: &Fmu) -> Ports {
    let md = &fmu.description;
    let real = |c: Causality| {
        (0..md.variables.len())
            .filter(|&i| {
                md.variables[i].causality == c && md.variables[i].type_name == VarType::Real
            })
            .collect::<Vec<_>>()
    };
    let (inputs, outputs) = (real(Causality::Input), real(Causality::Output));
    let declared = outputs
        .iter()
        .map(|&o| inputs.iter().map(|&i| md.depends_on(o, i)).collect())
        .collect();
    let vr = |i: &usize| md.variables[*i].value_reference;
    Ports {
        inputs: inputs.iter().map(vr).collect(),
        outputs: outputs.iter().map(vr).collect(),
        declared,
    }
}

/// Perturbs each input in turn at the current point; returns how many declared
/// dependencies were seen to act (so that the check is known to have teeth).
fn check_point(fmu: &Fmu, inst: &mut Slave, p: &Ports, k: usize, when: &str) -> usize {
    let name = &fmu.description.model_name;
    let base: Vec<f64> = (0..p.inputs.len()).map(|j| excitation(j, k)).collect();
    inst.set_real(&p.inputs, &base).unwrap();
    let y0 = inst.get_real(&p.outputs).unwrap();
    let mut acted = 0;
    for (j, &input) in p.inputs.iter().enumerate() {
        let moved = base[j] + 0.25 * (1.0 + base[j].abs());
        inst.set_real(&[input], &[moved]).unwrap();
        let y1 = inst.get_real(&p.outputs).unwrap();
        for (o, (a, b)) in y0.iter().zip(&y1).enumerate() {
            if p.declared[o][j] {
                acted += usize::from(a.to_bits() != b.to_bits());
            } else {
                assert_eq!(
                    a.to_bits(),
                    b.to_bits(),
                    "{name}: output {} moved from {a} to {b} when input {} moved {when}, \
                     but its declared dependencies leave that input out",
                    fmu.description
                        .variables
                        .iter()
                        .find(|v| v.value_reference == p.outputs[o])
                        .unwrap()
                        .name,
                    fmu.description
                        .variables
                        .iter()
                        .find(|v| v.value_reference == input)
                        .unwrap()
                        .name,
                );
            }
        }
        inst.set_real(&[input], &[base[j]]).unwrap();
    }
    let y2 = inst.get_real(&p.outputs).unwrap();
    assert_eq!(
        y0.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        y2.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        "{name}: Gets and Sets at one point {when} changed the outputs"
    );
    acted
}

#[test]
fn no_output_depends_on_an_input_it_does_not_declare() {
    let mut acted = 0;
    for entry in ALL {
        let model = (entry.info)().model_name;
        let fmu = common::open(model);
        let p = ports(&fmu);
        let mut inst = fmu.instantiate("feedthrough", false).unwrap();
        inst.setup_experiment(0.0, None).unwrap();
        inst.enter_initialization_mode().unwrap();
        acted += check_point(&fmu, &mut inst, &p, 0, "in Initialization Mode");
        inst.exit_initialization_mode().unwrap();
        for k in 0..STEPS {
            let t = k as f64 * H;
            acted += check_point(&fmu, &mut inst, &p, k, &format!("at t = {t} s"));
            inst.do_step(t, H).unwrap();
        }
    }
    // The robot's applied voltages, the wheel's, the controllers' u and the navigator's
    // outputs follow their inputs: the perturbations reach outputs.
    assert!(
        acted > 0,
        "no declared dependency ever acted: the check has no teeth"
    );
}
