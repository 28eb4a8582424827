//! Snapshots: a model's complete state as compact, versioned bytes with a checksum, restored
//! exactly (the run that goes on from a restored state gives the same bits as one never stopped).
//!
//! The layout, little-endian throughout:
//!
//! | bytes | what |
//! |---|---|
//! | 8 | magic `YSSNAP\0\0` |
//! | 4 | format version ([`FORMAT`]) |
//! | 8 + n | solver version ([`crate::SOLVER_VERSION`]), length-prefixed UTF-8 |
//! | 8 + n | identity of what was saved (e.g. a point's key), length-prefixed UTF-8 |
//! | 8 + n | payload, length-prefixed: the state as its owner wrote it ([`Writer`]) |
//! | 4 | CRC-32 (IEEE) of every byte before it |
//!
//! [`open`] refuses bytes of another format, another solver version or another identity, and
//! bytes whose checksum does not match, each with an error that says which.

use crate::params::Drive;
use crate::rng::SolverRng;

/// The layout's version: bumped when the header or the encoding of a state changes.
pub const FORMAT: u32 = 1;

const MAGIC: &[u8; 8] = b"YSSNAP\0\0";

/// Why bytes are not a snapshot that can be restored here.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SnapshotError {
    #[error("not a yieldsweep snapshot (no magic bytes)")]
    NotASnapshot,
    #[error("snapshot format {found} is not this solver's format {expected}")]
    Format { found: u32, expected: u32 },
    #[error("snapshot of solver {found}, not of this solver {expected}: rerun the point from its start")]
    Version { found: String, expected: String },
    #[error("snapshot of {found}, not of {expected}")]
    Identity { found: String, expected: String },
    #[error("snapshot checksum mismatch (stored {stored:08x}, computed {computed:08x}): the file is damaged")]
    Checksum { stored: u32, computed: u32 },
    #[error("snapshot truncated: {0}")]
    Truncated(&'static str),
    #[error("snapshot does not fit this model: {0}")]
    Mismatch(String),
}

/// Appends a state's values to a payload.
#[derive(Debug, Default)]
pub struct Writer {
    buf: Vec<u8>,
}

