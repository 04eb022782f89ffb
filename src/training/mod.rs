//! The inverse neural model's tooling: its weights file (read inside the FMU), and, with
//! the `tools` feature, the training data (Fig. 5), the Levenberg-Marquardt training (24)
//! and the `diffdrive train` command.

pub mod cli;
pub mod dataset;
pub mod generate;
pub mod lm;
pub mod train;
