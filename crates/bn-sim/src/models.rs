//! Learned models that some methods need, shared read-only by every trial.

use alloc::sync::Arc;
use std::path::Path;

use bn_estimators::lstm::LoadedModel;

use crate::error::SimError;
use crate::scenario::Scenario;

/// The learned models available to an evaluation. Cheap to clone.
///
/// ```
/// use bn_sim::Models;
/// let none = Models::default();
/// assert!(none.lstm.is_none());
/// ```
#[derive(Debug, Clone, Default)]
pub struct Models {
    /// Weights for [`Method::Lstm`](crate::Method::Lstm).
    pub lstm: Option<Arc<LoadedModel>>,
}

impl Models {
    /// Models holding the LSTM weights in `path` (the project's safetensors
    /// format), checked on load.
    pub fn with_lstm_file(path: &Path) -> Result<Self, SimError> {
        let shown = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| SimError::WeightsIo {
            path: shown.clone(),
            source,
        })?;
        let model =
            LoadedModel::from_safetensors(&bytes).map_err(|source| SimError::WeightsFile {
                path: shown,
                source: Box::new(source),
            })?;
        Ok(Self {
            lstm: Some(Arc::new(model)),
        })
    }

    /// Checks that the LSTM exists and was trained for the scenario's gains
    /// and period.
    pub(crate) fn check_lstm(&self, scenario: &Scenario) -> Result<&LoadedModel, SimError> {
        let model = self.lstm.as_deref().ok_or(SimError::MissingWeights)?;
        let c = &model.config;
        let pairs = [
            ("k_t", c.k_t, scenario.control.k_t),
            ("k_r", c.k_r, scenario.control.k_r),
            ("d_star", c.d_star, scenario.control.d_star),
            ("dt", c.dt, scenario.dt),
        ];
        for (field, m, s) in pairs {
            let m = f64::from(m);
            if (m - s).abs() > 1e-6 * s.abs().max(1.0) {
                return Err(SimError::ModelMismatch {
                    field,
                    model: m,
                    scenario: s,
                });
            }
        }
        Ok(model)
    }
}
