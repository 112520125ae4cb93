//! Joint-name readings: the same bone is `LeftUpLeg`, `L_UpLeg`, `UpLeg_L`, `upleg.l`,
//! `UpLegLeft` or `left_upleg` depending on the exporter. A name is read as a side (left, right
//! or none) plus a body word (lower case, separators and case boundaries removed), and an alias
//! matches a file joint when one of their readings agree. `LeftHip` therefore matches `l_hip`,
//! `LHip`, `HipLeft` and `left_hip`; `LeftFemur` matches the Acclaim `lfemur`.

use super::bvh::normalize_name;

/// Which side of the body a joint name says it is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Side {
    /// `Left…`, `L_…`, `…_L`, `…Left`, `l…` (Acclaim).
    Left,
    /// `Right…`, `R_…`, `…_R`, `…Right`, `r…` (Acclaim).
    Right,
    /// No side marker.
    Centre,
}

/// One way to read a joint name: its side and its body word.
pub type Reading = (Side, String);

/// Words of a name: split at `_ . - space`, at lower→upper case changes and before the last
/// capital of a capital run followed by a lower-case letter (`LHip` → `L`, `Hip`).
fn words(name: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for part in name.split(['_', '.', '-', ' ']).filter(|p| !p.is_empty()) {
        let cs: Vec<char> = part.chars().collect();
        let mut cur = String::new();
        for (i, &c) in cs.iter().enumerate() {
            let boundary = i > 0
                && c.is_uppercase()
                && (cs[i - 1].is_lowercase()
                    || cs[i - 1].is_ascii_digit()
                    || (cs[i - 1].is_uppercase() && cs.get(i + 1).is_some_and(|n| n.is_lowercase())));
            if boundary && !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            cur.push(c);
        }
        if !cur.is_empty() {
            out.push(cur);
        }
    }
    out.into_iter().map(|w| w.to_lowercase()).collect()
}

fn side_word(w: &str) -> Option<Side> {
    match w {
        "l" | "left" => Some(Side::Left),
        "r" | "right" => Some(Side::Right),
        _ => None,
    }
}

/// Every reading of `name` (namespace prefix such as `mixamorig:` dropped first). A side word
/// at the start or the end of the name gives the side (`LeftUpLeg`, `UpLeg_L`, `HipLeft`,
/// `l_hip`); a leading `Bip01`-style word is dropped; an all-lower-case name that starts with
/// `l` or `r` is also read as a side plus the rest (`lfemur` → left `femur`), next to its plain
/// reading (`lowerback` stays centre `lowerback`).
pub fn readings(name: &str) -> Vec<Reading> {
    let bare = name.rsplit([':', '|']).next().unwrap_or(name).trim();
    let mut w = words(bare);
    if w.len() > 1 && w[0].starts_with("bip") && w[0][3..].chars().all(|c| c.is_ascii_digit()) {
        w.remove(0);
    }
    let mut out = Vec::new();
    if w.len() > 1 {
        if let Some(s) = side_word(&w[0]) {
            out.push((s, w[1..].concat()));
        } else if let Some(s) = side_word(&w[w.len() - 1]) {
            out.push((s, w[..w.len() - 1].concat()));
        } else if let Some(k) = (1..w.len() - 1).find(|&k| side_word(&w[k]).is_some()) {
            let body: String = w.iter().enumerate().filter(|(i, _)| *i != k).map(|(_, s)| s.as_str()).collect();
            out.push((side_word(&w[k]).unwrap_or(Side::Centre), body));
        }
    }
    if out.is_empty() {
        let whole = w.concat();
        if bare.chars().all(|c| !c.is_uppercase()) && whole.len() > 3 {
            // The first character, whatever its width in bytes (a mutated or non-ASCII name).
            let first = whole.chars().next().map_or(0, char::len_utf8);
            if let Some(s) = side_word(&whole[..first]) {
                out.push((s, whole[first..].to_string()));
            }
        }
        out.push((Side::Centre, whole));
    }
    out
}

/// Whether alias `alias` names the file joint `file`: the same normalised name, or a common
/// [`readings`] entry.
pub fn alias_matches(alias: &str, file: &str) -> bool {
    if normalize_name(alias) == normalize_name(file) {
        return true;
    }
    let a = readings(alias);
    readings(file).iter().any(|r| a.contains(r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_name_starting_with_a_wide_character_is_read_without_a_panic() {
        // Found by `demo_proptest::mutated_files_never_panic`: the one-letter side prefix was
        // cut at byte 1, inside a multi-byte character.
        assert_eq!(readings("\u{FFFD}ips"), vec![(Side::Centre, "\u{FFFD}ips".to_string())]);
        assert!(readings("lhips").contains(&(Side::Left, "hips".into())));
    }

    #[test]
    fn conventions_read_alike() {
        for n in ["LeftUpLeg", "L_UpLeg", "UpLeg_L", "upleg.l", "UpLegLeft", "left_upleg", "mixamorig:LeftUpLeg"] {
            assert!(readings(n).contains(&(Side::Left, "upleg".into())), "{n}: {:?}", readings(n));
        }
        for n in ["LHip", "l_hip", "HipLeft", "left_hip", "LeftHip", "Bip01_L_Hip"] {
            assert!(alias_matches("LeftHip", n), "{n}: {:?}", readings(n));
        }
        assert!(alias_matches("RightFemur", "rfemur"));
        assert!(alias_matches("LeftHumerus", "lhumerus"));
        // Not sides: words that merely start with l / r.
        assert_eq!(readings("LowerBack"), vec![(Side::Centre, "lowerback".into())]);
        assert!(!alias_matches("LeftHip", "LHipJoint"));
        assert!(!alias_matches("LeftLeg", "LeftUpLeg"));
        assert!(alias_matches("lowerback", "LowerBack"));
        assert!(!alias_matches("Root", "Right"));
    }
}
