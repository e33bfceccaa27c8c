//! The engine's LED samples as the current camera models triangulate them, kept between
//! looks.
//!
//! The local model looks at the samples near a target at every step of its approach, and
//! with the default rigid shift the models stay as the preplan fitted them: the same few
//! hundred samples were triangulated again at every step. A kept point is used only while
//! everything it came from is unchanged: the models, the sample's image points and its
//! outlier flags.

use nalgebra::{Vector2, Vector3};

use super::Sample;
use crate::camera::{triangulate, Cahvor};

/// The triangulated samples, by the sample's index (see the module's documentation).
#[derive(Debug, Default)]
pub(super) struct TriangulatedSamples {
    /// The models the kept points were triangulated with.
    models: Vec<Cahvor>,
    points: Vec<Option<Kept>>,
}

/// One kept point and what it was triangulated from.
#[derive(Debug)]
struct Kept {
    uv_px: Vec<Option<Vector2<f64>>>,
    outlier: Vec<bool>,
    /// The LED as triangulated (BF, m); None where fewer than two cameras saw it unflagged,
    /// or the triangulation failed.
    seen_bf_m: Option<Vector3<f64>>,
}

impl TriangulatedSamples {
    /// Sample number `index`, `sample`, triangulated by `models` from the cameras that saw it
    /// and did not flag it an outlier (BF, m); None where fewer than two did, or the
    /// triangulation failed.
    pub(super) fn seen_bf_m(
        &mut self,
        models: &[Cahvor],
        index: usize,
        sample: &Sample,
    ) -> Option<Vector3<f64>> {
        if self.models != models {
            self.models = models.to_vec();
            self.points.clear();
        }
        if self.points.len() <= index {
            self.points.resize_with(index + 1, || None);
        }
        let entry = &mut self.points[index];
        match entry {
            Some(k) if k.uv_px == sample.uv_px && k.outlier == sample.outlier => k.seen_bf_m,
            _ => {
                let seen_bf_m = triangulated(models, sample);
                *entry = Some(Kept {
                    uv_px: sample.uv_px.clone(),
                    outlier: sample.outlier.clone(),
                    seen_bf_m,
                });
                seen_bf_m
            }
        }
    }
}

/// `sample` triangulated by `models` from its unflagged cameras (BF, m).
fn triangulated(models: &[Cahvor], sample: &Sample) -> Option<Vector3<f64>> {
    let (models, uvs): (Vec<_>, Vec<_>) = sample
        .uv_px
        .iter()
        .zip(models)
        .zip(&sample.outlier)
        .filter_map(|((uv, m), &outlier)| Some((*m, (*uv)?)).filter(|_| !outlier))
        .unzip();
    if uvs.len() < 2 {
        return None;
    }
    triangulate(&models, &uvs).ok().map(|t| t.point)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Cahv;
    use crate::engine::SampleStage;

    fn pair() -> Vec<Cahvor> {
        [-0.075, 0.075]
            .iter()
            .map(|&x| {
                Cahvor::from(Cahv {
                    c: Vector3::new(x, 0.0, 0.0),
                    a: Vector3::z(),
                    h: Vector3::new(800.0, 0.0, 320.0),
                    v: Vector3::new(0.0, 800.0, 240.0),
                })
            })
            .collect()
    }

    /// The kept point is the triangulation's, and is taken again only when an input changed.
    #[test]
    fn a_kept_point_follows_the_models_the_image_points_and_the_flags() {
        let models = pair();
        let p = Vector3::new(0.02, -0.01, 1.0);
        let uv: Vec<_> = models.iter().map(|m| m.project(&p)).collect();
        let mut s = Sample::new(p, uv, SampleStage::Preplan);
        s.outlier = vec![false, false];
        let mut kept = TriangulatedSamples::default();
        let seen = kept.seen_bf_m(&models, 3, &s).expect("seen");
        assert!((seen - p).norm() < 1e-9);
        assert_eq!(kept.seen_bf_m(&models, 3, &s), Some(seen));
        // A moved image point is triangulated again.
        s.uv_px[0] = s.uv_px[0].map(|uv| uv + Vector2::new(1.0, 0.0));
        let moved = kept.seen_bf_m(&models, 3, &s).expect("seen");
        assert!((moved - seen).norm() > 1e-4);
        // A flagged camera leaves one: not triangulated.
        s.outlier[1] = true;
        assert_eq!(kept.seen_bf_m(&models, 3, &s), None);
        s.outlier[1] = false;
        // Other models: triangulated by them.
        let mut shifted = models.clone();
        for m in &mut shifted {
            m.c.y += 0.01;
        }
        let by_shifted = kept.seen_bf_m(&shifted, 3, &s).expect("seen");
        assert!((by_shifted.y - moved.y - 0.01).abs() < 1e-9);
    }
}
