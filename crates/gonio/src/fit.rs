//! Parameter derivatives for the fitter: f(wi, wo) and ∂f/∂θ of a model's
//! formula over a batch of direction pairs, by forward-mode dual numbers
//! ([`Dual`]) through the same formula the model's `eval` runs in f32 (so
//! the derivative is exact for the formula as coded, not a finite difference).
//!
//! Each fittable form has a parameter layout ([`Form::params`], the model's
//! Mitsuba names and their sizes: 3 for rgb), flattened into one θ vector.
//! The Jacobian is laid out (pair, channel, parameter), row-major.

use crate::bsdf::principled_lanes::{eta_from_specular, PointValues, PrincipledLanes, Switches};
use crate::bsdf::{cook_torrance, roughconductor, roughplastic, ward};
use crate::error::{Error, Result};
use crate::geometry::Vec3;
use crate::microfacet::{Distribution, Microfacet};
use crate::real::{Dual, Real, V3};
use rayon::prelude::*;
use std::f32::consts::FRAC_1_PI;

/// A model formula with analytic derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Form {
    /// `cook_torrance` with a dielectric Fresnel (relative IOR `int_ior`, `ext_ior` = 1).
    CookTorranceDielectric,
    /// `cook_torrance` with a conductor Fresnel (`eta`, `k`).
    CookTorranceConductor,
    /// `ward` (αu, αv).
    Ward,
    /// `roughconductor` with the separable Smith G (`height_correlated` false), Beckmann or GGX:
    /// the model's own formula (`roughconductor::eval_lane`).
    RoughConductor(Distribution),
    /// `roughplastic` on its interpolated tables (`tables = "interpolated"`, `nonlinear` and
    /// `height_correlated` false), Beckmann or GGX: the model's own formula (`roughplastic::Coating`).
    RoughPlastic(Distribution),
    /// `principled` in reflection (isotropic, no `spec_trans`): the model's own formula (`principled_lanes.rs`).
    Principled,
}

pub const FORMS: &[(&str, &str, Form)] = &[
    ("cook_torrance", "dielectric", Form::CookTorranceDielectric),
    ("cook_torrance", "conductor", Form::CookTorranceConductor),
    ("ward", "", Form::Ward),
    ("roughconductor", "beckmann", Form::RoughConductor(Distribution::Beckmann)),
    ("roughconductor", "ggx", Form::RoughConductor(Distribution::Ggx)),
    ("principled", "", Form::Principled),
    ("roughplastic", "beckmann", Form::RoughPlastic(Distribution::Beckmann)),
    ("roughplastic", "ggx", Form::RoughPlastic(Distribution::Ggx)),
];

impl Form {
    /// The form of a model and variant ("" when the model has one), or an error naming them.
    pub fn get(model: &str, variant: &str) -> Result<Form> {
        FORMS
            .iter()
            .find(|(m, v, _)| *m == model && *v == variant)
            .map(|x| x.2)
            .ok_or_else(|| Error::value(model, "variant", format!("no analytic derivatives for '{model}' variant '{variant}'")))
    }

