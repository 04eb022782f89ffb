//! The reference result inside every FMU (FMI-LS-REF) and the files of the FMI
//! cross-check (`<Model>_in.csv`, `<Model>_ref.csv`, `<Model>_ref.opt`): made from a
//! co-simulation run of the FMU's own host binary through the project's importer, with the
//! inputs of the model's [`Experiment`](crate::fmu_models::Experiment).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};

use crate::fmu_models::{Experiment, FmuEntry, interpolate};
use crate::importer::Fmu;
use crate::importer::description::{Causality, ModelDescription, VarType};

/// The layered standard's folder in the archive.
pub const DIR: &str = "extra/org.fmi-standard.fmi-ls-ref";
/// The manifest's name in [`DIR`].
pub const MANIFEST: &str = "fmi-ls-manifest.xml";
/// The documentation page of the experiment, linked from documentation/index.html.
pub const DOCUMENTATION: &str = "documentation/fmi-ls-ref.html";
/// The fixed attributes of the manifest's root (fmi3LayeredStandardReferenceManifest.xsd).
pub const LS_NAME: &str = "org.fmi-standard.fmi-ls-ref";
pub const LS_VERSION: &str = "1.0.0-alpha.1";
pub const LS_DESCRIPTION: &str =
    "Layered Standard providing information on related files included in an FMU.";
/// The manifest's namespace of the fmi-ls attributes.
pub const LS_NAMESPACE: &str = "http://fmi-standard.org/fmi-ls-manifest";

/// The inputs of a run: breakpoints and each input's values there, as `_in.csv` has them.
#[derive(Clone, Debug, PartialEq)]
pub struct Inputs {
    pub names: Vec<String>,
    pub times: Vec<f64>,
    /// One column per name, a value per time.
    pub values: Vec<Vec<f64>>,
}

impl Inputs {
    pub fn of(experiment: &Experiment) -> Inputs {
        Inputs {
            names: experiment
                .inputs
                .iter()
                .map(|(n, _)| n.to_string())
                .collect(),
            times: experiment.times.to_vec(),
            values: experiment.inputs.iter().map(|(_, v)| v.to_vec()).collect(),
        }
    }

    /// Input `i` at `t`, linear between the breakpoints.
    pub fn at(&self, i: usize, t: f64) -> f64 {
        interpolate(&self.times, &self.values[i], t)
    }

    /// `time,<name>,...` and a row per breakpoint.
    pub fn csv(&self) -> String {
        let rows: Vec<Vec<f64>> = (0..self.times.len())
            .map(|k| {
                std::iter::once(self.times[k])
                    .chain(self.values.iter().map(|v| v[k]))
                    .collect()
            })
            .collect();
        csv_text(&self.names, &rows)
    }

    /// Reads an `_in.csv` back; errors name `file` and the line.
    pub fn parse_csv(text: &str, file: &Path) -> Result<Inputs> {
        let table = Table::parse_csv(text, file)?;
        let values = (0..table.names.len())
            .map(|i| table.rows.iter().map(|r| r[i + 1]).collect())
            .collect();
        Ok(Inputs {
            names: table.names,
            times: table.rows.iter().map(|r| r[0]).collect(),
            values,
        })
    }
}

/// A recorded run: the time and the named columns, one row per communication point.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// The names of the columns after `time`.
    pub names: Vec<String>,
    /// `[t, values...]` per row.
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    pub fn csv(&self) -> String {
        csv_text(&self.names, &self.rows)
    }

    /// Reads a CSV of numbers with a `time` first column (as [`Table::csv`] writes it);
    /// errors name `file` and the line.
    pub fn parse_csv(text: &str, file: &Path) -> Result<Table> {
        let mut lines = text.lines();
        let header = lines
            .next()
            .with_context(|| format!("{}: empty", file.display()))?;
        let mut names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        if names.first().map(String::as_str) != Some("time") {
            bail!(
                "{}:1: the first column is '{}', not time",
                file.display(),
                names[0]
            );
        }
        names.remove(0);
        let mut rows = Vec::new();
        for (i, line) in lines.enumerate() {
            let row: Vec<f64> = line
                .split(',')
                .map(|c| c.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .with_context(|| {
                    format!("{}:{}: not a number in '{line}'", file.display(), i + 2)
                })?;
            if row.len() != names.len() + 1 {
                bail!(
                    "{}:{}: {} values, the header names {}",
                    file.display(),
                    i + 2,
                    row.len(),
                    names.len() + 1
                );
            }
            rows.push(row);
        }
        Ok(Table { names, rows })
    }
}

