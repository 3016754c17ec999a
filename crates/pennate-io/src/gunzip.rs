//! Reading a `.gz` file for the NIfTI reader: the whole file inflated at once
//! by libdeflate when that is safe, else the streaming decoder (flate2 on
//! zlib-rs), with the same bytes either way.
//!
//! Why two decoders: libdeflate inflates a whole buffer about twice as fast as
//! zlib-rs streams it (the 26 MB bench DWI of `docs/notes/dti.md`: 0.105 s
//! against ≈ 0.20 s of CPU, and the inflate is serial, so it is wall time in
//! `dti fit`), but it decodes one gzip member into an output buffer whose size
//! must be known. The streaming decoder stays for everything else:
//! - multi-member streams (bgzip, `cat a.gz b.gz`): libdeflate stops after the
//!   first member;
//! - a trailer whose ISIZE (the uncompressed length mod 2³², RFC 1952 §2.3.1)
//!   does not give the length: files of 4 GiB or more, or a wrong ISIZE;
//! - files too large to hold twice: whole-buffer decoding holds the compressed
//!   file and its inflated bytes at once, so it is used only up to
//!   [`WHOLE_LIMIT`] inflated bytes;
//! - corrupt data: the streaming decoder then reports the error it always did
//!   (the first bad byte, a CRC mismatch, a truncated stream).
//!
//! The whole-buffer result is accepted only when it fills exactly ISIZE bytes
//! and its CRC-32 is the one in the file's last trailer: a file of one member
//! ends with that member's trailer, so both hold; a multi-member file's last
//! trailer is another member's, whose CRC matches the first member's bytes
//! only by chance (2⁻³²) or when the members are identical copies.

use std::io::{Read, Seek, SeekFrom};

/// Largest inflated size (bytes) decoded as one buffer: beyond it the
/// compressed file and a second copy of the data would both be in memory at
/// once, so the streaming decoder is used.
pub(crate) const WHOLE_LIMIT: u64 = 1 << 30;

/// A reader over the inflated bytes of the gzip file `file` (at its start):
/// the whole file inflated by libdeflate when [`inflate_whole`] accepts it,
/// else a streaming multi-member decoder.
pub(crate) fn gz_reader(mut file: std::fs::File) -> std::io::Result<Box<dyn Read + Send>> {
    let Some(compressed) = read_for_whole(&mut file)? else {
        return Ok(streaming_file(file));
    };
    Ok(whole_or_streaming(compressed))
}

/// The decoder of a gzip file read whole (`compressed`): the bytes inflated
/// by libdeflate when [`inflate_whole`] accepts them, else a streaming
/// multi-member decoder over them.
pub(crate) fn whole_or_streaming(compressed: Vec<u8>) -> Box<dyn Read + Send> {
    match inflate_whole(&compressed) {
        Some(bytes) => Box::new(std::io::Cursor::new(bytes)),
        None => streaming(std::io::Cursor::new(compressed)),
    }
}

/// The compressed bytes of the gzip file `file` (at its start), read whole,
/// when its last trailer's ISIZE and its length allow a whole-buffer inflate
/// and the memory is there; `None` (the file back at its start) to stream.
pub(crate) fn read_for_whole(file: &mut std::fs::File) -> std::io::Result<Option<Vec<u8>>> {
    let Some((mut compressed, _)) = reserve_for_whole(file)? else {
        return Ok(None);
    };
    file.read_to_end(&mut compressed)?;
    Ok(Some(compressed))
}

/// An empty vector with room for the whole gzip file `file` (at its start)
/// and the last trailer's ISIZE, when they allow a whole-buffer inflate and
/// the memory is there; `None` (the file back at its start) to stream.
fn reserve_for_whole(file: &mut std::fs::File) -> std::io::Result<Option<(Vec<u8>, u64)>> {
    let len = file.metadata()?.len();
    if let Some(isize) = trailer_isize(file, len)?
        && isize <= WHOLE_LIMIT
        && len <= WHOLE_LIMIT
    {
        // fallible: a machine short of memory streams instead of aborting
        let mut compressed = Vec::new();
        if compressed.try_reserve_exact(len as usize).is_ok() {
            return Ok(Some((compressed, isize)));
        }
    }
    file.seek(SeekFrom::Start(0))?;
    Ok(None)
}

/// Compressed bytes read before the rest of the file in
/// [`read_for_whole_with`]: a NIfTI header (348 bytes) deflates into far
/// fewer, so `prepare` can decode it from these.
pub(crate) const HEAD_BYTES: usize = 1 << 16;

