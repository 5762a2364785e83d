//! Malformed or mismatched weights are rejected with a clear [`WeightsError`]
//! (the exact variant, and a message naming the tensor or metadata field at
//! fault), never with a panic.
//!
//! Every file case starts from the committed fixture
//! `tests/data/lstm_h16_l30.safetensors` (H = 16, l = 30), edits its header
//! text (plain string edits: no JSON library here) and/or its tensor bytes,
//! and re-frames it (8-byte little-endian header length, header, data).
//! [`known_bugs`] holds regression tests for bugs this file once found.

#![allow(clippy::unwrap_used)] // tests may unwrap

use core::ops::Range;
use std::panic::catch_unwind;
use std::path::Path;

use bn_estimators::lstm::{
    HeaderKey, LoadedModel, LstmModel, MAX_HEADER_KEYS, MAX_RANK, ModelConfig, PartialWindows,
    SafeTensors, WeightsError, WindowedLstm, names,
};
use bn_estimators::math::Vec2;

/// The six tensors, in the order the loader reads them.
const TENSORS: [&str; 6] = [
    names::WEIGHT_IH,
    names::WEIGHT_HH,
    names::BIAS_IH,
    names::BIAS_HH,
    names::HEAD_WEIGHT,
    names::HEAD_BIAS,
];

/// Every metadata field the loader requires (`training_config` is optional).
const REQUIRED_METADATA: [&str; 13] = [
    "format",
    "format_version",
    "hidden_size",
    "horizon",
    "frame",
    "input_offset",
    "input_scale",
    "output_offset",
    "output_scale",
    "k_t",
    "k_r",
    "d_star",
    "dt",
];

type Buffer = Vec<f32>;

// ---------------------------------------------------------------- helpers

fn fixture() -> Vec<u8> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/lstm_h16_l30.safetensors");
    std::fs::read(path).unwrap()
}

/// Frames a safetensors file from raw header bytes and a data blob.
fn frame_bytes(header: &[u8], data: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(8 + header.len() + data.len());
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(header);
    out.extend_from_slice(data);
    out
}

/// Frames a safetensors file from a header JSON string and a data blob.
fn frame(header: &str, data: &[u8]) -> Vec<u8> {
    frame_bytes(header.as_bytes(), data)
}

/// The valid fixture's header text and data.
fn parts() -> (String, Vec<u8>) {
    let file = fixture();
    let len = u64::from_le_bytes(file[..8].try_into().unwrap());
    let end = 8 + usize::try_from(len).unwrap();
    let header = String::from_utf8(file[8..end].to_vec()).unwrap();
    (header, file[end..].to_vec())
}

/// The fixture with its header text and data edited, re-framed.
fn reframed(edit: impl FnOnce(&mut String, &mut Vec<u8>)) -> Vec<u8> {
    let (mut header, mut data) = parts();
    edit(&mut header, &mut data);
    frame(&header, &data)
}

/// The fixture with only its header text edited.
fn with_header(edit: impl FnOnce(&str) -> String) -> Vec<u8> {
    reframed(|h, _| *h = edit(h))
}

/// Replaces the one occurrence of `from` in `text`.
fn replace_unique(text: &str, from: &str, to: &str) -> String {
    assert_eq!(
        text.matches(from).count(),
        1,
        "`{from}` must occur exactly once in {text}"
    );
    text.replacen(from, to, 1)
}

/// Byte range of tensor `name`'s header entry `,"name":{...}`, leading comma
/// included (every tensor entry follows `__metadata__`).
fn entry_range(header: &str, name: &str) -> Range<usize> {
    let key = format!(",\"{name}\":{{");
    assert_eq!(header.matches(&key).count(), 1, "entry of `{name}`");
    let start = header.find(&key).unwrap();
    let end = start + header[start..].find('}').unwrap() + 1;
    start..end
}

/// `header` without tensor `name`'s entry (its bytes are left in the data,
/// covered by no tensor).
fn without_tensor(header: &str, name: &str) -> String {
    let mut out = header.to_owned();
    out.replace_range(entry_range(header, name), "");
    out
}

/// `header` with tensor `name` renamed to `other.<name>`: the file still
/// tiles, but `name` is missing.
fn renamed_tensor(header: &str, name: &str) -> String {
    replace_unique(
        header,
        &format!(",\"{name}\":{{"),
        &format!(",\"other.{name}\":{{"),
    )
}

/// `header` with tensor `name`'s entry text passed through `edit`.
fn edit_entry(header: &str, name: &str, edit: impl FnOnce(&str) -> String) -> String {
    let r = entry_range(header, name);
    let new = edit(&header[r.clone()]);
    format!("{}{new}{}", &header[..r.start], &header[r.end..])
}

/// `header` with field `field` of tensor `name` set to the raw JSON `value`.
fn set_field(header: &str, name: &str, field: &str, value: &str) -> String {
    edit_entry(header, name, |entry| {
        let key = format!("\"{field}\":");
        let start = entry.find(&key).unwrap() + key.len();
        let rest = &entry[start..];
        let len = if rest.starts_with('[') {
            rest.find(']').unwrap() + 1
        } else if let Some(s) = rest.strip_prefix('"') {
            s.find('"').unwrap() + 2
        } else {
            rest.find([',', '}']).unwrap()
        };
        format!("{}{value}{}", &entry[..start], &rest[len..])
    })
}

/// `header` without field `field` of tensor `name`.
fn without_field(header: &str, name: &str, field: &str) -> String {
    edit_entry(header, name, |entry| {
        let key = format!("\"{field}\":");
        let start = entry.find(&key).unwrap();
        let rest = &entry[start + key.len()..];
        let len = if rest.starts_with('[') {
            rest.find(']').unwrap() + 1
        } else {
            rest.find([',', '}']).unwrap()
        };
        let mut end = start + key.len() + len;
        let mut start = start;
        if entry.as_bytes()[end] == b',' {
            end += 1;
        } else {
            start -= 1; // the comma before the last field
        }
        format!("{}{}", &entry[..start], &entry[end..])
    })
}

/// Where tensor `name`'s bytes start in the data blob.
fn data_start(header: &str, name: &str) -> usize {
    let entry = &header[entry_range(header, name)];
    let key = "\"data_offsets\":[";
    let s = entry.find(key).unwrap() + key.len();
    entry[s..]
        .split(',')
        .next()
        .unwrap()
        .trim()
        .parse()
        .unwrap()
}