impl Writer {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn u32(&mut self, x: u32) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }

    pub fn u64(&mut self, x: u64) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }

    pub fn u128(&mut self, x: u128) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }

    /// The exact bits of `x`.
    pub fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }

    pub fn bytes(&mut self, x: &[u8]) {
        self.u64(x.len() as u64);
        self.buf.extend_from_slice(x);
    }

    pub fn str(&mut self, x: &str) {
        self.bytes(x.as_bytes());
    }

    pub fn f64s(&mut self, x: &[f64]) {
        self.u64(x.len() as u64);
        self.buf.reserve(8 * x.len());
        for v in x {
            self.buf.extend_from_slice(&v.to_bits().to_le_bytes());
        }
    }

    pub fn u32s(&mut self, x: &[u32]) {
        self.u64(x.len() as u64);
        self.buf.reserve(4 * x.len());
        for v in x {
            self.buf.extend_from_slice(&v.to_le_bytes());
        }
    }

    /// A generator's key, stream and position: all it needs to go on with the same numbers.
    pub fn rng(&mut self, rng: &SolverRng) {
        self.buf.extend_from_slice(&rng.get_seed());
        self.u64(rng.get_stream());
        self.u128(rng.get_word_pos());
    }

    /// A drive: its kind and its rate or stress.
    pub fn drive(&mut self, d: Drive) {
        match d {
            Drive::Strain { gd } => {
                self.u32(0);
                self.f64(gd);
            }
            Drive::Stress { sigma } => {
                self.u32(1);
                self.f64(sigma);
            }
        }
    }

    /// The payload written so far.
    pub fn into_payload(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads a payload back in the order it was written.
#[derive(Debug)]
pub struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    pub fn new(payload: &'a [u8]) -> Self {
        Self { rest: payload }
    }

    fn take(&mut self, n: usize, what: &'static str) -> Result<&'a [u8], SnapshotError> {
        if self.rest.len() < n {
            return Err(SnapshotError::Truncated(what));
        }
        let (head, tail) = self.rest.split_at(n);
        self.rest = tail;
        Ok(head)
    }

    fn array<const N: usize>(&mut self, what: &'static str) -> Result<[u8; N], SnapshotError> {
        Ok(self.take(N, what)?.try_into().expect("took N bytes"))
    }

    pub fn u32(&mut self) -> Result<u32, SnapshotError> {
        Ok(u32::from_le_bytes(self.array("u32")?))
    }

    pub fn u64(&mut self) -> Result<u64, SnapshotError> {
        Ok(u64::from_le_bytes(self.array("u64")?))
    }

    pub fn u128(&mut self) -> Result<u128, SnapshotError> {
        Ok(u128::from_le_bytes(self.array("u128")?))
    }

    pub fn f64(&mut self) -> Result<f64, SnapshotError> {
        Ok(f64::from_bits(self.u64()?))
    }

    fn len(&mut self, width: usize, what: &'static str) -> Result<usize, SnapshotError> {
        let n = usize::try_from(self.u64()?).map_err(|_| SnapshotError::Truncated(what))?;
        if n.checked_mul(width).is_none_or(|bytes| bytes > self.rest.len()) {
            return Err(SnapshotError::Truncated(what));
        }
        Ok(n)
    }

    pub fn bytes(&mut self) -> Result<&'a [u8], SnapshotError> {
        let n = self.len(1, "bytes")?;
        self.take(n, "bytes")
    }

    pub fn str(&mut self) -> Result<&'a str, SnapshotError> {
        std::str::from_utf8(self.bytes()?).map_err(|_| SnapshotError::Mismatch("a text is not UTF-8".into()))
    }

    pub fn f64s(&mut self) -> Result<Vec<f64>, SnapshotError> {
        let n = self.len(8, "f64 array")?;
        let raw = self.take(8 * n, "f64 array")?;
        Ok(raw.chunks_exact(8).map(|c| f64::from_bits(u64::from_le_bytes(c.try_into().expect("8 bytes")))).collect())
    }

    /// `n` values into `out`, refusing another length (`what` names the field).
    pub fn f64s_into(&mut self, out: &mut [f64], what: &str) -> Result<(), SnapshotError> {
        let v = self.f64s()?;
        if v.len() != out.len() {
            return Err(SnapshotError::Mismatch(format!("{what} has {} values, the model {}", v.len(), out.len())));
        }
        out.copy_from_slice(&v);
        Ok(())
    }

    pub fn u32s(&mut self) -> Result<Vec<u32>, SnapshotError> {
        let n = self.len(4, "u32 array")?;
        let raw = self.take(4 * n, "u32 array")?;
        Ok(raw.chunks_exact(4).map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes"))).collect())
    }

    pub fn rng(&mut self) -> Result<SolverRng, SnapshotError> {
        use rand::SeedableRng;
        let seed: [u8; 32] = self.array("generator key")?;
        let mut rng = SolverRng::from_seed(seed);
        rng.set_stream(self.u64()?);
        rng.set_word_pos(self.u128()?);
        Ok(rng)
    }

    pub fn drive(&mut self) -> Result<Drive, SnapshotError> {
        match self.u32()? {
            0 => Ok(Drive::Strain { gd: self.f64()? }),
            1 => Ok(Drive::Stress { sigma: self.f64()? }),
            k => Err(SnapshotError::Mismatch(format!("drive kind {k}"))),
        }
    }

    /// Refuses a payload with bytes left over: the state read was not the one written.
    pub fn finish(self) -> Result<(), SnapshotError> {
        if self.rest.is_empty() {
            Ok(())
        } else {
            Err(SnapshotError::Mismatch(format!("{} bytes left over", self.rest.len())))
        }
    }
}

/// The identity snapshots of a point are sealed as: a digest (64-bit FNV-1a) of its spec with
/// every default filled in, exactly as this solver version prints it (the spec's `Debug`, not
/// its wrapper's).
pub fn identity_of(normalized: &crate::spec::NormalizedSpec) -> String {
    let spec: &crate::spec::PointSpec = normalized;
    let text = format!("{spec:?}");
    let digest = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3));
    format!("point {digest:016x}")
}

/// The identity a point's final snapshot is sealed as, for a point that extends it.
pub fn final_identity(identity: &str) -> String {
    format!("final of {identity}")
}

/// The identity a point's end state is sealed as, for the point that continues from it.
pub fn end_identity(identity: &str) -> String {
    format!("end of {identity}")
}

/// The identity snapshot `bytes` were sealed as, read without checking anything else (to name
/// the point an end state belongs to).
pub fn identity_in(bytes: &[u8]) -> Result<String, SnapshotError> {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(SnapshotError::NotASnapshot);
    }
    let mut r = Reader::new(&bytes[MAGIC.len()..]);
    r.u32()?;
    r.str()?;
    Ok(r.str()?.to_string())
}

/// The snapshot bytes of `payload`, saved by this solver for `identity`.
pub fn seal(identity: &str, payload: &[u8]) -> Vec<u8> {
    seal_as(crate::SOLVER_VERSION, identity, payload)
}

/// [`seal`] as solver `version` would write it.
fn seal_as(version: &str, identity: &str, payload: &[u8]) -> Vec<u8> {
    let mut w = Writer::new();
    w.buf.extend_from_slice(MAGIC);
    w.u32(FORMAT);
    w.str(version);
    w.str(identity);
    w.bytes(payload);
    let crc = crc32(&w.buf);
    w.u32(crc);
    w.buf
}

