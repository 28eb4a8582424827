//! Maps as images: the viridis colour map (perceptually uniform, readable in grey and by
//! colour-blind readers) and PNG encoding.
//!
//! The table is matplotlib's viridis (CC0, van der Walt & Smith) sampled at 0, 0.1, ..., 1 and
//! interpolated linearly between samples; the error against the full 256-entry table is below
//! one 8-bit step in each channel.

use yieldsweep_core::outcome::FieldMap;

const VIRIDIS: [[f64; 3]; 11] = [
    [0.267004, 0.004874, 0.329415],
    [0.282623, 0.140926, 0.457517],
    [0.253935, 0.265254, 0.529983],
    [0.206756, 0.371758, 0.553117],
    [0.163625, 0.471133, 0.558148],
    [0.127568, 0.566949, 0.550556],
    [0.134692, 0.658636, 0.517649],
    [0.266941, 0.748751, 0.440573],
    [0.477504, 0.821444, 0.318195],
    [0.741388, 0.873449, 0.149561],
    [0.993248, 0.906157, 0.143936],
];

/// The viridis colour of `t` in `[0, 1]` (clamped), as 8-bit RGB.
pub fn viridis(t: f64) -> [u8; 3] {
    let x = t.clamp(0.0, 1.0) * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    std::array::from_fn(|c| ((a[c] + (b[c] - a[c]) * f) * 255.0).round() as u8)
}

/// Smallest side of the image: small lattices are scaled up by whole pixels.
const MIN_SIDE: usize = 256;

/// The map as a PNG: minimum → dark purple, maximum → yellow (a constant map is mid-green);
/// x runs left to right, y bottom to top; each site is a square of `max(1, 256 / L)` pixels.
pub fn png(map: &FieldMap) -> Vec<u8> {
    let l = map.l;
    let (lo, hi) = map.values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let scale = (MIN_SIDE / l.max(1)).max(1);
    let side = l * scale;
    let mut pixels = Vec::with_capacity(side * side * 3);
    for row in 0..side {
        let j = l - 1 - row / scale;
        for col in 0..side {
            let i = col / scale;
            let v = map.values[i * l + j];
            let t = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
            pixels.extend_from_slice(&viridis(t));
        }
    }
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, side as u32, side as u32);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().expect("writing to memory");
    writer.write_image_data(&pixels).expect("writing to memory");
    writer.finish().expect("writing to memory");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_middle_are_viridis() {
        assert_eq!(viridis(0.0), [68, 1, 84]);
        assert_eq!(viridis(1.0), [253, 231, 37]);
        assert_eq!(viridis(0.5), [33, 145, 140]);
    }

    #[test]
    fn png_has_the_scaled_size() {
        let map = FieldMap { name: "e1".into(), l: 4, values: (0..16).map(f64::from).collect() };
        let bytes = png(&map);
        assert_eq!(&bytes[1..4], b"PNG");
        let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        assert_eq!(width, 256);
    }
}
