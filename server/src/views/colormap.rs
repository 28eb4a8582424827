//! Maps as images: the viridis colour map (perceptually uniform, readable in grey and by
//! colour-blind readers) over the map's range, or, for a map of a signed quantity whose sign is
//! the point ([`DIVERGING`]: the volume e1, which is zero by symmetry at alpha = 0), ColorBrewer's
//! red-blue diverging map centred at zero; and PNG encoding. The dashboard draws the same choice
//! (`web/plots.js`).
//!
//! The viridis table is matplotlib's (CC0, van der Walt & Smith) sampled at 0, 0.1, ..., 1 and
//! interpolated linearly between samples; the error against the full 256-entry table is below
//! one 8-bit step in each channel. The diverging table is ColorBrewer's 7-class RdBu (Apache 2.0,
//! Brewer), blue for negative, white at zero, red for positive.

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

const RED_BLUE: [[f64; 3]; 7] = [
    [0.129, 0.400, 0.675],
    [0.263, 0.576, 0.765],
    [0.573, 0.773, 0.871],
    [0.969, 0.969, 0.969],
    [0.957, 0.647, 0.510],
    [0.839, 0.376, 0.302],
    [0.698, 0.094, 0.169],
];

/// The maps drawn on the diverging scale centred at zero.
pub const DIVERGING: [&str; 2] = ["e1", "e1_change"];

/// The colour of `t` in `[0, 1]` (clamped) on the table `table`, as 8-bit RGB.
fn interpolate(table: &[[f64; 3]], t: f64) -> [u8; 3] {
    let x = t.clamp(0.0, 1.0) * (table.len() - 1) as f64;
    let i = (x.floor() as usize).min(table.len() - 2);
    let f = x - i as f64;
    let (a, b) = (table[i], table[i + 1]);
    std::array::from_fn(|c| ((a[c] + (b[c] - a[c]) * f) * 255.0).round() as u8)
}

/// The viridis colour of `t` in `[0, 1]` (clamped), as 8-bit RGB.
pub fn viridis(t: f64) -> [u8; 3] {
    interpolate(&VIRIDIS, t)
}

/// The diverging colour of `t` in `[0, 1]` (clamped; 0.5 is zero, white), as 8-bit RGB.
pub fn diverging(t: f64) -> [u8; 3] {
    interpolate(&RED_BLUE, t)
}

/// Smallest side of the image: small lattices are scaled up by whole pixels.
const MIN_SIDE: usize = 256;

/// The map as a PNG: minimum → dark purple, maximum → yellow (a constant map is mid-green); a
/// [`DIVERGING`] map from blue (-m) through white (0) to red (+m), `m` its largest magnitude;
/// x runs left to right, y bottom to top; each site is a square of `max(1, 256 / L)` pixels.
pub fn png(map: &FieldMap) -> Vec<u8> {
    let l = map.l;
    let (mut lo, mut hi) =
        map.values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    let signed = DIVERGING.contains(&map.name.as_str());
    if signed {
        (lo, hi) = (-lo.abs().max(hi.abs()), lo.abs().max(hi.abs()));
    }
    let color = if signed { diverging } else { viridis };
    let scale = (MIN_SIDE / l.max(1)).max(1);
    let side = l * scale;
    let mut pixels = Vec::with_capacity(side * side * 3);
    for row in 0..side {
        let j = l - 1 - row / scale;
        for col in 0..side {
            let i = col / scale;
            let v = map.values[i * l + j];
            let t = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
            pixels.extend_from_slice(&color(t));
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
        assert_eq!(diverging(0.5), [247, 247, 247], "zero is white");
        assert!(
            diverging(0.0)[2] > diverging(0.0)[0] && diverging(1.0)[0] > diverging(1.0)[2],
            "blue below, red above"
        );
    }

    /// The colour of the PNG's pixel at (`x`, `y`) of an 8-by-8 map scaled to 256 pixels.
    fn pixel(png_bytes: &[u8], x: usize, y: usize) -> [u8; 3] {
        let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        reader.next_frame(&mut buf).unwrap();
        let at = ((255 - y * 32) * 256 + x * 32) * 3;
        [buf[at], buf[at + 1], buf[at + 2]]
    }

    #[test]
    fn an_e1_map_is_white_at_zero_whatever_its_range() {
        // Mostly positive: zero is still white, not the low end of the scale.
        let values: Vec<f64> = (0..64).map(|i| if i == 0 { 0.0 } else { 0.01 * f64::from(i) - 0.1 }).collect();
        let e1 = FieldMap { name: "e1".into(), l: 8, values: values.clone() };
        assert_eq!(pixel(&png(&e1), 0, 0), [247, 247, 247]);
        let strain = FieldMap { name: "accumulated_e2".into(), l: 8, values };
        assert_ne!(pixel(&png(&strain), 0, 0), [247, 247, 247], "other maps are viridis over their range");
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
