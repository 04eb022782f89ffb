//! A system's structure: its description ([`SystemDesc`]) checked against the model
//! descriptions of its FMUs, everything resolved to variable indices, and no FMU binary
//! loaded. The master's execution loads the binaries for a [`System`], as many times as it
//! runs it (a sweep's threads share one).
//!
//! What is checked here: component names, FMU sources, each SSD connector against its
//! variable (causality and type), each binding's variable, type and range, each
//! connection's ends (an output to an input of one type, each input driven once) with its
//! transformation, mapping or unit conversion.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result, anyhow, bail};

use super::{
    ComponentDesc, ConnectionDesc, ConnectorDesc, MappingDesc, ParamValue, SystemDesc, UnitDesc,
    Within, read_bounded,
};
use crate::archive::{Archive, normalize};
use crate::importer::description::{Causality, ModelDescription, ScalarVariable, ValueType};
use crate::importer::{Interface, Unpacked};
use crate::interrupt::{self, Polling};
use crate::output::number as num;
use crate::scratch::ScratchDir;

/// A variable of a component: (component index, index of the variable in its FMU's
/// ModelVariables). Value references are unique only within a type; indices are unique.
pub type VarRef = (usize, u32);

/// A value as the FMU's C API takes it: an Enumeration item is its Integer.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

/// A checked parameter or start value of one component's variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Binding {
    /// The variable's index in its FMU's ModelVariables.
    pub variable: usize,
    /// The variable's name, for messages.
    pub name: String,
    pub value: Value,
    /// The line of the system file that gave it (0: not from the file).
    pub line: usize,
}

/// A component: an FMU source and the values its bindings give.
#[derive(Clone, Debug)]
pub struct Component {
    pub name: String,
    /// Its FMU in [`System::fmus`]: components of one source share it.
    pub fmu: usize,
    /// The interface it runs through, from SSP's `implementation`.
    pub interface: Interface,
    /// `implementation="any"` (or none) chose co-simulation over model exchange for an
    /// FMU that has both.
    pub chosen_of_both: bool,
    pub bindings: Vec<Binding>,
    pub line: usize,
}

/// A connection from an output to an input of one type.
#[derive(Clone, Debug, PartialEq)]
pub struct Connection {
    pub from: VarRef,
    pub to: VarRef,
    /// end = factor * start + offset (a LinearTransformation or a unit conversion); None
    /// when the value passes unchanged.
    pub scale: Option<(f64, f64)>,
    /// An Integer, Boolean or Enumeration mapping: (source, target) values.
    pub map: Option<Vec<(f64, f64)>>,
}

/// A checked system, ready to be loaded and run.
pub struct System {
    pub desc: SystemDesc,
    /// Each distinct FMU source, unpacked once, its description read.
    pub fmus: Vec<Arc<Unpacked>>,
    pub components: Vec<Component>,
    pub connections: Vec<Connection>,
    /// The inputs (`component.variable`) neither connected nor bound: they keep their
    /// start values.
    pub unconnected: Vec<String>,
    /// The inputs a connection drives (`component.variable`), sorted.
    pub connected_inputs: Vec<String>,
    /// Each component's index, by name.
    by_name: HashMap<String, usize>,
    /// Dropped after `fmus` (fields drop in order): the unpacked archive they live in;
    /// `None` for an unpacked `.ssd`, whose FMU sources are the user's files.
    unpacked: Option<ScratchDir>,
    /// A signal while the system is unpacked sets the interrupt flag that the runs poll, so
    /// the unpacked files are removed before the process ends.
    _polling: Polling,
}

impl std::fmt::Debug for System {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = self.components.iter().map(|c| c.name.as_str()).collect();
        f.debug_struct("System")
            .field("file", &self.desc.file)
            .field("components", &names)
            .finish()
    }
}

impl System {
    /// Reads an `.ssp` archive (or a `SystemStructure.ssd` beside its `resources/`) and
    /// checks it against its FMUs; every `source=` must name a file inside the archive
    /// (or the `.ssd`'s folder).
    pub fn open(path: &Path) -> Result<System> {
        Self::open_with(path, false)
    }

