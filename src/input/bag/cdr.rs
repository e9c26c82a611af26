//! A reader of OMG CDR (XCDR1), the wire format of ROS 2 messages: the 4-byte encapsulation
//! header, then primitives aligned to their own size (relative to the end of that header),
//! strings as a `u32` length that counts the closing NUL, sequences as a `u32` count then the
//! elements. Every read is bounds-checked and says what it was reading when the message ends
//! early; a `sequence<uint8>` (image data) is borrowed, not copied.
//!
//! Written here rather than taken from a crate: the `cdr` crate decodes through serde into owned
//! values (a byte sequence element by element), and cairn needs five message types, a borrowed
//! image buffer and an error that names the field.

/// A CDR message being read.
#[derive(Debug)]
pub struct Cdr<'a> {
    body: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> Cdr<'a> {
    /// Reads the encapsulation header (CDR_BE `00 00`, CDR_LE `00 01`, or their parameter-list
    /// forms `00 02` / `00 03`, which ROS 2 does not use for these types and are refused).
    pub fn new(message: &'a [u8]) -> Result<Self, String> {
        let Some(head) = message.get(..4) else {
            return Err(format!("the message is {} bytes, shorter than the 4-byte CDR header", message.len()));
        };
        let little = match (head[0], head[1]) {
            (0, 0) => false,
            (0, 1) => true,
            (a, b) => return Err(format!("not plain CDR (encapsulation {a:02x} {b:02x}; expected 00 00 or 00 01)")),
        };
        Ok(Self { body: &message[4..], pos: 0, little })
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.body.len()).ok_or_else(|| {
            format!(
                "the message ends while reading {what} ({n} bytes wanted at byte {}, {} left)",
                self.pos + 4,
                self.body.len().saturating_sub(self.pos)
            )
        })?;
        let s = &self.body[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn align(&mut self, n: usize) {
        let r = self.pos % n;
        if r != 0 {
            self.pos += n - r;
        }
    }

    fn fixed<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        self.align(N);
        let s = self.take(N, what)?;
        let mut b = [0u8; N];
        b.copy_from_slice(s);
        if !self.little {
            b.reverse();
        }
        Ok(b)
    }

    /// A `uint8` (or `bool`, `char`).
    pub fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.take(1, what)?[0])
    }

    /// A `uint32`.
    pub fn u32(&mut self, what: &str) -> Result<u32, String> {
        self.fixed::<4>(what).map(u32::from_le_bytes)
    }

    /// An `int32`.
    pub fn i32(&mut self, what: &str) -> Result<i32, String> {
        self.fixed::<4>(what).map(i32::from_le_bytes)
    }

    /// A `float64`.
    pub fn f64(&mut self, what: &str) -> Result<f64, String> {
        self.fixed::<8>(what).map(f64::from_le_bytes)
    }

    /// `N` `float64`s (a fixed array).
    pub fn f64s<const N: usize>(&mut self, what: &str) -> Result<[f64; N], String> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = self.f64(what)?;
        }
        Ok(out)
    }

    /// A sequence's element count, checked against what is left (each element at least
    /// `min_size` bytes), so a corrupt count cannot make the caller allocate without bound.
    pub fn count(&mut self, what: &str, min_size: usize) -> Result<usize, String> {
        let n = self.u32(what)? as usize;
        let left = self.body.len().saturating_sub(self.pos);
        if n.saturating_mul(min_size.max(1)) > left {
            return Err(format!("{what} claims {n} elements but only {left} bytes are left"));
        }
        Ok(n)
    }

    /// A `string`: its length counts the closing NUL, which is dropped.
    pub fn string(&mut self, what: &str) -> Result<String, String> {
        let n = self.u32(what)? as usize;
        let bytes = self.take(n, what)?;
        let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        String::from_utf8(text.to_vec()).map_err(|_| format!("{what} is not UTF-8 text"))
    }

    /// A `sequence<uint8>`, borrowed from the message.
    pub fn bytes(&mut self, what: &str) -> Result<&'a [u8], String> {
        let n = self.u32(what)? as usize;
        self.take(n, what)
    }

    /// Skips a `sequence<float64>`.
    pub fn skip_f64s(&mut self, what: &str) -> Result<(), String> {
        let n = self.count(what, 8)?;
        for _ in 0..n {
            self.f64(what)?;
        }
        Ok(())
    }
}

/// A CDR writer, little-endian: the tests' messages.
#[cfg(test)]
#[derive(Debug, Default)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

#[cfg(test)]
impl CdrWriter {
    /// A message with the CDR_LE header.
    #[must_use]
    pub fn new() -> Self {
        Self { buf: vec![0, 1, 0, 0] }
    }

    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }

    /// A `uint8`.
    pub fn u8(&mut self, v: u8) -> &mut Self {
        self.buf.push(v);
        self
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) -> &mut Self {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) -> &mut Self {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
        self
    }

    /// A `string`.
    pub fn string(&mut self, s: &str) -> &mut Self {
        self.u32(u32::try_from(s.len() + 1).unwrap_or(u32::MAX));
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        self
    }

    /// A `sequence<uint8>`.
    pub fn bytes(&mut self, b: &[u8]) -> &mut Self {
        self.u32(u32::try_from(b.len()).unwrap_or(u32::MAX));
        self.buf.extend_from_slice(b);
        self
    }

    /// The message.
    #[must_use]
    pub fn finish(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.buf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_back_what_it_wrote_with_alignment() {
        let msg = CdrWriter::new().u8(7).f64(1.5).string("rgb8").u32(3).bytes(&[1, 2, 3]).finish();
        // u8 at 0, pad to 8, f64 at 8..16, string length at 16, "rgb8\0" 20..25, pad, u32 at 28.
        assert_eq!(msg.len(), 4 + 32 + 4 + 3);
        let mut r = Cdr::new(&msg).unwrap();
        assert_eq!(r.u8("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap(), 1.5);
        assert_eq!(r.string("c").unwrap(), "rgb8");
        assert_eq!(r.u32("d").unwrap(), 3);
        assert_eq!(r.bytes("e").unwrap(), &[1, 2, 3]);
    }

    #[test]
    fn big_endian_and_errors_name_the_field() {
        let mut be = vec![0, 0, 0, 0];
        be.extend_from_slice(&640u32.to_be_bytes());
        assert_eq!(Cdr::new(&be).unwrap().u32("width").unwrap(), 640);
        let mut r = Cdr::new(&be).unwrap();
        r.u32("width").unwrap();
        let e = r.u32("height").unwrap_err();
        assert!(e.contains("while reading height"), "{e}");
        assert!(Cdr::new(&[0, 1]).unwrap_err().contains("shorter than"));
        assert!(Cdr::new(&[0, 3, 0, 0]).unwrap_err().contains("not plain CDR"));
        // A count larger than what is left is refused before anything is allocated.
        let huge = CdrWriter::new().u32(u32::MAX).finish();
        assert!(Cdr::new(&huge).unwrap().count("d", 8).unwrap_err().contains("claims"));
    }
}
