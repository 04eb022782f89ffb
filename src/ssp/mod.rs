//! SSP 1.0 systems as files: reading a `SystemStructure.ssd` with its parameter files into
//! a [`SystemDesc`] (desc.rs, tree.rs, params.rs), and writing one (write.rs). A [`System`] is a
//! description checked against its FMUs' model descriptions (system.rs). Nothing here
//! loads an FMU binary: the master does, for a `System`.

mod desc;
mod params;
pub mod system;
mod tree;
pub mod write;

pub use desc::*;
pub use params::{FileParameter, MAX_FILE_BYTES, Within, read_bounded, read_parameter_file};
pub use system::System;