    /// [`System::open`], and with `outside` an unpacked `.ssd` may name FMUs and parameter
    /// files anywhere (an archive's sources stay inside it).
    pub fn open_with(path: &Path, outside: bool) -> Result<System> {
        // Until the system holds its own, a signal during the unpacking only sets the flag.
        let _polling = Polling::new();
        if path.extension().is_some_and(|e| e == "ssd") {
            let xml = read_bounded(path).with_context(|| format!("{}", path.display()))?;
            let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
            let within = Within::folder(base, outside);
            let desc = SystemDesc::parse_in(&xml, path, &within).map_err(|e| anyhow!(e))?;
            interrupt::check()?;
            return Self::check(desc, &mut Sources::Files(within));
        }
        let mut archive = Archive::open(path).map_err(|e| anyhow!(e))?;
        let dir = ScratchDir::new("diffdrive-ssp-")?;
        // The system and parameter files; each FMU is read when a component names it.
        archive
            .extract_where(dir.path(), |name| {
                [".ssd", ".ssv", ".ssm", ".ssb"]
                    .iter()
                    .any(|ext| name.ends_with(ext))
            })
            .map_err(|e| anyhow!(e))?;
        interrupt::check()?;
        let ssd = dir.path().join("SystemStructure.ssd");
        if !ssd.is_file() {
            bail!("{}: no SystemStructure.ssd", path.display());
        }
        let xml = read_bounded(&ssd).with_context(|| format!("{}", path.display()))?;
        let within = Within::unpacked(dir.path().to_path_buf(), path.to_path_buf());
        let desc = SystemDesc::parse_in(&xml, &path.join("SystemStructure.ssd"), &within)
            .map_err(|e| anyhow!(e))?;
        interrupt::check()?;
        let mut system = Self::check(desc, &mut Sources::Archive(archive))?;
        system.unpacked = Some(dir);
        Ok(system)
    }

    /// Checks a parsed description whose FMU sources resolve in `base` (a folder of the
    /// user's: sources must not leave it).
    pub fn from_desc(desc: SystemDesc, base: &Path) -> Result<System> {
        Self::check(
            desc,
            &mut Sources::Files(Within::folder(base.to_path_buf(), false)),
        )
    }

    fn check(desc: SystemDesc, sources: &mut Sources) -> Result<System> {
        let mut names: HashSet<&str> = HashSet::new();
        // Each component's FMU by its distinct source, and the first component naming it.
        let mut opened: HashMap<String, usize> = HashMap::new();
        let mut fmu_of = Vec::with_capacity(desc.components.len());
        let mut packed: Vec<(Packed, usize)> = Vec::new();
        for (u, c) in desc.components.iter().enumerate() {
            let at = desc.at(c.line);
            if !names.insert(&c.name) {
                bail!("{at}: component name '{}' is used twice", c.name);
            }
            let (key, found) = sources.key(&c.source, &c.name, &at)?;
            let fmu = match opened.get(&key) {
                Some(&i) => i,
                None => {
                    let p = sources
                        .take(found)
                        .map_err(|e| anyhow!("{at}: component '{}': {e}", c.name))?;
                    packed.push((p, u));
                    opened.insert(key, packed.len() - 1);
                    packed.len() - 1
                }
            };
            fmu_of.push(fmu);
        }
        drop(names);
        let mut fmus: Vec<Arc<Unpacked>> = Vec::with_capacity(packed.len());
        for (result, (_, u)) in unpack_all(&packed).into_iter().zip(&packed) {
            let c = &desc.components[*u];
            let unpacked =
                result.map_err(|e| anyhow!("{}: component '{}': {e}", desc.at(c.line), c.name))?;
            fmus.push(Arc::new(unpacked));
        }
        interrupt::check()?;
        let mut components: Vec<Component> = Vec::with_capacity(desc.components.len());
        for (c, &fmu) in desc.components.iter().zip(&fmu_of) {
            let md = &fmus[fmu].description;
            for con in &c.connectors {
                check_connector(md, &c.name, &c.source, con, &desc.at(con.line))?;
            }
            let mut bindings = Vec::with_capacity(c.parameters.len());
            for (name, value, line, unit) in &c.parameters {
                let binding = md
                    .index_of(name)
                    .ok_or_else(|| anyhow!("component '{}' has no parameter '{name}'", c.name))
                    .and_then(|variable| {
                        let value =
                            in_variable_unit(&desc.units, md, &c.name, variable, value, unit)?;
                        binding(md, &c.name, variable, &value, *line)
                    })
                    .map_err(|e| anyhow!("{}: {e}", desc.at(*line)))?;
                bindings.push(binding);
            }
            let (interface, chosen_of_both) = interface(md, c, &desc.at(c.line))?;
            components.push(Component {
                name: c.name.clone(),
                fmu,
                interface,
                chosen_of_both,
                bindings,
                line: c.line,
            });
        }
        let by_name = components
            .iter()
            .enumerate()
            .map(|(u, c)| (c.name.clone(), u))
            .collect();
        let mut system = System {
            by_name,
            desc,
            fmus,
            components,
            connections: Vec::new(),
            unconnected: Vec::new(),
            connected_inputs: Vec::new(),
            unpacked: None,
            _polling: Polling::new(),
        };
        system.connect()?;
        Ok(system)
    }

