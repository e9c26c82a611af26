//! Telling a damaged image from a whole one.
//!
//! A JPEG that lost the end of its scan (a downlink that dropped packets, a copy cut short) is
//! decoded without complaint by lenient decoders, which fill the missing blocks. For baseline
//! JPEGs [`jpeg_scan_end`] walks the entropy-coded data itself (Huffman codes, byte stuffing,
//! restart markers) and counts the MCUs it holds, so a scan that ends early, a premature EOI and
//! data that is not a valid Huffman code are all found, with the first damaged pixel row.
//! Progressive JPEGs are checked by the decoder in its strict mode (in `load.rs`).

/// What the walk over a JPEG's scans found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum JpegScan {
    /// Every scan holds all of its MCUs.
    Whole,
    /// The data is damaged from this pixel row on (the first MCU row not fully decoded).
    Damaged {
        /// The first row whose pixels are not all from the file.
        rows_from: usize,
        /// What is wrong, for the one-line message.
        reason: String,
        /// The byte offset where the good data ends: a copy cut there (with an end-of-image
        /// marker) decodes the rows above `rows_from` with any lenient decoder.
        good_bytes: usize,
    },
    /// Not a baseline Huffman JPEG (progressive, arithmetic-coded, lossless …): not checked here.
    NotBaseline,
}

#[derive(Clone, Debug, Default)]
struct Huffman {
    /// Canonical codes by length: the codes of length `len` run from `first[len]` for
    /// `count[len]` codes, their symbols from `symbols[offset[len]]`.
    first: [u32; 17],
    count: [u32; 17],
    offset: [usize; 17],
    symbols: Vec<u8>,
    defined: bool,
}

impl Huffman {
    fn new(counts: &[u8; 16], symbols: &[u8]) -> Self {
        let mut h = Huffman { symbols: symbols.to_vec(), defined: true, ..Huffman::default() };
        let (mut code, mut off) = (0u32, 0usize);
        for len in 1..=16 {
            let n = u32::from(counts[len - 1]);
            h.first[len] = code;
            h.count[len] = n;
            h.offset[len] = off;
            code = (code + n) << 1;
            off += n as usize;
        }
        h
    }
}

#[derive(Clone, Copy, Debug)]
struct Component {
    id: u8,
    h: usize,
    v: usize,
}

/// Bits of one entropy-coded segment, with byte stuffing undone; stops at any marker.
struct Bits<'a> {
    data: &'a [u8],
    pos: usize,
    acc: u32,
    n: u32,
    /// The marker that ended the data (`None`: end of file).
    marker: Option<u8>,
    ended: bool,
}

impl<'a> Bits<'a> {
    fn new(data: &'a [u8], pos: usize) -> Self {
        Self { data, pos, acc: 0, n: 0, marker: None, ended: false }
    }

    fn bit(&mut self) -> Option<u32> {
        if self.n == 0 {
            if self.ended {
                return None;
            }
            let b = *self.data.get(self.pos)?;
            if b == 0xFF {
                let next = self.data.get(self.pos + 1).copied();
                match next {
                    Some(0x00) => self.pos += 2,
                    Some(m) => {
                        self.marker = Some(m);
                        self.ended = true;
                        return None;
                    }
                    None => {
                        self.ended = true;
                        return None;
                    }
                }
            } else {
                self.pos += 1;
            }
            self.acc = u32::from(b);
            self.n = 8;
        }
        self.n -= 1;
        Some((self.acc >> self.n) & 1)
    }

    fn bits(&mut self, k: u32) -> Option<()> {
        for _ in 0..k {
            self.bit()?;
        }
        Some(())
    }

    /// Decodes one Huffman symbol; `Err` when the bits are no code of the table.
    fn symbol(&mut self, t: &Huffman) -> Result<Option<u8>, ()> {
        let mut code = 0u32;
        for len in 1..=16 {
            let Some(b) = self.bit() else { return Ok(None) };
            code = (code << 1) | b;
            if t.count[len] > 0 && code >= t.first[len] && code < t.first[len] + t.count[len] {
                let i = t.offset[len] + (code - t.first[len]) as usize;
                return t.symbols.get(i).copied().map(Some).ok_or(());
            }
        }
        Err(())
    }

