//! The formulas of the `principled` BSDF, once, over any [`Real`]: the
//! per-point constants ([`PrincipledLanes::new`] from the parameter values),
//! and `eval_mi`, `pdf_mi` and `sample_mi` of one pair, branch-free. The
//! scalar `eval`/`pdf`/`sample` in `principled.rs` are the one-call f32
//! instance, the chunk kernels call the f32 instance per lane, and the fitter
//! (`fit.rs`) runs `eval_mi` over dual numbers for ∂f/∂θ. Each lobe is
//! computed for every lane and masked by its activity as Mitsuba 3.9's
//! `principled.cpp` decides it.

use super::Lobe;
use crate::fresnel::{dielectric, schlick_weight};
use crate::microfacet::{Distribution, Microfacet};
use crate::real::{Real, Rgb, V3};
use crate::sampling::disk_concentric;
use crate::simd::{Dirs, Mask, Rgbs, SampleLanes, LANES};
use std::f32::consts::{FRAC_1_PI, PI, TAU};

/// Call a kernel generic over `<R, CC, ST>` with the instance for these switches
/// (R: the dispatch arm's number type, see `simd_dispatch!`).
macro_rules! with_switches {
    ($k:expr, $f:ident ( $($a:expr),* $(,)? )) => {
        match ($k.has_clearcoat, $k.has_spec_trans) {
            (false, false) => $crate::simd_dispatch!(R => $f::<R, false, false>($($a),*)),
            (false, true) => $crate::simd_dispatch!(R => $f::<R, false, true>($($a),*)),
            (true, false) => $crate::simd_dispatch!(R => $f::<R, true, false>($($a),*)),
            (true, true) => $crate::simd_dispatch!(R => $f::<R, true, true>($($a),*)),
        }
    };
}
pub(crate) use with_switches;

/// The parameter values at one point (textures read; a lobe the material
/// lacks reads 0), over any [`Real`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct PointValues<R> {
    pub base: Rgb<R>,
    pub roughness: R,
    pub anisotropic: R,
    pub metallic: R,
    pub spec_trans: R,
    /// Relative IOR int/ext.
    pub eta: R,
    pub spec_tint: R,
    pub sheen: R,
    pub sheen_tint: R,
    pub flatness: R,
    pub clearcoat: R,
    pub clearcoat_gloss: R,
}

/// Which lobes a material has (Mitsuba's flags: given and not 0) and its
/// lobe sampling rates.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Switches {
    pub has_anisotropic: bool,
    pub has_spec_trans: bool,
    pub has_sheen: bool,
    pub has_sheen_tint: bool,
    pub has_flatness: bool,
    pub has_spec_tint: bool,
    pub has_metallic: bool,
    pub has_clearcoat: bool,
    pub spec_srate: f32,
    pub clearcoat_srate: f32,
    pub diff_refl_srate: f32,
}

/// η of the `specular` parameter, 2 / (1 − √(0.08 specular)) − 1 (Mitsuba's).
#[inline(always)]
pub(crate) fn eta_from_specular<R: Real>(specular: R) -> R {
    R::c(2.0) / (R::c(1.0) - (specular * 0.08).sqrt()) - R::c(1.0)
}

/// Everything about a chunk's surface point that the lanes share.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PrincipledLanes<R: Real = f32> {
    spec: Microfacet<R>,
    /// The clearcoat's separable Smith-GGX masking, α = 0.25.
    cc_masking: Microfacet<R>,
    eta: R,
    inv_eta: R,
    radiance: bool,
    base: Rgb<R>,
    sqrt_base: Rgb<R>,
    roughness: R,
    metallic: R,
    clearcoat: R,
    brdf: R,
    bsdf: R,
    spec_tint: R,
    /// Schlick F0 of the tinted dielectric reflection, from outside and from inside.
    tint_f0_front: Rgb<R>,
    tint_f0_back: Rgb<R>,
    sheen: R,
    sheen_color: Rgb<R>,
    flatness: R,
    /// GTR1: α², (α² − 1)/(π ln α²), ln α².
    cc_a2: R,
    cc_norm: R,
    cc_ln_a2: R,
    spec_srate: f32,
    clearcoat_srate: f32,
    diff_refl_srate: f32,
    pub(crate) has_spec_trans: bool,
    has_metallic: bool,
    has_spec_tint: bool,
    /// Mitsuba's sheen is active where the diffuse lobe is (brdf > 0) and
    /// sheen·(1 − metallic) > 0; as the lobe is ∝ sheen·(1 − metallic), that
    /// is spec_trans < 1 (and the derivatives at sheen = 0 or metallic = 1
    /// stay those of the formula, for the fitter).
    sheen_on: bool,
    has_flatness: bool,
    pub(crate) has_clearcoat: bool,
}

