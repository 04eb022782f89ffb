//! Building a simulation from a system description, in stages: load each source once and
//! bind the parameters, wire the connections, plan the evaluation, choose what is recorded,
//! then the times.

use super::*;

/// The components, instantiated and bound ([`Simulation::load_stage`]).
type Loaded = Vec<Component>;

/// The wiring of the connections ([`Simulation::connect_stage`]). Nodes are (component,
/// index of the variable in its FMU's ModelVariables): value references are unique only
/// within a type.
struct Wiring {
    /// The output that drives each connected input.
    source_of: HashMap<(usize, u32), (usize, u32)>,
    /// The end of each connection whose value is not the start's: end = factor * start +
    /// offset (an ssc:LinearTransformation, or a conversion between units).
    scale_of: HashMap<(usize, u32), (f64, f64)>,
    map_of: MapOf,
    /// The connected outputs, in the order of the connections.
    outputs: Vec<(usize, u32)>,
    unconnected: Vec<String>,
    connected_inputs: Vec<String>,
}

/// The evaluation plan on variable indices, with its value slots ([`Simulation::plan_stage`]).
struct Planned {
    plan: Vec<Action>,
    slot_of: HashMap<(usize, u32), usize>,
    /// The slots in use so far: the connected outputs, then the delayed copies.
    slot_count: usize,
    delayed_names: Vec<String>,
    seed_gets: Vec<RecordGet>,
    delay_copies: Vec<(usize, usize)>,
    loops: Option<LoopSolver>,
}

/// What is recorded and how it is read ([`Simulation::record_stage`]).
struct Recorded {
    record_slots: Vec<usize>,
    record_gets: Vec<RecordGet>,
    record_names: Vec<String>,
    /// The recorded Strings: their text slots and names.
    text_slots: Vec<usize>,
    text_names: Vec<String>,
    /// Every slot of the run, the recorded ones included.
    slot_count: usize,
}

/// The times of the run ([`Simulation::time_stage`]).
struct Times {
    step: f64,
    full_steps: u64,
    last_step: Option<f64>,
    start_time: f64,
    stop_time: f64,
}

impl Simulation {
    pub(super) fn build(desc: SystemDesc, base: &Path, options: Options) -> Result<Simulation> {
        let components = Self::load_stage(&desc, base)?;
        let wiring = Self::connect_stage(&desc, &components, options.strict)?;
        let mut planned = Self::plan_stage(
            &components,
            &wiring,
            options.delay_loops,
            options.iterate_loops,
        )?;
        let recorded = Self::record_stage(&components, &mut planned, options.record.as_ref())?;
        // From variable indices to batches of value references of one type each.
        let plan: Vec<Action> = std::mem::take(&mut planned.plan)
            .into_iter()
            .flat_map(|a| typed(&components, a, &wiring.map_of))
            .collect();
        let times = Self::time_stage(&desc, &options, &components)?;
        let width = recorded.record_slots.len() + 1;
        Ok(Simulation {
            slots: vec![0.0; recorded.slot_count],
            texts: vec![String::new(); recorded.slot_count],
            batch: vec![0.0; recorded.slot_count + wiring.source_of.len()],
            desc,
            components,
            plan,
            record_slots: recorded.record_slots,
            record_gets: recorded.record_gets,
            record_names: recorded.record_names,
            text_row: Vec::with_capacity(recorded.text_names.len()),
            text_names: recorded.text_names,
            record_text_slots: recorded.text_slots,
            unconnected: wiring.unconnected,
            connected_inputs: wiring.connected_inputs,
            delayed: planned.delayed_names,
            seed_gets: planned.seed_gets,
            delay_copies: planned.delay_copies,
            iterated: planned
                .loops
                .as_ref()
                .map(|l| l.names.clone())
                .unwrap_or_default(),
            loops: planned.loops,
            stopped: None,
            row: Vec::with_capacity(width),
            step: times.step,
            full_steps: times.full_steps,
            last_step: times.last_step,
            start_time: times.start_time,
            stop_time: times.stop_time,
            options,
            _unpacked: None,
            _polling: Polling::new(),
        })
    }

