//! A gzip file whose uncompressed content arrives in pieces at known offsets,
//! in any order and from any thread, and is compressed in offset order as
//! soon as the next piece is there ([`OrderedGz`]). `pennate dti fit
//! --compress` writes its `.nii.gz` maps this way while the fit runs: the
//! z slices of a map come from the workers roughly in order, so only the few
//! that arrive early wait in memory (and, in a multi-component map, the later
//! components until the first is complete; a uint8 or RGB24 map, 1–3 bytes
//! a voxel, whole: [`Writes`]), never a copy of the fit's tensor array.
//!
//! The bytes are exactly those of one `flate2::write::GzEncoder` fed the same
//! content in the same sequence of writes ([`Writes`]: what
//! [`crate::nifti::write_volume`] does — the header, then fixed-size runs of
//! samples). The sequence matters: zlib-rs at level 1 gives other (equally
//! valid) bytes for some inputs when the same content comes in other pieces
//! (seen on `dti fit`'s S0, colorFA and mask maps), so the pieces are
//! re-cut into that sequence before they reach the encoder.
//!
//! Written by hand because no crate does it: flate2 compresses a stream, and
//! a block-parallel gzip (pigz-style members) would change the bytes that
//! `write_volume` and nibabel's one-member files have.

use std::collections::BTreeMap;
use std::io::{self, Write};
use std::path::Path;
use std::sync::Mutex;

use flate2::write::GzEncoder;

use crate::atomic::PositionalFile;

/// Appends to a [`PositionalFile`] (the gzip stream is written in order).
struct Appender {
    file: PositionalFile,
    len: u64,
}

impl Write for Appender {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.write_at(self.len, buf)?;
        self.len += buf.len() as u64;
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// The sizes of the writes the content is fed to the encoder in: `first`
/// bytes, then runs of `then` bytes, the last one shorter (`usize::MAX`:
/// everything after the first write at once).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Writes {
    /// Bytes of the first write.
    pub first: usize,
    /// Bytes of each later write.
    pub then: usize,
}

/// The encoder and how far into the content it has got.
struct Encoder {
    gz: Option<GzEncoder<Appender>>,
    /// Content bytes taken in order so far (the offset the next piece must have).
    next: u64,
    /// Content bytes taken but not yet written (less than the next write).
    staged: Vec<u8>,
    /// Content bytes written to the encoder.
    fed: u64,
    /// The first write error; every later write reports it again.
    error: Option<String>,
}

/// A gzip file built from pieces of its content (see the module
/// documentation). It appears at `path` only through
/// [`crate::atomic::commit_all`] of what [`OrderedGz::finish`] returns;
/// dropped before, it leaves nothing behind.
pub struct OrderedGz {
    /// Pieces that arrived before the one at `Encoder::next`, by offset.
    waiting: Mutex<BTreeMap<u64, Vec<u8>>>,
    encoder: Mutex<Encoder>,
    /// The whole content's length in bytes.
    total: u64,
    writes: Writes,
}

impl std::fmt::Debug for OrderedGz {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OrderedGz")
            .field("total", &self.total)
            .finish_non_exhaustive()
    }
}

impl OrderedGz {
    /// Creates the temporary file of `path` for `total` content bytes,
    /// gzipped at `level` (flate2's levels; `write_volume` uses 1, as
    /// nibabel does) from the content cut into `writes`.
    pub fn create(
        path: &Path,
        total: u64,
        level: flate2::Compression,
        writes: Writes,
    ) -> io::Result<OrderedGz> {
        let file = PositionalFile::create(path, 0)?;
        let gz = GzEncoder::new(Appender { file, len: 0 }, level);
        Ok(OrderedGz {
            waiting: Mutex::new(BTreeMap::new()),
            encoder: Mutex::new(Encoder {
                gz: Some(gz),
                next: 0,
                staged: Vec::new(),
                fed: 0,
                error: None,
            }),
            total,
            writes: Writes {
                first: writes.first.max(1),
                then: writes.then.max(1),
            },
        })
    }

