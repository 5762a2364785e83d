//! Loading and saving the project's weights format (needs `alloc`).
//!
//! One safetensors file holds the six tensors under PyTorch's names (see
//! [`names`](super::model::names)) and string metadata:
//!
//! | key | value |
//! |---|---|
//! | `format` | `bearing-nav-lstm` |
//! | `format_version` | `1` |
//! | `hidden_size`, `horizon` | integers |
//! | `frame` | `world` or `latest-bearing` |
//! | `input_offset`, `input_scale`, `output_offset`, `output_scale` | `[a, b, c, d]` |
//! | `k_t`, `k_r`, `d_star`, `dt` | the gains and period the model was trained for |
//! | `training_config` | free text (the training config, TOML or JSON), optional |
//! | `partial_windows` | `hold` (the default when absent) or `zero-pad`: see [`PartialWindows`] |

use alloc::format;
use alloc::string::String;
use alloc::vec;
use alloc::vec::Vec;

use super::config::{FORMAT_NAME, FORMAT_VERSION, ModelConfig, PartialWindows};
use super::decode::{check_entry, layout};
use super::model::LstmModel;
use super::safetensors::SafeTensors;
use super::weights_error::WeightsError;

/// A model with owned weights, its configuration and its training config
/// text.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedModel {
    /// The network.
    pub model: LstmModel<Vec<f32>>,
    /// Sizes, frame, normalisation, gains.
    pub config: ModelConfig,
    /// The `training_config` metadata, decoded (empty if absent).
    pub training_config: String,
}

impl LoadedModel {
    /// Parses and checks a weights file: framing, metadata, every tensor's
    /// presence, dtype, shape and finiteness.
    pub fn from_safetensors(bytes: &[u8]) -> Result<Self, WeightsError> {
        let file = SafeTensors::parse(bytes)?;
        let config = ModelConfig::from_safetensors(&file)?;
        let h = config.hidden_size;
        // Check every entry (presence, dtype, shape, byte length) before
        // allocating anything, so a lying header cannot make us reserve memory.
        for (name, dims, rank) in layout(h) {
            check_entry(&file, name, &dims[..rank])?;
        }
        let mut tensors: [Vec<f32>; 6] = Default::default();
        for ((name, dims, rank), out) in layout(h).into_iter().zip(tensors.iter_mut()) {
            let dims = &dims[..rank];
            let t = file.tensor(name)?;
            if t.dims() == dims {
                *out = vec![0.0; dims.iter().product()];
            }
            // Reports the shape error, if any, naming the tensor.
            file.read_f32_into(name, dims, out)?;
        }
        let [w_ih, w_hh, b_ih, b_hh, head_w, head_b] = tensors;
        let model = LstmModel::from_pytorch(h, &w_ih, &w_hh, b_ih, b_hh, head_w, head_b)?;
        let training_config = match file.metadata("training_config")? {
            Some(raw) => unescape(raw).ok_or(WeightsError::BadMetadata {
                key: "training_config",
            })?,
            None => String::new(),
        };
        Ok(Self {
            model,
            config,
            training_config,
        })
    }

