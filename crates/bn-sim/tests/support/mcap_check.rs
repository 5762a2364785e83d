//! Reads an MCAP recording back with the `mcap` crate and checks every
//! message against the schema embedded in the file (shared by bn-sim's and
//! bn-cli's tests through `#[path]`).
//!
//! - `protobuf` channels: the schema's data is a `FileDescriptorSet`; the
//!   message named like the schema must be in it, and every message must
//!   decode with it (`prost-reflect`) with no field the schema lacks.
//! - `json` channels with a `jsonschema` schema: every message must be
//!   valid against it. The validator knows the keywords the project's
//!   schemas use (`type`, `properties`, `required`, `additionalProperties:
//!   false`, `items`, `minimum`, plus the annotations `$schema`, `title`,
//!   `description`) and refuses any other, so it never passes a schema it
//!   did not understand.

#![allow(dead_code, clippy::unwrap_used, clippy::std_instead_of_alloc)]

use std::collections::BTreeMap;

use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, ReflectMessage};
use serde_json::Value;

/// One message as decoded against its channel's schema.
pub enum Body<'a> {
    /// A protobuf message, decoded with the embedded descriptor.
    Proto(&'a DynamicMessage),
    /// A JSON message, valid against the embedded JSON schema.
    Json(&'a Value),
}

/// A channel's schema and encodings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Schema name.
    pub schema: String,
    /// Schema encoding (`protobuf`, `jsonschema`).
    pub schema_encoding: String,
    /// Message encoding (`protobuf`, `json`).
    pub message_encoding: String,
}

/// What [`check`] found.
#[derive(Debug, Default)]
pub struct Checked {
    /// Every channel, by topic.
    pub channels: BTreeMap<String, ChannelInfo>,
    /// Messages per topic.
    pub counts: BTreeMap<String, u64>,
}

enum Decoder {
    Proto(MessageDescriptor),
    Json(Value),
}

