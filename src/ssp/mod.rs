//! SSP 1.0 systems as files: reading a `SystemStructure.ssd` with its parameter files into
//! a [`SystemDesc`] (desc.rs, tree.rs, params.rs), and writing one (write.rs). Nothing here
//! loads an FMU; the master's `System` checks a description against its FMUs'.

mod desc;
mod params;
mod tree;
pub mod write;

pub use desc::*;
