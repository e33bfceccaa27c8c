//! Weighted least-squares estimation of a CAHVOR model (the paper's eq 4).
//!
//! Minimises `κ = Σ_k W_k [(u_k − f_u(x_k, Γ))² + (v_k − f_v(x_k, Γ))²]` over the model `Γ` by
//! Levenberg–Marquardt (the `levenberg-marquardt` crate, a MINPACK port) with the analytic
//! Jacobian of [`Cahvor::project_with_partials`].
//!
//! Parameterisation (15 or 16 numbers): `C` (3), `A` on the unit sphere (2, see
//! `unit_vector.rs`), `H` (3), `V` (3), `O` on the unit sphere (2), and `R` (`r1, r2`, plus `r0`
//! when it is not held). CAHV has exactly the 11 degrees of freedom of a projection matrix, so
//! there is no gauge freedom left. The skew-free fit ([`FitOptions::no_skew`]) replaces `A H V`
//! by a rotation and `hs, hc, vs, vc` (7 numbers, see `skew.rs`): 14 or 15 in all, and the
//! image axes stay orthogonal (`θ = −π/2`) exactly. `r0` is held at its start value by default: it rescales
//! the off-axis part of every ray, which for `O = A` is exactly a change of `Hs` and `Vs`
//! (and nearly so otherwise), so fitting it with `H` and `V` leaves a (near-)null direction.
//!
//! The covariance is the usual Gauss–Newton estimate at the solution,
//! `σ̂² (Jᵀ W J)⁻¹` with `σ̂² = κ / (2N − n)`, carried to the 18 JPL parameters by the
//! Jacobian of the parameterisation (held parameters get zero rows). Directions the data do
//! not determine (e.g. `O` when `R = 0`) are reported through `covariance_rank < n`.

use std::cell::Cell;

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt, TerminationReason};
use nalgebra::{storage::Owned, DMatrix, DVector, Dyn, SMatrix, Vector2, Vector3};

use super::cahvor::Cahvor;
use super::dlt::dlt;
use super::observation::Observation;
use super::skew::SkewFreeChart;
use super::unit_vector::UnitVectorChart;
use crate::error::{Error, Result};

/// Options of [`fit_cahvor`]. `Default` gives the values documented on each field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Estimate the distortion (`O`, `R`); `false` fits only `C A H V`. Default `true`.
    pub distortion: bool,
    /// Hold `r0` at its initial value (see the module docs). Default `true`.
    pub hold_r0: bool,
    /// Relative tolerance on the cost and on the step (MINPACK `ftol`, `xtol`). Default 1e-10.
    pub tolerance: f64,
    /// MINPACK patience: at most `patience × (n + 1)` cost evaluations. Default 100.
    pub patience: usize,
    /// A fit whose final RMS exceeds this (px) is reported as diverged. Default 10 px.
    pub max_rms_px: f64,
    /// Hold the image axes orthogonal (internal angle `θ = −π/2`, no skew), so that readers
    /// without a skew term (mrcal, OpenCV, ROS) read the model exactly. Default `false`: the
    /// paper's full 18-parameter model.
    pub no_skew: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            distortion: true,
            hold_r0: true,
            tolerance: 1e-10,
            patience: 100,
            max_rms_px: 10.0,
            no_skew: false,
        }
    }
}

/// How the minimiser stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum FitStatus {
    /// The cost or the step stopped changing (relative tolerance met), or the residuals vanished.
    Converged,
    /// The evaluation budget ran out before convergence; the model is the best found.
    MaxEvaluations,
    /// No further improvement is possible at machine precision; the model is the best found.
    Stalled,
}

