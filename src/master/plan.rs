//! The evaluation order of a communication point: connected variables (by their index in
//! the FMU's ModelVariables, which is unique over all types) ordered by the
//! FMUs' declared feedthrough (a cycle is an algebraic loop), batched into one Get and one
//! Set per component where feedthrough allows, and the Gets that recorded variables ride on.

use std::collections::{HashMap, HashSet};

use anyhow::{Result, bail};

use super::Action;
use super::evaluation::Wiring;
use crate::importer::ModelDescription;
use crate::importer::description::{Causality, VarType};
use crate::ssp::System;
use crate::ssp::system::VarRef;

/// Connections (output, input) that take the previous point's value.
pub(super) type Delayed = Vec<(VarRef, VarRef)>;

#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
enum Node {
    Out(usize, u32),
    In(usize, u32),
}

impl Node {
    fn component(&self) -> usize {
        match *self {
            Node::Out(u, _) | Node::In(u, _) => u,
        }
    }
}

/// The dependency graph of a communication point: each connected output before the inputs
/// it drives, and each connected input before the outputs of its component that depend on
/// it.
struct Graph {
    nodes: Vec<Node>,
    edges: HashMap<Node, Vec<Node>>,
}

/// The first Get of `component` in the plan after which no Set of `component` changes
/// an input that `vr` depends on (every input, unless it is an output with declared
/// dependencies), so the value read there is the one at the end of the evaluation.
pub(super) fn settled_get<'p>(
    plan: &'p mut [Action],
    md: &ModelDescription,
    component: usize,
    vr: u32,
) -> Option<&'p mut Action> {
    let index = vr as usize;
    let depends_on = |input: u32| {
        let input = input as usize;
        md.variables
            .get(input)
            .is_none_or(|v| v.causality != Causality::Input || md.depends_on(index, input))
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
    system: &System,
    wiring: &Wiring,
    delay: bool,
) -> Result<(Vec<Action>, Delayed)> {
    let mut graph = Graph::of(system, wiring);
    let mut order = graph.order();
    let mut delayed = Vec::new();
    if order.len() < graph.nodes.len() {
        let done: HashSet<Node> = order.iter().copied().collect();
        // The loops: strongly connected groups of the nodes left over; nodes only
        // downstream of a loop are not on it.
        let left: Vec<Node> = graph
            .nodes
            .iter()
            .filter(|n| !done.contains(n))
            .copied()
            .collect();
        let groups = strongly_connected(&left, &graph.edges);
        if !delay {
            refuse_loops(system, &groups)?;
        }
        delayed = graph.cut(&groups);
        order = graph.order();
        debug_assert_eq!(order.len(), graph.nodes.len());
    }
    Ok((batches(order), delayed))
}

impl Graph {
    fn of(system: &System, wiring: &Wiring) -> Graph {
        let Wiring {
            source_of, outputs, ..
        } = wiring;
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
            let md = system.description(u);
            let out_index = out_vr as usize;
            if md.variables[out_index].causality != Causality::Output {
                continue;
            }
            let inputs =
                (0..md.variables.len()).filter(|&i| md.variables[i].causality == Causality::Input);
            for i in inputs {
                if md.depends_on(out_index, i) && source_of.contains_key(&(u, i as u32)) {
                    add(Node::In(u, i as u32), Node::Out(u, out_vr));
                }
            }
        }
        Graph { nodes, edges }
    }

    /// A topological order that makes few FMI calls: outputs are read as soon as they
    /// are ready (one Get per component), and a component's inputs are set once all of
    /// them are ready (one Set per component) unless feedthrough forces a partial set. The
    /// nodes on loops are left out.
    fn order(&self) -> Vec<Node> {
        let mut indegree: HashMap<Node, usize> = self.nodes.iter().map(|n| (*n, 0)).collect();
        for m in self.edges.values().flatten() {
            *indegree.get_mut(m).unwrap() += 1;
        }
        let mut ready: Vec<Node> = self
            .nodes
            .iter()
            .filter(|n| indegree[n] == 0)
            .copied()
            .collect();
        let mut order = Vec::new();
        while !ready.is_empty() {
            let pick = self.pick(&ready, &indegree);
            ready.retain(|n| !pick.contains(n));
            for n in pick {
                order.push(n);
                for m in self.edges.get(&n).into_iter().flatten() {
                    let d = indegree.get_mut(m).unwrap();
                    *d -= 1;
                    if *d == 0 {
                        ready.push(*m);
                    }
                }
            }
        }
        order
    }

    /// The ready nodes taken next: every ready output of the first component with one,
    /// else the ready inputs of a component none of whose inputs still waits.
    fn pick(&self, ready: &[Node], indegree: &HashMap<Node, usize>) -> Vec<Node> {
        if let Some(out) = ready.iter().find(|n| matches!(n, Node::Out(..))) {
            let u = out.component();
            return ready
                .iter()
                .filter(|n| matches!(n, Node::Out(..)) && n.component() == u)
                .copied()
                .collect();
        }
        // Every input of `u` is ready or set already: none still waits.
        let complete = |u: usize| {
            self.nodes
                .iter()
                .filter(|n| matches!(n, Node::In(..)) && n.component() == u)
                .all(|n| indegree[n] == 0)
        };
        let u = ready
            .iter()
            .map(Node::component)
            .find(|&u| complete(u))
            .unwrap_or_else(|| ready[0].component());
        ready
            .iter()
            .filter(|n| n.component() == u)
            .copied()
            .collect()
    }

    /// Cuts every connection inside a loop (it takes the value of the previous point) and
    /// returns them, sorted.
    fn cut(&mut self, groups: &[Vec<Node>]) -> Delayed {
        let mut delayed = Vec::new();
        for g in groups {
            let members: HashSet<Node> = g.iter().copied().collect();
            for (from, tos) in self.edges.iter_mut() {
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
        delayed
    }
}

/// The error for algebraic loops that no option breaks, naming their variables.
fn refuse_loops(system: &System, groups: &[Vec<Node>]) -> Result<()> {
    let name = |n: &Node| match *n {
        Node::Out(u, vr) | Node::In(u, vr) => {
            let v = system
                .description(u)
                .variables
                .get(vr as usize)
                .map(|v| v.name.as_str())
                .unwrap_or("?");
            format!("{}.{v}", system.components[u].name)
        }
    };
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
    )
}

/// The order as batches: consecutive Gets (Sets) of one component in one action.
fn batches(order: Vec<Node>) -> Vec<Action> {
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
    plan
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