    /// The parameters θ, in order, with their sizes.
    pub fn params(self) -> &'static [(&'static str, usize)] {
        match self {
            Form::CookTorranceDielectric => &[("diffuse_reflectance", 3), ("specular_reflectance", 3), ("alpha", 1), ("int_ior", 1)],
            Form::CookTorranceConductor => {
                &[("diffuse_reflectance", 3), ("specular_reflectance", 3), ("alpha", 1), ("eta", 3), ("k", 3)]
            }
            Form::Ward => &[("diffuse_reflectance", 3), ("specular_reflectance", 3), ("alpha_u", 1), ("alpha_v", 1)],
            Form::RoughConductor(_) => &[("specular_reflectance", 3), ("alpha_u", 1), ("alpha_v", 1), ("eta", 3), ("k", 3)],
            Form::RoughPlastic(_) => &[("diffuse_reflectance", 3), ("specular_reflectance", 3), ("alpha", 1), ("int_ior", 1)],
            Form::Principled => &[
                ("base_color", 3),
                ("roughness", 1),
                ("metallic", 1),
                ("specular", 1),
                ("spec_tint", 1),
                ("sheen", 1),
                ("sheen_tint", 1),
                ("flatness", 1),
                ("clearcoat", 1),
                ("clearcoat_gloss", 1),
            ],
        }
    }

    /// The number of scalars in θ.
    pub fn len(self) -> usize {
        self.params().iter().map(|p| p.1).sum()
    }

    /// f(wi, wo) over any Real given θ (already lifted to R) and the form's [`Constants`] of θ.
    #[inline(always)]
    fn f<R: Real>(self, t: &[R], k: &Constants<R>, wi: Vec3, wo: Vec3) -> [R; 3] {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return [R::c(0.0); 3];
        }
        let kd = [t[0], t[1], t[2]];
        let ks = [t[3], t[4], t[5]];
        let g = match (self, k) {
            (_, Constants::Principled(k)) => {
                let f = k.eval_mi(V3::from_vec3(wo), V3::from_vec3(wi));
                return [f.x, f.y, f.z];
            }
            (_, Constants::RoughConductor(k)) => {
                let f = roughconductor::eval_lane(k, V3::from_vec3(wi), V3::from_vec3(wo), 1.0);
                return [f.x, f.y, f.z];
            }
            (_, Constants::RoughPlastic(mf, table, internal)) => {
                let c = roughplastic::Coating {
                    mf: *mf,
                    eta: t[7],
                    inv_eta_2: (t[7] * t[7]).recip(),
                    transmittance: table,
                    internal_reflectance: *internal,
                    nonlinear: false,
                };
                return c.eval(kd, ks, wi, wo).f;
            }
            (Form::CookTorranceDielectric, _) => {
                cook_torrance::glossy_real(ks, t[6], cook_torrance::FresnelReal::Dielectric(t[7]), wi, wo)
            }
            (Form::CookTorranceConductor, _) => cook_torrance::glossy_real(
                ks,
                t[6],
                cook_torrance::FresnelReal::Conductor([t[7], t[8], t[9]], [t[10], t[11], t[12]]),
                wi,
                wo,
            ),
            (Form::Ward, _) => ward::glossy_real(ks, t[6], t[7], wi, wo),
            _ => unreachable!("{self:?} has its constants"),
        };
        [0, 1, 2].map(|j| kd[j] * FRAC_1_PI + g[j])
    }

    /// What f needs of θ besides θ itself, made once per batch.
    fn constants<R: Real>(self, t: &[R]) -> Result<Constants<R>> {
        Ok(match self {
            Form::Principled => Constants::Principled(principled_constants(t)),
            Form::RoughConductor(dist) => Constants::RoughConductor(roughconductor::LaneConstants {
                mf: Microfacet::from_alpha(dist, t[3], t[4], false),
                tint: V3::new(t[0], t[1], t[2]),
                eta: V3::new(t[5], t[6], t[7]),
                k: V3::new(t[8], t[9], t[10]),
            }),
            Form::RoughPlastic(dist) => {
                let (a, e) = (roughplastic::GRID_ALPHA, roughplastic::GRID_ETA);
                let (table, internal) = roughplastic::interpolated_tables(dist, t[6], t[7]).ok_or_else(|| {
                    let why = format!(
                        "alpha = {} or the relative IOR {} is outside the interpolated tables (alpha {}-{}, IOR {}-{})",
                        t[6].value(),
                        t[7].value(),
                        a.0,
                        a.1,
                        e.0,
                        e.1
                    );
                    Error::value("roughplastic", "alpha", why)
                })?;
                Constants::RoughPlastic(Microfacet::from_alpha(dist, t[6], t[6], false), table, internal)
            }
            _ => Constants::None,
        })
    }
}

/// A form's per-batch constants: principled's lobes, roughconductor's lane constants,
/// roughplastic's microfacet and interpolated tables (T(cos θ), F_int).
enum Constants<R: Real> {
    None,
    Principled(PrincipledLanes<R>),
    RoughConductor(roughconductor::LaneConstants<R>),
    RoughPlastic(Microfacet<R>, Vec<R>, R),
}