/// As [`read_for_whole`], and while the rest of the file is read, `prepare`
/// runs on a second thread with the file's first bytes (up to
/// [`HEAD_BYTES`]) and the last trailer's ISIZE; its result comes back with
/// the bytes. Why: the NIfTI reader allocates and faults in the inflate's
/// destination there (`prefaulted_zeroed_vec`), kernel work that otherwise
/// follows the read on one core (issue 15 §4: ≈ 0.024 s of the OLS bench's
/// 0.29 s wall, with the other core idle).
pub(crate) fn read_for_whole_with<P: Send>(
    file: &mut std::fs::File,
    prepare: impl Fn(&[u8], u64) -> P + Sync,
) -> std::io::Result<Option<(Vec<u8>, P)>> {
    let Some((mut compressed, isize)) = reserve_for_whole(file)? else {
        return Ok(None);
    };
    file.by_ref()
        .take(HEAD_BYTES as u64)
        .read_to_end(&mut compressed)?;
    let head = compressed.clone();
    let (head, prepare) = (&head, &prepare);
    let (read, prepared) = std::thread::scope(|s| {
        let thread = std::thread::Builder::new().spawn_scoped(s, move || prepare(head, isize));
        let read = file.read_to_end(&mut compressed);
        let prepared = match thread {
            Ok(t) => t.join().unwrap_or_else(|p| std::panic::resume_unwind(p)),
            // no second thread (the OS refused one: a process limit): the
            // same work here, after the read
            Err(_) => prepare(head, isize),
        };
        (read, prepared)
    });
    read?;
    Ok(Some((compressed, prepared)))
}

/// The streaming decoder over a file at its start.
pub(crate) fn streaming_file(file: std::fs::File) -> Box<dyn Read + Send> {
    streaming(std::io::BufReader::with_capacity(1 << 16, file))
}

pub(crate) fn streaming<R: Read + Send + 'static>(r: R) -> Box<dyn Read + Send> {
    // multi-member streams too (bgzip writes them)
    Box::new(flate2::read::MultiGzDecoder::new(r))
}

/// The last trailer's ISIZE, with the file left at its start; `None` for a
/// file too short to be gzip (the streaming decoder then says why).
fn trailer_isize(file: &mut std::fs::File, len: u64) -> std::io::Result<Option<u64>> {
    if len < 18 {
        return Ok(None);
    }
    file.seek(SeekFrom::Start(len - 4))?;
    let mut b = [0u8; 4];
    file.read_exact(&mut b)?;
    file.seek(SeekFrom::Start(0))?;
    Ok(Some(u32::from_le_bytes(b) as u64))
}

/// The inflated bytes of `gz` when it is one gzip member that libdeflate
/// decodes into exactly its trailer's ISIZE bytes with its trailer's CRC-32;
/// `None` otherwise (the caller streams instead).
pub(crate) fn inflate_whole(gz: &[u8]) -> Option<Vec<u8>> {
    let (mut out, got) = inflate_whole_into::<u8>(gz, None)?;
    out.truncate(got);
    Some(out)
}

/// As [`inflate_whole`], but the inflated bytes fill a vector of `T` (its
/// first `got` bytes, returned with it; the rest of it zero): a NIfTI's
/// samples can then be moved into place in the vector that keeps them,
/// instead of being inflated into bytes and copied into a second array
/// (issue 15 §4: that copy and its fresh pages were a fifth of `dti fit`).
pub(crate) fn inflate_whole_into<T: Plain>(
    gz: &[u8],
    prepared: Option<Vec<T>>,
) -> Option<(Vec<T>, usize)> {
    let n = gz.len();
    if n < 18 {
        return None;
    }
    let crc = u32::from_le_bytes(gz[n - 8..n - 4].try_into().ok()?);
    let isize = u32::from_le_bytes(gz[n - 4..].try_into().ok()?) as u64;
    let len = whole_len::<T>(n as u64, isize)?;
    // a buffer made ahead for this file ([`prefaulted_zeroed_vec`]) when its
    // length is this one, else a fresh one
    let mut out = match prepared {
        Some(v) if v.len() == len => v,
        _ => try_zeroed_vec::<T>(len)?,
    };
    let bytes = as_bytes_mut(&mut out);
    let got = libdeflater::Decompressor::new()
        .gzip_decompress(gz, bytes)
        .ok()?;
    if got as u64 != isize || libdeflater::crc32(&bytes[..got]) != crc {
        return None;
    }
    Some((out, got))
}

