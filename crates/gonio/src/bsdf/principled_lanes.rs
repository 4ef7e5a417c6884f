//! The formulas of the `principled` BSDF, once: `eval_mi`, `pdf_mi` and
//! `sample_mi` of one pair, branch-free, with every texture and per-point value
//! taken once (per call or per chunk) in [`PrincipledLanes`]. The scalar
//! `eval`/`pdf`/`sample` in `principled.rs` call them once; the chunk kernels
//! call them per lane. Each lobe is computed for every lane and masked by its
//! activity as Mitsuba 3.9's `principled.cpp` decides it.

use super::Lobe;
use crate::color::Rgb;
use crate::fresnel::dielectric;
use crate::geometry::Vec3;
use crate::microfacet::Microfacet;
use crate::sampling::disk_concentric;
use crate::simd::{math, Dirs, Mask, Rgbs, SampleLanes, LANES};
use std::f32::consts::{FRAC_1_PI, TAU};

/// Call a kernel generic over `<CC, ST>` with the instance for these switches.
macro_rules! with_switches {
    ($k:expr, $f:ident ( $($a:expr),* $(,)? )) => {
        match ($k.has_clearcoat, $k.has_spec_trans) {
            (false, false) => $crate::simd_dispatch!($f::<false, false>($($a),*)),
            (false, true) => $crate::simd_dispatch!($f::<false, true>($($a),*)),
            (true, false) => $crate::simd_dispatch!($f::<true, false>($($a),*)),
            (true, true) => $crate::simd_dispatch!($f::<true, true>($($a),*)),
        }
    };
}
pub(crate) use with_switches;

/// Everything about a chunk's surface point that the lanes share.
#[derive(Clone, Copy, Debug)]
pub struct PrincipledLanes {
    pub spec: Microfacet,
    pub eta: f32,
    pub inv_eta: f32,
    pub radiance: bool,
    pub base: Rgb,
    pub sqrt_base: Rgb,
    pub roughness: f32,
    pub metallic: f32,
    pub clearcoat: f32,
    pub brdf: f32,
    pub bsdf: f32,
    pub spec_tint: f32,
    /// Schlick F0 of the tinted dielectric reflection, from outside and from inside.
    pub tint_f0_front: Rgb,
    pub tint_f0_back: Rgb,
    pub sheen: f32,
    pub sheen_color: Rgb,
    pub flatness: f32,
    /// GTR1: α², (α² − 1)/(π ln α²), ln α².
    pub cc_a2: f32,
    pub cc_norm: f32,
    pub cc_ln_a2: f32,
    pub spec_srate: f32,
    pub clearcoat_srate: f32,
    pub diff_refl_srate: f32,
    pub has_spec_trans: bool,
    pub has_metallic: bool,
    pub has_spec_tint: bool,
    pub has_sheen: bool,
    pub has_flatness: bool,
    pub has_clearcoat: bool,
}

#[inline(always)]
fn schlick_weight(c: f32) -> f32 {
    let m = (1.0 - c).clamp(0.0, 1.0);
    let m2 = m * m;
    m2 * m2 * m
}

#[inline(always)]
fn mulsign(m: Vec3, s: f32) -> Vec3 {
    if s.is_sign_negative() {
        -m
    } else {
        m
    }
}

/// Separable Smith masking of GGX for the clearcoat (α = 0.25), G1(wi) G1(wo),
/// over one division instead of four:
/// 2 / (1 + √(1 + α² tan² θ)) = 2 |z| / (|z| + √(z² + α² (1 − z²))), with the
/// scalar form's zeros (χ⁺, and 0 where its tan² θ overflows f32).
#[inline(always)]
fn clearcoat_g(wi: Vec3, wo: Vec3, m: Vec3) -> f32 {
    let part = |v: Vec3| {
        let (z, c2) = (v.z.abs(), v.z * v.z);
        let s = (c2 + 0.0625 * (1.0 - c2)).sqrt();
        let ok = v.dot(m) * v.z > 0.0 && 1.0 - c2 <= c2 * f32::MAX;
        // At |z| = 1 both forms are 1 (the scalar one by a special case).
        (if ok { z } else { 0.0 }, z + s)
    };
    let ((ni, di), (no, d_o)) = (part(wi), part(wo));
    4.0 * ni * no / (di * d_o)
}

