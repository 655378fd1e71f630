//! Compact arrays: many values as base64 bytes in one JSON string, the form both protocols accept
//! beside a plain list of numbers (an Invaders frame stack is 37.7 KB this way, 137 KB as numbers).
//!
//! Two forms, both exact:
//!
//! - `{"dtype": "f32", "b64": "..."}`: the values as little-endian IEEE f32, four bytes each;
//! - `{"dtype": "u8", "b64": "...", "divisor": 255}`: one byte per value, the value being
//!   `byte / divisor` computed in f32 (`divisor` optional, default 1, an integer in 1..=16777216),
//!   so `divisor: 255` gives exactly the `byte / 255` of stacked frames.

use base64::Engine;
use base64::engine::general_purpose::STANDARD;
use serde_json::{Map, Value};

/// The largest divisor: every integer up to it is exact in f32.
const MAX_DIVISOR: u64 = 1 << 24;

/// `values` as `{"dtype":"f32","b64":"..."}`.
pub fn compact_f32(values: &[f32]) -> String {
    let mut bytes = Vec::with_capacity(values.len() * 4);
    for v in values {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    format!(r#"{{"dtype":"f32","b64":"{}"}}"#, STANDARD.encode(bytes))
}

/// `bytes`, each read as `byte / divisor`, as `{"dtype":"u8","divisor":D,"b64":"..."}` (the
/// divisor left out when it is 1).
pub fn compact_u8(bytes: &[u8], divisor: u32) -> String {
    let b64 = STANDARD.encode(bytes);
    if divisor == 1 {
        format!(r#"{{"dtype":"u8","b64":"{b64}"}}"#)
    } else {
        format!(r#"{{"dtype":"u8","divisor":{divisor},"b64":"{b64}"}}"#)
    }
}

/// The values of a compact array object, or why it is not one. Values are not checked for
/// being finite: an f32 array can carry a NaN, which the caller refuses with its index.
pub fn decode_compact(object: &Map<String, Value>) -> Result<Vec<f32>, String> {
    if let Some(extra) = object
        .keys()
        .find(|k| !["dtype", "b64", "divisor"].contains(&k.as_str()))
    {
        return Err(format!(
            "unknown field `{extra}` in a compact array (it has `dtype`, `b64` and, for u8, `divisor`)"
        ));
    }
    let b64 = match object.get("b64") {
        Some(Value::String(s)) => s,
        Some(other) => return Err(format!("`b64` = {}: must be a base64 string", short(other))),
        None => return Err("a compact array without `b64`".into()),
    };
    let bytes = STANDARD
        .decode(b64)
        .map_err(|e| format!("`b64` is not standard base64 ({e})"))?;
    match object.get("dtype").and_then(Value::as_str) {
        Some("f32") => {
            if object.contains_key("divisor") {
                return Err("`divisor` is for u8 arrays only".into());
            }
            if bytes.len() % 4 != 0 {
                return Err(format!("an f32 array of {} bytes: not a multiple of 4", bytes.len()));
            }
            Ok(bytes
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect())
        }
        Some("u8") => {
            let divisor = match object.get("divisor") {
                None => 1,
                Some(d) => d
                    .as_u64()
                    .filter(|d| (1..=MAX_DIVISOR).contains(d))
                    .ok_or_else(|| format!("`divisor` = {}: must be an integer in 1..={MAX_DIVISOR}", short(d)))?,
            } as f32;
            Ok(bytes.iter().map(|&b| f32::from(b) / divisor).collect())
        }
        _ => Err(format!(
            "`dtype` = {}: must be \"f32\" or \"u8\"",
            object.get("dtype").map_or("(absent)".to_string(), short)
        )),
    }
}

/// A value for an error message, cut short.
fn short(v: &Value) -> String {
    crate::quote(&v.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(text: &str) -> Result<Vec<f32>, String> {
        match serde_json::from_str::<Value>(text).unwrap() {
            Value::Object(o) => decode_compact(&o),
            _ => unreachable!(),
        }
    }

    #[test]
    fn f32_arrays_round_trip_every_bit() {
        let values = [
            0.0,
            -0.0,
            1.0,
            -1.5e-38,
            f32::MAX,
            f32::MIN_POSITIVE,
            0.1,
            1e-45,
            f32::NAN,
        ];
        let back = decode(&compact_f32(&values)).unwrap();
        assert_eq!(
            back.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            values.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        // The layout is little-endian, four bytes a value: 1.0 is 00 00 80 3f.
        assert_eq!(compact_f32(&[1.0]), r#"{"dtype":"f32","b64":"AACAPw=="}"#);
    }

    #[test]
    fn u8_arrays_read_as_byte_over_divisor() {
        let bytes: Vec<u8> = (0..=255).collect();
        let frames = decode(&compact_u8(&bytes, 255)).unwrap();
        for (b, v) in bytes.iter().zip(&frames) {
            assert_eq!(v.to_bits(), (f32::from(*b) / 255.0).to_bits(), "byte {b}");
        }
        assert_eq!(compact_u8(&[7, 200], 1), r#"{"dtype":"u8","b64":"B8g="}"#);
        assert_eq!(decode(r#"{"dtype":"u8","b64":"B8g="}"#).unwrap(), vec![7.0, 200.0]);
    }

    #[test]
    fn malformed_arrays_say_what_is_wrong() {
        let cases = [
            (
                r#"{"dtype":"f64","b64":""}"#,
                "`dtype` = \"f64\": must be \"f32\" or \"u8\"",
            ),
            (r#"{"b64":""}"#, "`dtype` = (absent)"),
            (r#"{"dtype":"f32"}"#, "without `b64`"),
            (r#"{"dtype":"f32","b64":3}"#, "`b64` = 3: must be a base64 string"),
            (r#"{"dtype":"f32","b64":"AAA"}"#, "not standard base64"),
            (r#"{"dtype":"f32","b64":"AAAA"}"#, "3 bytes: not a multiple of 4"),
            (r#"{"dtype":"f32","b64":"","divisor":2}"#, "for u8 arrays only"),
            (
                r#"{"dtype":"u8","b64":"","divisor":0}"#,
                "`divisor` = 0: must be an integer",
            ),
            (r#"{"dtype":"u8","b64":"","divisor":2.5}"#, "`divisor` = 2.5"),
            (r#"{"dtype":"u8","b64":"","shape":[2]}"#, "unknown field `shape`"),
        ];
        for (text, want) in cases {
            let err = decode(text).unwrap_err();
            assert!(err.contains(want), "{text}: {err}");
        }
    }
}