    /// The components run through model exchange.
    pub fn model_exchange_components(&self) -> impl Iterator<Item = usize> + '_ {
        self.components
            .iter()
            .enumerate()
            .filter(|(_, c)| c.interface == Interface::ModelExchange)
            .map(|(u, _)| u)
    }

    /// The user's files a run reads: the system file as given, and the FMU sources and
    /// parameter files outside an unpacked archive (those of an unpacked `.ssd`).
    pub fn input_files(&self, path: &Path) -> Vec<PathBuf> {
        let mut files = vec![path.to_path_buf()];
        if self.unpacked.is_none() {
            files.extend(self.fmus.iter().filter_map(|f| f.archive.clone()));
            files.extend(self.desc.parameter_files.iter().cloned());
        }
        files
    }

    /// The model description of component `u`'s FMU.
    pub fn description(&self, u: usize) -> &ModelDescription {
        &self.fmus[self.components[u].fmu].description
    }

    pub fn variable(&self, (u, i): VarRef) -> &ScalarVariable {
        &self.description(u).variables[i as usize]
    }

    /// `component.variable` of a variable.
    pub fn name_of(&self, var: VarRef) -> String {
        format!(
            "{}.{}",
            self.components[var.0].name,
            self.variable(var).name
        )
    }

    pub fn component_index(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }

    /// The component and the variable of a `component.variable` name: the longest
    /// component name before a dot (components of nested systems have dotted names, and
    /// so may variables).
    pub fn split_name<'a>(&self, full: &'a str) -> Option<(usize, &'a str)> {
        self.components
            .iter()
            .enumerate()
            .filter(|(_, k)| {
                full.len() > k.name.len() + 1
                    && full.starts_with(&k.name)
                    && full.as_bytes()[k.name.len()] == b'.'
            })
            .max_by_key(|(_, k)| k.name.len())
            .map(|(u, k)| (u, &full[k.name.len() + 1..]))
    }

    /// A value for the variable `variable` (its index) of component `u` checked as a
    /// binding is (see [`binding`]), with no line of the system file.
    pub fn binding(&self, u: usize, variable: usize, value: &ParamValue) -> Result<Binding> {
        binding(
            self.description(u),
            &self.components[u].name,
            variable,
            value,
            0,
        )
    }

    /// Connect: each connection's ends checked and typed, its scale or mapping, and the
    /// inputs left unconnected.
    fn connect(&mut self) -> Result<()> {
        let mut driven: HashSet<VarRef> = HashSet::new();
        for con in &self.desc.connections {
            let connection = self.connection(con)?;
            if !driven.insert(connection.to) {
                bail!(
                    "{}: input '{}.{}' is connected twice",
                    self.desc.at(con.line),
                    con.end_element,
                    con.end_connector
                );
            }
            self.connections.push(connection);
        }
        // Inputs neither connected nor given a value keep their start values.
        for (u, c) in self.components.iter().enumerate() {
            let vars = &self.fmus[c.fmu].description.variables;
            for (i, v) in vars.iter().enumerate() {
                let bound = || c.bindings.iter().any(|b| b.variable == i);
                if v.causality == Causality::Input && !driven.contains(&(u, i as u32)) && !bound() {
                    self.unconnected.push(format!("{}.{}", c.name, v.name));
                }
            }
        }
        let mut connected: Vec<String> = driven.iter().map(|&v| self.name_of(v)).collect();
        connected.sort();
        self.connected_inputs = connected;
        Ok(())
    }

    /// One connection: its ends (an output and an input of one type), its mapping and its
    /// scale.
    fn connection(&self, con: &ConnectionDesc) -> Result<Connection> {
        let at = self.desc.at(con.line);
        let from = self.end(
            &con.start_element,
            &con.start_connector,
            Causality::Output,
            &at,
        )?;
        let to = self.end(&con.end_element, &con.end_connector, Causality::Input, &at)?;
        let (a, b) = (self.variable(from), self.variable(to));
        if a.type_label() != b.type_label() {
            bail!(
                "{at}: '{}.{}' is {} but '{}.{}' is {}: a connection joins variables of one type",
                con.start_element,
                con.start_connector,
                with_article(a.type_label().as_str()),
                con.end_element,
                con.end_connector,
                with_article(b.type_label().as_str())
            );
        }
        let map = match &con.mapping {
            Some(m) => Some(self.mapping(con, m, (from, to))?),
            None => None,
        };
        let scale = if a.type_label() == ValueType::Real {
            self.conversion(con)?
        } else if con.transformation.is_some() {
            bail!(
                "{at}: an ssc:LinearTransformation applies to Real connections; '{}.{}' is {}",
                con.start_element,
                con.start_connector,
                with_article(a.type_label().as_str())
            );
        } else {
            (1.0, 0.0)
        };
        Ok(Connection {
            from,
            to,
            scale: (scale != (1.0, 0.0)).then_some(scale),
            map,
        })
    }

    /// The variable a connection starts (`want` Output) or ends (Input) at.
    fn end(&self, element: &str, connector: &str, want: Causality, at: &str) -> Result<VarRef> {
        let u = self
            .component_index(element)
            .ok_or_else(|| anyhow!("{at}: connection names unknown component '{element}'"))?;
        let md = self.description(u);
        let index = md
            .index_of(connector)
            .ok_or_else(|| anyhow!("{at}: component '{element}' has no connector '{connector}'"))?;
        let causality = md.variables[index].causality;
        if causality != want {
            let end = if want == Causality::Output {
                "start"
            } else {
                "end"
            };
            bail!(
                "{at}: a connection must {end} at {}, but '{element}.{connector}' is {}",
                with_article(want.as_str()),
                with_article(causality.as_str())
            );
        }
        Ok((u, index as u32))
    }

    /// The (source, target) values of a connection's mapping transformation, checked
    /// against the type of its ends; Enumeration items by name in each end's type.
    fn mapping(
        &self,
        con: &ConnectionDesc,
        m: &MappingDesc,
        (from, to): (VarRef, VarRef),
    ) -> Result<Vec<(f64, f64)>> {
        let at = self.desc.at(m.line);
        let kind = self.variable(from).type_label().as_str();
        if m.kind != kind {
            bail!(
                "{at}: ssc:{}MappingTransformation on a connection of {kind} variables",
                m.kind,
            );
        }
        let value = |text: &str, var: VarRef, element: &str| -> Result<f64> {
            let v = match m.kind.as_str() {
                "Integer" => text.trim().parse::<i32>().ok(),
                "Boolean" => match text.trim() {
                    "true" | "1" => Some(1),
                    "false" | "0" => Some(0),
                    _ => None,
                },
                _ => self
                    .description(var.0)
                    .enumeration_value(self.variable(var), text.trim()),
            };
            v.map(f64::from).ok_or_else(|| {
                anyhow!(
                    "{at}: map entry value '{text}' is not {} of '{element}.{}'",
                    if m.kind == "Enumeration" {
                        "an item of the type"
                    } else {
                        "a valid value"
                    },
                    self.variable(var).name
                )
            })
        };
        m.entries
            .iter()
            .map(|(s, t)| {
                Ok((
                    value(s, from, &con.start_element)?,
                    value(t, to, &con.end_element)?,
                ))
            })
            .collect()
    }

    /// The unit of a connection's end, and whether the system file declares it (else the
    /// FMU does).
    fn unit_of(&self, element: &str, connector: &str) -> Option<(String, bool)> {
        let declared = self
            .desc
            .components
            .iter()
            .find(|c| c.name == element)
            .and_then(|c| c.connectors.iter().find(|k| k.name == connector))
            .and_then(|k| k.unit.clone());
        match declared {
            Some(d) => Some((d, true)),
            None => {
                let u = self.component_index(element)?;
                let var = self.description(u).variable(connector)?;
                var.unit.clone().map(|d| (d, false))
            }
        }
    }

    /// What a connection does to its value: (factor, offset) from its LinearTransformation,
    /// else from the units of its two ends (the SSD connector's unit, else the FMU
    /// variable's), converted through the system's `ssd:Units` unless suppressed. Units of
    /// other base units are refused by name.
    fn conversion(&self, con: &ConnectionDesc) -> Result<(f64, f64)> {
        if let Some(t) = con.transformation {
            return Ok(t);
        }
        if con.suppress_unit_conversion {
            return Ok((1.0, 0.0));
        }
        let (Some((from, from_ssd)), Some((to, to_ssd))) = (
            self.unit_of(&con.start_element, &con.start_connector),
            self.unit_of(&con.end_element, &con.end_connector),
        ) else {
            return Ok((1.0, 0.0));
        };
        if from == to {
            return Ok((1.0, 0.0));
        }
        let units = &self.desc.units;
        let known = |name: &str| units.iter().any(|u| u.name == name);
        // Units only the FMUs name, and the system does not define, are taken as they are.
        if !(from_ssd || to_ssd || known(&from) && known(&to)) {
            return Ok((1.0, 0.0));
        }
        let at = self.desc.at(con.line);
        let ends = format!(
            "'{}.{}' [{from}] -> '{}.{}' [{to}]",
            con.start_element, con.start_connector, con.end_element, con.end_connector
        );
        let defined = |name: &str| {
            units.iter().find(|u| u.name == name).ok_or_else(|| {
                anyhow!(
                    "{at}: {ends}: unit '{name}' is not defined in the system's ssd:Units, so \
                     it cannot be converted"
                )
            })
        };
        let (a, b) = (defined(&from)?, defined(&to)?);
        if a.exponents != b.exponents {
            bail!(
                "{at}: {ends}: the units '{from}' and '{to}' are incompatible (other base units)"
            );
        }
        // SI = f_a x + o_a = f_b y + o_b.
        Ok((a.factor / b.factor, (a.offset - b.offset) / b.factor))
    }
}

