//! Measures of where strain went: the participation fraction and band width of a map, the
//! fraction of sites that never yielded, and the correlation of two maps.

/// `(sum m)^2 / (N sum m^2)` over the positive part of `m`: 1 for uniform strain, the area
/// fraction for strain carried by a region of uniform intensity.
pub fn participation(map: &[f64]) -> f64 {
    let (s, s2) = map.iter().map(|&v| v.max(0.0)).fold((0.0, 0.0), |(a, b), v| (a + v, b + v * v));
    if s2 <= 0.0 {
        return 0.0;
    }
    s * s / (map.len() as f64 * s2)
}

/// Width, in lattice units perpendicular to the band, of one straight band that wraps once
/// around an `l x l` torus along a diagonal (length `l sqrt 2`) and carries the map's strain:
/// `participation * l / sqrt 2`.
pub fn band_width(map: &[f64], l: usize) -> f64 {
    participation(map) * l as f64 / std::f64::consts::SQRT_2
}

/// Fraction of sites with no plastic event (zero count in an activity map).
pub fn frozen_fraction(activity: &[f64]) -> f64 {
    activity.iter().filter(|&&a| a == 0.0).count() as f64 / activity.len().max(1) as f64
}

/// Pearson correlation coefficient of two maps (0 if either is constant).
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return 0.0;
    }
    sab / (saa * sbb).sqrt()
}

/// Coefficient of variation (std / mean) of a map; 0 for a zero mean.
pub fn coefficient_of_variation(map: &[f64]) -> f64 {
    let n = map.len() as f64;
    let m = map.iter().sum::<f64>() / n;
    if m == 0.0 {
        return 0.0;
    }
    (map.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n).sqrt() / m.abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_diagonal_band_has_its_width() {
        let l = 64;
        let mut m = vec![0.0; l * l];
        // A band of 8 anti-diagonals (i + j mod l in [0, 8)): perpendicular width 8 / sqrt 2.
        for i in 0..l {
            for j in 0..l {
                if (i + j) % l < 8 {
                    m[i * l + j] = 1.0;
                }
            }
        }
        assert!((participation(&m) - 8.0 / 64.0).abs() < 1e-12);
        assert!((band_width(&m, l) - 8.0 / std::f64::consts::SQRT_2).abs() < 1e-9);
        assert_eq!(participation(&[2.0; 16]), 1.0);
    }

    #[test]
    fn correlation_and_frozen_fraction() {
        let a = [1.0, 2.0, 3.0, 4.0];
        assert!((correlation(&a, &[2.0, 4.0, 6.0, 8.0]) - 1.0).abs() < 1e-12);
        assert!((correlation(&a, &[4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        assert_eq!(frozen_fraction(&[0.0, 1.0, 0.0, 3.0]), 0.5);
        assert!((coefficient_of_variation(&[1.0, 1.0]) - 0.0).abs() < 1e-15);
    }
}