    /// Hands over the content bytes at `offset`. They are compressed now if
    /// they are next (with any waiting pieces that follow them), by this
    /// thread; otherwise they wait, or the thread compressing now takes them.
    pub fn put(&self, offset: u64, bytes: Vec<u8>) -> io::Result<()> {
        if bytes.is_empty() {
            return Ok(());
        }
        if offset
            .checked_add(bytes.len() as u64)
            .is_none_or(|end| end > self.total)
        {
            return Err(io::Error::other(format!(
                "internal: {} bytes at {offset} past the content's {} bytes",
                bytes.len(),
                self.total
            )));
        }
        if lock(&self.waiting).insert(offset, bytes).is_some() {
            return Err(io::Error::other(format!(
                "internal: two pieces of gzip content at byte {offset}"
            )));
        }
        self.drain()
    }

    /// Compresses the waiting pieces that are next, unless another thread is
    /// compressing (it takes them). After letting go of the encoder it looks
    /// once more: a piece put while it held the encoder, by a thread that
    /// then found the encoder busy, is its to compress.
    fn drain(&self) -> io::Result<()> {
        loop {
            let Ok(mut enc) = self.encoder.try_lock() else {
                return Ok(());
            };
            loop {
                let next = enc.next;
                let piece = lock(&self.waiting).remove(&next);
                let Some(piece) = piece else { break };
                enc.next += piece.len() as u64;
                enc.take(&piece, self.writes, self.total);
            }
            let (next, error) = (enc.next, enc.error.clone());
            drop(enc);
            if let Some(e) = error {
                return Err(io::Error::other(e));
            }
            if !lock(&self.waiting).contains_key(&next) {
                return Ok(());
            }
        }
    }

    /// Ends the gzip stream once every content byte has been put, and returns
    /// the temporary file for [`crate::atomic::commit_all`]. Content missing
    /// (or pieces that overlap) is an error; the temporary file is removed.
    pub fn finish(self) -> io::Result<PositionalFile> {
        self.drain()?;
        let mut enc = self.encoder.into_inner().unwrap_or_else(|e| e.into_inner());
        if let Some(e) = enc.error {
            return Err(io::Error::other(e));
        }
        if enc.next != self.total || enc.fed != self.total {
            return Err(io::Error::other(format!(
                "internal: gzip content incomplete ({} of {} bytes in order)",
                enc.next, self.total
            )));
        }
        // complete, yet a piece waits: it started inside content compressed
        let stray = lock(&self.waiting).keys().next().copied();
        if let Some(at) = stray {
            return Err(io::Error::other(format!(
                "internal: gzip content overlaps at byte {at} (compressed up to {})",
                enc.next
            )));
        }
        let gz = enc.gz.take().expect("open until finished");
        Ok(gz.finish()?.file)
    }
}