/// Where a system's FMUs are: files of the user's, or entries of its archive.
enum Sources {
    Files(Within),
    Archive(Archive<std::fs::File>),
}

/// An FMU a source names: a file, or an entry of the archive.
enum Found {
    File(PathBuf),
    Entry(String),
}

impl Sources {
    /// What a component's `source` names, and the key under which it is unpacked once:
    /// the file's real path, or the entry's normalized name (so `./a.fmu` and `a.fmu`
    /// are one FMU).
    fn key(&self, source: &str, component: &str, at: &str) -> Result<(String, Found)> {
        let quoted = crate::quote::clip(source);
        match self {
            Sources::Files(within) => {
                let path = within
                    .resolve(source, at)
                    .map_err(|e| anyhow!("{e} (component '{component}')"))?;
                if !path.is_file() {
                    bail!("{at}: component '{component}': FMU '{quoted}' not found");
                }
                let real = path.canonicalize().unwrap_or_else(|_| path.clone());
                Ok((real.to_string_lossy().into_owned(), Found::File(path)))
            }
            Sources::Archive(archive) => {
                let decoded = crate::percent::decode(source).map_err(|e| {
                    anyhow!("{at}: component '{component}': source=\"{quoted}\" {e}")
                })?;
                let Some(name) = normalize(&decoded) else {
                    bail!(
                        "{at}: component '{component}': source=\"{quoted}\" leaves the archive {}",
                        archive.name().display()
                    );
                };
                if !archive.has(&name) {
                    bail!(
                        "{at}: component '{component}': FMU '{quoted}' not found in {}",
                        archive.name().display()
                    );
                }
                Ok((name.clone(), Found::Entry(name)))
            }
        }
    }