/// The result of a fit.
#[derive(Debug, Clone)]
pub struct FitReport {
    /// The estimated model (|A| = |O| = 1).
    pub model: Cahvor,
    /// RMS, over the samples with a positive weight, of the length of the (unweighted) image
    /// residual, px.
    pub rms_px: f64,
    /// Per-point residual `f(x_k) − u_k` (px), in input order.
    pub residuals_px: Vec<Vector2<f64>>,
    /// How the minimiser stopped.
    pub status: FitStatus,
    /// Number of Levenberg–Marquardt iterations (Jacobian evaluations).
    pub iterations: usize,
    /// Number of cost evaluations.
    pub evaluations: usize,
    /// 18×18 covariance of `C A H V O R` (units² of each parameter: m², px², ...).
    pub covariance: SMatrix<f64, 18, 18>,
    /// Rank of the normal matrix; less than the number of free parameters when some direction
    /// is not determined by the data.
    pub covariance_rank: usize,
    /// Number of free parameters that were estimated.
    pub free_parameters: usize,
}

/// Fits a CAHVOR model to weighted observations, starting from `initial` (a previous model,
/// for the warm start of the teach loop, or a DLT/nominal start).
///
/// ```
/// use nalgebra::Vector3;
/// use teachless::camera::{fit_cahvor, Cahvor, FitOptions, Observation};
/// // A distorted camera looking along +z, and 5 × 5 × 3 points in front of it.
/// let truth = Cahvor {
///     c: Vector3::new(0.01, -0.02, 0.0),
///     a: Vector3::z(),
///     h: Vector3::new(800.0, 0.0, 320.0),
///     v: Vector3::new(0.0, 800.0, 240.0),
///     o: Vector3::new(0.01, 0.0, 1.0).normalize(),
///     r: Vector3::new(0.0, -0.1, 0.02),
/// };
/// let mut obs = Vec::new();
/// for i in 0..5 {
///     for j in 0..5 {
///         for k in 0..3 {
///             let p = Vector3::new(0.1 * i as f64 - 0.2, 0.08 * j as f64 - 0.16, 1.0 + 0.3 * k as f64);
///             obs.push(Observation::new(p, truth.project(&p).unwrap()));
///         }
///     }
/// }
/// // From a start without distortion, a little off in H: the fit finds the camera again.
/// let mut start = truth;
/// start.o = start.a;
/// start.r = Vector3::zeros();
/// start.h.x += 5.0;
/// let fit = fit_cahvor(&obs, &start, &FitOptions::default()).unwrap();
/// assert!(fit.rms_px < 1e-6, "{}", fit.rms_px);
/// let p = Vector3::new(0.05, 0.05, 1.5);
/// assert!((fit.model.project(&p).unwrap() - truth.project(&p).unwrap()).norm() < 1e-6);
/// ```
pub fn fit_cahvor(
    obs: &[Observation],
    initial: &Cahvor,
    options: &FitOptions,
) -> Result<FitReport> {
    check_observations(obs, options)?;
    let mut start = *initial;
    start.a = start.a.normalize();
    start.o = start.o.normalize();
    start.validate()?;
    if let Some(i) = obs.iter().position(|o| start.project(&o.point).is_none()) {
        let p = obs[i].point;
        return Err(Error::BehindCamera {
            index: i,
            x: p.x,
            y: p.y,
            z: p.z,
        });
    }
    let problem = CahvorProblem::new(obs, start, options)?;
    let n = problem.layout.len();
    let lm = LevenbergMarquardt::new()
        .with_ftol(options.tolerance)
        .with_xtol(options.tolerance)
        .with_gtol(1e-14)
        .with_patience(options.patience);
    let (problem, report) = lm.minimize(problem);
    let status = match report.termination {
        TerminationReason::Converged { .. }
        | TerminationReason::ResidualsZero
        | TerminationReason::Orthogonal => FitStatus::Converged,
        TerminationReason::LostPatience => FitStatus::MaxEvaluations,
        TerminationReason::NoImprovementPossible(_) => FitStatus::Stalled,
        other => {
            return Err(Error::FitDiverged {
                what: "CAHVOR fit",
                reason: format!("minimiser stopped: {other:?}"),
            })
        }
    };
    let model = problem.model;
    model.validate().map_err(|e| Error::FitDiverged {
        what: "CAHVOR fit",
        reason: format!("the result is not a valid camera: {e}"),
    })?;
    let mut residuals_px = Vec::with_capacity(obs.len());
    for (i, o) in obs.iter().enumerate() {
        match model.project(&o.point) {
            Some(uv) => residuals_px.push(uv - o.uv),
            None => {
                return Err(Error::FitDiverged {
                    what: "CAHVOR fit",
                    reason: format!("observation {i} ended behind the camera"),
                })
            }
        }
    }
    let used = obs.iter().filter(|o| o.weight > 0.0).count();
    let rms_px = (residuals_px
        .iter()
        .zip(obs)
        .filter(|(_, o)| o.weight > 0.0)
        .map(|(r, _)| r.norm_squared())
        .sum::<f64>()
        / used as f64)
        .sqrt();
    if !rms_px.is_finite() || rms_px > options.max_rms_px {
        return Err(Error::FitDiverged {
            what: "CAHVOR fit",
            reason: format!(
                "RMS {rms_px:.3} px exceeds the limit of {} px",
                options.max_rms_px
            ),
        });
    }
    let (covariance, covariance_rank) = problem.covariance();
    Ok(FitReport {
        model,
        rms_px,
        residuals_px,
        status,
        iterations: problem.iterations.get(),
        evaluations: report.number_of_evaluations,
        covariance,
        covariance_rank,
        free_parameters: n,
    })
}