/// The constants of principled's f for wi, wo above the surface, for the model's own formula
/// (`PrincipledLanes::eval_mi`, Mitsuba's argument order) over dual numbers,
/// with every reflection lobe switched on (a lobe whose parameter is 0 adds 0,
/// as Mitsuba's flags) and no anisotropy or transmission. θ = [base_color (3),
/// roughness, metallic, specular, spec_tint, sheen, sheen_tint, flatness,
/// clearcoat, clearcoat_gloss].
fn principled_constants<R: Real>(t: &[R]) -> PrincipledLanes<R> {
    let p = PointValues {
        base: V3::new(t[0], t[1], t[2]),
        roughness: t[3],
        anisotropic: R::c(0.0),
        metallic: t[4],
        spec_trans: R::c(0.0),
        eta: eta_from_specular(t[5]),
        spec_tint: t[6],
        sheen: t[7],
        sheen_tint: t[8],
        flatness: t[9],
        clearcoat: t[10],
        clearcoat_gloss: t[11],
    };
    let sw = Switches {
        has_anisotropic: false,
        has_spec_trans: false,
        has_sheen: true,
        has_sheen_tint: true,
        has_flatness: true,
        has_spec_tint: true,
        has_metallic: true,
        has_clearcoat: true,
        spec_srate: 1.0,
        clearcoat_srate: 1.0,
        diff_refl_srate: 1.0,
    };
    PrincipledLanes::new(&p, &sw, true).fixed::<true, false>()
}

fn run<const N: usize>(form: Form, theta: &[f32], wi: &[Vec3], wo: &[Vec3], f: &mut [f32], jac: &mut [f32]) -> Result<()> {
    let p = theta.len();
    let t: Vec<Dual<N>> = theta.iter().enumerate().map(|(j, &v)| Dual::var(v, j)).collect();
    let k = form.constants(&t)?;
    const CHUNK: usize = 1024;
    f.par_chunks_mut(3 * CHUNK).zip(jac.par_chunks_mut(3 * p * CHUNK)).enumerate().for_each(|(c, (fc, jc))| {
        let base = c * CHUNK;
        for i in 0..fc.len() / 3 {
            let r = form.f(&t, &k, wi[base + i], wo[base + i]);
            for ch in 0..3 {
                fc[3 * i + ch] = r[ch].v;
                jc[(3 * i + ch) * p..(3 * i + ch + 1) * p].copy_from_slice(&r[ch].d[..p]);
            }
        }
    });
    Ok(())
}

