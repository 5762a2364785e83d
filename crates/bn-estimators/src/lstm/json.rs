//! A minimal, allocation-free JSON scanner: just enough to read a
//! safetensors header (objects, arrays, strings, numbers, literals).
//!
//! Strings are returned raw (escape sequences left as written), which is
//! exact for the ASCII names and numbers the loader compares.

/// A scanning error: what was expected, at which byte offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct JsonError {
    pub(crate) expected: &'static str,
    pub(crate) offset: usize,
}

/// A raw JSON value: its kind and its source text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Value<'a> {
    /// An object; the text includes the braces.
    Object(&'a str),
    /// An array; the text includes the brackets.
    Array(&'a str),
    /// A string's contents between the quotes, escapes not decoded.
    String(&'a str),
    /// A number's text.
    Number(&'a str),
    /// `true`, `false` or `null`.
    Literal(&'a str),
}

struct Scanner<'a> {
    text: &'a str,
    pos: usize,
}

const MAX_DEPTH: usize = 32;

impl<'a> Scanner<'a> {
    fn err<T>(&self, expected: &'static str) -> Result<T, JsonError> {
        Err(JsonError {
            expected,
            offset: self.pos,
        })
    }

    fn skip_ws(&mut self) {
        let bytes = self.text.as_bytes();
        while self.pos < bytes.len() && matches!(bytes[self.pos], b' ' | b'\t' | b'\n' | b'\r') {
            self.pos += 1;
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.skip_ws();
        self.text.as_bytes().get(self.pos).copied()
    }

    fn expect(&mut self, byte: u8, what: &'static str) -> Result<(), JsonError> {
        if self.peek() == Some(byte) {
            self.pos += 1;
            Ok(())
        } else {
            self.err(what)
        }
    }

    fn string(&mut self) -> Result<&'a str, JsonError> {
        self.expect(b'"', "a string")?;
        let start = self.pos;
        let bytes = self.text.as_bytes();
        while self.pos < bytes.len() {
            match bytes[self.pos] {
                b'"' => {
                    let s = self.text.get(start..self.pos);
                    self.pos += 1;
                    return match s {
                        Some(s) => Ok(s),
                        None => self.err("valid UTF-8"),
                    };
                }
                b'\\' => self.pos += 2,
                _ => self.pos += 1,
            }
        }
        self.err("a closing quote")
    }

    fn value(&mut self, depth: usize) -> Result<Value<'a>, JsonError> {
        if depth > MAX_DEPTH {
            return self.err("less nesting");
        }
        let start = self.pos;
        match self.peek() {
            Some(b'{') => {
                let start = self.pos;
                self.pos += 1;
                if self.peek() == Some(b'}') {
                    self.pos += 1;
                } else {
                    loop {
                        self.string()?;
                        self.expect(b':', "`:`")?;
                        self.value(depth + 1)?;
                        match self.peek() {
                            Some(b',') => self.pos += 1,
                            Some(b'}') => {
                                self.pos += 1;
                                break;
                            }
                            _ => return self.err("`,` or `}`"),
                        }
                    }
                }
                self.slice(start).map(Value::Object)
            }
            Some(b'[') => {
                let start = self.pos;
                self.pos += 1;
                if self.peek() == Some(b']') {
                    self.pos += 1;
                } else {
                    loop {
                        self.value(depth + 1)?;
                        match self.peek() {
                            Some(b',') => self.pos += 1,
                            Some(b']') => {
                                self.pos += 1;
                                break;
                            }
                            _ => return self.err("`,` or `]`"),
                        }
                    }
                }
                self.slice(start).map(Value::Array)
            }
            Some(b'"') => self.string().map(Value::String),
            Some(b) if b == b'-' || b.is_ascii_digit() => {
                let start = self.pos;
                let bytes = self.text.as_bytes();
                while self.pos < bytes.len()
                    && matches!(
                        bytes[self.pos],
                        b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E'
                    )
                {
                    self.pos += 1;
                }
                self.slice(start).map(Value::Number)
            }
            Some(b't' | b'f' | b'n') => {
                let start = self.pos;
                for lit in ["true", "false", "null"] {
                    if self.text[start..].starts_with(lit) {
                        self.pos += lit.len();
                        return Ok(Value::Literal(lit));
                    }
                }
                self.err("a value")
            }
            _ => {
                self.pos = start;
                self.err("a value")
            }
        }
    }

    fn slice(&self, start: usize) -> Result<&'a str, JsonError> {
        match self.text.get(start..self.pos) {
            Some(s) => Ok(s),
            None => self.err("valid UTF-8"),
        }
    }
}

/// Checks that `text` is one complete JSON value.
pub(crate) fn validate(text: &str) -> Result<Value<'_>, JsonError> {
    let mut s = Scanner { text, pos: 0 };
    let v = s.value(0)?;
    if s.peek().is_some() {
        return s.err("the end of the document");
    }
    Ok(v)
}

