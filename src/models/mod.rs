pub mod drive;
pub mod navigator;
pub mod neural;
pub mod pi;
pub mod reference;
pub mod robot;
pub mod sampling;
pub mod wheel;
