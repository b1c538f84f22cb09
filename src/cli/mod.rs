//! One file per subcommand; each owns its `Args` and `run`.
pub mod aircraft;
pub mod atlas;
pub mod attitude_map;
pub mod bench;
pub mod companion;
pub mod day;
pub mod demo;
pub mod log;
pub mod mission;
pub mod optimize;
pub mod params;
pub mod quality;
pub mod robustness;
pub mod size;
pub mod study;
pub mod sun;