impl PrincipledLanes {
    /// These constants over a lane kernel's number type.
    #[inline(always)]
    fn cast<S: Real>(&self) -> PrincipledLanes<S> {
        let c = S::c;
        PrincipledLanes {
            spec: self.spec.cast(),
            cc_masking: self.cc_masking.cast(),
            eta: c(self.eta),
            inv_eta: c(self.inv_eta),
            radiance: self.radiance,
            base: self.base.cast(),
            sqrt_base: self.sqrt_base.cast(),
            roughness: c(self.roughness),
            metallic: c(self.metallic),
            clearcoat: c(self.clearcoat),
            brdf: c(self.brdf),
            bsdf: c(self.bsdf),
            spec_tint: c(self.spec_tint),
            tint_f0_front: self.tint_f0_front.cast(),
            tint_f0_back: self.tint_f0_back.cast(),
            sheen: c(self.sheen),
            sheen_color: self.sheen_color.cast(),
            flatness: c(self.flatness),
            cc_a2: c(self.cc_a2),
            cc_norm: c(self.cc_norm),
            cc_ln_a2: c(self.cc_ln_a2),
            spec_srate: self.spec_srate,
            clearcoat_srate: self.clearcoat_srate,
            diff_refl_srate: self.diff_refl_srate,
            has_spec_trans: self.has_spec_trans,
            has_metallic: self.has_metallic,
            has_spec_tint: self.has_spec_tint,
            sheen_on: self.sheen_on,
            has_flatness: self.has_flatness,
            has_clearcoat: self.has_clearcoat,
        }
    }
}

/// Schlick's F0 of a dielectric of relative IOR η, ((η − 1)/(η + 1))².
#[inline(always)]
fn schlick_r0_eta<R: Real>(eta: R) -> R {
    ((eta - R::c(1.0)) / (eta + R::c(1.0))).sqr()
}

/// Values of one pair that eval and pdf share.
struct Half<R> {
    wh: V3<R>,
    f_d: R,
    reflect: bool,
    refract: bool,
    front: bool,
    eta_path: R,
    refl_ok: bool,
    refr_ok: bool,
    dih: R,
    doh: R,
}

impl<R: Real> PrincipledLanes<R> {
    /// The shared values of a point: lobe weights, the main lobe's GGX
    /// (αu = max(0.001, r²/√(1 − 0.9 a)), αv = max(0.001, r² √(1 − 0.9 a))),
    /// the tint and sheen colours, the GTR1 constants. `radiance`: the
    /// transport mode (transmission is scaled by 1/η² in radiance mode).
    #[inline(always)]
    pub(crate) fn new(p: &PointValues<R>, sw: &Switches, radiance: bool) -> PrincipledLanes<R> {
        let one = R::c(1.0);
        let brdf = (one - p.metallic) * (one - p.spec_trans);
        // Without a transmission lobe spec_trans = 0, so bsdf = 0 (Mitsuba's sample() zeroes it explicitly).
        let bsdf = (one - p.metallic) * p.spec_trans;
        let r2 = p.roughness * p.roughness;
        let (ax, ay) = if sw.has_anisotropic {
            let aspect = (one - p.anisotropic * 0.9).sqrt();
            ((r2 / aspect).max(R::c(0.001)), (r2 * aspect).max(R::c(0.001)))
        } else {
            (r2.max(R::c(0.001)), r2.max(R::c(0.001)))
        };
        let base = p.base;
        let lum = base.x * 0.212671 + base.y * 0.715160 + base.z * 0.072169;
        let c_tint = Rgb::select(lum > R::c(0.0), Rgb::new(base.x / lum, base.y / lum, base.z / lum), Rgb::splat(one));
        let sheen_color = if sw.has_sheen_tint { Rgb::splat(one) + (c_tint - Rgb::splat(one)) * p.sheen_tint } else { Rgb::splat(one) };
        let cc_alpha = p.clearcoat_gloss * (0.001 - 0.1) + 0.1;
        let cc_a2 = cc_alpha * cc_alpha;
        let cc_ln_a2 = cc_a2.ln();
        let inv_eta = p.eta.recip();
        PrincipledLanes {
            spec: Microfacet::from_alpha(Distribution::Ggx, ax, ay, true),
            cc_masking: Microfacet::from_alpha(Distribution::Ggx, R::c(0.25), R::c(0.25), true),
            eta: p.eta,
            inv_eta,
            radiance,
            base,
            sqrt_base: Rgb::new(base.x.sqrt(), base.y.sqrt(), base.z.sqrt()),
            roughness: p.roughness,
            metallic: p.metallic,
            clearcoat: p.clearcoat,
            brdf,
            bsdf,
            spec_tint: p.spec_tint,
            tint_f0_front: c_tint * schlick_r0_eta(p.eta),
            tint_f0_back: c_tint * schlick_r0_eta(inv_eta),
            sheen: p.sheen,
            sheen_color,
            flatness: p.flatness,
            cc_a2,
            cc_norm: (cc_a2 - one) / (cc_ln_a2 * PI),
            cc_ln_a2,
            spec_srate: sw.spec_srate,
            clearcoat_srate: sw.clearcoat_srate,
            diff_refl_srate: sw.diff_refl_srate,
            has_spec_trans: sw.has_spec_trans,
            has_metallic: sw.has_metallic,
            has_spec_tint: sw.has_spec_tint,
            sheen_on: sw.has_sheen && p.spec_trans < one,
            has_flatness: sw.has_flatness,
            has_clearcoat: sw.has_clearcoat,
        }
    }

