//! The binary glTF container (glTF 2.0, section 4.4): a 12-byte header, a JSON chunk padded
//! with spaces to 4 bytes and an optional binary chunk padded with zeros.

/// `json` (and `bin`, when given) wrapped as a GLB file.
pub fn glb_container(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
    let mut text = json.to_vec();
    text.resize(json.len().next_multiple_of(4), b' ');
    let bin = bin.map(|b| {
        let mut b = b.to_vec();
        b.resize(b.len().next_multiple_of(4), 0);
        b
    });
    let total = 12 + 8 + text.len() + bin.as_ref().map_or(0, |b| 8 + b.len());
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&text);
    if let Some(bin) = bin {
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_are_padded_and_the_header_counts_every_byte() {
        let glb = glb_container(b"{}", Some(&[1, 2, 3, 4, 5]));
        assert_eq!(&glb[..4], b"glTF");
        assert_eq!(u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize, glb.len());
        assert_eq!(&glb[12..20], &[4, 0, 0, 0, b'J', b'S', b'O', b'N']);
        assert_eq!(&glb[20..24], b"{}  ");
        assert_eq!(&glb[24..32], &[8, 0, 0, 0, b'B', b'I', b'N', 0]);
        assert_eq!(&glb[32..], &[1, 2, 3, 4, 5, 0, 0, 0]);
        assert_eq!(glb_container(b"{}", None).len(), 24);
    }
}
