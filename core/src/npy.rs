//! NumPy files: an array as `.npy` (version 1.0, little-endian f64, C order), the raw format the
//! worker writes and the server serves (`numpy.load("e1.npy")` gives an `L x L` map whose axis 0
//! is x), and several arrays as an `.npz` archive (a zip of `.npy` files, stored uncompressed:
//! `numpy.load("state.npz")["e1"]`).

pub use crate::observe::Array;
use crate::outcome::FieldMap;
use crate::snapshot::crc32;

/// The bytes of an `.npy` file holding `values` as a float64 array of `shape` (C order).
pub fn encode_array(shape: &[usize], values: &[f64]) -> Vec<u8> {
    debug_assert_eq!(shape.iter().product::<usize>(), values.len());
    let dims = match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(usize::to_string).collect::<Vec<_>>().join(", ")),
    };
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {dims}, }}");
    // Magic (6) + version (2) + header length (2) + header, padded with spaces to a multiple of
    // 64 and ended by a newline.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + 8 * values.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// The bytes of an `.npy` file holding `map` as an `L x L` float64 array.
pub fn encode(map: &FieldMap) -> Vec<u8> {
    encode_array(&[map.l, map.l], &map.values)
}

/// The bytes of an `.npz` archive of `arrays`, each stored as `NAME.npy` (zip, no compression,
/// no timestamps, so the same arrays give the same bytes).
pub fn archive(arrays: &[Array]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut directory = Vec::new();
    for a in arrays {
        let name = format!("{}.npy", a.name);
        let data = encode_array(&a.shape, &a.values);
        let (crc, size) = (crc32(&data), data.len() as u32);
        let offset = out.len() as u32;
        // Version needed 2.0, no flags, stored, time and date zero, CRC, sizes, name length,
        // no extra field.
        let common = |b: &mut Vec<u8>| {
            for x in [20u16, 0, 0, 0, 0] {
                b.extend_from_slice(&x.to_le_bytes());
            }
            for x in [crc, size, size] {
                b.extend_from_slice(&x.to_le_bytes());
            }
            b.extend_from_slice(&(name.len() as u16).to_le_bytes());
            b.extend_from_slice(&0u16.to_le_bytes());
        };
        out.extend_from_slice(&0x0403_4b50u32.to_le_bytes());
        common(&mut out);
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(&data);
        directory.extend_from_slice(&0x0201_4b50u32.to_le_bytes());
        directory.extend_from_slice(&20u16.to_le_bytes()); // made by: version 2.0
        common(&mut directory);
        // Comment length, disk, internal and external attributes, offset of the local header.
        for x in [0u16, 0, 0] {
            directory.extend_from_slice(&x.to_le_bytes());
        }
        directory.extend_from_slice(&0u32.to_le_bytes());
        directory.extend_from_slice(&offset.to_le_bytes());
        directory.extend_from_slice(name.as_bytes());
    }
    let (start, length, count) = (out.len() as u32, directory.len() as u32, arrays.len() as u16);
    out.extend_from_slice(&directory);
    out.extend_from_slice(&0x0605_4b50u32.to_le_bytes());
    for x in [0u16, 0, count, count] {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out.extend_from_slice(&length.to_le_bytes());
    out.extend_from_slice(&start.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn u16_at(b: &[u8], i: usize) -> usize {
        u16::from_le_bytes([b[i], b[i + 1]]) as usize
    }
    fn u32_at(b: &[u8], i: usize) -> usize {
        u32::from_le_bytes(b[i..i + 4].try_into().unwrap()) as usize
    }

    #[test]
    fn header_is_aligned_and_data_follows() {
        let map = FieldMap { name: "e1".into(), l: 4, values: (0..16).map(f64::from).collect() };
        let bytes = encode(&map);
        let hlen = u16_at(&bytes, 8);
        assert_eq!((10 + hlen) % 64, 0);
        assert_eq!(bytes.len(), 10 + hlen + 16 * 8);
        assert_eq!(bytes[10 + hlen - 1], b'\n');
        let header = std::str::from_utf8(&bytes[10..10 + hlen]).unwrap();
        assert!(header.contains("'shape': (4, 4)"), "{header}");
        let last = f64::from_le_bytes(bytes[bytes.len() - 8..].try_into().unwrap());
        assert_eq!(last, 15.0);
    }

    #[test]
    fn shapes_are_written_as_numpy_writes_them() {
        let header = |shape: &[usize], n: usize| {
            let b = encode_array(shape, &vec![0.0; n]);
            String::from_utf8(b[10..10 + u16_at(&b, 8)].to_vec()).unwrap()
        };
        assert!(header(&[], 1).contains("'shape': ()"));
        assert!(header(&[3], 3).contains("'shape': (3,)"));
        assert!(header(&[2, 3], 6).contains("'shape': (2, 3)"));
    }

    /// Reads the archive back by its central directory, as a zip reader does.
    #[test]
    fn an_archive_lists_every_array_with_its_bytes_and_checksum() {
        let arrays = vec![
            Array { name: "e1".into(), shape: vec![2, 2], values: vec![1.0, 2.0, 3.0, 4.0] },
            Array { name: "strain".into(), shape: vec![], values: vec![0.5] },
        ];
        let zip = archive(&arrays);
        let end = zip.len() - 22;
        assert_eq!(u32_at(&zip, end), 0x0605_4b50);
        assert_eq!((u16_at(&zip, end + 8), u16_at(&zip, end + 10)), (2, 2));
        let (length, mut at) = (u32_at(&zip, end + 12), u32_at(&zip, end + 16));
        assert_eq!(at + length, end);
        for a in &arrays {
            assert_eq!(u32_at(&zip, at), 0x0201_4b50);
            let (crc, size, name_len) = (u32_at(&zip, at + 16), u32_at(&zip, at + 20), u16_at(&zip, at + 28));
            let name = std::str::from_utf8(&zip[at + 46..at + 46 + name_len]).unwrap();
            assert_eq!(name, format!("{}.npy", a.name));
            let local = u32_at(&zip, at + 42);
            assert_eq!(u32_at(&zip, local), 0x0403_4b50);
            let data_at = local + 30 + u16_at(&zip, local + 26) + u16_at(&zip, local + 28);
            let data = &zip[data_at..data_at + size];
            assert_eq!(data, encode_array(&a.shape, &a.values).as_slice());
            assert_eq!(crc32(data) as usize, crc);
            at += 46 + name_len;
        }
        assert_eq!(archive(&arrays), zip, "the same arrays give the same bytes");
    }
}
