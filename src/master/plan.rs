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
    /// With `delay`, an algebraic loop is broken: every connection inside it takes the
    /// value of the previous communication point; those connections (output, input) are
    /// returned beside the plan.
    pub(super) fn plan(
        components: &[Component],
        source_of: &HashMap<(usize, u32), (usize, u32)>,
        outputs: &[(usize, u32)],
        delay: bool,
    ) -> Result<(Vec<Action>, Delayed)> {
        let mut edges: HashMap<Node, Vec<Node>> = HashMap::new();
        let mut nodes: Vec<Node> = outputs.iter().map(|&(u, v)| Node::Out(u, v)).collect();
        let mut inputs: Vec<&(usize, u32)> = source_of.keys().collect();
        inputs.sort();
        nodes.extend(inputs.iter().map(|&&(u, v)| Node::In(u, v)));
        let mut add = |a: Node, b: Node| edges.entry(a).or_default().push(b);
        for (&to, &from) in source_of {
            add(Node::Out(from.0, from.1), Node::In(to.0, to.1));
        }
        for &(u, out_vr) in outputs {
            let md = &components[u].fmu.description;
            let out_index = out_vr as usize;
            if md.variables[out_index].causality != "output" {
                continue;
            }
            for i in (0..md.variables.len()).filter(|&i| md.variables[i].causality == "input") {
                if md.depends_on(out_index, i) && source_of.contains_key(&(u, i as u32)) {
                    add(Node::In(u, i as u32), Node::Out(u, out_vr));
                }
            }
        }
        // A topological order that makes few FMI calls: outputs are read as soon as they
        // are ready (one Get per component), and a component's inputs are set once all of them are
        // ready (one Set per component) unless feedthrough forces a partial set.
        let component_of = |n: &Node| match *n {
            Node::Out(u, _) | Node::In(u, _) => u,
        };
        let order_of = |edges: &HashMap<Node, Vec<Node>>| {
            let mut indegree: HashMap<Node, usize> = nodes.iter().map(|n| (*n, 0)).collect();
            for m in edges.values().flatten() {
                *indegree.get_mut(m).unwrap() += 1;
            }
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
            order
        };
        let mut order = order_of(&edges);
        let mut delayed = Vec::new();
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
            // The loops: strongly connected groups of the nodes left over; nodes only
            // downstream of a loop are not on it.
            let left: Vec<Node> = nodes
                .iter()
                .filter(|n| !done.contains(n))
                .copied()
                .collect();
            let groups = strongly_connected(&left, &edges);
            if !delay {
                let on_loops: Vec<String> = groups
                    .iter()
                    .map(|g| g.iter().map(name).collect::<Vec<_>>().join(", "))
                    .collect();
                bail!(
                    "algebraic loop: these variables depend on each other without delay: {} \
                     (--loops delay breaks each loop with one communication step of delay; \
                     --loops iterate solves it by fixed-point iteration when its FMUs can get \
                     and set their state)",
                    on_loops.join("; and ")
                );
            }
            // Every connection inside a loop takes the value of the previous point.
            for g in &groups {
                let members: HashSet<Node> = g.iter().copied().collect();
                for (from, tos) in edges.iter_mut() {
                    if let Node::Out(u, vr) = *from
                        && members.contains(from)
                    {
                        tos.retain(|t| match *t {
                            Node::In(v, input) if members.contains(t) => {
                                delayed.push(((u, vr), (v, input)));
                                false
                            }
                            _ => true,
                        });
                    }
                }
            }
            delayed.sort();
            order = order_of(&edges);
            debug_assert_eq!(order.len(), nodes.len());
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
                    maps: vec![],
                    last_text: vec![],
                }),
            }
        }
        Ok((plan, delayed))
    }
}

/// Connections (output, input) that take the previous point's value.
pub(super) type Delayed = Vec<((usize, u32), (usize, u32))>;

#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
enum Node {
    Out(usize, u32),
    In(usize, u32),
}

/// The strongly connected groups of more than one node among `nodes` (Tarjan's algorithm,
/// iterative), each in the order of `nodes`.
fn strongly_connected(nodes: &[Node], edges: &HashMap<Node, Vec<Node>>) -> Vec<Vec<Node>> {
    let inside: HashSet<Node> = nodes.iter().copied().collect();
    let mut index: HashMap<Node, usize> = HashMap::new();
    let mut low: HashMap<Node, usize> = HashMap::new();
    let mut stack: Vec<Node> = Vec::new();
    let mut on_stack: HashSet<Node> = HashSet::new();
    let mut groups = Vec::new();
    let next = |n: &Node| -> Vec<Node> {
        edges
            .get(n)
            .into_iter()
            .flatten()
            .filter(|m| inside.contains(m))
            .copied()
            .collect()
    };
    for &root in nodes {
        if index.contains_key(&root) {
            continue;
        }
        // (node, its successors, the next successor to visit)
        let mut work: Vec<(Node, Vec<Node>, usize)> = vec![(root, next(&root), 0)];
        let i = index.len();
        index.insert(root, i);
        low.insert(root, i);
        stack.push(root);
        on_stack.insert(root);
        while let Some((n, succ, k)) = work.last_mut() {
            let n = *n;
            if *k < succ.len() {
                let m = succ[*k];
                *k += 1;
                if !index.contains_key(&m) {
                    let i = index.len();
                    index.insert(m, i);
                    low.insert(m, i);
                    stack.push(m);
                    on_stack.insert(m);
                    let s = next(&m);
                    work.push((m, s, 0));
                } else if on_stack.contains(&m) {
                    let l = low[&n].min(index[&m]);
                    low.insert(n, l);
                }
                continue;
            }
            work.pop();
            if let Some((parent, _, _)) = work.last() {
                let l = low[parent].min(low[&n]);
                low.insert(*parent, l);
            }
            if low[&n] == index[&n] {
                let mut group = Vec::new();
                while let Some(m) = stack.pop() {
                    on_stack.remove(&m);
                    group.push(m);
                    if m == n {
                        break;
                    }
                }
                if group.len() > 1 {
                    group.sort_by_key(|m| nodes.iter().position(|x| x == m));
                    groups.push(group);
                }
            }
        }
    }
    groups
}
