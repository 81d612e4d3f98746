//! Number formatting as Python's format specifications `.Ne`, `.Ng` and `.Nf` write it, and a
//! string as Python's `repr` writes it, so the reasons of a failed check read exactly as those of
//! the numpy references (`python/fjms/lmi/verification.py`, `python/fjms/lmi/certificate.py`). Both round the exact binary value correctly, so the
//! digits agree; only the exponent (`e-05` against Rust's `e-5`), `%g`'s choice of notation and
//! the spelling of NaN differ, and are handled here.

fn special(x: f64) -> Option<String> {
    if x.is_nan() {
        Some("nan".into())
    } else if x.is_infinite() {
        Some(if x > 0.0 { "inf".into() } else { "-inf".into() })
    } else {
        None
    }
}

/// Splits Rust's `{:.p$e}` output into mantissa and exponent.
fn rust_e(x: f64, p: usize) -> (String, i32) {
    let s = format!("{x:.p$e}");
    let (m, e) = s.split_once('e').unwrap_or((s.as_str(), "0"));
    (m.to_string(), e.parse().unwrap_or(0))
}

fn exponent(e: i32) -> String {
    format!("e{}{:02}", if e < 0 { '-' } else { '+' }, e.abs())
}

/// Python's `format(x, f".{p}e")`.
pub fn e(x: f64, p: usize) -> String {
    if let Some(s) = special(x) {
        return s;
    }
    let (m, ex) = rust_e(x, p);
    m + &exponent(ex)
}

/// Python's `format(x, f".{p}f")`.
pub fn f(x: f64, p: usize) -> String {
    special(x).unwrap_or_else(|| format!("{x:.p$}"))
}

fn strip_zeros(s: &str) -> &str {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        s
    }
}

/// Python's `format(x, f".{p}g")` (p ≥ 1): exponent X of x rounded to p significant digits;
/// fixed notation with p − 1 − X decimals if −4 ≤ X < p, else scientific; trailing zeros removed.
pub fn g(x: f64, p: usize) -> String {
    if let Some(s) = special(x) {
        return s;
    }
    let p = p.max(1);
    if x == 0.0 {
        return if x.is_sign_negative() { "-0".into() } else { "0".into() };
    }
    let (m, ex) = rust_e(x, p - 1);
    if ex >= -4 && (ex as i64) < p as i64 {
        let decimals = (p as i64 - 1 - ex as i64).max(0) as usize;
        strip_zeros(&format!("{x:.decimals$}")).to_string()
    } else {
        strip_zeros(&m).to_string() + &exponent(ex)
    }
}

/// Python's `repr(s)` of a `str`: in single quotes, or double quotes where `s` holds a single
/// quote and no double quote; backslash, the quote, `\t`, `\n`, `\r` escaped, the other ASCII and
/// C1 control characters, U+00A0 and U+00AD as `\xNN`. Other characters are written as they are
/// (Python escapes a few more non-printable ones, none of them in a cone's name).
pub fn repr_str(s: &str) -> String {
    let quote = if s.contains('\'') && !s.contains('"') { '"' } else { '\'' };
    let mut out = String::with_capacity(s.len() + 2);
    out.push(quote);
    for c in s.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '\t' => out.push_str("\\t"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            c if c == quote => {
                out.push('\\');
                out.push(c);
            }
            c if (c as u32) < 0x20 || (0x7f..=0xa0).contains(&(c as u32)) || c as u32 == 0xad => {
                out.push_str(&format!("\\x{:02x}", c as u32));
            }
            c => out.push(c),
        }
    }
    out.push(quote);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_python_format() {
        // expected strings written by CPython 3.11: format(x, spec)
        assert_eq!(e(-1.2345e-5, 3), "-1.234e-05"); // correctly rounded: -1.2345e-5 is below ...45
        assert_eq!(e(3.0, 3), "3.000e+00");
        assert_eq!(e(1.5e123, 3), "1.500e+123");
        assert_eq!(e(f64::NEG_INFINITY, 3), "-inf");
        assert_eq!(e(f64::NAN, 3), "nan");
        assert_eq!(g(1e-7, 6), "1e-07");
        assert_eq!(g(10.0, 6), "10");
        assert_eq!(g(11.000000001, 6), "11");
        assert_eq!(g(123456.7, 6), "123457");
        assert_eq!(g(1234567.0, 6), "1.23457e+06");
        assert_eq!(g(0.0001234, 6), "0.0001234");
        assert_eq!(g(0.00001234, 6), "1.234e-05");
        assert_eq!(g(999999.5, 6), "1e+06");
        assert_eq!(g(-2.5, 6), "-2.5");
        assert_eq!(g(0.0, 6), "0");
        assert_eq!(g(f64::INFINITY, 6), "inf");
        assert_eq!(f(0.999999999, 9), "0.999999999");
        assert_eq!(f(1.0000000004, 9), "1.000000000");
        assert_eq!(f(f64::INFINITY, 9), "inf");
    }

    #[test]
    fn repr_str_matches_python() {
        // expected strings written by CPython 3.11: repr(s)
        assert_eq!(repr_str("SecondOrderConeT"), "'SecondOrderConeT'");
        assert_eq!(repr_str(""), "''");
        assert_eq!(repr_str("it's"), "\"it's\"");
        assert_eq!(repr_str("a'b\"c"), "'a\\'b\"c'");
        assert_eq!(repr_str("tab\there\n"), "'tab\\there\\n'");
        assert_eq!(repr_str("back\\slash"), "'back\\\\slash'");
        assert_eq!(repr_str("\u{1}\u{7f}\u{85}\u{a0}"), "'\\x01\\x7f\\x85\\xa0'");
        assert_eq!(repr_str("λ"), "'λ'");
    }
}