/// Values of one pair that eval and pdf share.
struct Half {
    wh: Vec3,
    f_d: f32,
    reflect: bool,
    refract: bool,
    front: bool,
    eta_path: f32,
    refl_ok: bool,
    refr_ok: bool,
    dih: f32,
    doh: f32,
}

impl PrincipledLanes {
    /// With the main lobe's distribution and the clearcoat and transmission
    /// switches as constants, so that the lobes a material lacks compile away.
    #[inline(always)]
    fn fixed<const CC: bool, const ST: bool>(self) -> PrincipledLanes {
        PrincipledLanes { spec: self.spec.fixed::<true, true, false>(), has_clearcoat: CC, has_spec_trans: ST, ..self }
    }

    /// `mi_wi` is Mitsuba's si.wi (our wo), `mi_wo` our wi.
    #[inline(always)]
    fn half(&self, mi_wi: Vec3, mi_wo: Vec3) -> Half {
        let (ci, co) = (mi_wi.z, mi_wo.z);
        let reflect = ci * co > 0.0;
        let refract = ci * co < 0.0;
        let front = ci > 0.0;
        let eta_path = if front { self.eta } else { self.inv_eta };
        let wh = (mi_wi + mi_wo * if reflect { 1.0 } else { eta_path }).normalize();
        let wh = mulsign(wh, wh.z);
        let dih = mi_wi.dot(wh);
        let doh = mi_wo.dot(wh);
        let (f_d, _, _, _) = dielectric(dih, self.eta);
        let ms = mulsign(wh, ci);
        let (a, b) = (mi_wi.dot(ms), mi_wo.dot(ms));
        Half { wh, f_d, reflect, refract, front, eta_path, refl_ok: a > 0.0 && b > 0.0, refr_ok: a > 0.0 && -b > 0.0, dih, doh }
    }

    /// The GTR1 clearcoat distribution D(m).
    #[inline(always)]
    fn gtr1_d(&self, m: Vec3) -> f32 {
        let r = self.cc_norm / (1.0 + (self.cc_a2 - 1.0) * m.z * m.z);
        if r * m.z > 1e-20 {
            r
        } else {
            0.0
        }
    }

    /// Normalized lobe probabilities (spec reflect, spec trans, clearcoat, diffuse).
    #[inline(always)]
    fn probabilities(&self, front: bool, f: f32) -> [f32; 4] {
        let (bsdf, brdf) = (self.bsdf, self.brdf);
        let sr = if front { self.spec_srate * (1.0 - bsdf * (1.0 - f)) } else { f };
        let st = if front { self.spec_srate * bsdf * (1.0 - f) } else { 1.0 - f };
        let st = if self.has_spec_trans { st } else { 0.0 };
        let cc = if self.has_clearcoat && front { 0.25 * self.clearcoat * self.clearcoat_srate } else { 0.0 };
        let di = if front { brdf * self.diff_refl_srate } else { 0.0 };
        let rcp = 1.0 / (sr + st + cc + di);
        [sr * rcp, st * rcp, cc * rcp, di * rcp]
    }