/// Fits a CAHVOR model with no prior model: DLT on all points (unweighted), converted to a
/// CAHVOR start with `O = A`, `R = 0`, then [`fit_cahvor`].
pub fn fit_cahvor_from_dlt(obs: &[Observation], options: &FitOptions) -> Result<FitReport> {
    check_observations(obs, options)?;
    let points: Vec<Vector3<f64>> = obs.iter().map(|o| o.point).collect();
    let pixels: Vec<Vector2<f64>> = obs.iter().map(|o| o.uv).collect();
    let start = Cahvor::from(dlt(&points, &pixels)?);
    fit_cahvor(obs, &start, options)
}

/// The observations and options can make a fit: finite observations, a usable RMS limit, and
/// more equations (two per point of positive weight) than the fit has free parameters — an
/// under-determined fit "converges" to a zero residual and any model (6 points for 15
/// parameters once reported RMS 0 and a covariance of 1e-25).
fn check_observations(obs: &[Observation], options: &FitOptions) -> Result<()> {
    for (i, o) in obs.iter().enumerate() {
        o.validate(i)?;
    }
    if !(options.max_rms_px.is_finite() && options.max_rms_px > 0.0) {
        return Err(Error::InvalidArgument {
            name: "max_rms_px".into(),
            message: format!("{} must be a positive number of pixels", options.max_rms_px),
        });
    }
    let free = Layout::of(options).len();
    let needed = free / 2 + 1;
    let used = obs.iter().filter(|o| o.weight > 0.0).count();
    if used < needed {
        return Err(Error::TooFewPoints {
            what: if options.distortion {
                "CAHVOR fit (two equations per point, more than its free parameters)"
            } else {
                "CAHV fit (two equations per point, more than its free parameters)"
            },
            needed,
            got: used,
        });
    }
    Ok(())
}

/// The thinnest spread of the 3-D points over their widest (the square root of the smallest
/// over the largest eigenvalue of their scatter; 0 for coplanar or collinear points, about
/// 0.7 for the example's calibration volume). Points much thinner than they are wide do not
/// determine a camera model off their plane: on the example's camera, a set 2 % as thick as
/// it is wide gave a fit of 0.29 px RMS that was 0.84 px off at points of the full volume,
/// 10 % thick 0.12 px (docs/findings.md).
pub fn point_spread_ratio(points: &[Vector3<f64>]) -> f64 {
    if points.len() < 2 {
        return 0.0;
    }
    let mean = points.iter().sum::<Vector3<f64>>() / points.len() as f64;
    let scatter = points
        .iter()
        .map(|p| (p - mean) * (p - mean).transpose())
        .sum::<nalgebra::Matrix3<f64>>();
    let e = scatter.symmetric_eigen().eigenvalues;
    let (lo, hi) = (e.min().max(0.0), e.max());
    if hi > 0.0 && hi.is_finite() {
        (lo / hi).sqrt()
    } else {
        0.0
    }
}

