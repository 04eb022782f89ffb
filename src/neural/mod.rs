//! The inverse neural model's tooling: its weights file (read inside the FMU), and, with
//! the `tools` feature, the training data (Fig. 5), the Levenberg-Marquardt training (24)
//! and the `diffdrive train` command.

pub mod weights;

#[cfg(feature = "tools")]
pub mod cli;
#[cfg(feature = "tools")]
pub mod dataset;
#[cfg(feature = "tools")]
pub mod generate;
#[cfg(feature = "tools")]
pub mod lm;
#[cfg(feature = "tools")]
pub mod train;