    /// Load: each component's FMU opened (once per source unless it can be instantiated
    /// only once per process), its connectors checked, instantiated and its parameters bound.
    fn load_stage(desc: &SystemDesc, base: &Path) -> Result<Loaded> {
        let at = |line: usize| format!("{}:{line}", desc.file.display());
        let mut components = Vec::new();
        let mut loaded: HashMap<PathBuf, Rc<Fmu>> = HashMap::new();
        for c in &desc.components {
            if components.iter().any(|u: &Component| u.name == c.name) {
                bail!("{}: component name '{}' is used twice", at(c.line), c.name);
            }
            let source: PathBuf = base.join(
                crate::percent::decode(&c.source)
                    .map_err(|e| anyhow!("{}: source=\"{}\" {e}", at(c.line), c.source))?,
            );
            if !source.is_file() {
                bail!(
                    "{}: component '{}': FMU '{}' not found",
                    at(c.line),
                    c.name,
                    c.source
                );
            }
            let fmu = match loaded.get(&source) {
                Some(fmu) if !fmu.description.can_be_instantiated_only_once_per_process => {
                    Rc::clone(fmu)
                }
                _ => {
                    let fmu = Rc::new(
                        Fmu::open(&source)
                            .map_err(|e| anyhow!("{}: component '{}': {e}", at(c.line), c.name))?,
                    );
                    loaded.insert(source.clone(), Rc::clone(&fmu));
                    interrupt::check()?;
                    fmu
                }
            };
            for con in &c.connectors {
                let var = fmu.description.variable(&con.name).ok_or_else(|| {
                    anyhow!(
                        "{}: component '{}' has no variable '{}' (its FMU is {})",
                        at(con.line),
                        c.name,
                        con.name,
                        c.source
                    )
                })?;
                let kind_ok = match con.kind.as_str() {
                    "input" | "output" => var.causality == con.kind.as_str(),
                    "parameter" => matches!(var.causality.as_str(), "parameter" | "input"),
                    "calculatedParameter" => var.causality == "calculatedParameter",
                    _ => true,
                };
                if !kind_ok {
                    bail!(
                        "{}: connector '{}.{}' is declared {} but the FMU's variable is a {}",
                        at(con.line),
                        c.name,
                        con.name,
                        con.kind,
                        var.causality.as_str()
                    );
                }
                if let Some(t) = &con.type_name
                    && t != var.type_label()
                {
                    bail!(
                        "{}: connector '{}.{}' is declared {t} but the FMU's variable is {}",
                        at(con.line),
                        c.name,
                        con.name,
                        var.type_label()
                    );
                }
            }
            let mut instance = instantiate(&fmu, &c.name)
                .map_err(|e| anyhow!("{}: component '{}': {e:#}", at(c.line), c.name))?;
            // The FMU's own hint of its period; the master reads no parameter for it.
            let period = fmu
                .description
                .default_experiment
                .step_size
                .unwrap_or(f64::NAN);
            for (name, value, line) in &c.parameters {
                bind_value(&mut instance, &fmu, &c.name, name, value)
                    .map_err(|e| anyhow!("{}: {e}", at(*line)))?;
            }
            components.push(Component {
                name: c.name.clone(),
                fmu,
                instance,
                period,
            });
        }

        Ok(components)
    }

