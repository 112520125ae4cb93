//! Byte, line and token mutations of a valid text (structure-blind): the generic half of every
//! text family. Their oracle can only be "no panic, and an error says where"; the targeted
//! mutations with a known verdict live with each family.

use proptest::prelude::*;

/// One edit of a text.
#[derive(Debug, Clone)]
pub enum Mutation {
    /// Overwrite the byte at (index mod length).
    SetByte(usize, u8),
    /// Delete the byte at (index mod length).
    DeleteByte(usize),
    /// Delete a line.
    DeleteLine(usize),
    /// Duplicate a line.
    DuplicateLine(usize),
    /// Swap two lines.
    SwapLines(usize, usize),
    /// Cut the text at (index mod length).
    Truncate(usize),
    /// Insert a token (surrounded by `sep`) at (index mod length).
    Insert(usize, String, &'static str),
}

/// Tokens that exercise number parsing, structure keywords and separators.
fn token(keywords: &'static [&'static str]) -> impl Strategy<Value = String> {
    prop_oneof![
        3 => proptest::sample::select(keywords).prop_map(str::to_string),
        2 => proptest::sample::select(&[
            "nan", "inf", "-inf", "1e309", "-1e309", "1e300", "-0", "0x10", "1_0", "--1", "+", ".", "1..2",
            "18446744073709551616", "99999999999999999999", "\u{feff}", "\u{0}", "é", "\r", "\t", ",", ";", "\"",
            "'", "[", "]", "{", "}", "=", "#", "\\",
        ][..])
        .prop_map(str::to_string),
        1 => "[ -~]{0,10}",
    ]
}

/// A mutation strategy; `keywords` are the format's own words, `seps` how tokens are separated.
pub fn mutation(keywords: &'static [&'static str], seps: &'static [&'static str]) -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::SetByte(i, b)),
        any::<usize>().prop_map(Mutation::DeleteByte),
        any::<usize>().prop_map(Mutation::DeleteLine),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        any::<usize>().prop_map(Mutation::Truncate),
        (any::<usize>(), token(keywords), proptest::sample::select(seps))
            .prop_map(|(i, t, s)| Mutation::Insert(i, t, s)),
    ]
}

/// 1..=4 mutations.
pub fn mutations(
    keywords: &'static [&'static str],
    seps: &'static [&'static str],
) -> impl Strategy<Value = Vec<Mutation>> {
    proptest::collection::vec(mutation(keywords, seps), 1..=4)
}

/// Apply `muts` to `text`; invalid UTF-8 is replaced (the parsers take `&str`).
pub fn apply(text: &str, muts: &[Mutation]) -> String {
    let mut b = text.as_bytes().to_vec();
    for m in muts {
        let n = b.len();
        match m {
            Mutation::SetByte(i, v) if n > 0 => b[i % n] = *v,
            Mutation::DeleteByte(i) if n > 0 => {
                b.remove(i % n);
            }
            Mutation::Truncate(i) if n > 0 => b.truncate(i % n),
            Mutation::DeleteLine(i) | Mutation::DuplicateLine(i) | Mutation::SwapLines(i, _) => {
                let mut lines: Vec<Vec<u8>> = b.split(|c| *c == b'\n').map(<[u8]>::to_vec).collect();
                let k = i % lines.len();
                match m {
                    Mutation::DeleteLine(_) => {
                        lines.remove(k);
                    }
                    Mutation::DuplicateLine(_) => {
                        let l = lines[k].clone();
                        lines.insert(k, l);
                    }
                    Mutation::SwapLines(_, j) => {
                        let j = j % lines.len();
                        lines.swap(k, j);
                    }
                    _ => {}
                }
                b = lines.join(&b'\n');
            }
            Mutation::Insert(i, t, sep) => {
                let k = if n == 0 { 0 } else { i % n };
                let ins = format!("{sep}{t}{sep}");
                b.splice(k..k, ins.bytes());
            }
            _ => {}
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}
