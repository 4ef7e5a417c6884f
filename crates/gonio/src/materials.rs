//! Named materials: dielectric IORs (Hecht, ~589 nm; the names Mitsuba 3 uses),
//! conductors' complex IOR in linear Rec.709 RGB, and the lecture's diffuse
//! albedo presets. Sources: docs/conventions.md, "Reference data".

use crate::color::Rgb;

/// (name, IOR) of common dielectrics.
pub const IORS: &[(&str, f32)] = &[
    ("vacuum", 1.0),
    ("helium", 1.000036),
    ("hydrogen", 1.000132),
    ("air", 1.000277),
    ("carbon dioxide", 1.00045),
    ("water", 1.3330),
    ("acetone", 1.36),
    ("ethanol", 1.361),
    ("carbon tetrachloride", 1.461),
    ("glycerol", 1.4729),
    ("benzene", 1.501),
    ("silicone oil", 1.52045),
    ("bromine", 1.661),
    ("water ice", 1.31),
    ("fused quartz", 1.458),
    ("pyrex", 1.470),
    ("acrylic glass", 1.49),
    ("polypropylene", 1.49),
    ("bk7", 1.5046),
    ("sodium chloride", 1.544),
    ("amber", 1.55),
    ("pet", 1.5750),
    ("diamond", 2.419),
];

pub fn ior(name: &str) -> Option<f32> {
    let key = name.trim().to_ascii_lowercase();
    IORS.iter().find(|(n, _)| *n == key).map(|(_, v)| *v)
}

/// A conductor's complex IOR η + i k per RGB channel.
#[derive(Clone, Copy, Debug)]
pub struct Metal {
    pub name: &'static str,
    pub description: &'static str,
    pub eta: [f32; 3],
    pub k: [f32; 3],
}

/// Values to f32 precision (tables that quote them usually round to 4 decimals); the
/// same RGB reduction of the Palik/Luxpop spectra that Mitsuba 3's RGB variants load.
pub const METALS: &[Metal] = &[
    Metal { name: "Au", description: "gold", eta: [0.143036, 0.375307, 1.442045], k: [3.982997, 2.385556, 1.603359] },
    Metal { name: "Ag", description: "silver", eta: [0.155276, 0.116728, 0.138388], k: [4.828354, 3.122222, 2.146901] },
    Metal { name: "Cu", description: "copper", eta: [0.201005, 0.923750, 1.102215], k: [3.913262, 2.453045, 2.142090] },
    Metal { name: "Al", description: "aluminium", eta: [1.657501, 0.880405, 0.521244], k: [9.223811, 6.269502, 4.837004] },
    Metal { name: "Cr", description: "chromium", eta: [4.369668, 2.916505, 1.654905], k: [5.206547, 4.231306, 3.754699] },
];

pub fn metal(name: &str) -> Option<&'static Metal> {
    METALS.iter().find(|m| m.name.eq_ignore_ascii_case(name.trim()))
}

impl Metal {
    pub fn eta_rgb(&self) -> Rgb {
        Rgb::from_array(self.eta)
    }
    pub fn k_rgb(&self) -> Rgb {
        Rgb::from_array(self.k)
    }
}

/// A diffuse albedo preset: a range (lo..hi) where the lecture gives one.
#[derive(Clone, Copy, Debug)]
pub struct AlbedoPreset {
    pub name: &'static str,
    pub lo: [f32; 3],
    pub hi: [f32; 3],
}

impl AlbedoPreset {
    /// The middle of the range.
    pub fn rgb(&self) -> Rgb {
        (Rgb::from_array(self.lo) + Rgb::from_array(self.hi)) * 0.5
    }
}

const fn grey(name: &'static str, v: f32) -> AlbedoPreset {
    AlbedoPreset { name, lo: [v, v, v], hi: [v, v, v] }
}
const fn pct(name: &'static str, lo: [f32; 3], hi: [f32; 3]) -> AlbedoPreset {
    AlbedoPreset { name, lo: [lo[0] / 100.0, lo[1] / 100.0, lo[2] / 100.0], hi: [hi[0] / 100.0, hi[1] / 100.0, hi[2] / 100.0] }
}

pub const ALBEDO_PRESETS: &[AlbedoPreset] = &[
    grey("clouds", 0.80),
    grey("fresh snow", 0.80),
    grey("old snow", 0.40),
    grey("grass", 0.30),
    grey("soil", 0.15),
    grey("rivers", 0.07),
    grey("ocean", 0.03),
    pct("rhodes office desk", [35.0, 35.0, 34.0], [35.0, 35.0, 34.0]),
    pct("notebook paper", [89.0, 80.0, 71.0], [89.0, 80.0, 71.0]),
    pct("plate", [83.0, 81.0, 71.0], [83.0, 81.0, 71.0]),
    pct("paper plate", [82.0, 80.0, 78.0], [82.0, 80.0, 78.0]),
    pct("wood", [50.0, 30.0, 19.0], [80.0, 53.0, 34.0]),
    pct("office wall paint", [64.0, 60.0, 51.0], [64.0, 60.0, 51.0]),
    pct("office door paint", [24.0, 25.0, 22.0], [24.0, 25.0, 22.0]),
    pct("file cabinet gray paint", [6.6, 6.6, 6.4], [6.6, 6.6, 6.4]),
    pct("carpet", [18.0, 15.0, 13.0], [18.0, 15.0, 13.0]),
    pct("dark reddish wood", [18.0, 9.0, 4.0], [33.0, 17.0, 8.0]),
    pct("chair upholstery", [6.5, 6.0, 5.5], [13.0, 12.0, 11.0]),
    pct("plant leaf green", [6.0, 12.0, 5.0], [11.0, 18.0, 8.0]),
    pct("yellow leaf", [27.0, 36.0, 19.0], [31.0, 42.0, 16.0]),
    pct("blue recycle bin plastic", [1.0, 5.0, 25.0], [1.0, 5.0, 25.0]),
];

pub fn albedo_preset(name: &str) -> Option<&'static AlbedoPreset> {
    let key = name.trim().to_ascii_lowercase();
    ALBEDO_PRESETS.iter().find(|p| p.name == key)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fresnel::conductor;

    #[test]
    fn metal_f0_matches_design_table() {
        let expect = [("Au", [0.967, 0.802, 0.324]), ("Ag", [0.975, 0.958, 0.906]), ("Cu", [0.952, 0.620, 0.511]), ("Al", [0.928, 0.918, 0.919]), ("Cr", [0.688, 0.649, 0.687])];
        for (name, f0) in expect {
            let m = metal(name).unwrap();
            for c in 0..3 {
                let r = conductor(1.0, m.eta[c], m.k[c]);
                assert!((r - f0[c]).abs() < 2e-3, "{name}[{c}]: {r} vs {}", f0[c]);
            }
        }
    }
}