    /// Connect: each connection's ends checked and typed, its scale or mapping, and the
    /// inputs left unconnected.
    fn connect_stage(desc: &SystemDesc, components: &[Component], strict: bool) -> Result<Wiring> {
        let at = |line: usize| format!("{}:{line}", desc.file.display());
        let mut source_of: HashMap<(usize, u32), (usize, u32)> = HashMap::new();
        let mut scale_of: HashMap<(usize, u32), (f64, f64)> = HashMap::new();
        let mut map_of: MapOf = HashMap::new();
        let mut outputs: Vec<(usize, u32)> = Vec::new();
        for con in &desc.connections {
            let find = |element: &str, connector: &str, want: &str| -> Result<(usize, u32)> {
                let u = component_index(components, element).ok_or_else(|| {
                    anyhow!(
                        "{}: connection names unknown component '{element}'",
                        at(con.line)
                    )
                })?;
                let var = components[u]
                    .fmu
                    .description
                    .variable(connector)
                    .ok_or_else(|| {
                        anyhow!(
                            "{}: component '{element}' has no connector '{connector}'",
                            at(con.line)
                        )
                    })?;
                if var.causality != want {
                    let end = if want == "output" { "start" } else { "end" };
                    bail!(
                        "{}: a connection must {end} at an {want}, but '{element}.{connector}' is {}",
                        at(con.line),
                        with_article(var.causality.as_str())
                    );
                }
                let index = components[u]
                    .fmu
                    .description
                    .variables
                    .iter()
                    .position(|v| std::ptr::eq(v, var))
                    .unwrap();
                Ok((u, index as u32))
            };
            let from = find(&con.start_element, &con.start_connector, "output")?;
            let to = find(&con.end_element, &con.end_connector, "input")?;
            let var_of =
                |(u, i): (usize, u32)| &components[u].fmu.description.variables[i as usize];
            let (a, b) = (var_of(from), var_of(to));
            if a.type_label() != b.type_label() {
                bail!(
                    "{}: '{}.{}' is {} but '{}.{}' is {}: a connection joins variables of one type",
                    at(con.line),
                    con.start_element,
                    con.start_connector,
                    with_article(a.type_label()),
                    con.end_element,
                    con.end_connector,
                    with_article(b.type_label())
                );
            }
            if let Some(m) = &con.mapping {
                let entries = Self::mapping(desc, components, con, m, a, b)?;
                map_of.insert(to, entries);
            }
            let scale = if a.type_name == VarType::Real {
                Self::conversion(desc, components, con)?
            } else if con.transformation.is_some() {
                bail!(
                    "{}: an ssc:LinearTransformation applies to Real connections; '{}.{}' is {}",
                    at(con.line),
                    con.start_element,
                    con.start_connector,
                    with_article(a.type_label())
                );
            } else {
                (1.0, 0.0)
            };
            if scale != (1.0, 0.0) {
                scale_of.insert(to, scale);
            }
            if source_of.insert(to, from).is_some() {
                bail!(
                    "{}: input '{}.{}' is connected twice",
                    at(con.line),
                    con.end_element,
                    con.end_connector
                );
            }
            if !outputs.contains(&from) {
                outputs.push(from);
            }
        }
        // Inputs neither connected nor given a value keep their start values.
        let mut unconnected = Vec::new();
        for (u, c) in components.iter().zip(&desc.components) {
            let ui = component_index(components, &u.name).unwrap();
            for (i, v) in u
                .fmu
                .description
                .variables
                .iter()
                .enumerate()
                .filter(|(_, v)| v.causality == "input")
            {
                let bound = c.parameters.iter().any(|(n, _, _)| *n == v.name);
                if !bound && !source_of.contains_key(&(ui, i as u32)) {
                    unconnected.push(format!("{}.{}", u.name, v.name));
                }
            }
        }
        let mut connected_inputs: Vec<String> = source_of
            .keys()
            .map(|&(u, i)| {
                let c = &components[u];
                format!(
                    "{}.{}",
                    c.name, c.fmu.description.variables[i as usize].name
                )
            })
            .collect();
        connected_inputs.sort();
        if strict && !unconnected.is_empty() {
            bail!(
                "{}: unconnected input(s) {} (--strict): connect them or bind a value in the \
                 component's ParameterBindings",
                desc.file.display(),
                unconnected.join(", ")
            );
        }
        Ok(Wiring {
            source_of,
            scale_of,
            map_of,
            outputs,
            unconnected,
            connected_inputs,
        })
    }