/// Writes `bytes` (a snapshot, an archive) to a temporary file beside `path` (creating its
/// directory), syncs it, renames it over `path` and syncs the directory: a crash leaves the old
/// file or the new one, never a torn one.
pub fn write_file(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    if let Some(dir) = dir {
        std::fs::create_dir_all(dir)?;
    }
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    let mut f = std::fs::File::create(&tmp)?;
    f.write_all(bytes)?;
    f.sync_all()?;
    std::fs::rename(&tmp, path)?;
    std::fs::File::open(dir.unwrap_or(std::path::Path::new(".")))?.sync_all()
}

/// The payload of snapshot `bytes`, if they are intact, of this format and solver version, and
/// of `identity`.
pub fn open<'a>(bytes: &'a [u8], identity: &str) -> Result<&'a [u8], SnapshotError> {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(SnapshotError::NotASnapshot);
    }
    let Some(body_len) = bytes.len().checked_sub(4) else { return Err(SnapshotError::Truncated("checksum")) };
    let (body, tail) = bytes.split_at(body_len);
    let stored = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
    let computed = crc32(body);
    if stored != computed {
        return Err(SnapshotError::Checksum { stored, computed });
    }
    let mut r = Reader::new(&body[MAGIC.len()..]);
    let format = r.u32()?;
    if format != FORMAT {
        return Err(SnapshotError::Format { found: format, expected: FORMAT });
    }
    let version = r.str()?;
    if version != crate::SOLVER_VERSION {
        return Err(SnapshotError::Version { found: version.into(), expected: crate::SOLVER_VERSION.into() });
    }
    let found = r.str()?;
    if found != identity {
        return Err(SnapshotError::Identity { found: found.into(), expected: identity.into() });
    }
    let payload = r.bytes()?;
    r.finish()?;
    Ok(payload)
}

/// CRC-32 with the IEEE polynomial (that of zip, PNG and `crc32` tools).
pub fn crc32(bytes: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut table = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
                k += 1;
            }
            table[i] = c;
            i += 1;
        }
        table
    };
    !bytes.iter().fold(!0u32, |c, &b| TABLE[((c ^ u32::from(b)) & 0xFF) as usize] ^ (c >> 8))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngCore;

    #[test]
    fn crc32_matches_the_standard_check_value() {
        // The catalogued check value of CRC-32/ISO-HDLC for the ASCII digits 1-9.
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn values_come_back_as_written() {
        let mut rng = crate::rng::replica_rng(7, crate::rng::Stream::Basins, 3);
        for _ in 0..5 {
            rng.next_u64();
        }
        let mut w = Writer::new();
        w.u32(7);
        w.f64(-0.0);
        w.f64s(&[1.5, f64::MIN_POSITIVE, -3.25e300]);
        w.u32s(&[0, u32::MAX]);
        w.str("ok");
        w.rng(&rng);
        w.drive(Drive::Stress { sigma: 2.5 });
        let payload = w.into_payload();
        let mut r = Reader::new(&payload);
        assert_eq!(r.u32().unwrap(), 7);
        assert_eq!(r.f64().unwrap().to_bits(), (-0.0f64).to_bits());
        assert_eq!(r.f64s().unwrap(), vec![1.5, f64::MIN_POSITIVE, -3.25e300]);
        assert_eq!(r.u32s().unwrap(), vec![0, u32::MAX]);
        assert_eq!(r.str().unwrap(), "ok");
        let mut back = r.rng().unwrap();
        assert_eq!(r.drive().unwrap(), Drive::Stress { sigma: 2.5 });
        r.finish().unwrap();
        for _ in 0..100 {
            assert_eq!(back.next_u64(), rng.next_u64());
        }
    }

    #[test]
    fn a_sealed_snapshot_opens_only_intact_and_as_itself() {
        let bytes = seal("point abc", b"state");
        assert_eq!(open(&bytes, "point abc").unwrap(), b"state");
        assert!(matches!(open(&bytes, "point xyz"), Err(SnapshotError::Identity { .. })));
        assert_eq!(open(b"GIF89a..", "point abc"), Err(SnapshotError::NotASnapshot));
        for i in [10, bytes.len() / 2, bytes.len() - 1] {
            let mut damaged = bytes.clone();
            damaged[i] ^= 0x10;
            assert!(matches!(open(&damaged, "point abc"), Err(SnapshotError::Checksum { .. })), "byte {i}");
        }
        assert!(open(&bytes[..bytes.len() - 3], "point abc").is_err());
    }

    #[test]
    fn another_solver_version_is_refused_with_both_named() {
        let bytes = seal_as("yieldsweep-core/0.0.1", "p", b"");
        let e = open(&bytes, "p").unwrap_err();
        assert!(matches!(e, SnapshotError::Version { .. }), "{e}");
        assert!(e.to_string().contains("0.0.1") && e.to_string().contains(crate::SOLVER_VERSION), "{e}");
    }

    #[test]
    fn a_reader_refuses_lengths_beyond_its_bytes() {
        let mut w = Writer::new();
        w.u64(u64::MAX / 2);
        let payload = w.into_payload();
        assert!(matches!(Reader::new(&payload).f64s(), Err(SnapshotError::Truncated(_))));
    }
}