    /// Serialises to the project's format.
    pub fn to_safetensors(&self) -> Result<Vec<u8>, WeightsError> {
        let c = &self.config;
        if c.hidden_size != self.model.hidden_size() {
            return Err(WeightsError::Mismatch { key: "hidden_size" });
        }
        c.validate()?;
        let quad = |q: &[f32; 4]| format!("[{:?}, {:?}, {:?}, {:?}]", q[0], q[1], q[2], q[3]);
        let n = &c.normalization;
        let mut metadata: Vec<(&str, String)> = vec![
            ("format", FORMAT_NAME.into()),
            ("format_version", format!("{FORMAT_VERSION}")),
            ("hidden_size", format!("{}", c.hidden_size)),
            ("horizon", format!("{}", c.horizon)),
            ("frame", c.frame.name().into()),
            ("input_offset", quad(&n.input_offset)),
            ("input_scale", quad(&n.input_scale)),
            ("output_offset", quad(&n.output_offset)),
            ("output_scale", quad(&n.output_scale)),
            ("k_t", format!("{:?}", c.k_t)),
            ("k_r", format!("{:?}", c.k_r)),
            ("d_star", format!("{:?}", c.d_star)),
            ("dt", format!("{:?}", c.dt)),
            ("training_config", self.training_config.clone()),
        ];
        // Written only when it is not the default, so that a paper-style
        // model's file reads back byte for byte as before the key existed.
        if c.partial_windows != PartialWindows::Hold {
            metadata.push(("partial_windows", c.partial_windows.name().into()));
        }
        let mut header = String::from("{\"__metadata__\":{");
        for (i, (k, v)) in metadata.iter().enumerate() {
            if i > 0 {
                header.push(',');
            }
            header.push_str(&format!("\"{k}\":\"{}\"", escape(v)));
        }
        header.push('}');
        let mut offset = 0usize;
        let [_, _, b_ih, b_hh, head_w, head_b] = self.model.tensors();
        let (w_ih, w_hh) = self.model.gate_weights_pytorch();
        let tensors = [&w_ih[..], &w_hh[..], b_ih, b_hh, head_w, head_b];
        for ((name, dims, rank), data) in layout(c.hidden_size).into_iter().zip(tensors) {
            let shape = if rank == 1 {
                format!("[{}]", dims[0])
            } else {
                format!("[{}, {}]", dims[0], dims[1])
            };
            let end = offset + 4 * data.len();
            header.push_str(&format!(
                ",\"{name}\":{{\"dtype\":\"F32\",\"shape\":{shape},\"data_offsets\":[{offset}, {end}]}}"
            ));
            offset = end;
        }
        header.push('}');
        // Pad the header with spaces to a multiple of 8 bytes, as the format recommends.
        while (header.len() + 8) % 8 != 0 {
            header.push(' ');
        }
        let mut out = Vec::with_capacity(8 + header.len() + offset);
        out.extend_from_slice(&(header.len() as u64).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        for data in tensors {
            for v in data {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        Ok(out)
    }
}

/// JSON string escaping.
fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for ch in s.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out
}

/// Decodes JSON string escapes (`\uXXXX` surrogate pairs included).
fn unescape(raw: &str) -> Option<String> {
    let mut out = String::with_capacity(raw.len());
    let mut chars = raw.chars();
    while let Some(ch) = chars.next() {
        if ch != '\\' {
            out.push(ch);
            continue;
        }
        match chars.next()? {
            '"' => out.push('"'),
            '\\' => out.push('\\'),
            '/' => out.push('/'),
            'b' => out.push('\u{8}'),
            'f' => out.push('\u{c}'),
            'n' => out.push('\n'),
            'r' => out.push('\r'),
            't' => out.push('\t'),
            'u' => {
                let hex = |chars: &mut core::str::Chars<'_>| -> Option<u32> {
                    let s: String = chars.take(4).collect();
                    if s.len() == 4 {
                        u32::from_str_radix(&s, 16).ok()
                    } else {
                        None
                    }
                };
                let hi = hex(&mut chars)?;
                let code = if (0xD800..0xDC00).contains(&hi) {
                    if chars.next()? != '\\' || chars.next()? != 'u' {
                        return None;
                    }
                    let lo = hex(&mut chars)?;
                    0x10000 + ((hi - 0xD800) << 10) + (lo.checked_sub(0xDC00)?)
                } else {
                    hi
                };
                out.push(char::from_u32(code)?);
            }
            _ => return None,
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_round_trip() {
        for s in ["plain", "a \"quoted\" \\ path\n\ttab", "ünïcödé ✓", "\u{1}"] {
            assert_eq!(unescape(&escape(s)).as_deref(), Some(s));
        }
        assert_eq!(unescape(r"\ud83d\ude00").as_deref(), Some("😀"));
        assert_eq!(unescape(r"\x"), None);
    }
}