/// CSV under `time,<names>`, each number in the shortest form that reads back exactly.
fn csv_text(names: &[String], rows: &[Vec<f64>]) -> String {
    let mut out = String::from("time");
    for n in names {
        out.push(',');
        out.push_str(n);
    }
    out.push('\n');
    let mut buf = ryu::Buffer::new();
    for row in rows {
        for (i, v) in row.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            out.push_str(buf.format(*v));
        }
        out.push('\n');
    }
    out
}

/// The time grid of a run: `start + k step` for k = 0..=n.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub start: f64,
    pub step: f64,
    pub steps: usize,
}

impl Grid {
    /// From `start` to `stop` at `step`, which must divide the interval (to 1e-9 of a step).
    pub fn new(start: f64, step: f64, stop: f64) -> Result<Grid> {
        if !(step > 0.0 && stop > start && (stop - start) / step < 1e7) {
            bail!("no run from {start} s to {stop} s at a step of {step} s");
        }
        let n = ((stop - start) / step).round();
        if ((stop - start) / step - n).abs() > 1e-9 * n.max(1.0) {
            bail!("the step {step} s does not divide {start} s to {stop} s");
        }
        Ok(Grid {
            start,
            step,
            steps: n as usize,
        })
    }

    pub fn time(&self, k: usize) -> f64 {
        self.start + k as f64 * self.step
    }

    pub fn stop(&self) -> f64 {
        self.time(self.steps)
    }
}

/// The Real variables of `causality`, in the description's order, refusing any other type.
fn reals(md: &ModelDescription, causality: Causality) -> Result<Vec<(String, u32)>> {
    let mut out = Vec::new();
    for v in md.variables.iter().filter(|v| v.causality == causality) {
        if v.type_name != VarType::Real {
            bail!(
                "{}: {} is not a Real: the reference run records Reals only",
                md.model_name,
                v.name
            );
        }
        out.push((v.name.clone(), v.value_reference));
    }
    Ok(out)
}

/// Runs `fmu` for co-simulation on `grid` with `inputs` and records every output at every
/// communication point. At each point the inputs at that time are set and the outputs
/// read (so a direct-feedthrough output shows the inputs of its own time), then the step
/// taken. Any status but OK is an error, so a reference is never made of a run that
/// warned.
pub fn run(fmu: &Fmu, inputs: &Inputs, grid: Grid) -> Result<Table> {
    let md = &fmu.description;
    let model = &md.model_name;
    let declared = reals(md, Causality::Input)?;
    let mut input_vrs = Vec::new();
    for name in &inputs.names {
        let Some((_, vr)) = declared.iter().find(|(n, _)| n == name) else {
            bail!("{model} has no Real input '{name}'");
        };
        input_vrs.push(*vr);
    }
    let outputs = reals(md, Causality::Output)?;
    let output_vrs: Vec<u32> = outputs.iter().map(|(_, vr)| *vr).collect();
    let ok = |what: &str, r: Result<crate::fmi2::types::Status, crate::importer::CallError>| match r
    {
        Ok(crate::fmi2::types::Status::Ok) => Ok(()),
        Ok(s) => Err(anyhow::anyhow!("{model}: {what} returned {s:?}")),
        Err(e) => Err(anyhow::anyhow!("{model}: {e}")),
    };
    let mut slave = fmu
        .instantiate(model, false)
        .map_err(|e| anyhow::anyhow!(e))?;
    let mut values = vec![0.0; input_vrs.len()];
    let mut set_inputs = |slave: &mut crate::importer::Slave, t: f64| {
        for (i, v) in values.iter_mut().enumerate() {
            *v = inputs.at(i, t);
        }
        if input_vrs.is_empty() {
            return Ok(());
        }
        ok(
            &format!("fmi2SetReal at t = {t}"),
            slave.set_real(&input_vrs, &values),
        )
    };
    ok(
        "fmi2SetupExperiment",
        slave.setup_experiment(grid.start, Some(grid.stop())),
    )?;
    ok(
        "fmi2EnterInitializationMode",
        slave.enter_initialization_mode(),
    )?;
    set_inputs(&mut slave, grid.start)?;
    ok(
        "fmi2ExitInitializationMode",
        slave.exit_initialization_mode(),
    )?;
    let mut rows = Vec::with_capacity(grid.steps + 1);
    let mut out = vec![0.0; output_vrs.len()];
    for k in 0..=grid.steps {
        let t = grid.time(k);
        if k > 0 {
            set_inputs(&mut slave, t)?;
        }
        ok(
            &format!("fmi2GetReal at t = {t}"),
            slave.get_real_into(&output_vrs, &mut out),
        )?;
        rows.push(std::iter::once(t).chain(out.iter().copied()).collect());
        if k < grid.steps {
            ok(
                &format!("fmi2DoStep at t = {t}"),
                slave.do_step(t, grid.step),
            )?;
        }
    }
    ok("fmi2Terminate", slave.terminate())?;
    Ok(Table {
        names: outputs.into_iter().map(|(n, _)| n).collect(),
        rows,
    })
}