    /// Plan: the evaluation order by feedthrough, its value slots, and the delayed
    /// connections of broken loops with their initial reads.
    fn plan_stage(
        components: &[Component],
        wiring: &Wiring,
        delay_loops: bool,
        iterate: Option<Iterate>,
    ) -> Result<Planned> {
        let Wiring {
            source_of,
            scale_of,
            outputs,
            ..
        } = wiring;
        let (plan, cut) = Self::plan(
            components,
            source_of,
            outputs,
            delay_loops || iterate.is_some(),
        )?;
        // Iterated loops keep their connections on the live slots (see iterate.rs).
        let delayed = if iterate.is_some() {
            Vec::new()
        } else {
            cut.clone()
        };
        let slot_of: HashMap<(usize, u32), usize> =
            outputs.iter().enumerate().map(|(i, o)| (*o, i)).collect();
        // A delayed connection reads a slot of its own, a copy of its output's slot taken
        // at the end of each evaluation.
        let mut delayed_outputs: Vec<(usize, u32)> = Vec::new();
        for (from, _) in &delayed {
            if !delayed_outputs.contains(from) {
                delayed_outputs.push(*from);
            }
        }
        let delayed_slot: HashMap<(usize, u32), usize> = delayed_outputs
            .iter()
            .enumerate()
            .map(|(i, o)| (*o, outputs.len() + i))
            .collect();
        let delayed_inputs: HashSet<(usize, u32)> = delayed.iter().map(|(_, to)| *to).collect();
        let delay_copies: Vec<(usize, usize)> = delayed_outputs
            .iter()
            .map(|o| (slot_of[o], delayed_slot[o]))
            .collect();
        let plan: Vec<Action> = plan
            .into_iter()
            .map(|a| match a {
                Action::Get {
                    kind,
                    component,
                    vrs,
                    ..
                } => {
                    let slots = vrs.iter().map(|vr| slot_of[&(component, *vr)]).collect();
                    Action::Get {
                        kind,
                        component,
                        vrs,
                        slots,
                    }
                }
                Action::Set {
                    kind,
                    component,
                    vrs,
                    ..
                } => {
                    let slots = vrs
                        .iter()
                        .map(|vr| {
                            let from = source_of[&(component, *vr)];
                            if delayed_inputs.contains(&(component, *vr)) {
                                delayed_slot[&from]
                            } else {
                                slot_of[&from]
                            }
                        })
                        .collect();
                    let last = vec![f64::NAN; vrs.len()];
                    let scale: Vec<(f64, f64)> = vrs
                        .iter()
                        .map(|vr| {
                            scale_of
                                .get(&(component, *vr))
                                .copied()
                                .unwrap_or((1.0, 0.0))
                        })
                        .collect();
                    let scale = scale.iter().any(|s| *s != (1.0, 0.0)).then_some(scale);
                    Action::Set {
                        kind,
                        component,
                        vrs,
                        slots,
                        last,
                        scale,
                        maps: Vec::new(),
                        last_text: Vec::new(),
                    }
                }
            })
            .collect();

        // The outputs of delayed connections are read once in Initialization Mode, so their
        // inputs start from the FMUs' initial outputs.
        let mut delayed_names = Vec::new();
        let mut seed_gets: Vec<RecordGet> = Vec::new();
        for &(u, index) in &delayed_outputs {
            let var = &components[u].fmu.description.variables[index as usize];
            delayed_names.push(format!("{}.{}", components[u].name, var.name));
            let slot = delayed_slot[&(u, index)];
            for (kind, vrs, slots, _) in by_type(&components[u], &[index], &[slot]) {
                seed_gets.push((u, kind, vrs, slots));
            }
        }
        // The outputs of iterated loops are read once in Initialization Mode too: the first
        // pass starts from the FMUs' initial outputs.
        let loops = match iterate {
            // Without loops there is nothing to iterate: one pass, as without the option.
            Some(settings) if !cut.is_empty() => {
                let mut from: Vec<(usize, u32)> = cut.iter().map(|(f, _)| *f).collect();
                from.sort();
                from.dedup();
                for (u, index) in from {
                    let slot = slot_of[&(u, index)];
                    for (kind, vrs, slots, _) in by_type(&components[u], &[index], &[slot]) {
                        seed_gets.push((u, kind, vrs, slots));
                    }
                }
                Some(LoopSolver::new(settings, components, &cut, &slot_of)?)
            }
            _ => None,
        };
        Ok(Planned {
            loops,
            plan,
            slot_of,
            slot_count: outputs.len() + delayed_outputs.len(),
            delayed_names,
            seed_gets,
            delay_copies,
        })
    }

