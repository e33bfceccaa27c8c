//! Frames of several cameras paired into stereo sets by their capture timestamps: each live
//! camera's frames come with the time its driver stamped, and a stereo burst is the first
//! camera's frames, each with the others' nearest in time. Apart from the V4L2 backend so that
//! it is built and tested without the `v4l` feature.

/// Pairs frames across cameras: the first camera's frames, each with the other cameras'
/// frame nearest in time, kept while every partner is within `within_s`; the first `n` such
/// sets. The error says how far apart the cameras were.
pub fn pair_by_timestamp<T: Clone>(
    streams: &[Vec<(f64, T)>],
    n: usize,
    within_s: f64,
) -> std::result::Result<Vec<Vec<T>>, String> {
    let mut out: Vec<Vec<T>> = vec![Vec::new(); streams.len()];
    let mut worst: f64 = 0.0;
    let Some(first) = streams.first() else {
        return Err("no cameras".into());
    };
    for (t, frame) in first {
        let mut set = vec![frame.clone()];
        let mut ok = true;
        for other in &streams[1..] {
            match other
                .iter()
                .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
            {
                Some((u, f)) if (u - t).abs() <= within_s => set.push(f.clone()),
                Some((u, _)) => {
                    worst = worst.max((u - t).abs());
                    ok = false;
                }
                None => ok = false,
            }
        }
        if ok {
            for (k, f) in set.into_iter().enumerate() {
                out[k].push(f);
            }
            if out[0].len() == n {
                return Ok(out);
            }
        }
    }
    Err(format!(
        "only {} of {n} frames paired within {:.1} ms (cameras {:.1} ms apart): are they triggered together?",
        out[0].len(),
        within_s * 1e3,
        worst * 1e3
    ))
}

#[cfg(test)]
mod tests {
    use super::pair_by_timestamp;

    #[test]
    fn frames_pair_by_nearest_timestamp() {
        let a: Vec<(f64, u32)> = (0..6).map(|k| (k as f64 / 15.0, k)).collect();
        // The second camera runs 2 ms late and missed its first frame.
        let b: Vec<(f64, u32)> = (1..6).map(|k| (k as f64 / 15.0 + 0.002, 10 + k)).collect();
        let p = pair_by_timestamp(&[a.clone(), b], 3, 0.005).unwrap();
        // Its frame 0 has no partner within 5 ms: the burst starts at frame 1.
        assert_eq!(p[0], vec![1, 2, 3]);
        assert_eq!(p[1], vec![11, 12, 13]);
        let far: Vec<(f64, u32)> = a.iter().map(|(t, f)| (t + 0.03, *f)).collect();
        let e = pair_by_timestamp(&[a, far], 3, 0.005).unwrap_err();
        assert!(e.contains("30.0 ms apart"), "{e}");
    }
}
