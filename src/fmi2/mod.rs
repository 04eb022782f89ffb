//! The FMI 2.0 co-simulation export layer, generic over a `Model`.
pub mod description;
pub mod ffi;
pub mod instance;
pub mod model;
pub mod state;
pub mod types;
pub mod uri;