    /// f in gonio's convention; `mi_wi` is Mitsuba's si.wi (our wo), `mi_wo`
    /// Mitsuba's wo (our wi). The scalar `eval` is this, once.
    #[inline(always)]
    pub(super) fn eval_mi(&self, mi_wi: Vec3, mi_wo: Vec3) -> Rgb {
        let (ci, co) = (mi_wi.z, mi_wo.z);
        let h = self.half(mi_wi, mi_wo);
        let (wh, f_d, front) = (h.wh, h.f_d, h.front);
        let metallic = self.metallic;
        let spec_reflect_active = h.reflect && h.refl_ok && f_d > 0.0;
        let clearcoat_active = self.has_clearcoat && self.clearcoat > 0.0 && h.reflect && h.refl_ok && front;
        let spec_trans_active = self.has_spec_trans && self.bsdf > 0.0 && h.refract && h.refr_ok && f_d < 1.0;
        let diffuse_active = self.brdf > 0.0 && h.reflect && front;
        let sheen_active = self.has_sheen && self.sheen > 0.0 && 1.0 - metallic > 0.0 && diffuse_active;
        let d = self.spec.d(wh);
        let g = self.spec.g(mi_wi, mi_wo, wh);
        let (aci, aco) = (ci.abs(), co.abs());

        // Schlick weight of calc_schlick for cos = dih (shared by metallic, tint and clearcoat).
        let cos_i = h.dih;
        let outside = cos_i >= 0.0;
        let eta_ti = if outside { self.inv_eta } else { self.eta };
        let eta_it = if outside { self.eta } else { self.inv_eta };
        let cos_t = (1.0 - (1.0 - cos_i * cos_i) * eta_ti * eta_ti).max(0.0).sqrt();
        let w = if eta_it > 1.0 { schlick_weight(cos_i.abs()) } else { schlick_weight(cos_t) };
        let schlick = |r0: Rgb| r0 + (Rgb::ONE - r0) * w;

        let fs_metal = if self.has_metallic { schlick(self.base) * metallic } else { Rgb::ZERO };
        let f0 = if outside { self.tint_f0_front } else { self.tint_f0_back };
        let fs_tint = if self.has_spec_tint { schlick(f0) * ((1.0 - metallic) * self.spec_tint) } else { Rgb::ZERO };
        let fp_front = Rgb::splat((1.0 - metallic) * (1.0 - self.spec_tint) * f_d) + fs_metal + fs_tint;
        let fp = if front { fp_front } else { Rgb::splat(self.bsdf * f_d) };
        // Reflection and refraction exclude each other: one division serves the one active.
        let scale = if self.radiance { 1.0 / (h.eta_path * h.eta_path) } else { 1.0 };
        let den = h.dih + h.eta_path * h.doh;
        let inv = 1.0 / (aco * if h.reflect { 4.0 * aci } else { ci * den * den });
        let spec_r = fp * (d * g * inv);
        let t = (scale * (1.0 - f_d) * d * g * h.eta_path * h.eta_path * h.dih * h.doh * inv).abs();
        let spec_t = self.sqrt_base * (self.bsdf * t);

        let fcc = 0.04 + (1.0 - 0.04) * w;
        let gcc = clearcoat_g(mi_wi, mi_wo, wh);
        let cc = self.clearcoat * 0.25 * fcc * self.gtr1_d(wh) * gcc;

        let fo = schlick_weight(aco);
        let fi = schlick_weight(aci);
        let f_diff = (1.0 - 0.5 * fi) * (1.0 - 0.5 * fo);
        let cos_d = wh.dot(mi_wo);
        let rr = 2.0 * self.roughness * cos_d * cos_d;
        let f_retro = rr * (fo + fi + fo * fi * (rr - 1.0));
        let fss90 = rr / 2.0;
        let fss = (1.0 + (fss90 - 1.0) * fo) * (1.0 + (fss90 - 1.0) * fi);
        let f_ss = 1.25 * (fss * (1.0 / (aco + aci) - 0.5) + 0.5);
        let flat = (f_diff + f_retro) + (f_ss - (f_diff + f_retro)) * self.flatness;
        let lobe = if self.has_flatness { flat } else { f_diff + f_retro };
        let diffuse = self.base * (self.brdf * FRAC_1_PI * lobe);
        let sheen = self.sheen_color * (self.sheen * (1.0 - metallic) * schlick_weight(cos_d.abs()));

        let zero = Rgb::ZERO;
        let value = (if spec_reflect_active { spec_r } else { zero })
            + (if spec_trans_active { spec_t } else { zero })
            + Rgb::splat(if clearcoat_active { cc } else { 0.0 })
            + (if diffuse_active { diffuse } else { zero })
            + (if sheen_active { sheen } else { zero });
        let ok = ci != 0.0 && (value.x + value.y + value.z).abs() < f32::INFINITY;
        if ok {
            value
        } else {
            zero
        }
    }

