//! Measured BRDFs: RGL tensor files (`measured`) and MERL tables (`merl`),
//! their readers, the MERL writer and export of any BSDF to MERL.

pub mod marginal;
pub mod merl;
pub mod rgb_grid;
pub mod rgl;
pub mod spectrum;
pub mod tensor;

/// Largest BRDF value a measured table (MERL, `.gbtf`) may hold: far above any
/// measured peak (a mirror-like MERL material reaches ~10⁴), far below where
/// float32 sums of interpolation weights overflow. Larger values are corruption.
pub const MAX_MEASURED_VALUE: f64 = 1e10;

pub use merl::Merl;
pub use rgl::Rgl;
pub use tensor::TensorFile;