    /// Record: the recorded variables (`--record`, else every output), each read by a Get
    /// of the plan where one settles it, else by a Get of its own before the row is taken.
    fn record_stage(
        components: &[Component],
        planned: &mut Planned,
        record_option: Option<&Vec<String>>,
    ) -> Result<Recorded> {
        let mut record = Vec::new();
        let mut names = Vec::new();
        match record_option {
            Some(wanted) => {
                for full in wanted {
                    // The longest component name before a dot: components of nested systems
                    // have dotted names, and so may variables.
                    let (c, _) = full
                        .split_once('.')
                        .ok_or_else(|| anyhow!("record '{full}': write component.variable"))?;
                    let (u, v) = reset::split_name(components, full)
                        .ok_or_else(|| anyhow!("record '{full}': no component '{c}'"))?;
                    let c = components[u].name.as_str();
                    let md = &components[u].fmu.description;
                    let index = md
                        .variables
                        .iter()
                        .position(|x| x.name == v)
                        .ok_or_else(|| {
                            anyhow!("record '{full}': component '{c}' has no variable '{v}'")
                        })?;
                    record.push((u, index as u32));
                    names.push(full.clone());
                }
            }
            None => {
                for (u, component) in components.iter().enumerate() {
                    for (i, v) in component
                        .fmu
                        .description
                        .variables
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| v.causality == "output")
                    {
                        record.push((u, i as u32));
                        names.push(format!("{}.{}", component.name, v.name));
                    }
                }
            }
        }
        // A recorded variable rides on a Get of the plan where one reads its component after
        // every input it depends on is set: no FMI call of its own at each point.
        let mut slot_count = planned.slot_count;
        let mut record_slots = Vec::with_capacity(record.len());
        let mut record_names = Vec::with_capacity(record.len());
        // Strings are columns of their own after the numbers.
        let (mut text_slots, mut text_names) = (Vec::new(), Vec::new());
        let mut record_gets: Vec<(usize, Vec<u32>, Vec<usize>)> = Vec::new();
        for ((u, vr), name) in record.into_iter().zip(names) {
            let is_text =
                components[u].fmu.description.variables[vr as usize].type_name == VarType::String;
            let (to_slots, to_names) = if is_text {
                (&mut text_slots, &mut text_names)
            } else {
                (&mut record_slots, &mut record_names)
            };
            to_names.push(name);
            if let Some(&s) = planned.slot_of.get(&(u, vr)) {
                to_slots.push(s);
                continue;
            }
            let s = slot_count;
            slot_count += 1;
            to_slots.push(s);
            match Self::settled_get(&mut planned.plan, &components[u], u, vr) {
                Some(Action::Get { vrs, slots, .. }) => {
                    vrs.push(vr);
                    slots.push(s);
                }
                _ => match record_gets.last_mut() {
                    Some((last, vrs, slots)) if *last == u => {
                        vrs.push(vr);
                        slots.push(s);
                    }
                    _ => record_gets.push((u, vec![vr], vec![s])),
                },
            }
        }
        let record_gets: Vec<RecordGet> = record_gets
            .into_iter()
            .flat_map(|(u, indices, slots)| {
                by_type(&components[u], &indices, &slots)
                    .into_iter()
                    .map(move |(kind, vrs, slots, _)| (u, kind, vrs, slots))
            })
            .collect();
        Ok(Recorded {
            record_slots,
            record_gets,
            record_names,
            text_slots,
            text_names,
            slot_count,
        })
    }

    /// Time: the step (`--step`, the system's annotation, else the components' common
    /// step), the start and stop checked, and the steps of the run.
    fn time_stage(desc: &SystemDesc, options: &Options, components: &[Component]) -> Result<Times> {
        let periods: Vec<f64> = components.iter().map(|u| u.period).collect();
        // The step and where it came from, for the errors.
        let (step, step_is) = if let Some(h) = options.step {
            (h, format!("--step {}", num(h)))
        } else if let Some(h) = desc.step_size {
            let at = format!("{}:{}", desc.file.display(), desc.step_line);
            (h, format!("{at}: {} {}", desc.step_from, num(h)))
        } else if let Some(h) = common_step(&periods) {
            (
                h,
                format!(
                    "the components' common step {} s (from their DefaultExperiment stepSize)",
                    num(h)
                ),
            )
        } else {
            bail!(
                "no communication step: give --step, a step annotation in the system file, or \
                 FMUs with a DefaultExperiment stepSize"
            );
        };
        let (start_time, stop_time) = Self::check_times(desc, options, step, &step_is)?;
        let (full_steps, last_step) =
            Self::last_step(components, start_time, stop_time, step, &step_is)?;
        Ok(Times {
            step,
            full_steps,
            last_step,
            start_time,
            stop_time,
        })
    }
}

