//! Measures of where strain went: the participation fraction and band width of a map, the width
//! of the strip a band's strain fills across it, the fraction of sites that never yielded, and
//! the correlation of two maps.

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

/// The two diagonals of the lattice, along which a band at 45° to the loading axes wraps once
/// around the torus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Diagonal {
    /// Lines `i + j = const (mod l)`.
    Anti,
    /// Lines `i - j = const (mod l)`.
    Main,
}

/// The mean of `map` along each of the `l` diagonals of one direction: the profile across a band
/// that runs along them (consecutive entries are `1 / sqrt 2` apart, perpendicular to the band).
///
/// Precondition: `map.len() == l * l`.
pub fn diagonal_profile(map: &[f64], l: usize, diagonal: Diagonal) -> Vec<f64> {
    let mut profile = vec![0.0; l];
    for i in 0..l {
        for j in 0..l {
            let u = match diagonal {
                Diagonal::Anti => (i + j) % l,
                Diagonal::Main => (i + l - j) % l,
            };
            profile[u] += map[i * l + j];
        }
    }
    profile.iter_mut().for_each(|p| *p /= l as f64);
    profile
}

/// The diagonal whose profile of `map` varies most: the direction of its band.
pub fn band_diagonal(map: &[f64], l: usize) -> Diagonal {
    let variance = |d| {
        let p = diagonal_profile(map, l, d);
        let m = p.iter().sum::<f64>() / l as f64;
        p.iter().map(|v| (v - m).powi(2)).sum::<f64>()
    };
    if variance(Diagonal::Main) > variance(Diagonal::Anti) {
        Diagonal::Main
    } else {
        Diagonal::Anti
    }
}

/// Width, in lattice units perpendicular to the band, of the strip carrying the map's band,
/// measured across it: the strain of each diagonal in excess of the profile's median (the
/// background of the sample outside a band narrower than half of it: its elastic change and
/// scattered events), and the fewest diagonals that carry half of that excess, doubled.
/// A band of uniform strain `w` diagonals wide, on any uniform background, has width
/// `w / sqrt 2`, as [`band_width`] gives it on no background; a Gaussian profile of standard
/// deviation `s` (in diagonals) gives `2.70 s / sqrt 2`. The diagonals need not be contiguous,
/// so the images of a band that wraps more than once count as one strip. 0 for a map without a
/// profile above its median.
///
/// Unlike the participation ([`band_width`]), plastic activity scattered outside the band does
/// not widen it: it raises the background, which the median removes.
///
/// Precondition: `map.len() == l * l`.
pub fn strip_width(map: &[f64], l: usize, diagonal: Diagonal) -> f64 {
    let profile = diagonal_profile(map, l, diagonal);
    let mut sorted = profile.clone();
    sorted.sort_by(f64::total_cmp);
    let median = if l % 2 == 1 { sorted[l / 2] } else { 0.5 * (sorted[l / 2 - 1] + sorted[l / 2]) };
    let mut excess: Vec<f64> = profile.iter().map(|p| (p - median).max(0.0)).collect();
    let total: f64 = excess.iter().sum();
    if total <= 0.0 {
        return 0.0;
    }
    excess.sort_by(|a, b| b.total_cmp(a));
    let (mut carried, mut n) = (0.0, 0.0);
    for e in excess {
        if carried >= 0.5 * total {
            break;
        }
        // The last diagonal counts for the part of it that reaches half, so that the width
        // varies continuously with the profile.
        let need = 0.5 * total - carried;
        n += if e > need { need / e } else { 1.0 };
        carried += e;
    }
    2.0 * n / std::f64::consts::SQRT_2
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

    /// A band along `diagonal` with profile `shape(distance from its centre, in diagonals)` on a
    /// uniform `background`, with noise of amplitude `noise` per site.
    fn banded(l: usize, diagonal: Diagonal, background: f64, noise: f64, shape: impl Fn(f64) -> f64) -> Vec<f64> {
        let mut m = vec![0.0; l * l];
        for i in 0..l {
            for j in 0..l {
                let u = match diagonal {
                    Diagonal::Anti => (i + j) % l,
                    Diagonal::Main => (i + l - j) % l,
                };
                let d = (u as f64 - 20.0).abs().min(l as f64 - (u as f64 - 20.0).abs());
                // A fixed pattern of mean 0 along every diagonal of either direction, as noise.
                let wiggle = noise * (((3 * i + 2 * j) % 4) as f64 - 1.5);
                m[i * l + j] = background + shape(d) + wiggle;
            }
        }
        m
    }

    #[test]
    fn a_strip_has_its_width_on_any_background_and_scattered_events_do_not_widen_it() {
        let l = 64;
        for diagonal in [Diagonal::Anti, Diagonal::Main] {
            for background in [0.0, 0.3, -0.2] {
                // 9 diagonals (distance <= 4 from the centre) of strain 1.
                let m = banded(l, diagonal, background, 0.05, |d| if d <= 4.0 { 1.0 } else { 0.0 });
                assert_eq!(band_diagonal(&m, l), diagonal);
                let w = strip_width(&m, l, diagonal);
                assert!((w - 9.0 / std::f64::consts::SQRT_2).abs() < 1e-9, "{diagonal:?} on {background}: {w}");
            }
            // A Gaussian band of standard deviation 3 diagonals: 2.70 s / sqrt 2 (the sum over
            // whole diagonals makes it 2.67 s here).
            let m = banded(l, diagonal, 0.1, 0.0, |d| (-d * d / 18.0).exp());
            let w = strip_width(&m, l, diagonal) * std::f64::consts::SQRT_2 / 3.0;
            assert!((w - 2.70).abs() < 0.05, "Gaussian: {w} s");
        }
        // Scattered events: the participation counts them as band, the strip does not.
        let band = banded(l, Diagonal::Anti, 0.0, 0.0, |d| if d <= 4.0 { 1.0 } else { 0.0 });
        // One site in four, as many on every diagonal.
        let scattered: Vec<f64> =
            band.iter().enumerate().map(|(k, v)| v + if (k / l + 2 * (k % l)) % 4 == 0 { 0.3 } else { 0.0 }).collect();
        let clean = strip_width(&band, l, Diagonal::Anti);
        assert!((strip_width(&scattered, l, Diagonal::Anti) - clean).abs() < 0.2, "{clean}");
        assert!(band_width(&scattered, l) > 1.5 * band_width(&band, l));
        assert_eq!(strip_width(&vec![0.5; l * l], l, Diagonal::Anti), 0.0);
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