/// Which parameters are free, and where they sit in the minimiser's vector: `C` at 0..3,
/// then `A` (chart, 2) `H` (3) `V` (3) — or, skew-free, the rotation (3) and `hs hc vs vc`
/// (4) — then `O` (chart, 2) and `R` (2 or 3).
#[derive(Debug, Clone, Copy)]
struct Layout {
    distortion: bool,
    hold_r0: bool,
    no_skew: bool,
}

impl Layout {
    fn of(options: &FitOptions) -> Self {
        Layout {
            distortion: options.distortion,
            hold_r0: options.hold_r0,
            no_skew: options.no_skew,
        }
    }

    /// Number of parameters of the linear part `C A H V`.
    fn linear(&self) -> usize {
        if self.no_skew {
            10
        } else {
            11
        }
    }

    /// Where `O`'s chart starts (the `R` terms follow it, 2 later).
    fn o_at(&self) -> usize {
        self.linear()
    }

    /// Number of free parameters.
    fn len(&self) -> usize {
        self.linear()
            + match (self.distortion, self.hold_r0) {
                (false, _) => 0,
                (true, true) => 4,
                (true, false) => 5,
            }
    }
}

/// Residual value given to a point that a trial step puts behind the camera: large enough
/// that the minimiser rejects the step and shrinks its trust region.
const BEHIND_PENALTY_PX: f64 = 1e6;

/// `∂(A H V)/∂x` in the weighted Jacobian: `A`'s chart (3×2; `H` and `V` are parameters
/// themselves), or the skew-free chart of all three (9×7). One is made per Jacobian, on the
/// stack, so the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
enum AhvJacobian {
    Free(nalgebra::Matrix3x2<f64>),
    SkewFree(SMatrix<f64, 9, 7>),
}

struct CahvorProblem<'a> {
    obs: &'a [Observation],
    sqrt_w: Vec<f64>,
    base: Cahvor,
    chart_a: UnitVectorChart,
    chart_o: UnitVectorChart,
    /// The skew-free fit's chart of `A H V` (`None`: `A H V` free).
    skew_free: Option<SkewFreeChart>,
    layout: Layout,
    x: DVector<f64>,
    model: Cahvor,
    iterations: Cell<usize>,
}

impl<'a> CahvorProblem<'a> {
    /// The problem started at `base`; the skew-free fit starts at the skew-free model nearest
    /// `base` (its image axes orthogonalised).
    fn new(obs: &'a [Observation], base: Cahvor, options: &FitOptions) -> Result<Self> {
        let layout = Layout::of(options);
        let mut x = DVector::zeros(layout.len());
        x.fixed_rows_mut::<3>(0).copy_from(&base.c);
        let skew_free = if layout.no_skew {
            let (chart, x7) = SkewFreeChart::around(&base)?;
            x.fixed_rows_mut::<7>(3).copy_from(&x7);
            Some(chart)
        } else {
            x.fixed_rows_mut::<3>(5).copy_from(&base.h);
            x.fixed_rows_mut::<3>(8).copy_from(&base.v);
            None
        };
        let o = layout.o_at();
        if layout.distortion {
            if layout.hold_r0 {
                x[o + 2] = base.r[1];
                x[o + 3] = base.r[2];
            } else {
                x.fixed_rows_mut::<3>(o + 2).copy_from(&base.r);
            }
        }
        let mut problem = CahvorProblem {
            obs,
            sqrt_w: obs.iter().map(|o| o.weight.sqrt()).collect(),
            chart_a: UnitVectorChart::new(&base.a),
            chart_o: UnitVectorChart::new(&base.o),
            skew_free,
            base,
            layout,
            model: base,
            x: x.clone(),
            iterations: Cell::new(0),
        };
        problem.model = problem.unpack(&x);
        Ok(problem)
    }

