//! The evaluation order of a communication point: connected variables (by their index in
//! the FMU's ModelVariables, which is unique over all types) ordered by the
//! FMUs' declared feedthrough (a cycle is an algebraic loop), batched into one Get and one
//! Set per component where feedthrough allows, and the Gets that recorded variables ride on.

use std::collections::{HashMap, HashSet};

use anyhow::{Result, bail};

use super::{Action, Component, Simulation};
use crate::importer::description::VarType;

impl Simulation {
    /// The first Get of `component` in the plan after which no Set of `component` changes
    /// an input that `vr` depends on (every input, unless it is an output with declared
    /// dependencies), so the value read there is the one at the end of the evaluation.
    pub(super) fn settled_get<'p>(
        plan: &'p mut [Action],
        of: &Component,
        component: usize,
        vr: u32,
    ) -> Option<&'p mut Action> {
        let md = &of.fmu.description;
        let index = vr as usize;
        let depends_on = |input: u32| {
            let input = input as usize;
            md.variables
                .get(input)
                .is_none_or(|v| v.causality != "input" || md.depends_on(index, input))
        };
        let relevant_set = |a: &Action| match a {
            Action::Set {
                component: u, vrs, ..
            } => *u == component && vrs.iter().any(|&v| depends_on(v)),
            _ => false,
        };
        let last_relevant_set = plan.iter().rposition(relevant_set);
        let first = last_relevant_set.map_or(0, |i| i + 1);
        plan[first..]
            .iter_mut()
            .find(|a| matches!(a, Action::Get { component: u, .. } if *u == component))
    }

    /// Orders the connected variables by feedthrough; batches consecutive calls per component.
    pub(super) fn plan(
        components: &[Component],
        source_of: &HashMap<(usize, u32), (usize, u32)>,
        outputs: &[(usize, u32)],
    ) -> Result<Vec<Action>> {
        #[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
        enum Node {
            Out(usize, u32),
            In(usize, u32),
        }
        let mut edges: HashMap<Node, Vec<Node>> = HashMap::new();
        let mut indegree: HashMap<Node, usize> = HashMap::new();
        let mut nodes: Vec<Node> = outputs.iter().map(|&(u, v)| Node::Out(u, v)).collect();
        let mut inputs: Vec<&(usize, u32)> = source_of.keys().collect();
        inputs.sort();
        nodes.extend(inputs.iter().map(|&&(u, v)| Node::In(u, v)));
        for n in &nodes {
            indegree.entry(*n).or_insert(0);
        }
        let mut add = |a: Node, b: Node, indegree: &mut HashMap<Node, usize>| {
            edges.entry(a).or_default().push(b);
            *indegree.entry(b).or_insert(0) += 1;
        };
        for (&to, &from) in source_of {
            add(
                Node::Out(from.0, from.1),
                Node::In(to.0, to.1),
                &mut indegree,
            );
        }
        for &(u, out_vr) in outputs {
            let md = &components[u].fmu.description;
            let out_index = out_vr as usize;
            if md.variables[out_index].causality != "output" {
                continue;
            }
            for i in (0..md.variables.len()).filter(|&i| md.variables[i].causality == "input") {
                if md.depends_on(out_index, i) && source_of.contains_key(&(u, i as u32)) {
                    add(Node::In(u, i as u32), Node::Out(u, out_vr), &mut indegree);
                }
            }
        }
        // A topological order that makes few FMI calls: outputs are read as soon as they
        // are ready (one Get per component), and a component's inputs are set once all of them are
        // ready (one Set per component) unless feedthrough forces a partial set.
        let component_of = |n: &Node| match *n {
            Node::Out(u, _) | Node::In(u, _) => u,
        };
        let mut ready: Vec<Node> = nodes.iter().filter(|n| indegree[n] == 0).copied().collect();
        let mut order = Vec::new();
        while !ready.is_empty() {
            let pick: Vec<Node> =
                if let Some(out) = ready.iter().find(|n| matches!(n, Node::Out(..))) {
                    let u = component_of(out);
                    ready
                        .iter()
                        .filter(|n| matches!(n, Node::Out(..)) && component_of(n) == u)
                        .copied()
                        .collect()
                } else {
                    // Every input of `u` is ready or set already: none still waits.
                    let complete = |u: usize| {
                        nodes
                            .iter()
                            .filter(|n| matches!(n, Node::In(..)) && component_of(n) == u)
                            .all(|n| indegree[n] == 0)
                    };
                    let u = ready
                        .iter()
                        .map(component_of)
                        .find(|&u| complete(u))
                        .unwrap_or_else(|| component_of(&ready[0]));
                    ready
                        .iter()
                        .filter(|n| component_of(n) == u)
                        .copied()
                        .collect()
                };
            ready.retain(|n| !pick.contains(n));
            for n in pick {
                order.push(n);
                for m in edges.get(&n).into_iter().flatten() {
                    let d = indegree.get_mut(m).unwrap();
                    *d -= 1;
                    if *d == 0 {
                        ready.push(*m);
                    }
                }
            }
        }
        if order.len() < nodes.len() {
            let done: HashSet<Node> = order.iter().copied().collect();
            let name = |n: &Node| match *n {
                Node::Out(u, vr) | Node::In(u, vr) => {
                    let v = components[u]
                        .fmu
                        .description
                        .variables
                        .get(vr as usize)
                        .map(|v| v.name.as_str())
                        .unwrap_or("?");
                    format!("{}.{v}", components[u].name)
                }
            };
            let stuck: Vec<String> = nodes
                .iter()
                .filter(|n| !done.contains(n))
                .map(name)
                .collect();
            bail!(
                "algebraic loop: these variables depend on each other without delay: {}",
                stuck.join(", ")
            );
        }
        let mut plan: Vec<Action> = Vec::new();
        for n in order {
            match (n, plan.last_mut()) {
                (Node::Out(u, vr), Some(Action::Get { component, vrs, .. })) if *component == u => {
                    vrs.push(vr)
                }
                (Node::In(u, vr), Some(Action::Set { component, vrs, .. })) if *component == u => {
                    vrs.push(vr)
                }
                (Node::Out(u, vr), _) => plan.push(Action::Get {
                    kind: VarType::Real,
                    component: u,
                    vrs: vec![vr],
                    slots: vec![],
                }),
                (Node::In(u, vr), _) => plan.push(Action::Set {
                    kind: VarType::Real,
                    component: u,
                    vrs: vec![vr],
                    slots: vec![],
                    last: vec![],
                    scale: None,
                }),
            }
        }
        Ok(plan)
    }
}