/// The length of the vector of `T` that [`inflate_whole_into`] inflates a
/// gzip file of `gz_len` bytes and trailer ISIZE `isize` into; `None` when
/// that file is not inflated whole.
pub(crate) fn whole_len<T>(gz_len: u64, isize: u64) -> Option<usize> {
    // deflate gives at most 1032 bytes out per byte in: a larger ISIZE is a
    // corrupt or truncated trailer, not a size to allocate
    if gz_len < 18 || isize > WHOLE_LIMIT || isize > gz_len * 1032 {
        return None;
    }
    // one byte more than ISIZE: a first member longer than the last trailer
    // says fails with "insufficient space" instead of filling the buffer
    Some((isize as usize + 1).div_ceil(std::mem::size_of::<T>()))
}

/// As [`try_zeroed_vec`], with every page of it written once (a zero over
/// a zero), so that the kernel maps and clears them now, on the calling
/// thread, rather than inside the inflate that fills them later.
pub(crate) fn prefaulted_zeroed_vec<T: Plain>(len: usize) -> Option<Vec<T>> {
    let mut v = try_zeroed_vec::<T>(len)?;
    let bytes = as_bytes_mut(&mut v);
    for page in bytes.chunks_mut(4096) {
        // volatile: the compiler knows the bytes are zero and would drop a
        // plain store of zero
        // SAFETY: `page` is a non-empty, writable slice of initialised bytes
        unsafe { std::ptr::write_volatile(page.as_mut_ptr(), 0) };
    }
    Some(v)
}

/// Sample types of which every byte pattern is a value and which have no
/// padding, so that a vector of them may be filled as bytes.
///
/// # Safety
/// Implement only for such types (plain integers and floats).
pub(crate) unsafe trait Plain: Copy + Send + Sync + 'static {}
// SAFETY: integers and IEEE floats: no padding, every bit pattern a value
unsafe impl Plain for u8 {}
// SAFETY: as above
unsafe impl Plain for i16 {}
// SAFETY: as above
unsafe impl Plain for u16 {}
// SAFETY: as above
unsafe impl Plain for f32 {}
// SAFETY: as above
unsafe impl Plain for f64 {}

/// A vector of `len` zeros, allocated fallibly and zeroed by the allocator
/// (fresh pages from the kernel come zeroed, so nothing is written twice —
/// `resize(len, 0)` faulted every page in a serial memset first). Written
/// here because bytemuck's `try_zeroed_vec` needs its `extern_crate_alloc`
/// feature, which would rebuild faer (its only user here).
pub(crate) fn try_zeroed_vec<T: Plain>(len: usize) -> Option<Vec<T>> {
    let layout = std::alloc::Layout::array::<T>(len).ok()?;
    if layout.size() == 0 {
        return Some(Vec::new());
    }
    // SAFETY: the layout's size is not zero; all-zero bytes are a `T` (Plain)
    let ptr = unsafe { std::alloc::alloc_zeroed(layout) }.cast::<T>();
    if ptr.is_null() {
        return None;
    }
    // SAFETY: allocated by the global allocator with the layout of `len` `T`s,
    // every one initialised (zero)
    Some(unsafe { Vec::from_raw_parts(ptr, len, len) })
}