    /// With the main lobe's distribution and the clearcoat and transmission
    /// switches as constants, so that the lobes a material lacks compile away.
    #[inline(always)]
    pub(crate) fn fixed<const CC: bool, const ST: bool>(self) -> PrincipledLanes<R> {
        let (spec, cc_masking) = (self.spec.fixed::<true, true, false>(), self.cc_masking.fixed::<true, true, false>());
        PrincipledLanes { spec, cc_masking, has_clearcoat: CC, has_spec_trans: ST, ..self }
    }

    /// `mi_wi` is Mitsuba's si.wi (our wo), `mi_wo` our wi.
    #[inline(always)]
    fn half(&self, mi_wi: V3<R>, mi_wo: V3<R>) -> Half<R> {
        let zero = R::c(0.0);
        let (ci, co) = (mi_wi.z, mi_wo.z);
        let reflect = ci * co > zero;
        let refract = ci * co < zero;
        let front = ci > zero;
        let eta_path = R::select(front, self.eta, self.inv_eta);
        let wh = mi_wo.mul_add(R::select(reflect, R::c(1.0), eta_path), mi_wi).normalize();
        let wh = wh.mulsign(wh.z);
        let dih = mi_wi.dot(wh);
        let doh = mi_wo.dot(wh);
        let (f_d, _, _, _) = dielectric(dih, self.eta);
        let ms = wh.mulsign(ci);
        let (a, b) = (mi_wi.dot(ms), mi_wo.dot(ms));
        Half { wh, f_d, reflect, refract, front, eta_path, refl_ok: a > zero && b > zero, refr_ok: a > zero && -b > zero, dih, doh }
    }

    /// The GTR1 clearcoat distribution D(m).
    #[inline(always)]
    fn gtr1_d(&self, m: V3<R>) -> R {
        let r = self.cc_norm / ((self.cc_a2 - 1.0) * m.z).mul_add(m.z, R::c(1.0));
        R::select(r * m.z > R::c(1e-20), r, R::c(0.0))
    }

    /// Normalized lobe probabilities (spec reflect, spec trans, clearcoat, diffuse).
    #[inline(always)]
    fn probabilities(&self, front: bool, f: R) -> [R; 4] {
        let (zero, one) = (R::c(0.0), R::c(1.0));
        let (bsdf, brdf) = (self.bsdf, self.brdf);
        let sr = R::select(front, (-bsdf).mul_add(one - f, one) * self.spec_srate, f);
        let st = R::select(front, bsdf * self.spec_srate * (one - f), one - f);
        let st = R::select(self.has_spec_trans, st, zero);
        let cc = R::select(self.has_clearcoat && front, self.clearcoat * 0.25 * self.clearcoat_srate, zero);
        let di = R::select(front, brdf * self.diff_refl_srate, zero);
        let rcp = (sr + st + cc + di).recip();
        [sr * rcp, st * rcp, cc * rcp, di * rcp]
    }

