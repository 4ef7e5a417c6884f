//! # `tabulated`: a BRDF measured by gonio's virtual gonio-reflectometer
//!
//! Reads a `.gbtf` table (see [`crate::microsurface::btf_file`]) and uses
//! the average over its texels as an isotropic-or-not BRDF: f(wi, wo) is
//! bilinear over the incident and outgoing bin centres of the table
//! (equal-projected-solid-angle concentric bins). With `symmetrize` (the
//! default, when the incident and outgoing grids match) the table is
//! projected onto reciprocal functions, f ← ½ (f(i, o) + f(o, i)): the
//! simulated BRDF is reciprocal, its histogram only up to noise.
//!
//! Sampling: with probability ¾ a bin of the incident grid is chosen in
//! proportion to f(·, wo*) at the outgoing bin wo* of `wo` (its channel
//! mean), then a point uniformly inside the bin (in the square, i.e.
//! uniformly in projected solid angle); with ¼ a cosine-weighted direction.
//! The pdf is that mixture, exactly.
//!
//! Parameters: `filename` (a `.gbtf` file), `symmetrize` (bool, true).
//!
//! References: the measurement is gonio's (microsurface ray tracing as in
//! Cabral, Max & Springmeyer 1987, "Bidirectional Reflection Functions from
//! Surface Bump Maps", and Westin, Arvo & Torrance 1992, "Predicting
//! Reflectance Functions from Complex Surfaces").

use super::{weighted, Bsdf, Build, Context, Lobe, Model, Sample};
use crate::color::Rgb;
use crate::error::{Error, Result};
use crate::geometry::{Vec2, Vec3};
use crate::microsurface::btf_file::BtfTable;
use crate::microsurface::grid::{square_to_dir, Grid};
use crate::params::{ParamDecl, Params};
use crate::sampling::{square_to_cosine_hemisphere, square_to_cosine_hemisphere_pdf};
use std::sync::Arc;

pub static PARAMS: &[ParamDecl] = &[
    ParamDecl::file("filename", "a gonio BTF/BRDF table (.gbtf) written by gonio.microsurface or gonio.btf"),
    ParamDecl::boolean("symmetrize", true, "enforce reciprocity by averaging f(i, o) and f(o, i) (needs equal grids)"),
];

pub static MODEL: Model = Model {
    name: "tabulated",
    summary: "BRDF tabulated by the virtual gonio-reflectometer (texel average of a .gbtf table)",
    paper: "Cabral, Max & Springmeyer 1987; Westin, Arvo & Torrance 1992",
    params: PARAMS,
    anisotropic: true,
    plausible: true,
    mitsuba: false,
    nested: 0,
    build: Build::Leaf(build),
};

fn build(p: &Params) -> Result<Arc<dyn Bsdf>> {
    let path = p.path("filename")?;
    let t = BtfTable::read(&path)?.average();
    let t = if p.boolean("symmetrize")? {
        match t.symmetrized() {
            Some(s) => s,
            None => return Err(p.error("symmetrize", format!("needs equal incident and outgoing grids, the table has {}² and {}²; pass symmetrize=false", t.ni, t.no))),
        }
    } else {
        t
    };
    Ok(Arc::new(TableBsdf::new(t, false)?))
}

/// Share of the cosine-weighted strategy in the sampling mixture.
const COSINE_SHARE: f32 = 0.25;

/// A BSDF over a BTF table: per texel (at Context.uv) or of its single texel.
#[derive(Debug, Clone)]
pub struct TableBsdf {
    pub table: BtfTable,
    pub per_texel: bool,
    /// CDF over incident bins for each (texel, outgoing bin): index (t · no² + o) · ni².
    cdf: Vec<f32>,
}

impl TableBsdf {
    pub fn new(table: BtfTable, per_texel: bool) -> Result<TableBsdf> {
        if !per_texel && table.texels() != 1 {
            return Err(Error::Invalid("TableBsdf: a BRDF table needs one texel (use average())".into()));
        }
        let (mi, mo) = (table.ni * table.ni, table.no * table.no);
        let mut cdf = vec![0f32; table.texels() * mo * mi];
        for t in 0..table.texels() {
            for o in 0..mo {
                let base = (t * mo + o) * mi;
                let mut acc = 0f64;
                for i in 0..mi {
                    let f = table.get(t, i, o);
                    acc += ((f.x + f.y + f.z) / 3.0) as f64;
                    cdf[base + i] = acc as f32;
                }
                if acc > 0.0 {
                    for i in 0..mi {
                        cdf[base + i] = (cdf[base + i] as f64 / acc) as f32;
                    }
                    cdf[base + mi - 1] = 1.0;
                }
            }
        }
        Ok(TableBsdf { table, per_texel, cdf })
    }

    fn texel(&self, ctx: &Context) -> usize {
        if self.per_texel {
            self.table.texel(ctx.uv.x, ctx.uv.y)
        } else {
            0
        }
    }

    fn row(&self, t: usize, wo: Vec3) -> &[f32] {
        let mi = self.table.ni * self.table.ni;
        let o = self.table.grid_out().cell(wo);
        let base = (t * self.table.no * self.table.no + o) * mi;
        &self.cdf[base..base + mi]
    }

    fn table_pdf(&self, t: usize, wi: Vec3, wo: Vec3) -> f32 {
        let row = self.row(t, wo);
        if row[row.len() - 1] <= 0.0 {
            return 0.0;
        }
        let i = self.table.grid_in().cell(wi);
        let p = row[i] - if i > 0 { row[i - 1] } else { 0.0 };
        p.max(0.0) / Grid::new(self.table.ni).proj_solid_angle() as f32 * wi.z
    }
}

impl Bsdf for TableBsdf {
    fn flags(&self) -> Lobe {
        Lobe::GLOSSY_REFLECTION
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Rgb {
        self.table.eval(self.texel(ctx), wi, wo)
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let t = self.texel(ctx);
        let row_ok = self.row(t, wo).last().copied().unwrap_or(0.0) > 0.0;
        let cos = square_to_cosine_hemisphere_pdf(wi);
        if !row_ok {
            return cos;
        }
        COSINE_SHARE * cos + (1.0 - COSINE_SHARE) * self.table_pdf(t, wi, wo)
    }

    fn sample(&self, ctx: &Context, wo: Vec3, u: Vec3) -> Option<Sample> {
        if wo.z <= 0.0 {
            return None;
        }
        let t = self.texel(ctx);
        let row = self.row(t, wo);
        let row_ok = row[row.len() - 1] > 0.0;
        let wi = if !row_ok || u.x < COSINE_SHARE {
            square_to_cosine_hemisphere(Vec2::new(u.y, u.z))
        } else {
            let v = (u.x - COSINE_SHARE) / (1.0 - COSINE_SHARE);
            let i = row.partition_point(|&c| c <= v).min(row.len() - 1);
            let n = self.table.ni;
            let (iu, iv) = (i % n, i / n);
            square_to_dir((iu as f64 + u.y as f64) / n as f64, (iv as f64 + u.z as f64) / n as f64)
        };
        if wi.z <= 0.0 {
            return None;
        }
        let f = self.eval(ctx, wi, wo);
        weighted(wi, f, self.pdf(ctx, wi, wo), Lobe::GLOSSY_REFLECTION, 1.0)
    }

    fn is_spatially_varying(&self) -> bool {
        self.per_texel && self.table.texels() > 1
    }
}
