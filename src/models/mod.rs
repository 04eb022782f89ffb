pub mod drive;
pub mod robot;
pub mod wheel;
