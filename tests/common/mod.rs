//! Shared helpers of the integration tests: the packaged FMUs and small run loops.
//!
//! The test files are named by subject: `ssp_*` the master's SSP features, `fmi_contract_*`
//! the FMI 2.0 contract of the exported FMUs through their C ABI, `import_*` the FMUs in a
//! third-party importer (the Python importers are in tests/python). The helpers of a few
//! tests only are included with `#[path]` by those tests: `test_fmu.rs` (the C test FMU that
//! most `ssp_*` tests run), `scenario.rs` (the plant's accuracy scenario), `me_fmu.rs` (the C
//! model-exchange FMUs) and `fuzz/` (the FMI call-sequence fuzzer of the two
//! `fmi_contract_fuzz_*` tests). `compat.rs` writes the records of docs/compatibility.md.
#![allow(dead_code)]

pub mod compat;

use std::path::{Path, PathBuf};

use diffdrive::importer::{Fmu, Slave};

/// `file://` and the path, percent-escaped: the resource URI the C drivers hand an FMU.
pub fn file_uri(p: &Path) -> String {
    let mut uri = String::from("file://");
    for b in p.to_string_lossy().bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'/' | b'-' | b'_' | b'.' | b'~' => {
                uri.push(b as char)
            }
            _ => uri.push_str(&format!("%{b:02X}")),
        }
    }
    uri
}

/// A packaged FMU, packaged first by this test process (cargo rebuilds what changed).
pub fn fmu_file(name: &str) -> PathBuf {
    diffdrive::package::ensure_packaged().unwrap_or_else(|e| panic!("{e:#}"));
    diffdrive::package::fmu_path(name)
}

/// A packaged shipped system (`target/ssp/<name>.ssp`), packaged first like [`fmu_file`].
pub fn ssp_file(name: &str) -> PathBuf {
    diffdrive::package::ensure_packaged().unwrap_or_else(|e| panic!("{e:#}"));
    diffdrive::package::ssp_dir().join(format!("{name}.ssp"))
}

pub fn open(name: &str) -> Fmu {
    Fmu::open(&fmu_file(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// An instance through Initialization Mode, with the given real parameters set first.
pub fn initialized(fmu: &Fmu, name: &str, params: &[(&str, f64)]) -> Slave {
    let mut inst = fmu.instantiate(name, false).unwrap();
    let vrs: Vec<u32> = params.iter().map(|(n, _)| fmu.vr(n).unwrap()).collect();
    let values: Vec<f64> = params.iter().map(|(_, v)| *v).collect();
    inst.set_real(&vrs, &values).unwrap();
    inst.initialize(0.0, None).unwrap();
    inst
}

/// Steps `n` times at `h` with constant inputs and returns the outputs after each step.
pub fn run(
    fmu: &Fmu,
    inst: &mut Slave,
    t0: f64,
    h: f64,
    n: usize,
    inputs: &[(&str, f64)],
    outputs: &[&str],
) -> Vec<Vec<f64>> {
    let in_vrs: Vec<u32> = inputs.iter().map(|(n, _)| fmu.vr(n).unwrap()).collect();
    let in_vals: Vec<f64> = inputs.iter().map(|(_, v)| *v).collect();
    let out_vrs: Vec<u32> = outputs.iter().map(|n| fmu.vr(n).unwrap()).collect();
    inst.set_real(&in_vrs, &in_vals).unwrap();
    (0..n)
        .map(|k| {
            inst.do_step(t0 + k as f64 * h, h).unwrap();
            inst.get_real(&out_vrs).unwrap()
        })
        .collect()
}

pub const ROBOT_STATES: &[&str] = &["x", "y", "phi", "v", "omega", "i_R", "i_L"];

/// Every file below `dir`, at any depth (none when `dir` cannot be read).
pub fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut dirs = vec![dir.to_path_buf()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                dirs.push(p);
            } else {
                files.push(p);
            }
        }
    }
    files
}

/// splitmix64: a seeded, portable generator, enough to draw calls and values.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    pub fn chance(&mut self, p: f64) -> bool {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64 <= p
    }
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}
