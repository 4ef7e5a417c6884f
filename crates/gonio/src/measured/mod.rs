//! Measured BRDFs: RGL tensor files (`measured`) and MERL tables (`merl`),
//! their readers, the MERL writer and export of any BSDF to MERL.

pub mod marginal;
pub mod merl;
pub mod rgb_grid;
pub mod rgl;
pub mod spectrum;
pub mod tensor;

pub use merl::Merl;
pub use rgl::Rgl;
pub use tensor::TensorFile;