/// The `_ref.opt` of the cross-check rules: `Name,value` lines.
pub fn opt_text(grid: Grid, rel_tol: f64) -> String {
    format!(
        "StepSize,{:?}\nStartTime,{:?}\nStopTime,{:?}\nRelTol,{:?}\n",
        grid.step,
        grid.start,
        grid.stop(),
        rel_tol
    )
}

/// The experiment's grid: the DefaultExperiment's start and step, to its own stop time.
pub fn grid_of(fmu: &FmuEntry) -> Result<Grid> {
    let d = (fmu.info)().default_experiment;
    Grid::new(d.start_time, d.step_size, fmu.experiment.stop_time)
}

/// The reference files of one FMU, as (path in the archive, bytes), made by running the
/// host binary `binary` (unpacked with the description and the crate's resources into a
/// temporary directory, then loaded through the importer).
pub fn reference_files(fmu: &FmuEntry, binary: &Path) -> Result<Vec<(String, Vec<u8>)>> {
    let info = (fmu.info)();
    let name = info.model_name;
    let grid = grid_of(fmu).with_context(|| format!("{name}: the reference experiment"))?;
    let dir = crate::scratch::ScratchDir::new("diffdrive-reference-")
        .context("creating a directory for the reference run")?;
    std::fs::write(
        dir.path().join("modelDescription.xml"),
        (fmu.model_description)(),
    )?;
    let host = super::Platform::host().context("no FMI platform for this host")?;
    let entry = dir.path().join(host.fmu_entry(info.model_identifier));
    std::fs::create_dir_all(entry.parent().expect("binaries/<platform>"))?;
    std::fs::copy(binary, &entry).with_context(|| format!("copying {}", binary.display()))?;
    let resources = dir.path().join("resources");
    std::fs::create_dir_all(&resources)?;
    for path in super::resource_files(fmu.crate_name)? {
        std::fs::copy(&path, resources.join(path.file_name().expect("a file")))?;
    }
    let loaded = Fmu::from_dir(dir.path()).map_err(|e| anyhow::anyhow!(e))?;
    let inputs = Inputs::of(fmu.experiment);
    let table =
        run(&loaded, &inputs, grid).with_context(|| format!("{name}: the reference run"))?;
    drop(loaded);
    let has_inputs = !inputs.names.is_empty();
    let mut files = vec![(
        format!("{DIR}/{MANIFEST}"),
        manifest(name, has_inputs).into_bytes(),
    )];
    if has_inputs {
        files.push((format!("{DIR}/{name}_in.csv"), inputs.csv().into_bytes()));
    }
    files.push((format!("{DIR}/{name}_ref.csv"), table.csv().into_bytes()));
    files.push((
        format!("{DIR}/{name}_ref.opt"),
        opt_text(grid, info.default_experiment.tolerance).into_bytes(),
    ));
    files.push((
        DOCUMENTATION.to_string(),
        documentation(fmu, grid, &table).into_bytes(),
    ));
    Ok(files)
}

fn xml_attr(s: &str) -> String {
    quick_xml::escape::escape(s).into_owned()
}