/// Iterates over the `(key, value)` members of an object's text.
pub(crate) fn members(object: &str) -> Members<'_> {
    Members {
        scanner: Scanner {
            text: object,
            pos: 1,
        },
        done: false,
    }
}

/// Iterator over an object's members; see [`members`].
pub(crate) struct Members<'a> {
    scanner: Scanner<'a>,
    done: bool,
}

impl<'a> Iterator for Members<'a> {
    type Item = Result<(&'a str, Value<'a>), JsonError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let s = &mut self.scanner;
        if s.peek() == Some(b'}') {
            self.done = true;
            return None;
        }
        let item = (|| {
            let key = s.string()?;
            s.expect(b':', "`:`")?;
            let value = s.value(1)?;
            match s.peek() {
                Some(b',') => s.pos += 1,
                Some(b'}') => {}
                _ => return s.err("`,` or `}`"),
            }
            Ok((key, value))
        })();
        if item.is_err() {
            self.done = true;
        }
        Some(item)
    }
}

/// Iterates over the elements of an array's text.
pub(crate) fn elements(array: &str) -> Elements<'_> {
    Elements {
        scanner: Scanner {
            text: array,
            pos: 1,
        },
        done: false,
    }
}

/// Iterator over an array's elements; see [`elements`].
pub(crate) struct Elements<'a> {
    scanner: Scanner<'a>,
    done: bool,
}

impl<'a> Iterator for Elements<'a> {
    type Item = Result<Value<'a>, JsonError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        let s = &mut self.scanner;
        if s.peek() == Some(b']') {
            self.done = true;
            return None;
        }
        let item = (|| {
            let value = s.value(1)?;
            match s.peek() {
                Some(b',') => s.pos += 1,
                Some(b']') => {}
                _ => return s.err("`,` or `]`"),
            }
            Ok(value)
        })();
        if item.is_err() {
            self.done = true;
        }
        Some(item)
    }
}

/// Looks up `key` in an object's text. The object's keys are compared
/// decoded (`"\u0077"` is the key `w`), as Python's reader does.
pub(crate) fn get<'a>(object: &'a str, key: &str) -> Result<Option<Value<'a>>, JsonError> {
    for member in members(object) {
        let (k, v) = member?;
        if key_eq(k, key) {
            return Ok(Some(v));
        }
    }
    Ok(None)
}

/// Whether the raw (escaped) key `raw` decodes to `key`. An undecodable
/// `raw` equals nothing.
pub(crate) fn key_eq(raw: &str, key: &str) -> bool {
    if !raw.contains('\\') {
        return raw == key;
    }
    let mut want = key.chars();
    for c in decode(raw) {
        match (c, want.next()) {
            (Ok(c), Some(w)) if c == w => {}
            _ => return false,
        }
    }
    want.next().is_none()
}

/// The characters of a raw JSON string's contents (between the quotes),
/// escapes decoded (`\uXXXX` surrogate pairs included); `Err(offset)` at
/// the byte offset of the first invalid escape, after which it ends.
pub(crate) fn decode(raw: &str) -> Decode<'_> {
    Decode {
        raw,
        pos: 0,
        failed: false,
    }
}

/// Iterator over decoded characters; see [`decode`].
pub(crate) struct Decode<'a> {
    raw: &'a str,
    pos: usize,
    failed: bool,
}

impl Decode<'_> {
    fn hex4(&mut self) -> Option<u32> {
        let digits = self.raw.get(self.pos..self.pos + 4)?;
        if !digits.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        self.pos += 4;
        u32::from_str_radix(digits, 16).ok()
    }

    fn escape(&mut self) -> Option<char> {
        let b = *self.raw.as_bytes().get(self.pos)?;
        self.pos += 1;
        let c = match b {
            b'"' => '"',
            b'\\' => '\\',
            b'/' => '/',
            b'b' => '\u{8}',
            b'f' => '\u{c}',
            b'n' => '\n',
            b'r' => '\r',
            b't' => '\t',
            b'u' => {
                let hi = self.hex4()?;
                let code = if (0xD800..0xDC00).contains(&hi) {
                    if self.raw.get(self.pos..self.pos + 2) != Some("\\u") {
                        return None;
                    }
                    self.pos += 2;
                    let lo = self.hex4()?;
                    if !(0xDC00..0xE000).contains(&lo) {
                        return None;
                    }
                    0x10000 + ((hi - 0xD800) << 10) + (lo - 0xDC00)
                } else {
                    hi
                };
                return char::from_u32(code);
            }
            _ => return None,
        };
        Some(c)
    }
}