/// Byte range of metadata `key`'s raw value (between its quotes).
fn meta_value_range(header: &str, key: &str) -> Range<usize> {
    let pat = format!("\"{key}\":\"");
    assert_eq!(header.matches(&pat).count(), 1, "metadata `{key}`");
    let start = header.find(&pat).unwrap() + pat.len();
    let bytes = header.as_bytes();
    let mut end = start;
    while bytes[end] != b'"' {
        end += if bytes[end] == b'\\' { 2 } else { 1 };
    }
    start..end
}

/// `header` with metadata `key` set to the raw (already escaped) string `raw`.
fn set_meta(header: &str, key: &str, raw: &str) -> String {
    let r = meta_value_range(header, key);
    format!("{}{raw}{}", &header[..r.start], &header[r.end..])
}

/// `header` with metadata `key`'s value (quotes included) replaced by the raw
/// JSON `value`.
fn set_meta_json(header: &str, key: &str, value: &str) -> String {
    let r = meta_value_range(header, key);
    format!("{}{value}{}", &header[..r.start - 1], &header[r.end + 1..])
}

/// `header` without metadata `key`.
fn without_meta(header: &str, key: &str) -> String {
    let r = meta_value_range(header, key);
    let mut start = r.start - (key.len() + 4); // `"key":"`
    let mut end = r.end + 1;
    if header.as_bytes()[end] == b',' {
        end += 1;
    } else {
        start -= 1; // the comma before the last field
    }
    format!("{}{}", &header[..start], &header[end..])
}

/// Loads `bytes`, failing the test (not aborting it) on a panic.
fn load(bytes: &[u8]) -> Result<LoadedModel, WeightsError> {
    catch_unwind(|| LoadedModel::from_safetensors(bytes))
        .unwrap_or_else(|_| panic!("from_safetensors panicked on a {}-byte file", bytes.len()))
}

/// The error `bytes` must be rejected with.
fn load_err(bytes: &[u8]) -> WeightsError {
    match load(bytes) {
        Ok(m) => panic!("accepted a bad file: {:?}", m.config),
        Err(e) => e,
    }
}

/// Asserts `e`'s message contains each of `words`.
fn assert_mentions(e: &WeightsError, words: &[&str]) {
    let text = e.to_string();
    for w in words {
        assert!(text.contains(w), "`{text}` should mention `{w}` ({e:?})");
    }
}

/// Asserts loading `bytes` fails with exactly `expected`, and that its message
/// names `what`.
fn assert_rejects(bytes: &[u8], expected: WeightsError, what: &str) {
    let e = load_err(bytes);
    assert_eq!(e, expected, "(should mention `{what}`)");
    assert_mentions(&e, &[what]);
}

/// `dims` padded to `MAX_RANK`.
fn dims4(dims: &[usize]) -> [usize; MAX_RANK] {
    let mut out = [0; MAX_RANK];
    out[..dims.len()].copy_from_slice(dims);
    out
}

fn wrong_shape(tensor: &'static str, expected: &[usize], found: &[usize]) -> WeightsError {
    WeightsError::WrongShape {
        tensor,
        expected: dims4(expected),
        expected_rank: expected.len(),
        found: dims4(found),
        found_rank: found.len(),
    }
}

fn valid_model() -> LoadedModel {
    LoadedModel::from_safetensors(&fixture()).unwrap()
}

fn owned_tensors(model: &LstmModel<Vec<f32>>) -> [Vec<f32>; 6] {
    model.tensors().map(<[f32]>::to_vec)
}

fn from_parts(hidden: usize, t: [Vec<f32>; 6]) -> Result<LstmModel<Vec<f32>>, WeightsError> {
    let [a, b, c, d, e, f] = t;
    catch_unwind(|| LstmModel::from_parts(hidden, a, b, c, d, e, f))
        .unwrap_or_else(|_| panic!("from_parts panicked (hidden = {hidden})"))
}

fn windowed(
    model: LstmModel<Vec<f32>>,
    config: ModelConfig,
    buffer_len: usize,
    initial: Vec2,
) -> Result<WindowedLstm<Vec<f32>, Buffer>, WeightsError> {
    catch_unwind(|| WindowedLstm::new(model, config, vec![0.0; buffer_len], initial))
        .unwrap_or_else(|_| panic!("WindowedLstm::new panicked"))
}

// ---------------------------------------------------------------- baseline

#[test]
fn the_fixture_and_the_helpers_are_sound() {
    let (header, data) = parts();
    assert_eq!(frame(&header, &data), fixture());
    let loaded = load(&fixture()).unwrap();
    assert_eq!((loaded.config.hidden_size, loaded.config.horizon), (16, 30));
    // Edits that keep the file valid: the helpers do not break the framing.
    let same = with_header(|h| set_meta(h, "horizon", "30"));
    assert_eq!(load(&same).unwrap(), loaded);
    let same = with_header(|h| set_field(h, names::HEAD_BIAS, "dtype", "\"F32\""));
    assert_eq!(load(&same).unwrap(), loaded);
    let same = with_header(|h| set_field(h, names::HEAD_BIAS, "shape", "[4]"));
    assert_eq!(load(&same).unwrap(), loaded);
    let world =
        with_header(|h| replace_unique(h, "\"frame\":\"latest-bearing\"", "\"frame\":\"world\""));
    assert_eq!(
        load(&world).unwrap().config.frame,
        bn_estimators::lstm::Frame::World
    );
    // `training_config` is optional.
    let no_training = load(&with_header(|h| without_meta(h, "training_config"))).unwrap();
    assert_eq!(no_training.training_config, "");
    assert_eq!(no_training.model, loaded.model);
    // Removing the last metadata field (the comma-before case) keeps valid JSON.
    let no_last = with_header(|h| without_meta(h, "output_scale"));
    assert_eq!(
        load_err(&no_last),
        WeightsError::MissingMetadata {
            key: "output_scale"
        }
    );
}

// ---------------------------------------------------------------- framing

#[test]
fn bad_framing_is_not_safetensors() {
    let file = fixture();
    let (header, data) = parts();
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("empty file", vec![]),
        ("3-byte file", vec![1, 2, 3]),
        ("7-byte file", file[..7].to_vec()),
        ("header length larger than the file", {
            let mut f = file.clone();
            f[..8].copy_from_slice(&(file.len() as u64).to_le_bytes());
            f
        }),
        ("header length one past the end", {
            let mut f = file.clone();
            f[..8].copy_from_slice(&((file.len() - 8 + 1) as u64).to_le_bytes());
            f
        }),
        ("header length u64::MAX", {
            let mut f = file.clone();
            f[..8].copy_from_slice(&u64::MAX.to_le_bytes());
            f
        }),
        ("header length over the 100 MB limit", {
            let mut f = file.clone();
            f[..8].copy_from_slice(&100_000_001u64.to_le_bytes());
            f
        }),
        ("header not UTF-8 (0xFF)", {
            let mut h = header.clone().into_bytes();
            h[2] = 0xFF;
            frame_bytes(&h, &data)
        }),
        ("header not UTF-8 (cut multi-byte char)", {
            frame_bytes(b"{\"\xC3\":1}", &data)
        }),
        ("header JSON array", frame("[1]", &data)),
        ("header JSON number", frame("1", &data)),
        ("header JSON string", frame("\"x\"", &data)),
        ("header JSON null", frame("null", &data)),
        ("header JSON true", frame("true", &[])),
    ];
    for (what, bytes) in cases {
        let e = load_err(&bytes);
        assert_eq!(e, WeightsError::NotSafetensors, "{what}");
        assert_mentions(&e, &["safetensors"]);
    }
}