    fn unpack(&self, x: &DVector<f64>) -> Cahvor {
        let mut m = self.base;
        m.c = x.fixed_rows::<3>(0).into_owned();
        match &self.skew_free {
            Some(chart) => (m.a, m.h, m.v) = chart.ahv(&x.fixed_rows::<7>(3).into_owned()),
            None => {
                m.a = self.chart_a.point(&x.fixed_rows::<2>(3).into_owned());
                m.h = x.fixed_rows::<3>(5).into_owned();
                m.v = x.fixed_rows::<3>(8).into_owned();
            }
        }
        if self.layout.distortion {
            let o = self.layout.o_at();
            m.o = self.chart_o.point(&x.fixed_rows::<2>(o).into_owned());
            if self.layout.hold_r0 {
                m.r = Vector3::new(self.base.r[0], x[o + 2], x[o + 3]);
            } else {
                m.r = x.fixed_rows::<3>(o + 2).into_owned();
            }
        }
        m
    }

    /// `∂(A H V)/∂x` at the current parameters: 9 × 8 (`A` chart, `H`, `V`) or, skew-free,
    /// 9 × 7; the columns are those of x from 3 on.
    fn ahv_jacobian(&self) -> DMatrix<f64> {
        match &self.skew_free {
            Some(chart) => {
                let j = chart.jacobian(&self.x.fixed_rows::<7>(3).into_owned());
                DMatrix::from_fn(9, 7, |r, c| j[(r, c)])
            }
            None => {
                let mut g = DMatrix::zeros(9, 8);
                g.view_mut((0, 0), (3, 2)).copy_from(
                    &self
                        .chart_a
                        .jacobian(&self.x.fixed_rows::<2>(3).into_owned()),
                );
                for k in 0..6 {
                    g[(3 + k, 2 + k)] = 1.0;
                }
                g
            }
        }
    }

    /// `∂(C A H V O R)/∂x`, 18 × n, at the current parameters.
    fn param_jacobian(&self) -> DMatrix<f64> {
        let n = self.layout.len();
        let mut g = DMatrix::zeros(18, n);
        for k in 0..3 {
            g[(k, k)] = 1.0;
        }
        let ahv = self.ahv_jacobian();
        g.view_mut((3, 3), (9, ahv.ncols())).copy_from(&ahv);
        if self.layout.distortion {
            let o = self.layout.o_at();
            g.view_mut((12, o), (3, 2)).copy_from(
                &self
                    .chart_o
                    .jacobian(&self.x.fixed_rows::<2>(o).into_owned()),
            );
            if self.layout.hold_r0 {
                g[(16, o + 2)] = 1.0;
                g[(17, o + 3)] = 1.0;
            } else {
                for k in 0..3 {
                    g[(15 + k, o + 2 + k)] = 1.0;
                }
            }
        }
        g
    }

