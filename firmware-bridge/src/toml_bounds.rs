//! A backstop every TOML config reader runs before its own checks: each number in the file
//! must be finite and at most [`MAX_MAGNITUDE`] in magnitude. No quantity in these files
//! (seconds, metres, radians, hertz, gains, counts, baud rates) is meaningful beyond it, and a
//! value such as `1e300` or `nan` that slipped past a field's own range check would reach the
//! physics, the servos or an allocation. Fields keep their own, tighter ranges.

/// Largest magnitude of any number in a config file.
pub const MAX_MAGNITUDE: f64 = 1e9;

/// The first number in the TOML `text` that is non-finite or beyond ±[`MAX_MAGNITUDE`]: its key
/// (`table.key[index]`) and a sentence saying what is wrong. `None` if every number is in range,
/// or if `text` is not TOML (the reader's own parser reports that).
pub fn first_out_of_range(text: &str) -> Option<(String, String)> {
    let v: toml::Value = toml::from_str(text).ok()?;
    let mut key = String::new();
    walk(&v, &mut key)
}

fn walk(v: &toml::Value, key: &mut String) -> Option<(String, String)> {
    let bad = |key: &str, shown: String| {
        Some((
            key.to_string(),
            format!("{shown} is out of range: every number in a config file is finite and within ±{MAX_MAGNITUDE:e}"),
        ))
    };
    match v {
        toml::Value::Float(x) if !(x.is_finite() && x.abs() <= MAX_MAGNITUDE) => bad(key, format!("{x:e}")),
        toml::Value::Integer(i) if (*i as f64).abs() > MAX_MAGNITUDE => bad(key, format!("{i}")),
        toml::Value::Table(t) => t.iter().find_map(|(k, x)| {
            let n = key.len();
            if !key.is_empty() {
                key.push('.');
            }
            key.push_str(k);
            let r = walk(x, key);
            key.truncate(n);
            r
        }),
        toml::Value::Array(a) => a.iter().enumerate().find_map(|(i, x)| {
            let n = key.len();
            key.push_str(&format!("[{i}]"));
            let r = walk(x, key);
            key.truncate(n);
            r
        }),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_the_first_number_out_of_range() {
        assert_eq!(first_out_of_range("a = 1.0\n[b]\nc = [0.5, 2e9]\n").map(|x| x.0).as_deref(), Some("b.c[1]"));
        assert_eq!(first_out_of_range("x = nan").map(|x| x.0).as_deref(), Some("x"));
        assert_eq!(first_out_of_range("n = 9223372036854775807").map(|x| x.0).as_deref(), Some("n"));
        assert!(first_out_of_range("baud = 4_500_000\nt = -1e9\n").is_none());
        assert!(first_out_of_range("not toml [").is_none());
    }
}