/// The manifest: one `Related` per file.
pub fn manifest(model: &str, has_inputs: bool) -> String {
    let mut related = Vec::new();
    if has_inputs {
        related.push((
            "text/csv",
            format!("{model}_in.csv"),
            "testcase",
            "Inputs of the reference experiment: breakpoints of continuous, piecewise-linear \
             signals (interpolate linearly); FMI cross-check _in.csv",
        ));
    }
    related.push((
        "text/csv",
        format!("{model}_ref.csv"),
        "result",
        "Outputs of the reference experiment at every communication point, from a \
         co-simulation run of this FMU; FMI cross-check _ref.csv",
    ));
    related.push((
        "text/plain",
        format!("{model}_ref.opt"),
        "configuration",
        "Options of the reference experiment (StepSize, StartTime, StopTime, RelTol); FMI \
         cross-check _ref.opt",
    ));
    related.push((
        "text/html",
        format!("../../{DOCUMENTATION}"),
        "document",
        "What the reference experiment's inputs are and what its outputs show",
    ));
    let mut xml = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<fmiReferences\n  xmlns:fmi-ls=\"{LS_NAMESPACE}\"\n  \
         fmi-ls:fmi-ls-name=\"{LS_NAME}\"\n  fmi-ls:fmi-ls-version=\"{LS_VERSION}\"\n  \
         fmi-ls:fmi-ls-description=\"{LS_DESCRIPTION}\">\n"
    );
    for (mime, source, role, description) in related {
        let _ = writeln!(
            xml,
            "  <Related type=\"{mime}\" source=\"{}\" role=\"{role}\" description=\"{}\"/>",
            xml_attr(&source),
            xml_attr(description)
        );
    }
    xml.push_str("</fmiReferences>\n");
    xml
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// documentation/fmi-ls-ref.html: the experiment, its inputs, how the result was made.
fn documentation(fmu: &FmuEntry, grid: Grid, table: &Table) -> String {
    let info = (fmu.info)();
    let name = info.model_name;
    let e = fmu.experiment;
    let mut html = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>{name}: reference result</title>\n\
         <style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;}}\
         table{{border-collapse:collapse;}}td,th{{border:1px solid #999;padding:2px 6px;}}\
         th{{background:#eee;}}</style>\n</head>\n<body>\n\
         <h1>{name}: reference result</h1>\n\
         <p>This FMU carries a reference experiment and its result, described by \
         <code>{DIR}/{MANIFEST}</code> (the layered standard FMI-LS-REF {LS_VERSION}); \
         the files are those of the FMI cross-check: <code>{name}_in.csv</code> (the \
         inputs, where the model has any), <code>{name}_ref.csv</code> (the result) and \
         <code>{name}_ref.opt</code> (the options).</p>\n<h2>Experiment</h2>\n"
    );
    html.push_str(e.about);
    let _ = write!(
        html,
        "\n<p>From {} s to {} s, co-simulation at a communication step of {} s (the \
         DefaultExperiment's step): {} rows; the parameters keep their start values.</p>\n",
        grid.start,
        grid.stop(),
        grid.step,
        table.rows.len()
    );
    if !e.inputs.is_empty() {
        html.push_str(
            "<h2>Inputs</h2>\n<p>Continuous and piecewise linear: linear between these \
             breakpoints (no time repeats, so there are no jumps), the values of the \
             last held after it.</p>\n<table>\n<tr><th>time [s]</th>",
        );
        for (n, _) in e.inputs {
            let _ = write!(html, "<th><code>{}</code></th>", html_escape(n));
        }
        html.push_str("</tr>\n");
        for (k, t) in e.times.iter().enumerate() {
            let _ = write!(html, "<tr><td>{t}</td>");
            for (_, v) in e.inputs {
                let _ = write!(html, "<td>{}</td>", v[k]);
            }
            html.push_str("</tr>\n");
        }
        html.push_str("</table>\n");
    }
    html.push_str(
        "<h2>How the result was made</h2>\n<p>When the FMU was packaged, its binary for the \
         packaging host was loaded and run for co-simulation: at each communication point \
         the inputs at that time (interpolated linearly) are set and every output is read, \
         then the step is taken. Running the FMU again this way on the same platform \
         reproduces the result to the bit. An importer that holds each input over a step, \
         or integrates the model-exchange interface with its own solver, gets results \
         within the cross-check's tolerance band; an importer that reads the outputs \
         before it sets the inputs of the same point (FMPy's co-simulation loop) sees a \
         direct-feedthrough output one step late.</p>\n</body>\n</html>\n",
    );
    html
}