impl Iterator for Decode<'_> {
    type Item = Result<char, usize>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let c = self.raw.get(self.pos..)?.chars().next()?;
        let start = self.pos;
        self.pos += c.len_utf8();
        if c != '\\' {
            return Some(Ok(c));
        }
        match self.escape() {
            Some(c) => Some(Ok(c)),
            None => {
                self.failed = true;
                Some(Err(start))
            }
        }
    }
}

/// Most members an object of a checked document may have
/// ([`check_unique_keys`]); it bounds the check's stack scratch.
pub(crate) const MAX_KEYS: usize = 128;

/// Why [`check_unique_keys`] rejected a document.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum KeyError {
    /// A key occurs twice in one object: the byte range of its second
    /// occurrence's raw text (between the quotes).
    Duplicate { start: usize, end: usize },
    /// The object starting at this byte offset has more than [`MAX_KEYS`]
    /// members.
    TooMany { offset: usize },
    /// A key holds an invalid escape at this byte offset (or the document
    /// is not valid JSON: call [`validate`] first).
    Syntax(JsonError),
}

/// 64-bit FNV-1a of a key's decoded UTF-8 bytes.
fn key_hash(raw: &str, at: usize) -> Result<u64, KeyError> {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut buf = [0u8; 4];
    for c in decode(raw) {
        let c = c.map_err(|o| {
            KeyError::Syntax(JsonError {
                expected: "a valid escape sequence in the key",
                offset: at + o,
            })
        })?;
        for &b in c.encode_utf8(&mut buf).as_bytes() {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    Ok(h)
}

/// Whether two raw keys decode to the same string.
fn same_key(a: &str, b: &str) -> bool {
    let mut b = decode(b);
    for c in decode(a) {
        match (c, b.next()) {
            (Ok(x), Some(Ok(y))) if x == y => {}
            _ => return false,
        }
    }
    b.next().is_none()
}

/// Checks that no object anywhere in `text` (a document [`validate`]
/// accepted) has two members whose keys decode to the same string, and that
/// none has more than [`MAX_KEYS`] members.
///
/// No allocation: each object's keys are fingerprinted into a fixed
/// stack array (2 KiB) and sorted, so the check costs
/// O(depth · len + k log k) rather than a quadratic scan.
pub(crate) fn check_unique_keys(text: &str) -> Result<(), KeyError> {
    let bytes = text.as_bytes();
    let mut pos = 0;
    let mut in_string = false;
    while pos < bytes.len() {
        match (in_string, bytes[pos]) {
            (true, b'\\') => pos += 1,
            (_, b'"') => in_string = !in_string,
            (false, b'{') => check_object(text, pos)?,
            _ => {}
        }
        pos += 1;
    }
    Ok(())
}

/// [`check_unique_keys`] for the object starting at byte `start`.
fn check_object(text: &str, start: usize) -> Result<(), KeyError> {
    // (fingerprint, raw key start, raw key end) per member.
    let mut keys = [(0u64, 0u32, 0u32); MAX_KEYS];
    let mut n = 0;
    let object = text.get(start..).unwrap_or_default();
    for member in members(object) {
        let (key, _) = member.map_err(|e| {
            KeyError::Syntax(JsonError {
                expected: e.expected,
                offset: start + e.offset,
            })
        })?;
        if n == MAX_KEYS {
            return Err(KeyError::TooMany { offset: start });
        }
        let at = key.as_ptr().addr() - text.as_ptr().addr();
        // The header is at most 100 MB (`MAX_HEADER_LEN`), so offsets fit.
        let (Ok(s), Ok(e)) = (u32::try_from(at), u32::try_from(at + key.len())) else {
            return Err(KeyError::TooMany { offset: start });
        };
        keys[n] = (key_hash(key, at)?, s, e);
        n += 1;
    }
    let keys = &mut keys[..n];
    keys.sort_unstable();
    let raw = |k: &(u64, u32, u32)| text.get(k.1 as usize..k.2 as usize).unwrap_or_default();
    // Within a run of equal fingerprints (nearly always one pair), compare
    // every pair exactly; report the later occurrence.
    let mut i = 0;
    while i < keys.len() {
        let mut j = i + 1;
        while j < keys.len() && keys[j].0 == keys[i].0 {
            j += 1;
        }
        for a in i..j {
            for b in a + 1..j {
                if same_key(raw(&keys[a]), raw(&keys[b])) {
                    let later = keys[a].1.max(keys[b].1);
                    let k = if keys[a].1 == later { keys[a] } else { keys[b] };
                    return Err(KeyError::Duplicate {
                        start: k.1 as usize,
                        end: k.2 as usize,
                    });
                }
            }
        }
        i = j;
    }
    Ok(())
}

#[cfg(all(test, feature = "alloc"))]
mod tests {
    use super::*;
    use alloc::vec::Vec;

    #[test]
    fn scans_a_safetensors_header() {
        let text = r#"{"__metadata__":{"a":"x\"y"},"w":{"dtype":"F32","shape":[2, 3],"data_offsets":[0,24]}}"#;
        let Value::Object(obj) = validate(text).unwrap() else {
            panic!()
        };
        let Some(Value::Object(w)) = get(obj, "w").unwrap() else {
            panic!()
        };
        assert_eq!(get(w, "dtype").unwrap(), Some(Value::String("F32")));
        let Some(Value::Array(shape)) = get(w, "shape").unwrap() else {
            panic!()
        };
        let dims: Vec<_> = elements(shape).map(|e| e.unwrap()).collect();
        assert_eq!(dims, [Value::Number("2"), Value::Number("3")]);
        let Some(Value::Object(meta)) = get(obj, "__metadata__").unwrap() else {
            panic!()
        };
        assert_eq!(get(meta, "a").unwrap(), Some(Value::String(r#"x\"y"#)));
    }

    #[test]
    fn rejects_broken_documents() {
        for bad in [
            r#"{"a":}"#,
            r#"{"a":1"#,
            r#"{"a" 1}"#,
            "[1,2",
            r#"{"a":1} x"#,
            "",
            r#"{"a":"#,
        ] {
            assert!(validate(bad).is_err(), "{bad}");
        }
        let deep = "[".repeat(100) + &"]".repeat(100);
        assert!(validate(&deep).is_err());
    }

    fn unique(text: &str) -> Result<(), KeyError> {
        validate(text).expect("valid JSON");
        check_unique_keys(text)
    }

    #[test]
    fn finds_duplicate_keys_at_any_depth() {
        for ok in [
            r#"{}"#,
            r#"{"a":1,"b":{"a":2},"c":[{"a":3},{"a":4}]}"#,
            r#"{"a":"{\"a\":1,\"a\":2}","b":"}{"}"#,
            r#"{"ab":1,"a":1,"b":1,"\\":1,"\"":1}"#,
        ] {
            assert_eq!(unique(ok), Ok(()), "{ok}");
        }
        // (document, raw text of the second occurrence)
        for (bad, second) in [
            (r#"{"a":1,"a":2}"#, "a"),
            (r#"{"x":{"a":1,"b":2,"a":3}}"#, "a"),
            (r#"{"x":[0,{"k":1,"k":1}]}"#, "k"),
            (r#"{"w":1,"\u0077":2}"#, r"\u0077"),
            (r#"{"\/":1,"/":2}"#, "/"),
            (r#"{"😀":1,"\ud83d\ude00":2}"#, r"\ud83d\ude00"),
        ] {
            match unique(bad) {
                Err(KeyError::Duplicate { start, end }) => assert_eq!(&bad[start..end], second),
                other => panic!("{bad}: {other:?}"),
            }
        }
        for bad_escape in [r#"{"\x":1}"#, r#"{"\ud800":1}"#, r#"{"\u12":1}"#] {
            assert!(
                matches!(unique(bad_escape), Err(KeyError::Syntax(_))),
                "{bad_escape}"
            );
        }
        let many = |n: usize| {
            let members: Vec<_> = (0..n).map(|i| alloc::format!("\"k{i}\":{i}")).collect();
            alloc::format!("{{\"outer\":{{{}}}}}", members.join(","))
        };
        assert_eq!(unique(&many(MAX_KEYS)), Ok(()));
        assert_eq!(
            unique(&many(MAX_KEYS + 1)),
            Err(KeyError::TooMany { offset: 9 })
        );
    }

    #[test]
    fn keys_compare_decoded() {
        assert!(key_eq("head.bias", "head.bias"));
        assert!(key_eq(r"head\u002ebias", "head.bias"));
        assert!(!key_eq(r"head\u002ebias", "head.bia"));
        assert!(!key_eq(r"head\u002e", "head.bias"));
        assert!(!key_eq(r"bad\x", "bad\\x"));
        let Value::Object(obj) = validate(r#"{"\u0077":5}"#).unwrap() else {
            panic!()
        };
        assert_eq!(get(obj, "w").unwrap(), Some(Value::Number("5")));
    }
}
