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

/// Looks up `key` in an object's text.
pub(crate) fn get<'a>(object: &'a str, key: &str) -> Result<Option<Value<'a>>, JsonError> {
    for member in members(object) {
        let (k, v) = member?;
        if k == key {
            return Ok(Some(v));
        }
    }
    Ok(None)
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
}
