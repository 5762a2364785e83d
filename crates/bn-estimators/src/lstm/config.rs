//! What a weights file says about its model: sizes, frame, normalisation and
//! the controller gains it was trained for (the safetensors `__metadata__`).

use super::safetensors::SafeTensors;
use super::weights_error::WeightsError;

/// The weights format's name, in metadata field `format`.
pub const FORMAT_NAME: &str = "bearing-nav-lstm";
/// The weights format version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// The frame the network's inputs and outputs are expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Frame {
    /// World frame: inputs and outputs as measured.
    World,
    /// Each window is rotated by the rotation `R` that maps its latest
    /// bearing `φ(k)` to `[1, 0]` (bearings and agent velocities alike); the
    /// network predicts `R d` and `R v_T`, which are rotated back with `Rᵀ`.
    #[default]
    LatestBearing,
}

impl Frame {
    /// The name used in metadata (`world`, `latest-bearing`).
    pub fn name(self) -> &'static str {
        match self {
            Self::World => "world",
            Self::LatestBearing => "latest-bearing",
        }
    }

    /// Parses a metadata name.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "world" => Some(Self::World),
            "latest-bearing" => Some(Self::LatestBearing),
            _ => None,
        }
    }
}

/// What the model does while its window is still filling (the first
/// `l − 1` steps of a trial), from the weights' `partial_windows` metadata.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PartialWindows {
    /// The paper's rule: no estimate until `l` observations have been seen;
    /// the estimate is held at `p̂_T(0)` (with `v̂_T = 0`) until then. The
    /// default, and what a weights file without the key means.
    #[default]
    Hold,
    /// An estimate from the first observation on: a window of `n < l`
    /// observations is run as a full window whose oldest `l − n` rows are
    /// zero *after* normalisation (left-padded). Only models trained that
    /// way (`[model] partial_windows = "zero-pad"` in a training config)
    /// say so in their metadata.
    ZeroPad,
}

impl PartialWindows {
    /// The name used in metadata (`hold`, `zero-pad`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Hold => "hold",
            Self::ZeroPad => "zero-pad",
        }
    }

    /// Parses a metadata name.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "hold" => Some(Self::Hold),
            "zero-pad" => Some(Self::ZeroPad),
            _ => None,
        }
    }
}

/// Affine input and output normalisation, part of the model:
/// `net_in = (x − input_offset) / input_scale` and
/// `y = net_out · output_scale + output_offset`, per component, in the
/// model's frame. Component order: `[φ_x, φ_y, v_Ax, v_Ay]` in,
/// `[d_x, d_y, v_Tx, v_Ty]` out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normalization {
    /// Subtracted from each input.
    pub input_offset: [f32; 4],
    /// Each input is divided by this (non-zero).
    pub input_scale: [f32; 4],
    /// Added to each output.
    pub output_offset: [f32; 4],
    /// Each output is multiplied by this.
    pub output_scale: [f32; 4],
}

impl Normalization {
    /// No normalisation.
    pub const IDENTITY: Self = Self {
        input_offset: [0.0; 4],
        input_scale: [1.0; 4],
        output_offset: [0.0; 4],
        output_scale: [1.0; 4],
    };

    /// The recommended scaling for gains `k_t` and orbit radius `d*`: φ as is,
    /// `v_A / k_t` in; `d / d*` and `v_T / 10` out.
    pub fn for_gains(k_t: f32, d_star: f32) -> Self {
        Self {
            input_offset: [0.0; 4],
            input_scale: [1.0, 1.0, k_t, k_t],
            output_offset: [0.0; 4],
            output_scale: [d_star, d_star, 10.0, 10.0],
        }
    }

    fn validate(&self) -> Result<(), WeightsError> {
        let finite = |a: &[f32; 4]| a.iter().all(|v| v.is_finite());
        if !finite(&self.input_offset) {
            return Err(WeightsError::BadMetadata {
                key: "input_offset",
            });
        }
        if !finite(&self.input_scale) || self.input_scale.contains(&0.0) {
            return Err(WeightsError::BadMetadata { key: "input_scale" });
        }
        if !finite(&self.output_offset) {
            return Err(WeightsError::BadMetadata {
                key: "output_offset",
            });
        }
        if !finite(&self.output_scale) {
            return Err(WeightsError::BadMetadata {
                key: "output_scale",
            });
        }
        Ok(())
    }
}