/// f (n × 3) and ∂f/∂θ (n × 3 × len) of `form` at θ on the pairs (wi, wo).
pub fn eval_grad(form: Form, theta: &[f32], wi: &[Vec3], wo: &[Vec3], f: &mut [f32], jac: &mut [f32]) -> Result<()> {
    let (n, p) = (wi.len(), form.len());
    let name = FORMS.iter().find(|x| x.2 == form).map_or("fit", |x| x.0);
    if theta.len() != p {
        return Err(Error::value(name, "theta", format!("expected {p} parameters, got {}", theta.len())));
    }
    if wo.len() != n || f.len() != 3 * n || jac.len() != 3 * n * p {
        return Err(Error::value(name, "wo", format!("{n} wi but {} wo, {} f and {} jacobian entries", wo.len(), f.len(), jac.len())));
    }
    if let Some(j) = theta.iter().position(|v| !v.is_finite()) {
        return Err(Error::value(name, "theta", format!("parameter {j} is not finite ({})", theta[j])));
    }
    if p <= 8 {
        run::<8>(form, theta, wi, wo, f, jac)
    } else {
        run::<16>(form, theta, wi, wo, f, jac)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::Context;
    use crate::catalogue::load;
    use crate::geometry::spherical_direction;
    use crate::params::{Dict, Value};

    fn dirs() -> (Vec<Vec3>, Vec<Vec3>) {
        let mut wi = vec![];
        let mut wo = vec![];
        for a in 0..9 {
            for b in 0..7 {
                wo.push(spherical_direction(0.1 + 0.17 * a as f32, 0.3 * b as f32));
                // Near the mirror direction (the peak) and away from it.
                wi.push(spherical_direction(0.12 + 0.16 * a as f32 + 0.01 * b as f32, 0.3 * b as f32 + 3.0 + 0.05 * a as f32));
            }
        }
        (wi, wo)
    }

    /// An independent f64 implementation of the three forms (the papers' closed forms).
    fn f64_eval(form: Form, t: &[f64], wi: Vec3, wo: Vec3) -> [f64; 3] {
        let (wi, wo) = (wi.as_dvec3(), wo.as_dvec3());
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return [0.0; 3];
        }
        let h = (wi + wo).normalize();
        let pi = std::f64::consts::PI;
        let (c2, t2) = (h.z * h.z, (h.x * h.x + h.y * h.y) / (h.z * h.z));
        let conductor = |c: f64, eta: f64, k: f64| -> f64 {
            // Born & Wolf: r_s, r_p of the complex IOR η + ik (pbrt-v3 FrConductor).
            let s2 = 1.0 - c * c;
            let t0 = eta * eta - k * k - s2;
            let a2b2 = (t0 * t0 + 4.0 * eta * eta * k * k).sqrt();
            let a = (0.5 * (a2b2 + t0)).sqrt();
            let rs = (a2b2 + c * c - 2.0 * a * c) / (a2b2 + c * c + 2.0 * a * c);
            let rp = rs * (a2b2 * c * c + s2 * s2 - 2.0 * a * c * s2) / (a2b2 * c * c + s2 * s2 + 2.0 * a * c * s2);
            0.5 * (rs + rp)
        };
        if let Form::RoughConductor(dist) = form {
            // Walter et al. 2007's anisotropic D and G1 (α² tan²θ projected on the azimuth; Beckmann's
            // G1 by their rational approximation, as Mitsuba), αu = t[3], αv = t[4].
            let (au, av) = (t[3], t[4]);
            let g1 = |v: glam::DVec3| -> f64 {
                let at2 = (au * au * v.x * v.x + av * av * v.y * v.y) / (v.z * v.z);
                if dist == Distribution::Ggx {
                    2.0 / (1.0 + (1.0 + at2).sqrt())
                } else {
                    let a = 1.0 / at2.sqrt();
                    if a >= 1.6 { 1.0 } else { (3.535 * a + 2.181 * a * a) / (1.0 + 2.276 * a + 2.577 * a * a) }
                }
            };
            let e = (h.x / au).powi(2) + (h.y / av).powi(2);
            let d = if dist == Distribution::Ggx {
                1.0 / (pi * au * av * (e + c2).powi(2))
            } else {
                (-e / c2).exp() / (pi * au * av * c2 * c2)
            };
            let s = d * g1(wi) * g1(wo) / (4.0 * wi.z * wo.z);
            return [0, 1, 2].map(|j| t[j] * conductor(wo.dot(h), t[5 + j], t[8 + j]) * s);
        }
        let g = match form {
            Form::Ward => {
                let d = (-((h.x / t[6]).powi(2) + (h.y / t[7]).powi(2)) / c2).exp() / (pi * t[6] * t[7] * c2 * c2);
                [1.0; 3].map(|_| d / (4.0 * wi.dot(h).powi(2)))
            }
            _ => {
                let d = (-t2 / (t[6] * t[6])).exp() / (pi * t[6] * t[6] * c2 * c2);
                let vg = (2.0 * h.z * wo.z / wo.dot(h)).min(2.0 * h.z * wi.z / wo.dot(h)).min(1.0);
                let c = wi.dot(h);
                let fr = |j: usize| -> f64 {
                    if form == Form::CookTorranceDielectric {
                        let eta = t[7];
                        let ct = (1.0 - (1.0 - c * c) / (eta * eta)).max(0.0).sqrt();
                        let rs = (c - eta * ct) / (c + eta * ct);
                        let rp = (ct - eta * c) / (ct + eta * c);
                        0.5 * (rs * rs + rp * rp)
                    } else {
                        conductor(c, t[7 + j], t[10 + j])
                    }
                };
                [0, 1, 2].map(|j| fr(j) * d * vg / (4.0 * wi.z * wo.z))
            }
        };
        [0, 1, 2].map(|j| t[j] * std::f64::consts::FRAC_1_PI + t[3 + j] * g[j])
    }

    /// ∂f/∂θ (f32 duals) against central differences of the f64 closed forms at steps ±h·max(|θ|, 0.1).
    fn check(form: Form, theta: &[f32]) {
        let (wi, wo) = dirs();
        let (n, p) = (wi.len(), theta.len());
        let mut f = vec![0.0; 3 * n];
        let mut jac = vec![0.0; 3 * n * p];
        eval_grad(form, theta, &wi, &wo, &mut f, &mut jac).unwrap();
        let mut checked = 0;
        for i in 0..n {
            for j in 0..p {
                let h = 1e-3 * (theta[j].abs() as f64).max(0.1);
                let mut a: Vec<f64> = theta.iter().map(|&x| x as f64).collect();
                let mut b = a.clone();
                a[j] += h;
                b[j] -= h;
                let (fa, fb) = (f64_eval(form, &a, wi[i], wo[i]), f64_eval(form, &b, wi[i], wo[i]));
                for ch in 0..3 {
                    let fd = (fa[ch] - fb[ch]) / (2.0 * h);
                    let an = jac[(3 * i + ch) * p + j] as f64;
                    let scale = fd.abs().max(1e-3 * f[3 * i + ch].abs() as f64).max(1e-6);
                    assert!((an - fd).abs() <= 2e-3 * scale + 1e-5, "{form:?} pair {i} ch {ch} ∂/∂θ{j}: analytic {an}, FD {fd}");
                    checked += (fd.abs() > 1e-4) as usize;
                }
            }
        }
        assert!(checked > n, "{form:?}: too few nonzero derivatives ({checked})");
    }

    #[test]
    fn derivatives_match_central_differences() {
        check(Form::CookTorranceDielectric, &[0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.25, 1.6]);
        check(Form::CookTorranceConductor, &[0.1, 0.05, 0.0, 0.8, 0.7, 0.9, 0.3, 0.2, 0.9, 1.4, 3.9, 2.4, 1.8]);
        check(Form::Ward, &[0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.15, 0.35]);
        for d in [Distribution::Beckmann, Distribution::Ggx] {
            check(Form::RoughConductor(d), &[0.9, 0.8, 0.7, 0.3, 0.3, 0.2, 0.9, 1.4, 3.9, 2.4, 1.8]);
        }
    }

    fn dict(pairs: &[(&str, Value)]) -> Dict {
        Dict(pairs.iter().map(|(k, v)| (k.to_string(), v.clone())).collect())
    }

    #[test]
    fn values_are_the_models_eval() {
        let (wi, wo) = dirs();
        let rgb = |a: f32, b: f32, c: f32| Value::List(vec![Value::Float(a as f64), Value::Float(b as f64), Value::Float(c as f64)]);
        let cases = [
            (Form::CookTorranceDielectric, vec![0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.25, 1.6], dict(&[
                ("type", Value::Str("cook_torrance".into())), ("diffuse_reflectance", rgb(0.2, 0.3, 0.4)),
                ("specular_reflectance", rgb(0.5, 0.6, 0.7)), ("alpha", Value::Float(0.25)), ("int_ior", Value::Float(1.6)),
                ("ext_ior", Value::Float(1.0))])),
            (Form::CookTorranceConductor, vec![0.1, 0.05, 0.0, 0.8, 0.7, 0.9, 0.3, 0.2, 0.9, 1.4, 3.9, 2.4, 1.8], dict(&[
                ("type", Value::Str("cook_torrance".into())), ("diffuse_reflectance", rgb(0.1, 0.05, 0.0)),
                ("specular_reflectance", rgb(0.8, 0.7, 0.9)), ("alpha", Value::Float(0.3)), ("eta", rgb(0.2, 0.9, 1.4)),
                ("k", rgb(3.9, 2.4, 1.8))])),
            (Form::Ward, vec![0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.15, 0.35], dict(&[
                ("type", Value::Str("ward".into())), ("diffuse_reflectance", rgb(0.2, 0.3, 0.4)),
                ("specular_reflectance", rgb(0.5, 0.6, 0.7)), ("alpha_u", Value::Float(0.15)), ("alpha_v", Value::Float(0.35))])),
            (Form::RoughConductor(Distribution::Beckmann), vec![0.9, 0.8, 0.7, 0.15, 0.35, 0.2, 0.9, 1.4, 3.9, 2.4, 1.8], dict(&[
                ("type", Value::Str("roughconductor".into())), ("distribution", Value::Str("beckmann".into())),
                ("specular_reflectance", rgb(0.9, 0.8, 0.7)), ("alpha_u", Value::Float(0.15)), ("alpha_v", Value::Float(0.35)),
                ("eta", rgb(0.2, 0.9, 1.4)), ("k", rgb(3.9, 2.4, 1.8))])),
            (Form::RoughConductor(Distribution::Ggx), vec![0.9, 0.8, 0.7, 0.15, 0.35, 0.2, 0.9, 1.4, 3.9, 2.4, 1.8], dict(&[
                ("type", Value::Str("roughconductor".into())), ("distribution", Value::Str("ggx".into())),
                ("specular_reflectance", rgb(0.9, 0.8, 0.7)), ("alpha_u", Value::Float(0.15)), ("alpha_v", Value::Float(0.35)),
                ("eta", rgb(0.2, 0.9, 1.4)), ("k", rgb(3.9, 2.4, 1.8))])),
        ];
        for (form, theta, d) in cases {
            let b = load(&d).unwrap();
            let n = wi.len();
            let (mut f, mut jac) = (vec![0.0; 3 * n], vec![0.0; 3 * n * theta.len()]);
            eval_grad(form, &theta, &wi, &wo, &mut f, &mut jac).unwrap();
            for i in 0..n {
                let e = b.bsdf.eval(&Context::default(), wi[i], wo[i]);
                for ch in 0..3 {
                    // The same formula (an ulp from glam's vector ops and the dual division's reciprocal).
                    let tol = 1e-6 * e[ch].abs() + 1e-9;
                    assert!((f[3 * i + ch] - e[ch]).abs() <= tol, "{form:?} pair {i}: {} vs {}", f[3 * i + ch], e[ch]);
                }
            }
        }
    }

    /// The form against the model it runs: f equals `model(θ)`'s eval within `vtol` (relative), and
    /// ∂f/∂θⱼ its central differences at steps `step(θⱼ)` within `dtol` (relative; f32 evals, so looser
    /// than the closed forms above), with at least `min_nonzero` derivatives away from 0.
    fn check_against_model(form: Form, theta: &[f32], model: impl Fn(&[f32]) -> crate::catalogue::Loaded, vtol: f32,
                           step: impl Fn(f32) -> f32, dtol: f64, min_nonzero: usize) {
        let (wi, wo) = dirs();
        let (n, p) = (wi.len(), theta.len());
        let (mut f, mut jac) = (vec![0.0; 3 * n], vec![0.0; 3 * n * p]);
        eval_grad(form, theta, &wi, &wo, &mut f, &mut jac).unwrap();
        let b = model(theta);
        for i in 0..n {
            let e = b.bsdf.eval(&Context::default(), wi[i], wo[i]);
            for ch in 0..3 {
                assert!((f[3 * i + ch] - e[ch]).abs() <= vtol * e[ch].abs() + 1e-9, "{form:?} pair {i} ch {ch}: {} vs {}", f[3 * i + ch], e[ch]);
            }
        }
        let mut checked = 0;
        for j in 0..p {
            let h = step(theta[j]);
            let (mut a, mut c) = (theta.to_vec(), theta.to_vec());
            a[j] += h;
            c[j] -= h;
            let (ba, bc) = (model(&a), model(&c));
            for i in 0..n {
                let (fa, fc) = (ba.bsdf.eval(&Context::default(), wi[i], wo[i]), bc.bsdf.eval(&Context::default(), wi[i], wo[i]));
                for ch in 0..3 {
                    let fd = (fa[ch] as f64 - fc[ch] as f64) / (2.0 * h as f64);
                    let an = jac[(3 * i + ch) * p + j] as f64;
                    let scale = fd.abs().max(an.abs()).max(1e-2 * f[3 * i + ch].abs() as f64).max(1e-5);
                    assert!((an - fd).abs() <= dtol * scale, "{form:?} ∂f/∂θ{j} pair {i} ch {ch}: analytic {an}, FD {fd}");
                    checked += (fd.abs() > 1e-4) as usize;
                }
            }
        }
        assert!(checked > min_nonzero, "{form:?}: too few nonzero derivatives ({checked})");
    }

    /// principled: the model's own formula (steps of 1e-2 on the unit parameters).
    #[test]
    fn principled_values_and_derivatives_are_the_models() {
        let names = ["roughness", "metallic", "specular", "spec_tint", "sheen", "sheen_tint", "flatness", "clearcoat", "clearcoat_gloss"];
        let model = |t: &[f32]| {
            let mut d = dict(&[("type", Value::Str("principled".into()))]);
            d.0.push(("base_color".into(), Value::List(t[..3].iter().map(|&x| Value::Float(x as f64)).collect())));
            for (k, nm) in names.iter().enumerate() {
                d.0.push((nm.to_string(), Value::Float(t[3 + k] as f64)));
            }
            load(&d).unwrap()
        };
        let theta = [0.6f32, 0.3, 0.2, 0.45, 0.3, 0.6, 0.2, 0.4, 0.3, 0.5, 0.25, 0.7];
        check_against_model(Form::Principled, &theta, model, 2e-5, |_| 1e-2, 2e-2, 6 * dirs().0.len());
    }

    /// roughplastic: the model's eval on its interpolated tables (steps of 1e-3 relative: the tables are
    /// piecewise cubic in ln α and 1/η²); outside the tables, an error.
    #[test]
    fn roughplastic_values_and_derivatives_are_the_models() {
        for dist in [Distribution::Beckmann, Distribution::Ggx] {
            let model = |t: &[f32]| {
                let rgb = |v: &[f32]| Value::List(v.iter().map(|&x| Value::Float(x as f64)).collect());
                load(&dict(&[
                    ("type", Value::Str("roughplastic".into())), ("distribution", Value::Str(dist.name().into())),
                    ("tables", Value::Str("interpolated".into())), ("diffuse_reflectance", rgb(&t[..3])),
                    ("specular_reflectance", rgb(&t[3..6])), ("alpha", Value::Float(t[6] as f64)), ("int_ior", Value::Float(t[7] as f64)),
                    ("ext_ior", Value::Float(1.0)),
                ]))
                .unwrap()
            };
            let theta = [0.3f32, 0.5, 0.2, 0.9, 0.8, 0.7, 0.18, 1.55];
            check_against_model(Form::RoughPlastic(dist), &theta, model, 1e-6, |v| 1e-3 * v.abs().max(0.1), 1e-2, 5 * dirs().0.len());
        }
        let (wi, wo) = dirs();
        let n = wi.len();
        let e = eval_grad(Form::RoughPlastic(Distribution::Ggx), &[0.5, 0.5, 0.5, 1.0, 1.0, 1.0, 0.1, 3.5], &wi, &wo, &mut vec![0.0; 3 * n], &mut vec![0.0; 3 * n * 8])
            .unwrap_err();
        assert!(e.to_string().contains("outside the interpolated tables"), "{e}");
    }

    #[test]
    fn bad_arguments_are_named() {
        let (wi, wo) = dirs();
        let n = wi.len();
        let e = eval_grad(Form::Ward, &[0.1; 7], &wi, &wo, &mut vec![0.0; 3 * n], &mut vec![0.0; 3 * n * 7]).unwrap_err();
        assert!(e.to_string().contains("expected 8 parameters"), "{e}");
        let e = Form::get("ward", "conductor").unwrap_err();
        assert!(e.to_string().contains("no analytic derivatives"), "{e}");
    }
}
