//! The renderer's subsurface step for the `subsurface` material: from the
//! point where light enters, find where it leaves, by probe rays (pbrt-v3
//! §15.4, King et al. 2013). A radius drawn from the dipole profile and a
//! projection axis (the shading normal with probability ½, each tangent ¼)
//! give a probe segment through the surface; every intersection of the
//! segment with the same shape is a candidate, one is chosen uniformly; its
//! density is the sum over the three axes and channels
//! ([`Dipole::pdf_exit`]) over the number of candidates. The returned weight
//! R_d(|p_o − p_i|) / pdf is dimensionless (both per mm²).

use super::ray::Ray;
use super::scene::Scene;
use super::shape::Interaction;
use crate::bssrdf::Dipole;
use crate::color::Rgb;
use crate::sampling::Pcg32;

/// Where the light leaves, and the throughput factor of the move.
pub struct Exit {
    pub it: Interaction,
    pub weight: Rgb,
}

/// Most candidates gathered along one probe segment.
const MAX_HITS: usize = 16;

pub fn exit(scene: &Scene, it: &Interaction, dipole: &Dipole, scale: f32, rng: &mut Pcg32) -> Option<Exit> {
    let p_mm = it.p * scale;
    let probe = dipole.sample_probe(p_mm, &it.frame, rng.next_f32(), [rng.next_f32(), rng.next_f32()])?;
    let (a, b) = (probe.p0 / scale, probe.p1 / scale);
    let seg = b - a;
    let len = seg.length();
    if !(len > 0.0) {
        return None;
    }
    let d = seg / len;
    let mut hits: Vec<Interaction> = Vec::new();
    let (mut o, mut remaining) = (a, len);
    while hits.len() < MAX_HITS && remaining > 0.0 {
        let Some(h) = scene.intersect(&Ray { o, d, tmax: remaining }) else { break };
        if h.shape == it.shape {
            hits.push(h);
        }
        let eps = 1e-4 * h.p.abs().max_element().max(1.0);
        let adv = h.t + eps;
        o += d * adv;
        remaining -= adv;
    }
    if hits.is_empty() {
        return None;
    }
    let k = ((rng.next_f32() * hits.len() as f32) as usize).min(hits.len() - 1);
    let h = hits[k];
    let pdf = dipole.pdf_exit(p_mm, &it.frame, h.p * scale, h.frame.n) / hits.len() as f32;
    if !(pdf > 0.0) {
        return None;
    }
    let r = (h.p - it.p).length() * scale;
    let weight = dipole.rd(r) / pdf;
    if !weight.is_finite() {
        return None;
    }
    Some(Exit { it: h, weight })
}


#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;
    use crate::render::ray::Ray;
    use crate::render::scene::Overrides;

    fn sphere_scene(material: &str, scale: f32) -> Scene {
        let xml = format!(
            r#"<scene version="3.0.0">
  <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film></sensor>
  <shape type="sphere"><float name="radius" value="1"/><bsdf type="subsurface"><string name="material" value="{material}"/><float name="scale" value="{scale}"/></bsdf></shape>
</scene>"#
        );
        let root = crate::render::xml::load_str(&xml, "s.xml", None, &[]).unwrap();
        crate::catalogue::scene::scene(&root, &Overrides::default()).unwrap()
    }

    /// On a sphere of radius R the area within chord distance r of a point
    /// is π r² for r ≤ 2R (Archimedes' hat-box theorem), so the exact
    /// ∫_sphere R_d(|x − x_i|) dA is the plane's ∫₀^{2R} R_d 2πr dr =
    /// R_d · CDF(2R). The probe-ray estimate E[weight] must equal it, per
    /// channel, within 4 standard errors: for a large sphere (no loss) and
    /// for small ones (skin1 red loses 3.3 % at R = 5 mm and 24 % at 2 mm,
    /// because the light would leave beyond the object).
    #[test]
    fn exit_weight_on_a_sphere_is_the_profile_up_to_its_diameter() {
        for (material, scale) in [("skin1", 100.0f32), ("skin1", 5.0), ("skin1", 2.0), ("marble", 2.0)] {
            let scene = sphere_scene(material, scale);
            let it = scene.intersect(&Ray::new(Vec3::new(0.3, 0.2, 5.0), -Vec3::Z)).unwrap();
            let (dipole, sc) = scene.shapes[it.shape].bsdf.bssrdf().unwrap();
            let dipole = dipole.clone();
            let mut rng = Pcg32::new(11, 5);
            let n = 100_000;
            let (mut acc, mut acc2) = ([0f64; 3], [0f64; 3]);
            for _ in 0..n {
                if let Some(e) = exit(&scene, &it, &dipole, sc, &mut rng) {
                    assert_eq!(e.it.shape, it.shape);
                    for c in 0..3 {
                        acc[c] += e.weight[c] as f64;
                        acc2[c] += (e.weight[c] as f64).powi(2);
                    }
                }
            }
            for (c, ch) in dipole.ch.iter().enumerate() {
                let exact = ch.rd_total * ch.radius_cdf_full(2.0 * scale as f64);
                let mean = acc[c] / n as f64;
                let se = ((acc2[c] / n as f64 - mean * mean) / n as f64).sqrt();
                assert!((mean - exact).abs() <= 4.0 * se + 1e-4 * exact, "{material} R = {scale} mm, channel {c}: {mean} ± {se} vs {exact}");
            }
        }
    }
}
