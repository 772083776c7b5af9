//! Damped least-squares inverse and null-space projector.

use crate::chain::{Matrix6x7, Matrix7, Matrix7x6};

/// Singularity-aware damping of [`dls_inverse_6x7`].
///
/// Damping λ is zero while the smallest singular value σ_min of J is at least `epsilon`
/// and grows smoothly to `lambda_max` as σ_min → 0:
/// λ² = (1 − (σ_min/ε)²)·λ_max² for σ_min < ε (Maciejewski & Klein 1988; Nakamura 1991,
/// "Advanced Robotics: Redundancy and Optimization", §4.4). The tool Jacobian mixes units
/// (rows m/rad and rad/rad), so both values are in those mixed units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DampingParams {
    /// Damping at an exact singularity (σ_min = 0). Default 0.1.
    pub lambda_max: f64,
    /// Singular-value threshold below which damping starts. Default 0.05.
    pub epsilon: f64,
}

impl Default for DampingParams {
    fn default() -> Self {
        DampingParams {
            lambda_max: 0.1,
            epsilon: 0.05,
        }
    }
}

impl DampingParams {
    /// The damping factor λ² for a smallest singular value `sigma_min`.
    ///
    /// Non-finite or non-positive `epsilon` disables damping; a negative or NaN
    /// `lambda_max` counts as 0.
    pub fn lambda_squared(&self, sigma_min: f64) -> f64 {
        let lambda_max = if self.lambda_max.is_finite() {
            self.lambda_max.abs()
        } else {
            0.0
        };
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) || sigma_min >= self.epsilon {
            return 0.0;
        }
        let ratio = (sigma_min / self.epsilon).max(0.0);
        (1.0 - ratio * ratio) * lambda_max * lambda_max
    }
}

/// Result details of [`dls_inverse_6x7_with_info`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DlsInfo {
    /// Smallest singular value σ_min of J (0 if J was not finite).
    pub sigma_min: f64,
    /// Damping λ that was applied.
    pub lambda: f64,
    /// False if J was not finite or its SVD did not converge; the inverse is then zero
    /// (no motion) rather than NaN.
    pub ok: bool,
}

/// Damped least-squares inverse J⁺ = Σ_i σ_i/(σ_i² + λ²)·v_i·u_iᵀ of a 6×7 Jacobian
/// (equivalently Jᵀ(JJᵀ + λ²I)⁻¹), with λ from [`DampingParams`]. Fixed-size SVD: no
/// allocation. A non-finite J gives the zero matrix.
pub fn dls_inverse_6x7(j: &Matrix6x7<f64>, damping: &DampingParams) -> Matrix7x6<f64> {
    dls_inverse_6x7_with_info(j, damping).0
}

/// [`dls_inverse_6x7`] that also reports σ_min and λ.
pub fn dls_inverse_6x7_with_info(
    j: &Matrix6x7<f64>,
    damping: &DampingParams,
) -> (Matrix7x6<f64>, DlsInfo) {
    let mut inverse = Matrix7x6::zeros();
    if !j.iter().all(|v| v.is_finite()) {
        return (inverse, DlsInfo::default());
    }
    // 200 sweeps is far more than a 6×7 matrix needs; a non-converging SVD (impossible for
    // finite input in practice) gives no motion instead of a panic.
    let Some(svd) = j.try_svd(true, true, f64::EPSILON, 200) else {
        return (inverse, DlsInfo::default());
    };
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return (inverse, DlsInfo::default());
    };
    let sigma_min = svd.singular_values.min();
    let lambda_sq = damping.lambda_squared(sigma_min);
    // Singular values below this count as zero when undamped (rank deficiency).
    let tiny = f64::EPSILON * svd.singular_values.max().max(1.0) * 8.0;
    for k in 0..6 {
        let sigma = svd.singular_values[k];
        let denom = sigma * sigma + lambda_sq;
        if sigma <= tiny && lambda_sq == 0.0 || denom <= 0.0 {
            continue;
        }
        let w = sigma / denom;
        inverse += (v_t.row(k).transpose() * w) * u.column(k).transpose();
    }
    let info = DlsInfo {
        sigma_min,
        lambda: lambda_sq.sqrt(),
        ok: true,
    };
    (inverse, info)
}

/// Null-space projector N = I − J⁺J (7×7): q̇ = J⁺ẋ + N·q̇₀ leaves the task velocity
/// unchanged for any q̇₀. Exact (J·N = 0, N·J⁺ = 0) when J⁺ is the undamped
/// pseudo-inverse; with damping active it leaks a little task motion, as usual for DLS.
pub fn null_space_projector(j: &Matrix6x7<f64>, j_pinv: &Matrix7x6<f64>) -> Matrix7<f64> {
    Matrix7::identity() - j_pinv * j
}