    /// What an FMU is unpacked from: its file, or its bytes read from the archive (the
    /// archive is read by one thread; the unpacking of distinct FMUs is shared out).
    fn take(&mut self, found: Found) -> Result<Packed, String> {
        match found {
            Found::File(path) => Ok(Packed::File(path)),
            Found::Entry(name) => {
                let Sources::Archive(archive) = self else {
                    return Err(format!("{name}: not an entry of an archive"));
                };
                let bytes = archive.read(&name)?;
                Ok(Packed::Bytes(Arc::new(bytes), archive.name().join(&name)))
            }
        }
    }
}

/// An FMU not yet unpacked.
enum Packed {
    File(PathBuf),
    /// Its bytes and what messages call it.
    Bytes(Arc<Vec<u8>>, PathBuf),
}

/// Each FMU unpacked (only what a run needs) and its description read, on up to one
/// thread per core: inflating the binaries is most of the time a system takes to load.
fn unpack_all(packed: &[(Packed, usize)]) -> Vec<Result<Unpacked, String>> {
    let unpack = |p: &Packed| match p {
        Packed::File(path) => Unpacked::open(path),
        Packed::Bytes(bytes, shown) => Unpacked::from_bytes(Arc::clone(bytes), shown),
    };
    let threads = std::thread::available_parallelism()
        .map_or(1, usize::from)
        .min(packed.len());
    if threads <= 1 {
        return packed.iter().map(|(p, _)| unpack(p)).collect();
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut results: Vec<Option<Result<Unpacked, String>>> = Vec::new();
    results.resize_with(packed.len(), || None);
    let done: Vec<(usize, Result<Unpacked, String>)> = std::thread::scope(|scope| {
        let work = || {
            let mut done = Vec::new();
            loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some((p, _)) = packed.get(i) else {
                    break done;
                };
                done.push((i, unpack(p)));
            }
        };
        let handles: Vec<_> = (0..threads).map(|_| scope.spawn(work)).collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    });
    for (i, r) in done {
        results[i] = Some(r);
    }
    results
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err("its unpacking failed".into())))
        .collect()
}