    /// The density of `sample_mi` (Mitsuba's argument order, as `eval_mi`).
    #[inline(always)]
    pub(super) fn pdf_mi(&self, mi_wi: Vec3, mi_wo: Vec3) -> f32 {
        let ci = mi_wi.z;
        let h = self.half(mi_wi, mi_wo);
        let [p_sr, p_st, p_cc, p_di] = self.probabilities(h.front, h.f_d);
        let den = h.dih + h.eta_path * h.doh;
        let refl_dwh = (1.0 / (4.0 * h.doh)).abs();
        let refr_dwh = (h.eta_path * h.eta_path * h.doh / (den * den)).abs();
        let dwh_dwo = if self.has_spec_trans && !h.reflect { refr_dwh } else { refl_dwh };
        let spec_pdf = self.spec.pdf(mulsign(mi_wi, ci), h.wh) * dwh_dwo;
        let refl_macmic = h.refl_ok && h.reflect;
        let cc_pdf = if h.wh.z < 0.0 { 0.0 } else { h.wh.z * self.gtr1_d(h.wh) } * dwh_dwo;
        let pdf = (if refl_macmic { p_sr * spec_pdf } else { 0.0 })
            + (if h.reflect { p_di * FRAC_1_PI * mi_wo.z.max(0.0) } else { 0.0 })
            + (if self.has_spec_trans && h.refr_ok && h.refract { p_st * spec_pdf } else { 0.0 })
            + (if self.has_clearcoat && refl_macmic { p_cc * cc_pdf } else { 0.0 });
        let ok = ci != 0.0 && (h.front || (self.has_spec_trans && self.bsdf > 0.0)) && pdf < f32::INFINITY;
        if ok {
            pdf
        } else {
            0.0
        }
    }
}

#[inline(always)]
pub fn eval_lanes<const CC: bool, const ST: bool>(k: &PrincipledLanes, wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut Rgbs) {
    let k = (*k).fixed::<CC, ST>();
    for i in 0..LANES {
        let f = k.eval_mi(wo.get(i), wi.get(i));
        out.set(i, if valid[i] != 0.0 { f } else { Rgb::ZERO });
    }
}

#[inline(always)]
pub fn pdf_lanes<const CC: bool, const ST: bool>(k: &PrincipledLanes, wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut [f32; LANES]) {
    let k = (*k).fixed::<CC, ST>();
    for i in 0..LANES {
        let p = k.pdf_mi(wo.get(i), wi.get(i));
        out[i] = if valid[i] != 0.0 { p } else { 0.0 };
    }
}

/// One sample record; `ok` false means "no sample" (zeros, lobe 0, η 1).
pub(super) struct LaneSample {
    pub wi: Vec3,
    pub weight: Rgb,
    pub pdf: f32,
    pub lobe: u32,
    pub eta: f32,
    pub ok: bool,
}