    /// Skips to the marker after the current byte-aligned position (for restarts and scan ends):
    /// returns the marker byte and the position after it.
    fn next_marker(&mut self) -> Option<(u8, usize)> {
        if let Some(m) = self.marker.take() {
            let after = self.pos + 2;
            self.reset(after);
            return Some((m, after));
        }
        let mut p = self.pos;
        while p + 1 < self.data.len() {
            if self.data[p] == 0xFF && self.data[p + 1] != 0x00 && self.data[p + 1] != 0xFF {
                let m = self.data[p + 1];
                self.reset(p + 2);
                return Some((m, p + 2));
            }
            p += 1;
        }
        None
    }

    fn reset(&mut self, pos: usize) {
        self.pos = pos;
        self.acc = 0;
        self.n = 0;
        self.marker = None;
        self.ended = false;
    }
}

fn be16(d: &[u8], p: usize) -> Option<usize> {
    Some(usize::from(*d.get(p)?) << 8 | usize::from(*d.get(p + 1)?))
}

/// Walks a JPEG's markers and baseline scans and says whether every MCU is in the file.
#[must_use]
pub fn jpeg_scan_end(d: &[u8]) -> JpegScan {
    let damaged = |rows_from: usize, reason: &str, good_bytes: usize| JpegScan::Damaged {
        rows_from,
        reason: reason.to_string(),
        good_bytes,
    };
    if d.len() < 4 || d[0] != 0xFF || d[1] != 0xD8 {
        return damaged(0, "no JPEG start-of-image marker", 0);
    }
    let mut dc: [Huffman; 4] = Default::default();
    let mut ac: [Huffman; 4] = Default::default();
    let mut comps: Vec<Component> = Vec::new();
    let (mut width, mut height) = (0usize, 0usize);
    let mut restart = 0usize;
    let mut scans = 0usize;
    let mut p = 2;
    loop {
        // Find the next marker (fill bytes 0xFF allowed).
        while p < d.len() && d[p] != 0xFF {
            p += 1;
        }
        while p < d.len() && d[p] == 0xFF {
            p += 1;
        }
        let Some(&m) = d.get(p) else {
            return if scans == 0 { damaged(0, "the file ends before the image data", 0) } else { JpegScan::Whole };
        };
        p += 1;
        match m {
            0xD9 => {
                return if scans == 0 {
                    damaged(0, "the end-of-image marker comes before any image data", 0)
                } else {
                    JpegScan::Whole
                };
            }
            0x01 | 0xD0..=0xD7 => continue,
            _ => {}
        }
        let Some(len) = be16(d, p).filter(|&l| l >= 2) else {
            return damaged(0, "the file ends inside a header segment", 0);
        };
        let seg = p + 2;
        let end = p + len;
        if end > d.len() {
            return damaged(0, "the file ends inside a header segment", 0);
        }
        match m {
            0xC0 | 0xC1 => {
                if len < 8 {
                    return damaged(0, "a frame header too short", 0);
                }
                height = be16(d, seg + 1).unwrap_or(0);
                width = be16(d, seg + 3).unwrap_or(0);
                let n = usize::from(d[seg + 5]);
                comps.clear();
                for i in 0..n {
                    let c = seg + 6 + 3 * i;
                    if c + 2 >= end {
                        return damaged(0, "a frame header too short", 0);
                    }
                    let hv = d[c + 1];
                    comps.push(Component { id: d[c], h: usize::from(hv >> 4).max(1), v: usize::from(hv & 15).max(1) });
                }
            }
            0xC2 | 0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF => return JpegScan::NotBaseline,
            0xC4 => {
                let mut q = seg;
                while q + 17 <= end {
                    let tc = d[q] >> 4;
                    let th = usize::from(d[q] & 15) & 3;
                    let mut counts = [0u8; 16];
                    counts.copy_from_slice(&d[q + 1..q + 17]);
                    let total: usize = counts.iter().map(|&c| usize::from(c)).sum();
                    if q + 17 + total > end {
                        return damaged(0, "a Huffman table runs past its segment", 0);
                    }
                    let t = Huffman::new(&counts, &d[q + 17..q + 17 + total]);
                    if tc == 0 {
                        dc[th] = t;
                    } else {
                        ac[th] = t;
                    }
                    q += 17 + total;
                }
            }
            0xDD => restart = be16(d, seg).unwrap_or(0),
            0xDA => {
                if comps.is_empty() || width == 0 || height == 0 {
                    return damaged(0, "image data before the frame header", 0);
                }
                let ns = usize::from(*d.get(seg).unwrap_or(&0));
                let mut scan: Vec<(Component, usize, usize)> = Vec::new();
                for i in 0..ns {
                    let (Some(&id), Some(&tables)) = (d.get(seg + 1 + 2 * i), d.get(seg + 2 + 2 * i)) else {
                        return damaged(0, "a scan header too short", 0);
                    };
                    let Some(c) = comps.iter().find(|c| c.id == id) else {
                        return damaged(0, "a scan names a component the frame does not have", 0);
                    };
                    scan.push((*c, usize::from(tables >> 4) & 3, usize::from(tables & 15) & 3));
                }
                if scan.is_empty() {
                    return damaged(0, "a scan with no components", 0);
                }
                scans += 1;
                let hmax = comps.iter().map(|c| c.h).max().unwrap_or(1);
                let vmax = comps.iter().map(|c| c.v).max().unwrap_or(1);
                // Blocks per MCU per component, MCUs per row, and the MCU's height in pixels.
                let (blocks, per_row, rows, mcu_h): (Vec<usize>, usize, usize, usize) = if scan.len() == 1 {
                    let c = scan[0].0;
                    let cw = (width * c.h).div_ceil(hmax);
                    let ch = (height * c.v).div_ceil(vmax);
                    (vec![1], cw.div_ceil(8), ch.div_ceil(8), 8 * vmax / c.v)
                } else {
                    (
                        scan.iter().map(|s| s.0.h * s.0.v).collect(),
                        width.div_ceil(8 * hmax),
                        height.div_ceil(8 * vmax),
                        8 * vmax,
                    )
                };
                let total = per_row * rows;
                let mut bits = Bits::new(d, end);
                let mut done = 0usize;
                let mut why: Option<&str> = None;
                'mcus: while done < total {
                    if restart > 0
                        && done > 0
                        && done.is_multiple_of(restart)
                        && !matches!(bits.next_marker(), Some((0xD0..=0xD7, _)))
                    {
                        why = Some("the data ends before the image does (a restart marker is missing)");
                        break 'mcus;
                    }
                    for (k, &(_, td, ta)) in scan.iter().enumerate() {
                        if !dc[td].defined || !ac[ta].defined {
                            why = Some("a scan uses a Huffman table that is not defined");
                            break 'mcus;
                        }
                        for _ in 0..blocks[k] {
                            match block(&mut bits, &dc[td], &ac[ta]) {
                                Ok(true) => {}
                                Ok(false) => {
                                    why = Some(if bits.marker == Some(0xD9) {
                                        "the image data stops early (an end-of-image marker inside the scan)"
                                    } else if bits.marker.is_some() {
                                        "the image data stops early (a marker inside the scan)"
                                    } else {
                                        "the file ends before the image data does (cut short)"
                                    });
                                    break 'mcus;
                                }
                                Err(()) => {
                                    why = Some("the image data is corrupt (bits that are no Huffman code)");
                                    break 'mcus;
                                }
                            }
                        }
                    }
                    done += 1;
                }
                if let Some(why) = why {
                    // What follows damaged data cannot be trusted to be markers: stop here.
                    let r = ((done / per_row.max(1)) * mcu_h).min(height);
                    return damaged(r, why, bits.pos.min(d.len()));
                }
                // Continue after the scan's data: the next marker that is not a restart.
                loop {
                    match bits.next_marker() {
                        Some((0xD0..=0xD7, _)) => {}
                        Some((_, after)) => {
                            p = after - 2;
                            break;
                        }
                        None => {
                            return JpegScan::Whole;
                        }
                    }
                }
                continue;
            }
            _ => {}
        }
        p = end;
    }
}

/// One 8×8 block's coefficients: `Ok(false)` when the data ended first, `Err` on a bad code.
fn block(bits: &mut Bits<'_>, dc: &Huffman, ac: &Huffman) -> Result<bool, ()> {
    let Some(s) = bits.symbol(dc)? else { return Ok(false) };
    if s > 16 {
        return Err(());
    }
    if bits.bits(u32::from(s)).is_none() {
        return Ok(false);
    }
    let mut k = 1;
    while k < 64 {
        let Some(rs) = bits.symbol(ac)? else { return Ok(false) };
        let (r, s) = (usize::from(rs >> 4), u32::from(rs & 15));
        if s == 0 {
            if r == 15 {
                k += 16;
                continue;
            }
            break;
        }
        k += r;
        if k > 63 {
            return Err(());
        }
        if bits.bits(s).is_none() {
            return Ok(false);
        }
        k += 1;
    }
    Ok(true)
}