/// An instance of `fmu` named `name`, with its warnings logged where the FMU has the
/// category for them: what loading does, and a reset whose fmi2Reset failed.
pub(super) fn instantiate(fmu: &Fmu, name: &str) -> Result<Slave> {
    let mut instance = fmu.instantiate(name, false).map_err(|e| anyhow!(e))?;
    if fmu
        .description
        .log_categories
        .iter()
        .any(|n| n == "logStatusWarning")
    {
        instance.set_debug_logging(true, &["logStatusWarning"])?;
    }
    Ok(instance)
}

/// Sets one parameter or start value of an instantiated component, checked against its
/// FMU's description: the variable exists, the value has its type (an Enumeration item by
/// name) and lies in its declared range. The bind stage of [`Simulation::build`], and of
/// every [`Simulation::reset`].
pub(super) fn bind_value(
    instance: &mut Slave,
    fmu: &Fmu,
    component: &str,
    name: &str,
    value: &ParamValue,
) -> Result<()> {
    let var = check_value(fmu, component, name, value)?;
    let vr = [var.value_reference];
    let result = match (value, var.type_label()) {
        (ParamValue::Real(v), "Real") => instance.set_real(&vr, &[*v]),
        (ParamValue::Integer(v), "Integer" | "Enumeration") => instance.set_integer(&vr, &[*v]),
        (ParamValue::Boolean(v), "Boolean") => instance.set_boolean(&vr, &[*v]),
        (ParamValue::String(item), "Enumeration") => {
            // check_value found the item.
            let v = fmu
                .description
                .enumeration_value(var, item)
                .unwrap_or_default();
            instance.set_integer(&vr, &[v])
        }
        (ParamValue::String(v), "String") => instance.set_string(&vr, &[v.as_str()]),
        _ => unreachable!("check_value refuses a value of another type"),
    };
    result.map_err(|e| anyhow!("parameter '{component}.{name}': {e}"))?;
    Ok(())
}

/// Whether `value` can be given to the variable `name` of `fmu` (see [`bind_value`]),
/// without calling the FMU; the variable when it can.
pub(super) fn check_value<'f>(
    fmu: &'f Fmu,
    component: &str,
    name: &str,
    value: &ParamValue,
) -> Result<&'f crate::importer::description::ScalarVariable> {
    let var = fmu
        .description
        .variable(name)
        .ok_or_else(|| anyhow!("component '{component}' has no parameter '{name}'"))?;
    let number = match value {
        ParamValue::Real(v) => Some(*v),
        ParamValue::Integer(v) => Some(f64::from(*v)),
        _ => None,
    };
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
    match (value, var.type_label()) {
        (ParamValue::Real(_), "Real")
        | (ParamValue::Integer(_), "Integer" | "Enumeration")
        | (ParamValue::Boolean(_), "Boolean")
        | (ParamValue::String(_), "String") => Ok(var),
        (ParamValue::String(item), "Enumeration") => {
            if fmu.description.enumeration_value(var, item).is_none() {
                bail!(
                    "parameter '{component}.{name}': '{item}' is no item of its Enumeration type {}",
                    var.declared_type.as_deref().unwrap_or("(undeclared)")
                );
            }
            Ok(var)
        }
        (v, t) => {
            let (given, text) = match v {
                ParamValue::Real(x) => ("Real", num(*x)),
                ParamValue::Integer(x) => ("Integer", x.to_string()),
                ParamValue::Boolean(x) => ("Boolean", x.to_string()),
                ParamValue::String(x) => ("String", format!("{x:?}")),
            };
            bail!(
                "parameter '{component}.{name}' is {}, but the binding gives {} {text}",
                with_article(t),
                with_article(given)
            )
        }
    }
}