impl Encoder {
    /// Takes the next `piece` of the content and writes every whole write of
    /// `writes` now staged (the last, shorter one once the content is
    /// complete), keeping the first error.
    fn take(&mut self, piece: &[u8], writes: Writes, total: u64) {
        let Encoder {
            gz,
            staged,
            fed,
            error,
            ..
        } = self;
        staged.extend_from_slice(piece);
        let mut start = 0;
        loop {
            let size = if *fed == 0 { writes.first } else { writes.then };
            let size = (size as u64).min(total - *fed) as usize;
            if size == 0 || staged.len() - start < size {
                break;
            }
            if error.is_none()
                && let Some(gz) = gz.as_mut()
                && let Err(e) = gz.write_all(&staged[start..start + size])
            {
                *error = Some(e.to_string());
            }
            start += size;
            *fed += size as u64;
        }
        staged.drain(..start);
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    /// Content that compresses like a map: smooth floats with noise, zeros.
    fn content(n: usize) -> Vec<u8> {
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut out = Vec::with_capacity(4 * n);
        for i in 0..n {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let x = if i % 97 < 20 {
                0.0f32
            } else {
                (i as f32 * 1e-3).sin() + (s % 1000) as f32 * 1e-6
            };
            out.extend_from_slice(&x.to_le_bytes());
        }
        out
    }

    /// One encoder fed `bytes` in the writes `w` (as `write_volume` does).
    fn gzip_in_writes(bytes: &[u8], level: flate2::Compression, w: Writes) -> Vec<u8> {
        let mut e = GzEncoder::new(Vec::new(), level);
        let first = w.first.min(bytes.len());
        e.write_all(&bytes[..first]).unwrap();
        for c in bytes[first..].chunks(w.then) {
            e.write_all(c).unwrap();
        }
        e.finish().unwrap()
    }

    #[test]
    fn pieces_in_any_order_from_any_thread_give_the_bytes_of_the_same_writes() {
        let d = tempfile::tempdir().unwrap();
        let data = content(600_000);
        let (f32s, whole) = (
            Writes {
                first: 352,
                then: 32_768,
            },
            Writes {
                first: 352,
                then: usize::MAX,
            },
        );
        for (level, piece, w) in [
            (1, 65_536, f32s),
            (1, 4_000, f32s),
            (6, 12_345, f32s),
            (1, 3_001, whole),
            (1, 65_536, whole),
        ] {
            let level = flate2::Compression::new(level);
            let p = d.path().join(format!("x{piece}.gz"));
            let gz = OrderedGz::create(&p, data.len() as u64, level, w).unwrap();
            let mut pieces: Vec<(usize, &[u8])> = data.chunks(piece).enumerate().collect();
            // a scrambled order: reversed in blocks of 7, put from rayon workers
            pieces.sort_by_key(|(i, _)| (i / 7, std::cmp::Reverse(*i)));
            pieces
                .par_iter()
                .for_each(|(i, c)| gz.put((i * piece) as u64, c.to_vec()).unwrap());
            crate::atomic::commit_all(vec![gz.finish().unwrap()]).unwrap();
            assert!(
                std::fs::read(&p).unwrap() == gzip_in_writes(&data, level, w),
                "level {level:?}, pieces of {piece}"
            );
        }
    }

    #[test]
    fn missing_or_overlapping_content_is_refused_and_leaves_no_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("m.gz");
        let w = Writes { first: 3, then: 4 };
        let gz = OrderedGz::create(&p, 10, flate2::Compression::fast(), w).unwrap();
        gz.put(0, vec![1; 4]).unwrap();
        gz.put(6, vec![2; 4]).unwrap();
        let e = gz.finish().unwrap_err().to_string();
        assert!(e.contains("incomplete (4 of 10"), "{e}");
        let gz = OrderedGz::create(&p, 10, flate2::Compression::fast(), w).unwrap();
        gz.put(0, vec![1; 6]).unwrap();
        gz.put(4, vec![2; 6]).unwrap(); // overlaps: never next
        assert!(gz.finish().is_err());
        // complete, and a stray piece inside it; two pieces at one offset
        let gz = OrderedGz::create(&p, 10, flate2::Compression::fast(), w).unwrap();
        gz.put(0, vec![1; 10]).unwrap();
        gz.put(4, vec![2; 2]).unwrap();
        let e = gz.finish().unwrap_err().to_string();
        assert!(e.contains("overlaps at byte 4"), "{e}");
        let gz = OrderedGz::create(&p, 10, flate2::Compression::fast(), w).unwrap();
        gz.put(6, vec![1; 4]).unwrap();
        let e = gz.put(6, vec![2; 4]).unwrap_err().to_string();
        assert!(e.contains("two pieces of gzip content at byte 6"), "{e}");
        drop(gz);
        let gz = OrderedGz::create(&p, 10, flate2::Compression::fast(), w).unwrap();
        assert!(gz.put(8, vec![0; 4]).is_err(), "past the end");
        assert!(
            gz.put(u64::MAX, vec![0; 4]).is_err(),
            "past the end, overflowing"
        );
        drop(gz);
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 0);
    }
}