impl PrincipledLanes {
    /// Draw a lobe with u.x by its probability, then a direction from it with
    /// (u.y, u.z); weight = f |cos θi| / pdf. `mi_wi` is our `wo`. The scalar
    /// `sample` is this, once.
    #[inline(always)]
    pub(super) fn sample_mi(&self, mi_wi: Vec3, u: Vec3, valid: f32) -> LaneSample {
        let ci = mi_wi.z;
        let front = ci > 0.0;
        let (u1, u2) = (u.y, u.z);
        let (m_spec, _) = self.spec.sample(mulsign(mi_wi, ci), u1, u2);
        let m_spec = Vec3::from(m_spec);
        let dot_s = mi_wi.dot(m_spec);
        let (f_d, cos_t, eta_it, eta_ti) = dielectric(dot_s, self.eta);
        let [_, p_st, p_cc, p_di] = self.probabilities(front, f_d);
        let s1 = u.x;
        let pick_diffuse = s1 < p_di;
        let pick_cc = !pick_diffuse && self.has_clearcoat && s1 < p_di + p_cc;
        let pick_st = !pick_diffuse && !pick_cc && self.has_spec_trans && s1 < p_di + p_cc + p_st;

        // Diffuse: cosine-weighted hemisphere.
        let (dx, dy) = disk_concentric(u1, u2);
        let w_diff = Vec3::new(dx, dy, (1.0 - (dx * dx + dy * dy)).max(0.0).sqrt());
        // Clearcoat: a GTR1 normal, reflected.
        let (sp, cp) = math::sincos(TAU * u1);
        let cos2 = (1.0 - math::exp((1.0 - u2) * self.cc_ln_a2)) / (1.0 - self.cc_a2);
        let sin_t = (1.0 - cos2).max(0.0).sqrt();
        let m_cc = Vec3::new(cp * sin_t, sp * sin_t, cos2.max(0.0).sqrt());
        // Main lobe: the visible GGX normal, reflected or refracted.
        let m = if pick_cc { m_cc } else { m_spec };
        let dot_m = mi_wi.dot(m);
        let w_refl = 2.0 * dot_m * m - mi_wi;
        let w_refr = m_spec * (dot_s * eta_ti + cos_t) - mi_wi * eta_ti;
        let wi = if pick_diffuse {
            w_diff
        } else if pick_st {
            w_refr
        } else {
            w_refl
        };
        let ms = mulsign(m, ci);
        let (a, b) = (mi_wi.dot(ms), wi.dot(ms));
        let facet_ok = if pick_st { a > 0.0 && -b > 0.0 && ci * wi.z < 0.0 } else { a > 0.0 && b > 0.0 && ci * wi.z > 0.0 };
        let dir_ok = if pick_diffuse { ci * wi.z > 0.0 } else { facet_ok };

        let pdf = self.pdf_mi(mi_wi, wi);
        let f = self.eval_mi(mi_wi, wi);
        let weight = f * (wi.z.abs() / pdf);
        let ok = valid != 0.0
            && ci != 0.0
            && (front || self.bsdf > 0.0)
            && dir_ok
            && pdf > 0.0
            && pdf < f32::INFINITY
            && (weight.x + weight.y + weight.z).abs() < f32::INFINITY;
        let lobe = if pick_diffuse {
            Lobe::DIFFUSE_REFLECTION.0
        } else if pick_st {
            Lobe::GLOSSY_TRANSMISSION.0
        } else {
            Lobe::GLOSSY_REFLECTION.0
        };
        LaneSample {
            wi: if ok { wi } else { Vec3::ZERO },
            weight: if ok { weight } else { Rgb::ZERO },
            pdf: if ok { pdf } else { 0.0 },
            lobe: if ok { lobe } else { 0 },
            eta: if ok && pick_st { eta_it } else { 1.0 },
            ok,
        }
    }
}

#[inline(always)]
pub fn sample_lanes<const CC: bool, const ST: bool>(k: &PrincipledLanes, wo: &Dirs, u: &Dirs, valid: &Mask, out: &mut SampleLanes) {
    let k = (*k).fixed::<CC, ST>();
    for i in 0..LANES {
        let s = k.sample_mi(wo.get(i), u.get(i), valid[i]);
        out.wi.set(i, s.wi);
        out.weight.set(i, s.weight);
        out.pdf[i] = s.pdf;
        out.lobe[i] = s.lobe;
        out.eta[i] = s.eta;
    }
}