/// An SSD connector against its FMU's variable: it exists, and its kind and type agree.
fn check_connector(
    md: &ModelDescription,
    component: &str,
    source: &str,
    con: &ConnectorDesc,
    at: &str,
) -> Result<()> {
    let var = md.variable(&con.name).ok_or_else(|| {
        anyhow!(
            "{at}: component '{component}' has no variable '{}' (its FMU is {source})",
            con.name
        )
    })?;
    let kind_ok = match con.kind.as_str() {
        "input" => var.causality == Causality::Input,
        "output" => var.causality == Causality::Output,
        "parameter" => matches!(var.causality, Causality::Parameter | Causality::Input),
        "calculatedParameter" => var.causality == Causality::CalculatedParameter,
        _ => true,
    };
    if !kind_ok {
        bail!(
            "{at}: connector '{component}.{}' is declared {} but the FMU's variable is a {}",
            con.name,
            con.kind,
            var.causality.as_str()
        );
    }
    if let Some(t) = &con.type_name
        && t != var.type_label().as_str()
    {
        bail!(
            "{at}: connector '{component}.{}' is declared {t} but the FMU's variable is {}",
            con.name,
            var.type_label().as_str()
        );
    }
    Ok(())
}

/// A bound value given in `unit` (an ssv:Real's unit=) in the unit of the variable, through
/// the system's `ssd:Units` (SSP 1.0: value in SI = factor * value + offset), both units
/// defined there and of the same SI base units. A value in the variable's own unit, or for a
/// variable that declares none, is taken as it is.
fn in_variable_unit(
    units: &[UnitDesc],
    md: &ModelDescription,
    component: &str,
    variable: usize,
    value: &ParamValue,
    unit: &Option<String>,
) -> Result<ParamValue> {
    let var = &md.variables[variable];
    let (Some(from), Some(to), ParamValue::Real(x)) = (unit, &var.unit, value) else {
        return Ok(value.clone());
    };
    if from == to {
        return Ok(value.clone());
    }
    let what = format!("parameter '{component}.{}' = {} {from}", var.name, num(*x));
    let defined = |name: &str, whose: &str| {
        units.iter().find(|u| u.name == name).ok_or_else(|| {
            anyhow!(
                "{what}: {whose} unit '{name}' is not defined in the system's ssd:Units, so the \
                 value cannot be converted from '{from}' to '{to}'"
            )
        })
    };
    let (a, b) = (
        defined(from, "the value's")?,
        defined(to, "the variable's")?,
    );
    if a.exponents != b.exponents {
        bail!(
            "{what}: the value's unit '{from}' and the variable's unit '{to}' are of other \
             dimensions (other SI base units), so it cannot be converted"
        );
    }
    Ok(ParamValue::Real(
        (a.factor * x + a.offset - b.offset) / b.factor,
    ))
}

