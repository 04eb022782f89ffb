//! The main job: the paper's experiment (Section 5) with the PI velocity loops, run through
//! the co-simulation master on the packaged SSP, its figures (8, 9, 11, 12) and a metrics
//! table; the single-wheel PI step response against the pole-placement design; the
//! open-loop demo of the robot FMU through the importer; the inverse neural loop against
//! the PI loop with the paper's claims; and the uneven load of the Conclusions.
//!
//! One room per concern: `signals` (measures on sampled signals, unit-tested on signals
//! whose answer is known), `report` (the tables and number formats), `pi_loop` and
//! `pi_metrics` (the PI loop, its step comparison and its metrics), `figures`,
//! `open_loop`, `comparison` (neural against PI, the claims), `uneven_load`, `robustness` (the sweep maps of both loops), and `ssd`
//! (the systems the experiment writes).

pub mod comparison;
mod figures;
pub mod open_loop;
pub mod pi_loop;
pub mod pi_metrics;
pub mod report;
pub mod robustness;
pub mod signals;
pub mod uneven_load;

pub use comparison::{Controller, neural_comparison, run_loop, summarize_loop};
pub use open_loop::open_loop;
pub use pi_loop::paper_experiment;
pub use robustness::robustness;
pub use uneven_load::uneven_load;