/// Everything about a model beyond its tensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelConfig {
    /// Hidden size `H`.
    pub hidden_size: usize,
    /// Window length `l` (observations per estimate).
    pub horizon: usize,
    /// Input/output frame.
    pub frame: Frame,
    /// Input/output normalisation.
    pub normalization: Normalization,
    /// Tangential gain `k_t` the model was trained with (m/s).
    pub k_t: f32,
    /// Radial gain `k_r` the model was trained with (1/s).
    pub k_r: f32,
    /// Orbit radius `d*` the model was trained with (m).
    pub d_star: f32,
    /// Control period `dt` the model was trained with (s).
    pub dt: f32,
    /// What the model does while its window fills (metadata
    /// `partial_windows`; absent means [`PartialWindows::Hold`]).
    pub partial_windows: PartialWindows,
}

impl ModelConfig {
    /// Checks sizes, frame and normalisation.
    pub fn validate(&self) -> Result<(), WeightsError> {
        if self.hidden_size == 0 || self.hidden_size > super::model::MAX_HIDDEN {
            return Err(WeightsError::BadMetadata { key: "hidden_size" });
        }
        if self.horizon == 0 || self.horizon > 100_000 {
            return Err(WeightsError::BadMetadata { key: "horizon" });
        }
        for (key, v) in [
            ("k_t", self.k_t),
            ("k_r", self.k_r),
            ("d_star", self.d_star),
            ("dt", self.dt),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(WeightsError::BadMetadata { key });
            }
        }
        self.normalization.validate()
    }

    /// Reads and checks the metadata of a weights file.
    pub fn from_safetensors(file: &SafeTensors<'_>) -> Result<Self, WeightsError> {
        let get = |key: &'static str| -> Result<&str, WeightsError> {
            file.metadata(key)?
                .ok_or(WeightsError::MissingMetadata { key })
        };
        if get("format")? != FORMAT_NAME {
            return Err(WeightsError::BadMetadata { key: "format" });
        }
        let version: u32 =
            get("format_version")?
                .parse()
                .map_err(|_| WeightsError::BadMetadata {
                    key: "format_version",
                })?;
        if version != FORMAT_VERSION {
            return Err(WeightsError::UnsupportedVersion { found: version });
        }
        let int = |key: &'static str| -> Result<usize, WeightsError> {
            get(key)?
                .trim()
                .parse()
                .map_err(|_| WeightsError::BadMetadata { key })
        };
        let real = |key: &'static str| -> Result<f32, WeightsError> {
            get(key)?
                .trim()
                .parse()
                .map_err(|_| WeightsError::BadMetadata { key })
        };
        let quad = |key: &'static str| -> Result<[f32; 4], WeightsError> {
            parse_quad(get(key)?).ok_or(WeightsError::BadMetadata { key })
        };
        let config = Self {
            hidden_size: int("hidden_size")?,
            horizon: int("horizon")?,
            frame: Frame::from_name(get("frame")?)
                .ok_or(WeightsError::BadMetadata { key: "frame" })?,
            normalization: Normalization {
                input_offset: quad("input_offset")?,
                input_scale: quad("input_scale")?,
                output_offset: quad("output_offset")?,
                output_scale: quad("output_scale")?,
            },
            k_t: real("k_t")?,
            k_r: real("k_r")?,
            d_star: real("d_star")?,
            dt: real("dt")?,
            partial_windows: match file.metadata("partial_windows")? {
                None => PartialWindows::Hold,
                Some(name) => PartialWindows::from_name(name).ok_or(WeightsError::BadMetadata {
                    key: "partial_windows",
                })?,
            },
        };
        config.validate()?;
        Ok(config)
    }
}

/// Parses `"[a, b, c, d]"`.
fn parse_quad(text: &str) -> Option<[f32; 4]> {
    let inner = text.trim().strip_prefix('[')?.strip_suffix(']')?;
    let mut out = [0.0f32; 4];
    let mut n = 0;
    for part in inner.split(',') {
        if n == 4 {
            return None;
        }
        out[n] = part.trim().parse().ok()?;
        n += 1;
    }
    (n == 4).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quads() {
        assert_eq!(
            parse_quad("[1, 2.5, -3e-2, 4]"),
            Some([1.0, 2.5, -0.03, 4.0])
        );
        assert_eq!(parse_quad("[1, 2, 3]"), None);
        assert_eq!(parse_quad("[1, 2, 3, 4, 5]"), None);
        assert_eq!(parse_quad("1, 2, 3, 4"), None);
        assert_eq!(parse_quad("[1, x, 3, 4]"), None);
    }
}