/// A value for the variable `variable` (an index into the FMU's ModelVariables), checked
/// without calling the FMU: the value has its type (an Enumeration item by name), is finite
/// and lies in its declared range.
pub fn binding(
    md: &ModelDescription,
    component: &str,
    variable: usize,
    value: &ParamValue,
    line: usize,
) -> Result<Binding> {
    let var = &md.variables[variable];
    let name = var.name.as_str();
    let number = match value {
        ParamValue::Real(v) => Some(*v),
        ParamValue::Integer(v) => Some(f64::from(*v)),
        _ => None,
    };
    if let Some(x) = number
        && !x.is_finite()
    {
        // The FMU would refuse it only when the run sets it.
        bail!(
            "parameter '{component}.{name}' = {}: a value must be a finite number",
            num(x)
        );
    }
    if let Some(x) = number
        && (var.min.is_some_and(|m| x < m) || var.max.is_some_and(|m| x > m))
    {
        let bound = |b: Option<f64>, none: &str| b.map_or(none.to_string(), num);
        bail!(
            "parameter '{component}.{name}' = {} is outside its declared range [{}, {}]",
            num(x),
            bound(var.min, "-inf"),
            bound(var.max, "inf")
        );
    }
    let value = match (value, var.type_label()) {
        (ParamValue::Real(v), ValueType::Real) => Value::Real(*v),
        (ParamValue::Integer(v), ValueType::Integer | ValueType::Enumeration) => Value::Integer(*v),
        (ParamValue::Boolean(v), ValueType::Boolean) => Value::Boolean(*v),
        (ParamValue::String(v), ValueType::String) => Value::String(v.clone()),
        (ParamValue::String(item) | ParamValue::Enumeration(item), ValueType::Enumeration) => {
            match md.enumeration_value(var, item) {
                Some(v) => Value::Integer(v),
                None => bail!(
                    "parameter '{component}.{name}': '{item}' is no item of its Enumeration type {}",
                    var.declared_type.as_deref().unwrap_or("(undeclared)")
                ),
            }
        }
        // SSP 1.0 gives an Enumeration value no number: only an Enumeration takes it.
        (ParamValue::Enumeration(item), t) => bail!(
            "parameter '{component}.{name}' is {}, but the binding gives the Enumeration item \
             \"{item}\" (ssv:Enumeration), which has no value as {}: bind an ssv:{} value",
            with_article(t.as_str()),
            with_article(t.as_str()),
            t.as_str()
        ),
        (v, t) => {
            let (given, text) = match v {
                ParamValue::Real(x) => ("Real", num(*x)),
                ParamValue::Integer(x) => ("Integer", x.to_string()),
                ParamValue::Boolean(x) => ("Boolean", x.to_string()),
                ParamValue::String(x) => ("String", format!("{x:?}")),
                ParamValue::Enumeration(x) => ("Enumeration", format!("{x:?}")),
            };
            bail!(
                "parameter '{component}.{name}' is {}, but the binding gives {} {text}",
                with_article(t.as_str()),
                with_article(given)
            )
        }
    };
    Ok(Binding {
        variable,
        name: var.name.clone(),
        value,
        line,
    })
}

/// "a word" or "an word", for messages.
pub fn with_article(word: &str) -> String {
    let article = if word.starts_with(['a', 'e', 'i', 'o', 'u', 'A', 'E', 'I', 'O', 'U']) {
        "an"
    } else {
        "a"
    };
    format!("{article} {word}")
}

/// The interface component `c` runs through, by SSP's `implementation` (SSP 1.0 section
/// 5.3.2): `CoSimulation` or `ModelExchange` where the FMU declares it, and `any` (the
/// default) co-simulation where the FMU has it, else model exchange; and whether `any`
/// chose between two.
fn interface(md: &ModelDescription, c: &ComponentDesc, at: &str) -> Result<(Interface, bool)> {
    let has = |i: Interface| i.model_identifier(md).is_some();
    let wanted = match c.implementation.as_deref() {
        None | Some("any") => None,
        Some("CoSimulation") => Some(Interface::CoSimulation),
        Some("ModelExchange") => Some(Interface::ModelExchange),
        Some(other) => bail!(
            "{at}: component '{}': implementation=\"{}\" is not one of any, CoSimulation, \
             ModelExchange",
            c.name,
            crate::quote::clip(other)
        ),
    };
    match wanted {
        Some(i) if has(i) => Ok((i, false)),
        Some(i) => bail!(
            "{at}: component '{}': implementation=\"{}\", but its FMU {} declares no <{}>",
            c.name,
            i.name(),
            md.model_name,
            i.name()
        ),
        None if has(Interface::CoSimulation) => {
            Ok((Interface::CoSimulation, has(Interface::ModelExchange)))
        }
        None => Ok((Interface::ModelExchange, false)),
    }
}