/// Checks every message of `bytes` against its embedded schema, calling
/// `visit` with the topic, the log time and the decoded message.
pub fn check(bytes: &[u8], mut visit: impl FnMut(&str, u64, Body<'_>)) -> Result<Checked, String> {
    let summary = mcap::Summary::read(bytes)
        .map_err(|e| format!("not an MCAP file: {e}"))?
        .ok_or("no summary section")?;
    let mut checked = Checked::default();
    let mut decoders: BTreeMap<u16, Decoder> = BTreeMap::new();
    for channel in summary.channels.values() {
        let schema = channel
            .schema
            .as_ref()
            .ok_or_else(|| format!("{}: no schema", channel.topic))?;
        let info = ChannelInfo {
            schema: schema.name.clone(),
            schema_encoding: schema.encoding.clone(),
            message_encoding: channel.message_encoding.clone(),
        };
        let decoder = match (
            info.schema_encoding.as_str(),
            info.message_encoding.as_str(),
        ) {
            ("protobuf", "protobuf") => {
                let pool = DescriptorPool::decode(schema.data.as_ref())
                    .map_err(|e| format!("{}: not a FileDescriptorSet: {e}", channel.topic))?;
                let descriptor = pool.get_message_by_name(&schema.name).ok_or_else(|| {
                    format!(
                        "{}: {} is not in its descriptor",
                        channel.topic, schema.name
                    )
                })?;
                Decoder::Proto(descriptor)
            }
            ("jsonschema", "json") => Decoder::Json(
                serde_json::from_slice(&schema.data)
                    .map_err(|e| format!("{}: the JSON schema is not JSON: {e}", channel.topic))?,
            ),
            (s, m) => return Err(format!("{}: schema {s}, messages {m}", channel.topic)),
        };
        decoders.insert(channel.id, decoder);
        checked.channels.insert(channel.topic.clone(), info);
    }
    for message in mcap::MessageStream::new(bytes).map_err(|e| e.to_string())? {
        let message = message.map_err(|e| e.to_string())?;
        let topic = &message.channel.topic;
        let decoder = decoders
            .get(&message.channel.id)
            .ok_or_else(|| format!("{topic}: a channel the summary lacks"))?;
        let at = |e: String| format!("{topic} at {}: {e}", message.log_time);
        match decoder {
            Decoder::Proto(descriptor) => {
                let decoded = DynamicMessage::decode(descriptor.clone(), message.data.as_ref())
                    .map_err(|e| at(format!("does not decode: {e}")))?;
                let name = &message.channel.schema.as_ref().unwrap().name;
                if decoded.descriptor().full_name() != name {
                    return Err(at(format!(
                        "decoded as {}, schema {name}",
                        decoded.descriptor().full_name()
                    )));
                }
                no_unknown_fields(&decoded).map_err(at)?;
                visit(topic, message.log_time, Body::Proto(&decoded));
            }
            Decoder::Json(schema) => {
                let value: Value = serde_json::from_slice(&message.data)
                    .map_err(|e| at(format!("not JSON: {e}")))?;
                validate(schema, &value, "$").map_err(at)?;
                visit(topic, message.log_time, Body::Json(&value));
            }
        }
        *checked.counts.entry(topic.clone()).or_default() += 1;
    }
    Ok(checked)
}

/// No field, at any depth, that the descriptor does not know.
fn no_unknown_fields(m: &DynamicMessage) -> Result<(), String> {
    if let Some(u) = m.unknown_fields().next() {
        return Err(format!(
            "{}: field {} is not in the schema",
            m.descriptor().full_name(),
            u.number()
        ));
    }
    for (_, value) in m.fields() {
        match value {
            prost_reflect::Value::Message(inner) => no_unknown_fields(inner)?,
            prost_reflect::Value::List(items) => {
                for item in items {
                    if let Some(inner) = item.as_message() {
                        no_unknown_fields(inner)?;
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// `value` against the JSON-schema subset described in the module docs.
pub fn validate(schema: &Value, value: &Value, path: &str) -> Result<(), String> {
    let schema = schema
        .as_object()
        .ok_or_else(|| format!("{path}: the schema is not an object"))?;
    for key in schema.keys() {
        if !matches!(
            key.as_str(),
            "$schema"
                | "title"
                | "description"
                | "type"
                | "properties"
                | "required"
                | "additionalProperties"
                | "items"
                | "minimum"
        ) {
            return Err(format!("{path}: the validator does not know `{key}`"));
        }
    }
    if let Some(t) = schema.get("type") {
        let types: Vec<&str> = match t {
            Value::String(s) => vec![s.as_str()],
            Value::Array(a) => a.iter().filter_map(Value::as_str).collect(),
            _ => return Err(format!("{path}: `type` is {t}")),
        };
        let fits = |t: &str| match t {
            "object" => value.is_object(),
            "array" => value.is_array(),
            "string" => value.is_string(),
            "boolean" => value.is_boolean(),
            "null" => value.is_null(),
            "number" => value.is_number(),
            "integer" => value.is_i64() || value.is_u64(),
            _ => false,
        };
        if !types.iter().any(|t| fits(t)) {
            return Err(format!("{path}: {value} is not of type {t}"));
        }
    }
    if let (Some(min), Some(v)) = (
        schema.get("minimum").and_then(Value::as_f64),
        value.as_f64(),
    ) && v < min
    {
        return Err(format!("{path}: {v} is below the minimum {min}"));
    }
    if let Some(object) = value.as_object() {
        let properties = schema.get("properties").and_then(Value::as_object);
        if let Some(required) = schema.get("required").and_then(Value::as_array) {
            for r in required.iter().filter_map(Value::as_str) {
                if !object.contains_key(r) {
                    return Err(format!("{path}: `{r}` is required"));
                }
            }
        }
        for (key, v) in object {
            match properties.and_then(|p| p.get(key)) {
                Some(s) => validate(s, v, &format!("{path}.{key}"))?,
                None if schema.get("additionalProperties") == Some(&Value::Bool(false)) => {
                    return Err(format!("{path}: `{key}` is not in the schema"));
                }
                None => {}
            }
        }
    }
    if let (Some(items), Some(array)) = (schema.get("items"), value.as_array()) {
        for (i, v) in array.iter().enumerate() {
            validate(items, v, &format!("{path}[{i}]"))?;
        }
    }
    Ok(())
}