#[test]
fn header_that_is_not_json_is_bad_header() {
    let (header, data) = parts();
    let cases: Vec<(&str, String)> = vec![
        ("truncated to half", header[..header.len() / 2].to_owned()),
        (
            "truncated by one",
            header.trim_end()[..header.trim_end().len() - 1].to_owned(),
        ),
        ("empty header", String::new()),
        ("blank header", "        ".to_owned()),
        ("missing value", r#"{"a":}"#.to_owned()),
        ("missing colon", r#"{"a" 1}"#.to_owned()),
        ("unterminated string", r#"{"a"#.to_owned()),
        ("trailing garbage", format!("{} x", header.trim_end())),
        ("two documents", format!("{0}{0}", header.trim_end())),
        ("deep nesting", "[".repeat(100) + &"]".repeat(100)),
        ("bare word", "nope".to_owned()),
    ];
    for (what, h) in cases {
        let e = load_err(&frame(&h, &data));
        assert!(
            matches!(e, WeightsError::BadHeader { offset, .. } if offset <= h.len()),
            "{what}: {e:?}"
        );
        assert_mentions(&e, &["not valid JSON", "at byte"]);
    }
    // A JSON object whose `__metadata__` is not an object.
    let e = load_err(&frame(r#"{"__metadata__":[1]}"#, &data));
    assert_eq!(
        e,
        WeightsError::BadHeader {
            expected: "`__metadata__` to be an object",
            offset: 0
        }
    );
    assert_mentions(&e, &["__metadata__"]);
}

// ---------------------------------------------------------------- tensors

#[test]
fn each_missing_tensor_is_named() {
    for name in TENSORS {
        let bytes = with_header(|h| renamed_tensor(h, name));
        assert_rejects(&bytes, WeightsError::MissingTensor { tensor: name }, name);
        assert_mentions(&load_err(&bytes), &["missing"]);
    }
    // No tensors at all: the first one read is named.
    let bytes = with_header(|h| {
        TENSORS
            .iter()
            .fold(h.to_owned(), |h, n| renamed_tensor(&h, n))
    });
    assert_rejects(
        &bytes,
        WeightsError::MissingTensor {
            tensor: names::WEIGHT_IH,
        },
        names::WEIGHT_IH,
    );
}

#[test]
fn a_tensor_entry_that_is_not_an_object_is_named() {
    for name in TENSORS {
        for value in ["[1]", "\"F32\"", "4", "null"] {
            let bytes = with_header(|h| {
                let r = entry_range(h, name);
                format!("{},\"{name}\":{value}{}", &h[..r.start], &h[r.end..])
            });
            let e = load_err(&bytes);
            assert!(
                matches!(e, WeightsError::BadTensorEntry { tensor } if tensor == name),
                "{name} = {value}: {e:?}"
            );
            assert_mentions(&e, &[name]);
        }
    }
}

#[test]
fn wrong_dtype_is_named() {
    for name in TENSORS {
        for dtype in ["F64", "BF16", "F16", "I32", "f32", ""] {
            let bytes = with_header(|h| set_field(h, name, "dtype", &format!("\"{dtype}\"")));
            assert_rejects(&bytes, WeightsError::WrongDtype { tensor: name }, name);
            assert_mentions(&load_err(&bytes), &["F32"]);
        }
    }
}

#[test]
fn wrong_shape_is_named_with_both_shapes() {
    let cases: [(&'static str, &str, &[usize], &[usize]); 10] = [
        (names::HEAD_BIAS, "[5]", &[4], &[5]),
        (names::HEAD_BIAS, "[]", &[4], &[]),
        (names::HEAD_BIAS, "[2, 2]", &[4], &[2, 2]),
        (names::HEAD_WEIGHT, "[16, 4]", &[4, 16], &[16, 4]),
        (names::BIAS_IH, "[65]", &[64], &[65]),
        (names::BIAS_HH, "[64, 1]", &[64], &[64, 1]),
        (names::WEIGHT_IH, "[64, 5]", &[64, 4], &[64, 5]),
        (names::WEIGHT_IH, "[256]", &[64, 4], &[256]),
        (names::WEIGHT_HH, "[1024]", &[64, 16], &[1024]),
        (names::WEIGHT_HH, "[64, 16, 1]", &[64, 16], &[64, 16, 1]),
    ];
    for (name, shape, expected, found) in cases {
        let bytes = with_header(|h| set_field(h, name, "shape", shape));
        let e = load_err(&bytes);
        assert_eq!(e, wrong_shape(name, expected, found), "{name} {shape}");
        assert_mentions(&e, &[name, &format!("{found:?}"), &format!("{expected:?}")]);
    }
}

#[test]
fn weight_hh_of_another_hidden_size_is_a_hidden_size_mismatch() {
    // A consistent [4H', H'] recurrent weight with H' != hidden_size: the
    // metadata names the wrong size.
    for shape in ["[68, 17]", "[60, 15]", "[128, 32]"] {
        let bytes = with_header(|h| set_field(h, names::WEIGHT_HH, "shape", shape));
        assert_rejects(
            &bytes,
            WeightsError::Mismatch { key: "hidden_size" },
            "hidden_size",
        );
    }
    // Any other 2-D shape is a plain shape error on the tensor.
    for shape in ["[64, 17]", "[64, 15]"] {
        let bytes = with_header(|h| set_field(h, names::WEIGHT_HH, "shape", shape));
        let err = load(&bytes).expect_err("must fail");
        assert!(
            matches!(err, WeightsError::WrongShape { tensor, .. } if tensor == names::WEIGHT_HH),
            "{shape}: {err:?}"
        );
    }
}

#[test]
fn malformed_tensor_entries_are_named() {
    let hb = names::HEAD_BIAS;
    let ih = names::WEIGHT_IH;
    let hh = names::WEIGHT_HH;
    let cases: [(&'static str, &str, &str); 18] = [
        (hb, "shape", "[1, 1, 1, 1, 4]"),
        (hb, "shape", "[-4]"),
        (hb, "shape", "[4.0]"),
        (hb, "shape", "[\"4\"]"),
        (hb, "shape", "\"4\""),
        (hb, "shape", "4"),
        (hb, "shape", "[99999999999999999999999]"),
        (hb, "dtype", "32"),
        (hb, "dtype", "null"),
        (hb, "data_offsets", "[16, 0]"),
        (hb, "data_offsets", "[0]"),
        (hb, "data_offsets", "[]"),
        (hb, "data_offsets", "[0, 16, 32]"),
        (hb, "data_offsets", "[-1, 16]"),
        (hb, "data_offsets", "[0, 99999999999999999999999]"),
        (hb, "data_offsets", "[\"0\", \"16\"]"),
        (ih, "data_offsets", "[5904, 4880]"),
        (hh, "data_offsets", "[4880, 784]"),
    ];
    for (name, field, value) in cases {
        let bytes = with_header(|h| set_field(h, name, field, value));
        assert_rejects(
            &bytes,
            WeightsError::BadTensorEntry {
                tensor: name.into(),
            },
            name,
        );
    }
    for field in ["dtype", "shape", "data_offsets"] {
        for name in TENSORS {
            let bytes = with_header(|h| without_field(h, name, field));
            assert_rejects(
                &bytes,
                WeightsError::BadTensorEntry {
                    tensor: name.into(),
                },
                name,
            );
        }
    }
    // Offsets that are well formed but do not fit the tensor's shape (the
    // other tensors rearranged so that the file still tiles).
    // Offsets that are well formed and tile the data but do not fit the
    // tensor's shape: `lstm.weight_ih_l0` (the last tensor) 4 bytes short.
    let bytes = reframed(|h, data| {
        let start = data_start(h, names::WEIGHT_IH);
        let end = data.len() - 4;
        *h = set_field(
            h,
            names::WEIGHT_IH,
            "data_offsets",
            &format!("[{start},{end}]"),
        );
        data.truncate(end);
    });
    assert_rejects(
        &bytes,
        WeightsError::BadTensorEntry {
            tensor: names::WEIGHT_IH.into(),
        },
        names::WEIGHT_IH,
    );
}

// ---------------------------------------------------------------- layout
//
// The tensors' byte ranges must lie in the data section, not overlap and
// cover it exactly, and the header's keys must be unique (the safetensors
// format; every case below loaded, or loaded differently from Python's
// reader, before the reader checked it).

/// The fixture's data section: head.bias [0, 16), head.weight [16, 272),
/// lstm.bias_hh_l0 [272, 528), lstm.bias_ih_l0 [528, 784),
/// lstm.weight_hh_l0 [784, 4880), lstm.weight_ih_l0 [4880, 5904).
const DATA_LEN: usize = 5904;

#[test]
fn the_fixture_layout_is_as_documented() {
    let (header, data) = parts();
    assert_eq!(data.len(), DATA_LEN);
    let starts = [0, 16, 272, 528, 784, 4880];
    let order = [
        names::HEAD_BIAS,
        names::HEAD_WEIGHT,
        names::BIAS_HH,
        names::BIAS_IH,
        names::WEIGHT_HH,
        names::WEIGHT_IH,
    ];
    for (name, start) in order.into_iter().zip(starts) {
        assert_eq!(data_start(&header, name), start, "{name}");
    }
}

#[test]
fn offsets_past_the_data_section_are_named() {
    let cases: [(&'static str, usize, usize); 4] = [
        (names::HEAD_BIAS, 0, DATA_LEN + 1),
        (names::WEIGHT_IH, 4880, DATA_LEN + 1),
        (names::WEIGHT_HH, 784, 99_999),
        (names::WEIGHT_IH, DATA_LEN + 8, DATA_LEN + 8),
    ];
    for (name, start, end) in cases {
        let bytes =
            with_header(|h| set_field(h, name, "data_offsets", &format!("[{start},{end}]")));
        let e = load_err(&bytes);
        assert_eq!(
            e,
            WeightsError::TensorOutOfBounds {
                tensor: name.into(),
                start,
                end,
                data_len: DATA_LEN,
            }
        );
        assert_mentions(
            &e,
            &[name, &format!("[{start}, {end}]"), "5904-byte data section"],
        );
    }
}

#[test]
fn overlapping_tensors_are_named() {
    // Two tensors on the same bytes: both biases read lstm.bias_hh_l0's
    // values (this loaded, and ran with the wrong bias, before).
    let aliased = with_header(|h| set_field(h, names::BIAS_IH, "data_offsets", "[272,528]"));
    let e = load_err(&aliased);
    assert_eq!(
        e,
        WeightsError::TensorsOverlap {
            first: names::BIAS_HH.into(),
            second: names::BIAS_IH.into(),
        }
    );
    assert_mentions(&e, &[names::BIAS_HH, names::BIAS_IH, "overlap"]);
    // Partial overlap; and an empty tensor inside another.
    let partial = with_header(|h| set_field(h, names::HEAD_WEIGHT, "data_offsets", "[8,264]"));
    assert_eq!(
        load_err(&partial),
        WeightsError::TensorsOverlap {
            first: names::HEAD_BIAS.into(),
            second: names::HEAD_WEIGHT.into(),
        }
    );
    let inside = with_header(|h| {
        let extra = r#","extra":{"dtype":"F32","shape":[0],"data_offsets":[100,100]}"#;
        format!("{}{extra}}}", h.trim_end().strip_suffix('}').unwrap())
    });
    assert_eq!(
        load_err(&inside),
        WeightsError::TensorsOverlap {
            first: names::HEAD_WEIGHT.into(),
            second: "extra".into(),
        }
    );
    // An empty tensor between two others is no overlap.
    let between = with_header(|h| {
        let extra = r#","extra":{"dtype":"F32","shape":[0],"data_offsets":[16,16]}"#;
        format!("{}{extra}}}", h.trim_end().strip_suffix('}').unwrap())
    });
    assert_eq!(load(&between).unwrap(), valid_model());
}

#[test]
fn bytes_of_no_tensor_are_a_gap() {
    // A tensor's entry removed, its bytes left behind.
    let e = load_err(&with_header(|h| without_tensor(h, names::HEAD_WEIGHT)));
    assert_eq!(
        e,
        WeightsError::DataGap {
            start: 16,
            end: 272,
            after: Some(names::HEAD_BIAS.into()),
        }
    );
    assert_mentions(&e, &["bytes 16..272", names::HEAD_BIAS, "no tensor"]);
    let e = load_err(&with_header(|h| without_tensor(h, names::HEAD_BIAS)));
    assert_eq!(
        e,
        WeightsError::DataGap {
            start: 0,
            end: 16,
            after: None,
        }
    );
    assert_mentions(&e, &["bytes 0..16", "start of the data section"]);
    // A one-byte hole.
    let bytes = reframed(|h, data| {
        *h = set_field(h, names::HEAD_WEIGHT, "data_offsets", "[17,272]");
        let _ = data;
    });
    assert_eq!(
        load_err(&bytes),
        WeightsError::DataGap {
            start: 16,
            end: 17,
            after: Some(names::HEAD_BIAS.into()),
        }
    );
}

#[test]
fn bytes_after_the_last_tensor_are_trailing_bytes() {
    for extra in [1usize, 4, 4096] {
        let bytes = reframed(|_, data| data.extend(core::iter::repeat_n(0u8, extra)));
        let e = load_err(&bytes);
        assert_eq!(
            e,
            WeightsError::TrailingBytes {
                count: extra,
                after: Some(names::WEIGHT_IH.into()),
            }
        );
        assert_mentions(&e, &[&format!("{extra} trailing bytes"), names::WEIGHT_IH]);
    }
    // The last tensor's entry removed.
    let e = load_err(&with_header(|h| without_tensor(h, names::WEIGHT_IH)));
    assert_eq!(
        e,
        WeightsError::TrailingBytes {
            count: 1024,
            after: Some(names::WEIGHT_HH.into()),
        }
    );
    // Data but no tensor at all.
    let e = load_err(&frame(r#"{"__metadata__":{}}"#, &[0; 8]));
    assert_eq!(
        e,
        WeightsError::TrailingBytes {
            count: 8,
            after: None
        }
    );
    assert_mentions(&e, &["names no tensor"]);
}

#[test]
fn duplicate_keys_are_rejected_at_any_depth() {
    let hb_entry = r#""head.bias":{"dtype":"F32","shape":[4],"data_offsets":[0,16]}"#;
    let append =
        |h: &str, member: &str| format!("{},{member}}}", h.trim_end().strip_suffix('}').unwrap());
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        // Python's reader takes the last entry, this one took the first.
        (
            "a tensor twice, the second on other bytes",
            with_header(|h| {
                append(
                    h,
                    r#""head.bias":{"dtype":"F32","shape":[4],"data_offsets":[16,32]}"#,
                )
            }),
            names::HEAD_BIAS,
        ),
        (
            "a tensor twice, identical",
            with_header(|h| append(h, hb_entry)),
            names::HEAD_BIAS,
        ),
        (
            "a tensor twice, one name escaped",
            with_header(|h| {
                append(
                    h,
                    r#""head.bias":{"dtype":"F32","shape":[4],"data_offsets":[0,16]}"#,
                )
            }),
            names::HEAD_BIAS,
        ),
        (
            "a metadata field twice",
            with_header(|h| {
                replace_unique(h, r#""horizon":"30""#, r#""horizon":"30","horizon":"31""#)
            }),
            "horizon",
        ),
        (
            "a field of a tensor entry twice",
            with_header(|h| set_field(h, names::HEAD_BIAS, "dtype", r#""F32","dtype":"F64""#)),
            "dtype",
        ),
        (
            "__metadata__ twice",
            with_header(|h| append(h, r#""__metadata__":{}"#)),
            "__metadata__",
        ),
    ];
    for (what, bytes, key) in cases {
        let e = load_err(&bytes);
        assert!(
            matches!(e, WeightsError::DuplicateKey { key: k, .. } if k == key),
            "{what}: {e:?}"
        );
        assert_mentions(&e, &[key, "more than once"]);
    }
    // The offset is that of the second occurrence.
    let (header, _) = parts();
    let bytes = with_header(|h| append(h, hb_entry));
    let WeightsError::DuplicateKey { offset, .. } = load_err(&bytes) else {
        panic!()
    };
    assert_eq!(offset, header.trim_end().len());
}

#[test]
fn escaped_tensor_names_are_found() {
    // `\u002e` is `.`: Python's reader sees `head.bias`, and so does this one.
    let bytes = with_header(|h| replace_unique(h, r#""head.bias":{"#, r#""head\u002ebias":{"#));
    assert_eq!(load(&bytes).unwrap(), valid_model());
    // An invalid escape in a key is a header error.
    let bytes = with_header(|h| replace_unique(h, r#""head.bias":{"#, r#""head\xbias":{"#));
    assert!(
        matches!(load_err(&bytes), WeightsError::BadHeader { .. }),
        "{:?}",
        load_err(&bytes)
    );
}

/// A header of `n` empty tensors (and no data).
fn empty_tensors(n: usize) -> Vec<u8> {
    let members: Vec<String> = (0..n)
        .map(|i| format!(r#""t{i}":{{"dtype":"F32","shape":[0],"data_offsets":[0,0]}}"#))
        .collect();
    frame(&format!("{{{}}}", members.join(",")), &[])
}

#[test]
fn header_objects_hold_at_most_max_header_keys() {
    assert!(SafeTensors::parse(&empty_tensors(MAX_HEADER_KEYS)).is_ok());
    let e = SafeTensors::parse(&empty_tensors(MAX_HEADER_KEYS + 1)).unwrap_err();
    assert_eq!(
        e,
        WeightsError::TooManyKeys {
            limit: MAX_HEADER_KEYS,
            offset: 0
        }
    );
    assert_mentions(&e, &[&format!("more than {MAX_HEADER_KEYS} keys")]);
}

#[test]
fn long_names_are_cut_in_errors() {
    let long = "x".repeat(100);
    let bytes = frame(
        &format!(r#"{{"{long}":{{"dtype":"F32","shape":[1],"data_offsets":[0,8]}}}}"#),
        &[0; 4],
    );
    let e = SafeTensors::parse(&bytes).unwrap_err();
    let WeightsError::TensorOutOfBounds { tensor, .. } = e else {
        panic!("{e:?}")
    };
    assert!(tensor.is_truncated());
    assert!(long.starts_with(tensor.as_str()));
    assert!(e.to_string().contains('…'), "{e}");
    assert!(tensor != long.as_str(), "a cut name equals no full name");
    assert_eq!(HeaderKey::new("lstm.bias_ih_l0"), names::BIAS_IH);
}

/// Every committed safetensors file, and every file the project's writer
/// produces, passes the strict reader.
#[test]
fn committed_and_written_files_pass() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut models = 0;
    for dir in [
        "weights",
        "crates/bn-estimators/tests/data",
        "examples/firmware/data",
    ] {
        let mut paths: Vec<_> = std::fs::read_dir(root.join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "safetensors"))
            .collect();
        paths.sort();
        assert!(!paths.is_empty(), "{dir}");
        for path in paths {
            let bytes = std::fs::read(&path).unwrap();
            let file =
                SafeTensors::parse(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            if file.metadata("format").unwrap().is_some() {
                let model = LoadedModel::from_safetensors(&bytes)
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                // Written again by the project's writer: same model, and
                // that file passes too.
                let again = model.to_safetensors().unwrap();
                SafeTensors::parse(&again).unwrap();
                assert_eq!(LoadedModel::from_safetensors(&again).unwrap(), model);
                models += 1;
            }
        }
    }
    assert!(models >= 8, "{models} models");
    // The writer with awkward training-config text.
    let mut model = valid_model();
    model.training_config = "a \"quoted\" \\ path\n\ttab ünïcödé ✓ \u{1}".into();
    let bytes = model.to_safetensors().unwrap();
    assert_eq!(LoadedModel::from_safetensors(&bytes).unwrap(), model);
}

#[test]
fn non_finite_values_are_named_with_their_index() {
    let nan_payload = f32::from_bits(0x7FC0_0001);
    let negative_nan = f32::from_bits(0xFFC0_0000);
    let cases: [(&'static str, usize, f32); 9] = [
        (names::WEIGHT_HH, 0, f32::NAN),
        (names::WEIGHT_HH, 7, f32::INFINITY),
        (names::WEIGHT_HH, 1023, f32::NEG_INFINITY),
        (names::WEIGHT_HH, 500, nan_payload),
        (names::WEIGHT_HH, 501, negative_nan),
        (names::WEIGHT_IH, 255, f32::INFINITY),
        (names::BIAS_IH, 63, f32::NAN),
        (names::HEAD_WEIGHT, 10, f32::NEG_INFINITY),
        (names::HEAD_BIAS, 3, f32::NAN),
    ];
    for (name, index, value) in cases {
        let bytes = reframed(|h, data| {
            let at = data_start(h, name) + 4 * index;
            data[at..at + 4].copy_from_slice(&value.to_le_bytes());
        });
        let e = load_err(&bytes);
        assert_eq!(
            e,
            WeightsError::NonFinite {
                tensor: name,
                index
            },
            "{value} in {name}[{index}]"
        );
        assert_mentions(&e, &[name, &format!("index {index}"), "NaN or infinity"]);
    }
    // A NaN and an infinity in the same tensor: the first is reported.
    let bytes = reframed(|h, data| {
        let at = data_start(h, names::WEIGHT_HH);
        data[at + 40..at + 44].copy_from_slice(&f32::NAN.to_le_bytes());
        data[at + 80..at + 84].copy_from_slice(&f32::INFINITY.to_le_bytes());
    });
    assert_eq!(
        load_err(&bytes),
        WeightsError::NonFinite {
            tensor: names::WEIGHT_HH,
            index: 10
        }
    );
}

// ---------------------------------------------------------------- metadata

#[test]
fn each_missing_metadata_field_is_named() {
    for key in REQUIRED_METADATA {
        let bytes = with_header(|h| without_meta(h, key));
        assert_rejects(&bytes, WeightsError::MissingMetadata { key }, key);
        assert_mentions(&load_err(&bytes), &["missing"]);
    }
    // No `__metadata__` at all: the first field read is named.
    let bytes = with_header(|h| {
        let start = h.find("\"__metadata__\"").unwrap();
        let end = h.find("},").unwrap() + 2;
        format!("{}{}", &h[..start], &h[end..])
    });
    assert_rejects(
        &bytes,
        WeightsError::MissingMetadata { key: "format" },
        "format",
    );
    let e = load_err(&frame("{}", &[]));
    assert_eq!(e, WeightsError::MissingMetadata { key: "format" });
}

#[test]
fn bad_metadata_values_are_named() {
    let cases: [(&'static str, &str); 49] = [
        ("format", "bearing-nav-lstm2"),
        ("format", "Bearing-Nav-LSTM"),
        ("format", ""),
        ("format_version", "one"),
        ("format_version", "-1"),
        ("format_version", "1.0"),
        ("format_version", ""),
        ("format_version", "99999999999"),
        ("hidden_size", "sixteen"),
        ("hidden_size", "0"),
        ("hidden_size", "-16"),
        ("hidden_size", "16.0"),
        ("hidden_size", "65537"),
        ("hidden_size", "99999999999999999999999"),
        ("hidden_size", ""),
        ("horizon", "thirty"),
        ("horizon", "0"),
        ("horizon", "3e1"),
        ("horizon", "100001"),
        ("horizon", "-30"),
        ("frame", "body"),
        ("frame", "World"),
        ("frame", ""),
        ("input_scale", "[1.0, 0.0, 60.0, 60.0]"),
        ("input_scale", "[1.0, 1.0, -0.0, 60.0]"),
        ("input_scale", "[1.0, 1.0, 60.0]"),
        ("input_scale", "[1, 1, 1, 1, 1]"),
        ("input_scale", "1, 1, 60, 60"),
        ("input_scale", "[1, 1, inf, 60]"),
        ("input_scale", "[]"),
        ("input_offset", "[NaN, 0, 0, 0]"),
        ("input_offset", "[0, 0, x, 0]"),
        ("output_offset", "[inf, 0, 0, 0]"),
        ("output_offset", "[0, 0, 0]"),
        ("output_scale", "[10, 10, 10, -inf]"),
        ("output_scale", "[10, 10, 10, 10,]"),
        ("k_t", "-1"),
        ("k_t", "0"),
        ("k_t", "sixty"),
        ("k_r", "NaN"),
        ("k_r", "-10"),
        ("d_star", "inf"),
        ("d_star", "0.0"),
        ("d_star", ""),
        ("dt", "fast"),
        ("dt", "-0.02"),
        ("dt", "1e39"),
        ("training_config", "\\x"),
        ("training_config", "\\ud800"),
    ];
    for (key, value) in cases {
        let bytes = with_header(|h| set_meta(h, key, value));
        assert_rejects(&bytes, WeightsError::BadMetadata { key }, key);
        assert_mentions(&load_err(&bytes), &["cannot be parsed or is out of range"]);
    }
}

#[test]
fn other_format_versions_are_unsupported() {
    for (raw, found) in [("2", 2), ("0", 0), ("4294967295", u32::MAX)] {
        let bytes = with_header(|h| set_meta(h, "format_version", raw));
        let e = load_err(&bytes);
        assert_eq!(e, WeightsError::UnsupportedVersion { found });
        assert_mentions(&e, &[&format!("version {found}"), "not supported"]);
    }
}

#[test]
fn non_string_metadata_is_bad_metadata() {
    for (key, value) in [("hidden_size", "16"), ("frame", "null"), ("k_t", "[60]")] {
        let bytes = with_header(|h| set_meta_json(h, key, value));
        let e = load_err(&bytes);
        // Today the key is not named (see `known_bugs`); the variant is right.
        assert!(
            matches!(e, WeightsError::BadMetadata { .. }),
            "{key} = {value}: {e:?}"
        );
        assert_mentions(&e, &["metadata"]);
    }
}

#[test]
fn hidden_size_disagreeing_with_the_tensors_is_a_clear_error() {
    for (raw, h) in [("32", 32usize), ("8", 8), ("17", 17)] {
        let bytes = with_header(|hd| set_meta(hd, "hidden_size", raw));
        let e = load_err(&bytes);
        // Either the intended hidden-size mismatch, or today's shape error on
        // the first tensor read, which names the tensor and both shapes.
        let shape = wrong_shape(names::WEIGHT_IH, &[4 * h, 4], &[64, 4]);
        assert!(
            e == WeightsError::Mismatch { key: "hidden_size" } || e == shape,
            "hidden_size = {raw}: {e:?}"
        );
        match e {
            WeightsError::Mismatch { .. } => assert_mentions(&e, &["hidden_size"]),
            _ => assert_mentions(
                &e,
                &[names::WEIGHT_IH, "[64, 4]", &format!("[{}, 4]", 4 * h)],
            ),
        }
    }
}

// ---------------------------------------------------------------- in-memory API

#[test]
fn windowed_lstm_checks_its_buffer_and_config() {
    let loaded = valid_model();
    let (h, l) = (loaded.config.hidden_size, loaded.config.horizon);
    let needed = WindowedLstm::<Buffer, Buffer>::buffer_len(h, l);
    assert_eq!(needed, 2 * 4 * l + 6 * h);
    let origin = Vec2::zeros();

    let ok = windowed(loaded.model.clone(), loaded.config, needed, origin);
    assert!(ok.is_ok());

    let e = windowed(loaded.model.clone(), loaded.config, needed - 1, origin).unwrap_err();
    assert_eq!(
        e,
        WeightsError::BufferTooSmall {
            needed,
            got: needed - 1
        }
    );
    assert_mentions(
        &e,
        &[&format!("{needed} needed"), &format!("{}", needed - 1)],
    );
    let e = windowed(loaded.model.clone(), loaded.config, 0, origin).unwrap_err();
    assert_eq!(e, WeightsError::BufferTooSmall { needed, got: 0 });

    for other in [32, 8, 17] {
        let config = ModelConfig {
            hidden_size: other,
            ..loaded.config
        };
        let big = WindowedLstm::<Buffer, Buffer>::buffer_len(other.max(h), l);
        let e = windowed(loaded.model.clone(), config, big, origin).unwrap_err();
        assert_eq!(e, WeightsError::Mismatch { key: "hidden_size" });
        assert_mentions(&e, &["hidden_size"]);
    }

    let e = windowed(
        loaded.model.clone(),
        loaded.config,
        needed,
        Vec2::new(f32::NAN, 0.0),
    )
    .unwrap_err();
    assert_eq!(
        e,
        WeightsError::Mismatch {
            key: "initial_position"
        }
    );

    let bad_configs: [(&'static str, ModelConfig); 4] = [
        (
            "horizon",
            ModelConfig {
                horizon: 0,
                ..loaded.config
            },
        ),
        (
            "hidden_size",
            ModelConfig {
                hidden_size: 0,
                ..loaded.config
            },
        ),
        (
            "k_t",
            ModelConfig {
                k_t: f32::NAN,
                ..loaded.config
            },
        ),
        ("input_scale", {
            let mut c = loaded.config;
            c.normalization.input_scale[2] = 0.0;
            c
        }),
    ];
    for (key, config) in bad_configs {
        let e = windowed(loaded.model.clone(), config, needed, origin).unwrap_err();
        assert_eq!(e, WeightsError::BadMetadata { key });
        assert_mentions(&e, &[key]);
    }
}

#[test]
fn from_parts_checks_lengths_and_values() {
    let loaded = valid_model();
    let h = loaded.model.hidden_size();
    assert!(from_parts(h, owned_tensors(&loaded.model)).is_ok());

    // `from_parts` takes both gate weights transposed: [4, 4H] and [H, 4H].
    let expected: [&[usize]; 6] = [&[4, 64], &[16, 64], &[64], &[64], &[4, 16], &[4]];
    for (i, name) in TENSORS.into_iter().enumerate() {
        for delta in [-1isize, 1] {
            let mut t = owned_tensors(&loaded.model);
            let len = t[i].len().checked_add_signed(delta).unwrap();
            t[i].resize(len, 0.0);
            let e = from_parts(h, t).unwrap_err();
            assert_eq!(e, wrong_shape(name, expected[i], &[len]), "{name} {delta}");
            assert_mentions(&e, &[name, &format!("[{len}]")]);
        }
        for (index, value) in [(0, f32::NAN), (3, f32::INFINITY)] {
            let mut t = owned_tensors(&loaded.model);
            t[i][index] = value;
            let e = from_parts(h, t).unwrap_err();
            assert_eq!(
                e,
                WeightsError::NonFinite {
                    tensor: name,
                    index
                }
            );
            assert_mentions(&e, &[name]);
        }
    }

    let e = from_parts(0, owned_tensors(&loaded.model)).unwrap_err();
    assert_eq!(e, WeightsError::BadMetadata { key: "hidden_size" });
    let e = from_parts(17, owned_tensors(&loaded.model)).unwrap_err();
    assert_eq!(e, wrong_shape(names::WEIGHT_IH, &[4, 68], &[256]));
}

// ---------------------------------------------------------------- fuzz

/// A fixed 64-bit LCG (Knuth's MMIX constants), high bits out.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        self.0 >> 33
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Bytes that matter to a JSON scanner, plus non-ASCII.
const NASTY: &[u8] = b"\"\\{}[],:0129-+.eE tfn\x00\x7f\x80\xc3\xff";

/// Loads every input, returns how many were accepted, and fails with the
/// inputs that panicked.
fn no_panics(what: &str, inputs: impl Iterator<Item = (String, Vec<u8>)>) -> (usize, usize) {
    let (mut ok, mut total) = (0, 0);
    let mut panicked = Vec::new();
    for (label, bytes) in inputs {
        total += 1;
        match catch_unwind(|| LoadedModel::from_safetensors(&bytes)) {
            Ok(Ok(_)) => ok += 1,
            Ok(Err(e)) => {
                // Every error renders.
                assert!(!e.to_string().is_empty());
            }
            Err(_) => panicked.push(label),
        }
    }
    assert!(
        panicked.is_empty(),
        "{what}: {} of {total} inputs panicked, e.g. {:?}",
        panicked.len(),
        &panicked[..panicked.len().min(10)]
    );
    (ok, total)
}

#[test]
fn every_single_byte_edit_of_the_header_is_handled() {
    let file = fixture();
    let (header, _) = parts();
    let end = 8 + header.len();
    let inputs = (0..end).flat_map(|pos| {
        let file = &file;
        NASTY
            .iter()
            .copied()
            .chain([file[pos] ^ 0x01, file[pos] ^ 0x20, file[pos] ^ 0xFF])
            .filter(move |&b| b != file[pos])
            .map(move |b| {
                let mut f = file.clone();
                f[pos] = b;
                (format!("byte {pos} := {b:#04x}"), f)
            })
    });
    let (ok, total) = no_panics("single-byte edits", inputs);
    assert!(total > 20 * header.len());
    assert!(ok < total);
}

#[test]
fn multi_byte_characters_anywhere_in_the_header_are_handled() {
    let (header, data) = parts();
    let inputs = (0..header.len()).flat_map(|pos| {
        let (header, data) = (&header, &data);
        ["é", "✓", "😀"].into_iter().filter_map(move |ch| {
            let end = pos + ch.len();
            (end <= header.len()).then(|| {
                let mut h = header.clone();
                h.replace_range(pos..end, ch);
                (format!("header[{pos}..{end}] := {ch}"), frame(&h, data))
            })
        })
    });
    no_panics("multi-byte characters", inputs);
}

#[test]
fn every_truncation_is_handled() {
    let file = fixture();
    let (header, _) = parts();
    let inputs = (0..file.len()).map(|n| (format!("first {n} bytes"), file[..n].to_vec()));
    let (ok, total) = no_panics("truncations", inputs);
    assert_eq!((ok, total), (0, file.len()));
    // Truncating inside the header, re-framed so the length is consistent.
    let (_, data) = parts();
    let inputs = (0..header.len()).map(|n| (format!("header[..{n}]"), frame(&header[..n], &data)));
    no_panics("re-framed header truncations", inputs);
}

#[test]
fn random_edits_are_handled() {
    let file = fixture();
    let (header, _) = parts();
    let header_end = 8 + header.len();
    let mut rng = Lcg(0x5EED_BEA2_1A60_0F00);
    let mut inputs = Vec::new();
    for case in 0..600 {
        let mut f = file.clone();
        let edits = 1 + rng.below(4);
        for _ in 0..edits {
            // Mostly the header; sometimes the tensor bytes.
            let pos = if rng.below(4) == 0 {
                rng.below(f.len())
            } else {
                rng.below(header_end)
            };
            f[pos] = if rng.below(2) == 0 {
                NASTY[rng.below(NASTY.len())]
            } else {
                rng.below(256) as u8
            };
        }
        if rng.below(8) == 0 {
            let n = rng.below(f.len() + 1);
            f.truncate(n);
        }
        inputs.push((format!("random case {case}"), f));
    }
    no_panics("random edits", inputs.into_iter());
}

// ---------------------------------------------------------------- known bugs

/// Regressions: behaviour the library once lacked (each found by this file).
mod known_bugs {
    use super::*;

    /// `LoadedModel::from_safetensors` special-cases a hidden-size mismatch
    /// only for `lstm.weight_hh_l0`, which is read second: `lstm.weight_ih_l0`
    /// is read first and fails with `WrongShape`, so the `Mismatch` branch is
    /// unreachable when the metadata `hidden_size` alone is wrong.
    #[test]
    fn metadata_hidden_size_mismatch_names_hidden_size() {
        let bytes = with_header(|h| set_meta(h, "hidden_size", "32"));
        assert_rejects(
            &bytes,
            WeightsError::Mismatch { key: "hidden_size" },
            "hidden_size",
        );
    }

    /// `SafeTensors::metadata` reports a non-string value with the key
    /// `"<non-string metadata value>"` instead of the field's name.
    #[test]
    fn non_string_metadata_names_its_key() {
        let bytes = with_header(|h| set_meta_json(h, "hidden_size", "16"));
        assert_rejects(
            &bytes,
            WeightsError::BadMetadata { key: "hidden_size" },
            "hidden_size",
        );
    }

    /// `LstmModel::from_parts` computes `4 * hidden`, `g * hidden`, ... without
    /// overflow checks: with `hidden = 2^63` every expected length wraps to 0
    /// (4 for the head bias), the model is accepted, and `forward` then
    /// panics in `split_at_mut`.
    #[test]
    fn from_parts_rejects_absurd_hidden_sizes() {
        let empty = || Vec::<f32>::new();
        let t = [empty(), empty(), empty(), empty(), empty(), vec![0.0; 4]];
        let result = from_parts(1 << 63, t);
        assert!(result.is_err(), "accepted hidden = 2^63");
    }
}

/// `partial_windows` is optional: absent means `hold` and is not written for
/// `hold` (a paper-style model's file is unchanged by the key's existence);
/// `zero-pad` round-trips; anything else is bad metadata naming the key.
#[test]
fn partial_windows_metadata_round_trips_and_is_checked() {
    let original = LoadedModel::from_safetensors(&fixture()).unwrap();
    assert_eq!(original.config.partial_windows, PartialWindows::Hold);
    let written = original.to_safetensors().unwrap();
    assert!(!String::from_utf8_lossy(&written).contains("partial_windows"));

    let mut padded = original.clone();
    padded.config.partial_windows = PartialWindows::ZeroPad;
    let bytes = padded.to_safetensors().unwrap();
    let key = b"\"partial_windows\":\"zero-pad\"";
    let at = bytes
        .windows(key.len())
        .position(|w| w == key)
        .expect("the key is written");
    assert_eq!(LoadedModel::from_safetensors(&bytes).unwrap(), padded);

    for bad in ["zero-pod", "Zero-pad", "hold    "] {
        let mut spoiled = bytes.clone();
        let value = at + key.len() - 1 - 8;
        spoiled[value..value + 8].copy_from_slice(bad.as_bytes());
        let e = LoadedModel::from_safetensors(&spoiled).unwrap_err();
        assert_eq!(
            e,
            WeightsError::BadMetadata {
                key: "partial_windows"
            },
            "{bad}"
        );
        assert_mentions(&e, &["partial_windows"]);
    }
}
