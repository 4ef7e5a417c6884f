//! Spectra to linear Rec.709 RGB, for spectral RGL files.
//!
//! The CIE 1931 2° colour-matching functions are the multi-lobe Gaussian
//! fit of Wyman, Sloan & Shirley 2013 ("Simple Analytic Approximations to
//! the CIE XYZ Color Matching Functions", JCGT 2(2)), within about 1 % of
//! the tabulated functions; XYZ goes to linear Rec.709 with the standard
//! (D65) matrix. The spectrum is integrated piecewise linearly between its
//! samples, and the result is white balanced so that a constant spectrum
//! of value v maps to the grey (v, v, v) (equal-energy white, as a
//! reflectance's "no colour").

/// CIE 1931 x̄, ȳ, z̄ at wavelength `nm` (Wyman et al. 2013, multi-lobe fit).
pub fn cie1931(nm: f64) -> [f64; 3] {
    let g = |x: f64, mu: f64, s1: f64, s2: f64| {
        let t = (x - mu) / if x < mu { s1 } else { s2 };
        (-0.5 * t * t).exp()
    };
    [
        1.056 * g(nm, 599.8, 37.9, 31.0) + 0.362 * g(nm, 442.0, 16.0, 26.7) - 0.065 * g(nm, 501.1, 20.4, 26.2),
        0.821 * g(nm, 568.8, 46.9, 40.5) + 0.286 * g(nm, 530.9, 16.3, 31.1),
        1.217 * g(nm, 437.0, 11.8, 36.0) + 0.681 * g(nm, 459.0, 26.0, 13.8),
    ]
}

/// XYZ to linear Rec.709 / sRGB primaries.
pub const XYZ_TO_REC709: [[f64; 3]; 3] = [
    [3.2404542, -1.5371385, -0.4985314],
    [-0.9692660, 1.8760108, 0.0415560],
    [0.0556434, -0.2040259, 1.0572252],
];

/// Weights W (n × 3) such that rgb = Σ_k S(λ_k) W_k for a spectrum sampled
/// at the sorted wavelengths `nm` and linearly interpolated between them.
pub fn rgb_weights(nm: &[f32]) -> Vec<[f32; 3]> {
    let n = nm.len();
    let mut w = vec![[0f64; 3]; n];
    let mut white = [0f64; 3];
    // 0.25 nm steps over the visible range, tent functions of each sample.
    let (lo, hi, step) = (360.0, 830.0, 0.25);
    let mut l = lo;
    while l <= hi {
        let xyz = cie1931(l);
        let rgb: [f64; 3] = std::array::from_fn(|r| (0..3).map(|c| XYZ_TO_REC709[r][c] * xyz[c]).sum::<f64>() * step);
        for c in 0..3 {
            white[c] += rgb[c];
        }
        // Hat functions of the spectrum samples around l (constant beyond the ends).
        let k = nm.partition_point(|&x| (x as f64) <= l);
        if k == 0 {
            add(&mut w[0], &rgb, 1.0);
        } else if k == n {
            add(&mut w[n - 1], &rgb, 1.0);
        } else {
            let (a, b) = (nm[k - 1] as f64, nm[k] as f64);
            let t = if b > a { (l - a) / (b - a) } else { 0.0 };
            add(&mut w[k - 1], &rgb, 1.0 - t);
            add(&mut w[k], &rgb, t);
        }
        l += step;
    }
    w.iter().map(|x| std::array::from_fn(|c| (x[c] / white[c]) as f32)).collect()
}

fn add(a: &mut [f64; 3], b: &[f64; 3], t: f64) {
    for c in 0..3 {
        a[c] += b[c] * t;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_spectrum_is_grey_and_peaks_are_where_cie_puts_them() {
        let nm: Vec<f32> = (0..33).map(|i| 360.0 + 20.0 * i as f32).collect();
        let w = rgb_weights(&nm);
        for c in 0..3 {
            let s: f32 = w.iter().map(|x| x[c]).sum();
            assert!((s - 1.0).abs() < 1e-5);
        }
        // ȳ peaks near 555 nm, x̄ near 600, z̄ near 445 (CIE 1931).
        let argmax = |c: usize| (3800..7800).map(|i| i as f64 / 10.0).max_by(|a, b| cie1931(*a)[c].partial_cmp(&cie1931(*b)[c]).unwrap()).unwrap();
        assert!((argmax(1) - 555.0).abs() < 6.0);
        assert!((argmax(0) - 599.0).abs() < 6.0);
        assert!((argmax(2) - 446.0).abs() < 6.0);
        // ∫ȳ dλ of the CIE table is 106.857 nm.
        let y: f64 = (3600..8300).map(|i| cie1931(i as f64 / 10.0)[1] * 0.1).sum();
        assert!((y - 106.857).abs() / 106.857 < 0.01, "{y}");
    }
}