    /// f in gonio's convention; `mi_wi` is Mitsuba's si.wi (our wo), `mi_wo`
    /// Mitsuba's wo (our wi). The scalar `eval` is this, once.
    #[inline(always)]
    pub(crate) fn eval_mi(&self, mi_wi: V3<R>, mi_wo: V3<R>) -> Rgb<R> {
        let (zero, one) = (R::c(0.0), R::c(1.0));
        let none = Rgb::splat(zero);
        let (ci, co) = (mi_wi.z, mi_wo.z);
        let h = self.half(mi_wi, mi_wo);
        let (wh, f_d, front) = (h.wh, h.f_d, h.front);
        let metallic = self.metallic;
        let spec_reflect_active = h.reflect && h.refl_ok && f_d > zero;
        // Mitsuba also asks clearcoat > 0 and brdf > 0 of the clearcoat and
        // diffuse lobes, which are ∝ clearcoat and brdf: the values are the
        // same, and the derivatives at 0 those of the formula.
        let clearcoat_active = self.has_clearcoat && h.reflect && h.refl_ok && front;
        let spec_trans_active = self.has_spec_trans && self.bsdf > zero && h.refract && h.refr_ok && f_d < one;
        let diffuse_active = h.reflect && front;
        let sheen_active = self.sheen_on && diffuse_active;
        let (aci, aco) = (ci.abs(), co.abs());

        // Schlick weight of calc_schlick for cos = dih (shared by metallic, tint and clearcoat).
        let cos_i = h.dih;
        let outside = cos_i >= zero;
        let eta_ti = R::select(outside, self.inv_eta, self.eta);
        let eta_it = R::select(outside, self.eta, self.inv_eta);
        let cos_t = ((-cos_i).mul_add(cos_i, one) * eta_ti).mul_add(-eta_ti, one).max(zero).sqrt();
        let w = R::select(eta_it > one, schlick_weight(cos_i.abs()), schlick_weight(cos_t));
        let schlick = |r0: Rgb<R>| (Rgb::splat(one) - r0).mul_add(w, r0);

        let fs_metal = if self.has_metallic { schlick(self.base) * metallic } else { none };
        let f0 = Rgb::select(outside, self.tint_f0_front, self.tint_f0_back);
        let fs_tint = if self.has_spec_tint { schlick(f0) * ((one - metallic) * self.spec_tint) } else { none };
        let fp_front = Rgb::splat((one - metallic) * (one - self.spec_tint) * f_d) + fs_metal + fs_tint;
        let fp = Rgb::select(front, fp_front, Rgb::splat(self.bsdf * f_d));
        // D G over the cosines and the Jacobian in one division, with D = d_norm / q²
        // (flushed as `Microfacet::d`) and G a fraction (`Microfacet::ggx_g_fraction`).
        // Reflection and refraction exclude each other: the division serves the
        // one active. In radiance mode the 1/η² of the transmitted radiance cancels
        // the Jacobian's η².
        let q = self.spec.ggx_q(wh);
        let (g_num, g_den) = self.spec.ggx_g_fraction(mi_wi, mi_wo, wh);
        let d_ok = self.spec.d_norm() * wh.z > q * q * 1e-20;
        let den = h.eta_path.mul_add(h.doh, h.dih);
        let dg = R::select(d_ok, self.spec.d_norm() * g_num, zero) / (q * q * g_den * aco * R::select(h.reflect, aci * 4.0, ci * den * den));
        let spec_r = fp * dg;
        let t = (R::select(self.radiance, one, h.eta_path * h.eta_path) * (one - f_d) * h.dih * h.doh * dg).abs();
        let spec_t = self.sqrt_base * (self.bsdf * t);

        // The clearcoat's GTR1 D times its G over one division (flushed as `gtr1_d`).
        let fcc = w.mul_add(R::c(1.0 - 0.04), R::c(0.04));
        let (gcc_num, gcc_den) = self.cc_masking.ggx_g_fraction(mi_wi, mi_wo, wh);
        let t_cc = ((self.cc_a2 - 1.0) * wh.z).mul_add(wh.z, one);
        let cc_ok = self.cc_norm * wh.z > t_cc * 1e-20;
        let cc = self.clearcoat * 0.25 * fcc * (R::select(cc_ok, self.cc_norm * gcc_num, zero) / (t_cc * gcc_den));

        let fo = schlick_weight(aco);
        let fi = schlick_weight(aci);
        let f_diff = fi.mul_add(R::c(-0.5), one) * fo.mul_add(R::c(-0.5), one);
        let cos_d = wh.dot(mi_wo);
        let rr = self.roughness * 2.0 * cos_d * cos_d;
        let f_retro = rr * (fo * fi).mul_add(rr - one, fo + fi);
        let fss90 = rr * 0.5;
        let fss = (fss90 - one).mul_add(fo, one) * (fss90 - one).mul_add(fi, one);
        let f_ss = fss.mul_add((aco + aci).recip() - 0.5, R::c(0.5)) * 1.25;
        let base_lobe = f_diff + f_retro;
        let lobe = if self.has_flatness { (f_ss - base_lobe).mul_add(self.flatness, base_lobe) } else { base_lobe };
        let diffuse = self.base * (self.brdf * FRAC_1_PI * lobe);
        let sheen = self.sheen_color * (self.sheen * (one - metallic) * schlick_weight(cos_d.abs()));

        let value = Rgb::select(spec_reflect_active, spec_r, none)
            + Rgb::select(spec_trans_active, spec_t, none)
            + Rgb::splat(R::select(clearcoat_active, cc, zero))
            + Rgb::select(diffuse_active, diffuse, none)
            + Rgb::select(sheen_active, sheen, none);
        let ok = ci != zero && value.sum().abs() < R::c(f32::INFINITY);
        Rgb::select(ok, value, none)
    }

