//! # `btf`: a bidirectional texture function from gonio's virtual gonio-reflectometer
//!
//! Reads a `.gbtf` table (see [`crate::microsurface::btf_file`]): f per
//! texel, incident and outgoing bin, measured by ray tracing a meso-scale
//! height field (a weave, bumps) whose facets carry a base BSDF. Evaluated at
//! the texel of `Context.uv` (nearest texel, wrapping: the tile repeats),
//! bilinear over the direction bins; masking, shadowing and
//! interreflection of the meso-structure are in the values (Dana et al.
//! 1999, "Reflectance and Texture of Real-World Surfaces"). The texel
//! average is the `tabulated` BRDF of the same file. Sampled as `tabulated`,
//! per texel.
//!
//! Parameters: `filename` (a `.gbtf` file).
//!
//! References: Dana, van Ginneken, Nayar & Koenderink 1999; Müller et al.
//! 2005, "Acquisition, Synthesis and Rendering of Bidirectional Texture Functions".

use super::tabulated::TableBsdf;
use super::{Bsdf, Build, Model};
use crate::error::Result;
use crate::microsurface::btf_file::BtfTable;
use crate::params::{ParamDecl, Params};
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[ParamDecl::file("filename", "a gonio BTF table (.gbtf) written by gonio.btf.measure")];

pub static MODEL: Model = Model {
    name: "btf",
    summary: "bidirectional texture function: a tabulated BRDF per texel, evaluated at (u, v)",
    paper: "Dana et al. 1999; Müller et al. 2005",
    params: PARAMS,
    anisotropic: true,
    plausible: false,
    mitsuba: false,
    nested: 0,
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let t = BtfTable::read(&p.path("filename")?)?;
    Ok(Arc::new(TableBsdf::new(t, true)?))
}