    /// The weighted Jacobian of the residuals (2N × n) at the current parameters.
    ///
    /// Assembled block by block with stack matrices: the parameterisation's Jacobian is
    /// identity except for the unit-vector charts (3×2 each) and, skew-free, the 9×7 chart of
    /// `A H V`, so the product `∂(u,v)/∂(C A H V O R) · ∂(C A H V O R)/∂x` needs no general
    /// 18 × n matrix product.
    fn weighted_jacobian(&self) -> DMatrix<f64> {
        let n = self.layout.len();
        let g_ahv = match &self.skew_free {
            Some(chart) => {
                AhvJacobian::SkewFree(chart.jacobian(&self.x.fixed_rows::<7>(3).into_owned()))
            }
            None => AhvJacobian::Free(
                self.chart_a
                    .jacobian(&self.x.fixed_rows::<2>(3).into_owned()),
            ),
        };
        let o_at = self.layout.o_at();
        let go = self.layout.distortion.then(|| {
            self.chart_o
                .jacobian(&self.x.fixed_rows::<2>(o_at).into_owned())
        });
        let mut j = DMatrix::zeros(2 * self.obs.len(), n);
        for (k, o) in self.obs.iter().enumerate() {
            let Some(pr) = self.model.project_with_partials(&o.point) else {
                continue; // behind the camera: constant penalty, zero gradient
            };
            let d = pr.d_params * self.sqrt_w[k];
            let r = 2 * k;
            j.fixed_view_mut::<2, 3>(r, 0)
                .copy_from(&d.fixed_view::<2, 3>(0, 0));
            match &g_ahv {
                AhvJacobian::SkewFree(g) => j
                    .fixed_view_mut::<2, 7>(r, 3)
                    .copy_from(&(d.fixed_view::<2, 9>(0, 3) * g)),
                AhvJacobian::Free(ga) => {
                    j.fixed_view_mut::<2, 2>(r, 3)
                        .copy_from(&(d.fixed_view::<2, 3>(0, 3) * ga));
                    j.fixed_view_mut::<2, 6>(r, 5)
                        .copy_from(&d.fixed_view::<2, 6>(0, 6));
                }
            }
            if let Some(go) = &go {
                j.fixed_view_mut::<2, 2>(r, o_at)
                    .copy_from(&(d.fixed_view::<2, 3>(0, 12) * go));
                if self.layout.hold_r0 {
                    j.fixed_view_mut::<2, 2>(r, o_at + 2)
                        .copy_from(&d.fixed_view::<2, 2>(0, 16));
                } else {
                    j.fixed_view_mut::<2, 3>(r, o_at + 2)
                        .copy_from(&d.fixed_view::<2, 3>(0, 15));
                }
            }
        }
        j
    }

    /// Covariance of the 18 parameters and the rank of the normal matrix.
    fn covariance(&self) -> (SMatrix<f64, 18, 18>, usize) {
        let j = self.weighted_jacobian();
        let n = self.layout.len();
        let m = j.nrows();
        let cost: f64 = self.residual_vector().iter().map(|r| r * r).sum();
        let dof = m.saturating_sub(n).max(1) as f64;
        let sigma2 = cost / dof;
        let jtj = j.transpose() * &j;
        // Symmetric eigen-decomposition: a pseudo-inverse that also tells the rank.
        let eig = jtj.symmetric_eigen();
        let max = eig.eigenvalues.max();
        let mut inv = DMatrix::zeros(n, n);
        let mut rank = 0;
        for i in 0..n {
            let l = eig.eigenvalues[i];
            if l > max * 1e-12 && l > 0.0 {
                rank += 1;
                let v = eig.eigenvectors.column(i);
                inv += (v * v.transpose()) / l;
            }
        }
        let g = self.param_jacobian();
        let s = &g * (inv * sigma2) * g.transpose();
        (SMatrix::<f64, 18, 18>::from_fn(|r, c| s[(r, c)]), rank)
    }

    fn residual_vector(&self) -> DVector<f64> {
        let mut r = DVector::zeros(2 * self.obs.len());
        for (k, o) in self.obs.iter().enumerate() {
            let w = self.sqrt_w[k];
            match self.model.project(&o.point) {
                Some(uv) => {
                    r[2 * k] = w * (uv.x - o.uv.x);
                    r[2 * k + 1] = w * (uv.y - o.uv.y);
                }
                None => {
                    r[2 * k] = w * BEHIND_PENALTY_PX;
                    r[2 * k + 1] = w * BEHIND_PENALTY_PX;
                }
            }
        }
        r
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for CahvorProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
        self.model = self.unpack(x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        Some(self.residual_vector())
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        self.iterations.set(self.iterations.get() + 1);
        Some(self.weighted_jacobian())
    }
}