    /// The density of `sample_mi` (Mitsuba's argument order, as `eval_mi`).
    #[inline(always)]
    pub(crate) fn pdf_mi(&self, mi_wi: V3<R>, mi_wo: V3<R>) -> R {
        let zero = R::c(0.0);
        let ci = mi_wi.z;
        let h = self.half(mi_wi, mi_wo);
        let [p_sr, p_st, p_cc, p_di] = self.probabilities(h.front, h.f_d);
        let den = h.eta_path.mul_add(h.doh, h.dih);
        // The Jacobian of the lobe that applies, over one division.
        let refr = self.has_spec_trans && !h.reflect;
        let dwh_dwo = (R::select(refr, h.eta_path * h.eta_path * h.doh, R::c(1.0)) / R::select(refr, den * den, h.doh * 4.0)).abs();
        let spec_pdf = self.spec.ggx_visible_pdf(mi_wi.mulsign(ci), h.wh) * dwh_dwo;
        let refl_macmic = h.refl_ok && h.reflect;
        let cc_pdf = R::select(h.wh.z < zero, zero, h.wh.z * self.gtr1_d(h.wh)) * dwh_dwo;
        let pdf = R::select(refl_macmic, p_sr * spec_pdf, zero)
            + R::select(h.reflect, p_di * FRAC_1_PI * mi_wo.z.max(zero), zero)
            + R::select(self.has_spec_trans && h.refr_ok && h.refract, p_st * spec_pdf, zero)
            + R::select(self.has_clearcoat && refl_macmic, p_cc * cc_pdf, zero);
        let ok = ci != zero && (h.front || (self.has_spec_trans && self.bsdf > zero)) && pdf < R::c(f32::INFINITY);
        R::select(ok, pdf, zero)
    }
}

#[inline(always)]
pub(crate) fn eval_lanes<R: Real, const CC: bool, const ST: bool>(k: &PrincipledLanes, wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut Rgbs) {
    let k = (*k).fixed::<CC, ST>().cast::<R>();
    for i in 0..LANES {
        let f = k.eval_mi(V3::from_vec3(wo.get(i)), V3::from_vec3(wi.get(i)));
        out.set(i, Rgb::select(valid[i] != 0.0, f, Rgb::splat(R::c(0.0))).value());
    }
}

#[inline(always)]
pub(crate) fn pdf_lanes<R: Real, const CC: bool, const ST: bool>(k: &PrincipledLanes, wi: &Dirs, wo: &Dirs, valid: &Mask, out: &mut [f32; LANES]) {
    let k = (*k).fixed::<CC, ST>().cast::<R>();
    for i in 0..LANES {
        let p = k.pdf_mi(V3::from_vec3(wo.get(i)), V3::from_vec3(wi.get(i))).value();
        out[i] = if valid[i] != 0.0 { p } else { 0.0 };
    }
}

/// One sample record; `ok` false means "no sample" (zeros, lobe 0, η 1).
pub(crate) struct LaneSample<R> {
    pub wi: V3<R>,
    pub weight: Rgb<R>,
    pub pdf: R,
    pub lobe: u32,
    pub eta: R,
    pub ok: bool,
}

