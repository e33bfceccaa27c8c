//! Order statistics for reports.

/// The `p`-th percentile (0..=100) of `values` by linear interpolation between order
/// statistics (NumPy's default, "linear"); NaN for an empty slice.
pub fn percentile(values: &[f64], p: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let h = (v.len() - 1) as f64 * (p / 100.0).clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    v[lo] + (h - lo as f64) * (v[hi] - v[lo])
}

#[cfg(test)]
mod tests {
    use super::percentile;

    /// Reference values from NumPy 1.24 (Debian): `np.percentile([3, 1, 4, 1, 5, 9, 2, 6], [50, 95])`
    /// is `[3.5, 7.95]`.
    #[test]
    fn matches_numpy_linear() {
        let v = [3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0];
        assert!((percentile(&v, 50.0) - 3.5).abs() < 1e-12);
        assert!((percentile(&v, 95.0) - 7.95).abs() < 1e-12);
        assert!(percentile(&[], 50.0).is_nan());
        assert_eq!(percentile(&[2.0], 95.0), 2.0);
    }
}
