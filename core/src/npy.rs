//! Encodes a map as a NumPy `.npy` file (version 1.0, little-endian f64, C order), the raw format
//! the worker writes and the server serves: `numpy.load("e1.npy")` gives an `L x L` array whose
//! axis 0 is x.

use crate::outcome::FieldMap;

/// The bytes of an `.npy` file holding `map` as an `L x L` float64 array.
pub fn encode(map: &FieldMap) -> Vec<u8> {
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({}, {}), }}", map.l, map.l);
    // Magic (6) + version (2) + header length (2) + header, padded with spaces to a multiple of
    // 64 and ended by a newline.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + 8 * map.values.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    for v in &map.values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_aligned_and_data_follows() {
        let map = FieldMap { name: "e1".into(), l: 4, values: (0..16).map(f64::from).collect() };
        let bytes = encode(&map);
        let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        assert_eq!(bytes.len(), 10 + hlen + 16 * 8);
        assert_eq!(bytes[10 + hlen - 1], b'\n');
        let last = f64::from_le_bytes(bytes[bytes.len() - 8..].try_into().unwrap());
        assert_eq!(last, 15.0);
    }
}