/// The bytes of a slice of plain samples.
pub(crate) fn as_bytes_mut<T: Plain>(v: &mut [T]) -> &mut [u8] {
    let n = std::mem::size_of_val(v);
    // SAFETY: `T` has no padding and every byte pattern is a `T` (Plain), so
    // the same memory is `n` initialised bytes, writable as any; u8 has
    // alignment 1; the borrow of `v` is held for the result's lifetime
    unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr().cast::<u8>(), n) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;
    use std::sync::atomic::Ordering;

    fn gzip(data: &[u8], level: u32) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::new(level));
        e.write_all(data).unwrap();
        e.finish().unwrap()
    }

    fn stream_all(gz: &[u8]) -> std::io::Result<Vec<u8>> {
        let mut out = Vec::new();
        flate2::read::MultiGzDecoder::new(gz).read_to_end(&mut out)?;
        Ok(out)
    }

    /// Through [`gz_reader`], as the NIfTI reader reads a file.
    fn read_file(gz: &[u8]) -> std::io::Result<Vec<u8>> {
        let mut f = tempfile::tempfile().unwrap();
        f.write_all(gz).unwrap();
        f.seek(SeekFrom::Start(0)).unwrap();
        let mut out = Vec::new();
        gz_reader(f)?.read_to_end(&mut out)?;
        Ok(out)
    }

    /// Pseudo-random bytes with runs, like image data (compressible, not trivially).
    fn data(n: usize, seed: u64) -> Vec<u8> {
        let mut s = seed;
        (0..n)
            .map(|i| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                if (i / 64) % 3 == 0 {
                    (i % 7) as u8
                } else {
                    (s >> 56) as u8
                }
            })
            .collect()
    }

    #[test]
    fn one_member_is_inflated_whole_with_the_streaming_bytes() {
        for (n, level) in [(0, 6), (1, 6), (1000, 1), (300_000, 6), (1 << 21, 9)] {
            let d = data(n, n as u64 + 3);
            let gz = gzip(&d, level);
            assert_eq!(inflate_whole(&gz).as_deref(), Some(&d[..]), "n = {n}");
            assert_eq!(read_file(&gz).unwrap(), d);
            assert_eq!(stream_all(&gz).unwrap(), d);
        }
    }

    /// `prepare` sees the file's first [`HEAD_BYTES`] bytes and its ISIZE,
    /// and the bytes read are the whole file; a file too short for a
    /// trailer is not read whole and `prepare` does not run.
    #[test]
    fn the_reader_hands_the_head_and_isize_to_prepare_and_reads_everything() {
        let d = data(1 << 20, 11);
        let gz = gzip(&d, 1);
        assert!(gz.len() > HEAD_BYTES);
        let mut f = tempfile::tempfile().unwrap();
        f.write_all(&gz).unwrap();
        f.seek(SeekFrom::Start(0)).unwrap();
        let (bytes, (head, isize)) = read_for_whole_with(&mut f, |h, i| (h.to_vec(), i))
            .unwrap()
            .expect("read whole");
        assert_eq!(bytes, gz);
        assert_eq!(head, gz[..HEAD_BYTES]);
        assert_eq!(isize, d.len() as u64);
        let mut short = tempfile::tempfile().unwrap();
        short.write_all(&gz[..10]).unwrap();
        short.seek(SeekFrom::Start(0)).unwrap();
        let ran = std::sync::atomic::AtomicBool::new(false);
        let got = read_for_whole_with(&mut short, |_, _| ran.store(true, Ordering::Relaxed));
        assert!(got.unwrap().is_none());
        assert!(!ran.load(Ordering::Relaxed));
    }

    /// A prefaulted vector is zero, of the length asked, also for lengths
    /// that are not a whole number of pages.
    #[test]
    fn prefaulted_vectors_are_zero() {
        for len in [0, 1, 4095, 4097, 100_000] {
            let v = prefaulted_zeroed_vec::<i16>(len).unwrap();
            assert_eq!(v.len(), len);
            assert!(v.iter().all(|&x| x == 0));
        }
    }

    #[test]
    fn multi_member_streams_fall_back_and_read_every_member() {
        let (a, b) = (data(70_000, 1), data(50_000, 2));
        let mut both = gzip(&a, 6);
        both.extend(gzip(&b, 6));
        // bgzip's end-of-file marker: an empty member
        let mut bgzip_like = both.clone();
        bgzip_like.extend(gzip(&[], 6));
        // two members of the same length: ISIZE alone would accept the first
        let c = data(50_000, 9);
        let mut same_len = gzip(&c, 6);
        same_len.extend(gzip(&b, 6));
        for (gz, name) in [
            (both, "two"),
            (bgzip_like, "bgzip"),
            (same_len, "same length"),
        ] {
            assert_eq!(inflate_whole(&gz), None, "{name}");
            assert_eq!(read_file(&gz).unwrap(), stream_all(&gz).unwrap(), "{name}");
        }
        let mut expect = c.clone();
        expect.extend(&b);
        let mut same_len = gzip(&c, 6);
        same_len.extend(gzip(&b, 6));
        assert_eq!(read_file(&same_len).unwrap(), expect);
    }

    #[test]
    fn a_wrong_isize_or_crc_falls_back_to_the_streaming_error() {
        let d = data(100_000, 5);
        let good = gzip(&d, 6);
        let n = good.len();
        let mut wrong_isize = good.clone();
        wrong_isize[n - 4] ^= 1;
        let mut wrong_crc = good.clone();
        wrong_crc[n - 8] ^= 1;
        let mut corrupt = good.clone();
        corrupt[n / 2] ^= 0x55;
        let truncated = good[..n - 100].to_vec();
        for (gz, name) in [
            (wrong_isize, "ISIZE"),
            (wrong_crc, "CRC"),
            (corrupt, "corrupt"),
            (truncated, "truncated"),
        ] {
            assert_eq!(inflate_whole(&gz), None, "{name}");
            let whole = read_file(&gz).map_err(|e| e.to_string());
            let stream = stream_all(&gz).map_err(|e| e.to_string());
            assert!(stream.is_err(), "{name}: the streaming decoder accepts it");
            assert_eq!(whole, stream, "{name}");
        }
        // too short to hold a trailer: streamed, and refused by the stream
        assert!(read_file(&[0x1f, 0x8b]).is_err());
        assert!(stream_all(&[0x1f, 0x8b]).is_err());
    }
}
