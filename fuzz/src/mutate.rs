//! Structure-aware byte mutations of seed files: bit flips, interesting bytes, deleted,
//! duplicated and truncated ranges, and (for text) numbers replaced by the values readers
//! get wrong: negative, huge, beyond f32, not a number.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Numbers that stress range checks, casts and allocations.
pub const INTERESTING_NUMBERS: &[&str] = &[
    "-1",
    "0",
    "1e300",
    "-1e300",
    "nan",
    "inf",
    "4294967296",
    "18446744073709551616",
    "-2147483649",
    "1e-45",
    "99999999999",
    "2000000000",
    "0.5",
];

const INTERESTING_BYTES: &[u8] = &[0, 0xff, 0x7f, 0x80, b'-', b'9', b'.', b' ', b'\n', b'"', b'{', b'}', b'[', b','];

/// `seed` with 1 to 4 random mutations applied.
pub fn mutate(seed: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut data = seed.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        mutate_once(&mut data, rng);
    }
    data
}

fn mutate_once(data: &mut Vec<u8>, rng: &mut ChaCha8Rng) {
    if data.is_empty() {
        data.push(rng.random());
        return;
    }
    let at = rng.random_range(0..data.len());
    match rng.random_range(0..8) {
        0 => data[at] ^= 1 << rng.random_range(0..8),
        1 => data[at] = INTERESTING_BYTES[rng.random_range(0..INTERESTING_BYTES.len())],
        2 => {
            let end = (at + rng.random_range(1..=16)).min(data.len());
            data.drain(at..end);
        }
        3 => {
            let end = (at + rng.random_range(1..=64)).min(data.len());
            let copy = data[at..end].to_vec();
            let to = rng.random_range(0..=data.len());
            data.splice(to..to, copy);
        }
        4 => data.truncate(at),
        5 => data.insert(at, rng.random()),
        // Numbers are where text formats carry sizes, indices and values: mutate them twice
        // as often.
        _ => replace_number(data, at, rng),
    }
}

/// Replaces the ascii number at or after `at` (if any) by an interesting one.
fn replace_number(data: &mut Vec<u8>, at: usize, rng: &mut ChaCha8Rng) {
    let is_number = |b: u8| b.is_ascii_digit() || b == b'.' || b == b'-' || b == b'e' || b == b'+';
    let Some(start) = (at..data.len()).find(|&i| data[i].is_ascii_digit()) else { return };
    let start = (0..start).rev().take_while(|&i| is_number(data[i])).last().unwrap_or(start);
    let end = (start..data.len()).find(|&i| !is_number(data[i])).unwrap_or(data.len());
    let value = INTERESTING_NUMBERS[rng.random_range(0..INTERESTING_NUMBERS.len())];
    data.splice(start..end, value.bytes());
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn mutations_change_the_seed_and_numbers_get_interesting_values() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let seed = b"element vertex 12\nproperty float x\n";
        let mutated: Vec<Vec<u8>> = (0..200).map(|_| mutate(seed, &mut rng)).collect();
        assert!(mutated.iter().filter(|m| m.as_slice() != seed).count() > 190);
        let texts: Vec<String> = mutated.iter().map(|m| String::from_utf8_lossy(m).to_string()).collect();
        assert!(texts.iter().any(|t| t.contains("vertex -1\n") || t.contains("vertex 4294967296\n")));
        // Same seed, same sequence: findings reproduce.
        let mut again = ChaCha8Rng::seed_from_u64(1);
        assert_eq!(mutate(seed, &mut again), mutated[0]);
    }
}
