//! The FMI 2.0 export layer (co-simulation and model exchange), generic over a `Model`.
pub mod description;
pub mod ffi;
pub mod instance;
pub mod model;
pub mod state;
#[cfg(test)]
pub(crate) mod test_model;
pub mod types;
pub mod uri;
