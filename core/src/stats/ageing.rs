//! How much a mean would still move in a longer run: the lattice ages, its flow stress falling
//! about as the logarithm of the strain long after the transient (docs/ACCURACY.md §3), so a mean
//! over a window `[a, b]` is not the mean a run twice as long would give.
//!
//! If `x(t) = c - k ln t`, the means over two spans differ by `k` times the difference of the
//! mean of `ln t` over them. The drift a run measures between the halves of its window fixes
//! `k`; the same law then gives the change from the window to the one a run twice as long
//! would average over, the second half `[b, 2b]` of a doubled run. That change is a systematic
//! error of the convergence, not a statistical one: it is the same for every replica and every
//! seed of a point, so no spread shows it.

/// The mean of `ln t` over `[a, b]`, `0 <= a < b`.
fn mean_ln(a: f64, b: f64) -> f64 {
    let x_ln_x = |x: f64| if x > 0.0 { x * x.ln() } else { 0.0 };
    (x_ln_x(b) - x_ln_x(a)) / (b - a) - 1.0
}

/// How far a mean over `to` lies from one over `window`, in units of the drift between the
/// halves of `window` (second half minus first), for a quantity linear in the logarithm of the
/// strain (or time) from the start of the run. Zero for an empty window.
pub fn change_per_drift(window: [f64; 2], to: [f64; 2]) -> f64 {
    let [a, b] = window;
    if !(a >= 0.0 && b > a && to[0] >= 0.0 && to[1] > to[0]) {
        return 0.0;
    }
    let mid = 0.5 * (a + b);
    (mean_ln(to[0], to[1]) - mean_ln(a, b)) / (mean_ln(mid, b) - mean_ln(a, mid))
}

/// The change of a mean over `window` (strain or time from the start of its run) that a run
/// twice as long (to `2b`, averaged over its second half `[b, 2b]`) would make, from the `drift`
/// measured between the halves of `window`, for a lattice that had aged `age` before the run
/// began (a chained point's predecessors; 0 for a uniform start).
pub fn next_doubling(window: [f64; 2], age: f64, drift: f64) -> f64 {
    let [a, b] = window;
    change_per_drift([age + a, age + b], [age + b, age + 2.0 * b]) * drift
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The mean of `f` over `[a, b]` by the midpoint rule.
    fn mean_of(f: impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
        let n = 200_000;
        let h = (b - a) / n as f64;
        (0..n).map(|i| f(a + (i as f64 + 0.5) * h)).sum::<f64>() / n as f64
    }

    #[test]
    fn a_logarithmic_drift_predicts_the_next_window_exactly() {
        let x = |t: f64| 3.4 - 0.007 * t.ln();
        for window in [[50.0, 100.0], [20.0, 40.0], [100.0, 200.0], [37.5, 90.0], [0.0, 40.0]] {
            let mid = 0.5 * (window[0] + window[1]);
            let drift = mean_of(x, mid, window[1]) - mean_of(x, window[0], mid);
            let predicted = next_doubling(window, 0.0, drift);
            let seen = mean_of(x, window[1], 2.0 * window[1]) - mean_of(x, window[0], window[1]);
            assert!((predicted - seen).abs() < 1e-6 * seen.abs(), "{window:?}: {predicted} against {seen}");
        }
    }

    #[test]
    fn a_second_half_window_moves_about_twice_its_drift() {
        // [T/2, T] -> [T, 2T]: ln 2 over the mean-ln difference of the halves, whatever T.
        let f = change_per_drift([50.0, 100.0], [100.0, 200.0]);
        assert!((f - 2.040).abs() < 1e-3, "{f}");
        assert!((change_per_drift([5.0, 10.0], [10.0, 20.0]) - f).abs() < 1e-12);
    }

    #[test]
    fn an_aged_lattice_is_predicted_from_its_own_clock() {
        // A run that starts at age 200 and averages [12.5, 25] of its own strain: the law in
        // the lattice's clock, and the run doubled to 50.
        let x = |t: f64| 3.4 - 0.007 * t.ln();
        let (age, window) = (200.0, [12.5, 25.0]);
        let of_run = |a: f64, b: f64| mean_of(x, age + a, age + b);
        let drift = of_run(18.75, 25.0) - of_run(12.5, 18.75);
        let seen = of_run(25.0, 50.0) - of_run(12.5, 25.0);
        let predicted = next_doubling(window, age, drift);
        assert!((predicted - seen).abs() < 1e-6 * seen.abs(), "{predicted} against {seen}");
    }

    #[test]
    fn an_empty_window_predicts_nothing() {
        assert_eq!(next_doubling([10.0, 10.0], 0.0, 1.0), 0.0);
        assert_eq!(next_doubling([0.0, 0.0], 5.0, 1.0), 0.0);
    }
}