impl<R: Real> PrincipledLanes<R> {
    /// Draw a lobe with u.x by its probability, then a direction from it with
    /// (u.y, u.z); weight = f |cos θi| / pdf. `mi_wi` is our `wo`. The scalar
    /// `sample` is this, once.
    #[inline(always)]
    pub(crate) fn sample_mi(&self, mi_wi: V3<R>, u: V3<R>, valid: f32) -> LaneSample<R> {
        let (zero, one) = (R::c(0.0), R::c(1.0));
        let ci = mi_wi.z;
        let front = ci > zero;
        let (u1, u2) = (u.y, u.z);
        let (m_spec, _) = self.spec.sample(mi_wi.mulsign(ci), u1, u2);
        let dot_s = mi_wi.dot(m_spec);
        let (f_d, cos_t, eta_it, eta_ti) = dielectric(dot_s, self.eta);
        let [_, p_st, p_cc, p_di] = self.probabilities(front, f_d);
        let s1 = u.x;
        let pick_diffuse = s1 < p_di;
        let pick_cc = !pick_diffuse && self.has_clearcoat && s1 < p_di + p_cc;
        let pick_st = !pick_diffuse && !pick_cc && self.has_spec_trans && s1 < p_di + p_cc + p_st;

        // Diffuse: cosine-weighted hemisphere.
        let (dx, dy) = disk_concentric(u1, u2);
        let w_diff = V3::new(dx, dy, (one - dx.mul_add(dx, dy * dy)).max(zero).sqrt());
        // Clearcoat: a GTR1 normal, reflected.
        let (sp, cp) = (u1 * TAU).sin_cos();
        let cos2 = (one - ((one - u2) * self.cc_ln_a2).exp()) / (one - self.cc_a2);
        let sin_t = (one - cos2).max(zero).sqrt();
        let m_cc = V3::new(cp * sin_t, sp * sin_t, cos2.max(zero).sqrt());
        // Main lobe: the visible GGX normal, reflected or refracted.
        let m = V3::select(pick_cc, m_cc, m_spec);
        let dot_m = mi_wi.dot(m);
        let w_refl = m.mul_add(dot_m * 2.0, -mi_wi);
        let w_refr = m_spec.mul_add(dot_s.mul_add(eta_ti, cos_t), -mi_wi.scale(eta_ti));
        let wi = V3::select(pick_diffuse, w_diff, V3::select(pick_st, w_refr, w_refl));
        let ms = m.mulsign(ci);
        let (a, b) = (mi_wi.dot(ms), wi.dot(ms));
        let facet_ok = if pick_st { a > zero && -b > zero && ci * wi.z < zero } else { a > zero && b > zero && ci * wi.z > zero };
        let dir_ok = if pick_diffuse { ci * wi.z > zero } else { facet_ok };

        let pdf = self.pdf_mi(mi_wi, wi);
        let f = self.eval_mi(mi_wi, wi);
        let weight = f * (wi.z.abs() / pdf);
        let inf = R::c(f32::INFINITY);
        let ok = valid != 0.0
            && ci != zero
            && (front || self.bsdf > zero)
            && dir_ok
            && pdf > zero
            && pdf < inf
            && weight.sum().abs() < inf;
        let lobe = if pick_diffuse {
            Lobe::DIFFUSE_REFLECTION.0
        } else if pick_st {
            Lobe::GLOSSY_TRANSMISSION.0
        } else {
            Lobe::GLOSSY_REFLECTION.0
        };
        LaneSample {
            wi: V3::select(ok, wi, V3::splat(zero)),
            weight: Rgb::select(ok, weight, Rgb::splat(zero)),
            pdf: R::select(ok, pdf, zero),
            lobe: if ok { lobe } else { 0 },
            eta: R::select(ok && pick_st, eta_it, one),
            ok,
        }
    }
}

#[inline(always)]
pub(crate) fn sample_lanes<R: Real, const CC: bool, const ST: bool>(k: &PrincipledLanes, wo: &Dirs, u: &Dirs, valid: &Mask, out: &mut SampleLanes) {
    let k = (*k).fixed::<CC, ST>().cast::<R>();
    for i in 0..LANES {
        let s = k.sample_mi(V3::from_vec3(wo.get(i)), V3::from_vec3(u.get(i)), valid[i]);
        out.wi.set(i, s.wi.value());
        out.weight.set(i, s.weight.value());
        out.pdf[i] = s.pdf.value();
        out.lobe[i] = s.lobe;
        out.eta[i] = s.eta.value();
    }
}
