//! A fast path for `str::parse::<f64>` on plain decimals, giving exactly its value.
//!
//! [`parse_decimal`] reads `-?digits[.digits][(e|E)[+-]digits]` with at most 19
//! significant digits into `w · 10^q`, takes a candidate `f64` from one or two
//! floating-point operations (a few units in the last place off at most), and then
//! settles it exactly: the value lies within half a unit in the last place of the
//! candidate, compared in 128-bit integers (`w · 10^q` against the midpoints of the
//! candidate and its neighbours), ties to even, as the standard library rounds.
//! Anything else (other syntax, more digits, values whose comparisons would not fit
//! in 128 bits, zero-adjacent or huge values) is `None`: the caller then uses
//! `str::parse`. Tested against `str::parse` on random texts of every kind.

/// Powers of ten exactly representable as `f64`.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
    1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// 5^k for k ≤ 55 (5^55 < 2^128).
const fn pow5(k: u32) -> u128 {
    let mut p = 1u128;
    let mut i = 0;
    while i < k {
        p *= 5;
        i += 1;
    }
    p
}

const POW5: [u128; 56] = {
    let mut t = [0u128; 56];
    let mut k = 0;
    while k < 56 {
        t[k] = pow5(k as u32);
        k += 1;
    }
    t
};

/// The value of `text` when it is a plain decimal this path settles; `None` for the
/// standard library to parse.
#[inline]
pub fn parse_decimal(text: &str) -> Option<f64> {
    let b = text.as_bytes();
    let (neg, b) = match b.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, b),
    };
    let mut i = 0;
    let mut w: u64 = 0;
    let mut sig = 0u32; // significant digits taken into w
    let mut any = false;
    let mut q: i32 = 0;
    while i < b.len() && b[i].is_ascii_digit() {
        let d = b[i] - b'0';
        any = true;
        if w != 0 || d != 0 {
            sig += 1;
            if sig > 19 {
                return None;
            }
            w = w * 10 + u64::from(d);
        }
        i += 1;
    }
    if i < b.len() && b[i] == b'.' {
        i += 1;
        while i < b.len() && b[i].is_ascii_digit() {
            let d = b[i] - b'0';
            any = true;
            if w != 0 || d != 0 {
                sig += 1;
                if sig > 19 {
                    return None;
                }
                w = w * 10 + u64::from(d);
            }
            q -= 1;
            i += 1;
        }
    }
    if !any {
        return None;
    }
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        i += 1;
        let eneg = match b.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let start = i;
        let mut e: i32 = 0;
        while i < b.len() && b[i].is_ascii_digit() {
            if i - start >= 4 {
                return None;
            }
            e = e * 10 + i32::from(b[i] - b'0');
            i += 1;
        }
        if i == start {
            return None;
        }
        q += if eneg { -e } else { e };
    }
    if i != b.len() {
        return None;
    }
    let v = if w == 0 { Some(0.0) } else { settle(w, q) }?;
    Some(if neg { -v } else { v })
}

/// The `f64` nearest `w · 10^q` (ties to even), `w > 0`.
#[inline]
fn settle(w: u64, q: i32) -> Option<f64> {
    // Clinger's fast path: both operands exact, one correctly rounded operation
    if w <= 1 << 53 && (-22..=22).contains(&q) {
        let wf = w as f64;
        return Some(if q < 0 {
            wf / POW10[(-q) as usize]
        } else {
            wf * POW10[q as usize]
        });
    }
    if !(-44..=22).contains(&q) {
        return None;
    }
    let wf = w as f64;
    let mut x = if q >= 0 {
        wf * POW10[q as usize]
    } else if q >= -22 {
        wf / POW10[(-q) as usize]
    } else {
        wf / POW10[22] / POW10[(-q - 22) as usize]
    };
    for _ in 0..8 {
        if !x.is_normal() || x > 1e300 {
            return None;
        }
        let bits = x.to_bits();
        let m = (bits & ((1u64 << 52) - 1)) | (1u64 << 52);
        let e = ((bits >> 52) & 0x7ff) as i32 - 1075; // x = m · 2^e
        // upper midpoint: (2m + 1) · 2^(e-1)
        match cmp(w, q, 2 * m + 1, e - 1)? {
            std::cmp::Ordering::Greater => {
                x = f64::from_bits(bits + 1);
                continue;
            }
            std::cmp::Ordering::Equal => {
                // a tie: to the even mantissa
                return Some(if m & 1 == 0 { x } else { f64::from_bits(bits + 1) });
            }
            std::cmp::Ordering::Less => {}
        }
        // lower midpoint: (2m - 1) · 2^(e-1), or (4m - 1) · 2^(e-2) at a power of two
        let (lm, le) = if m == 1 << 52 {
            (4 * m - 1, e - 2)
        } else {
            (2 * m - 1, e - 1)
        };
        match cmp(w, q, lm, le)? {
            std::cmp::Ordering::Less => {
                x = f64::from_bits(bits - 1);
                continue;
            }
            std::cmp::Ordering::Equal => {
                return Some(if m & 1 == 0 { x } else { f64::from_bits(bits - 1) });
            }
            std::cmp::Ordering::Greater => return Some(x),
        }
    }
    None
}

/// `w · 10^q` against `n · 2^f`, exactly; `None` when it does not fit 128 bits.
#[inline]
fn cmp(w: u64, q: i32, n: u64, f: i32) -> Option<std::cmp::Ordering> {
    // w · 5^q · 2^q  vs  n · 2^f   (q ≥ 0)
    // w · 2^(-f-k)   vs  n · 5^k   (q = -k < 0, after dividing both by 2^f · 10^k... )
    let (mut l, mut r, shift) = if q >= 0 {
        let l = u128::from(w).checked_mul(POW5[q as usize])?;
        (l, u128::from(n), q - f)
    } else {
        let k = (-q) as usize;
        let r = u128::from(n).checked_mul(*POW5.get(k)?)?;
        (u128::from(w), r, -f - k as i32)
    };
    // compare l · 2^shift with r
    if shift >= 0 {
        let s = shift as u32;
        if s >= 128 || l.leading_zeros() < s {
            return None;
        }
        l <<= s;
    } else {
        let s = (-shift) as u32;
        if s >= 128 || r.leading_zeros() < s {
            return None;
        }
        r <<= s;
    }
    Some(l.cmp(&r))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(t: &str) {
        let want: Result<f64, _> = t.parse::<f64>();
        if let Some(v) = parse_decimal(t) {
            let want = want.unwrap_or_else(|_| panic!("{t}: std refuses it"));
            assert_eq!(v.to_bits(), want.to_bits(), "{t}");
        }
    }

    /// The fast path gives `str::parse`'s bits on shortest texts of random values of
    /// every size, on random digit strings (every length, point position, exponent),
    /// on exact midpoints (the ties) and on odd syntax; and it takes the common texts.
    #[test]
    fn parse_decimal_is_std_parse() {
        let mut x: u64 = 0x2545_F491_4F6C_DD1D;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut taken = 0usize;
        let n = 300_000;
        for _ in 0..n {
            let u = (next() >> 11) as f64 / (1u64 << 53) as f64;
            for v in [u, 1e-3 * u, 0.07 * u, 133.0 + 50.0 * u, -2e-3 * u, 1e-7 * u, 1e5 * u] {
                let t = format!("{v:?}");
                check(&t);
                taken += usize::from(parse_decimal(&t).is_some());
                check(&format!("{v:e}"));
                check(&format!("{v:.3}"));
            }
            check(&format!("{:?}", f64::from_bits(next())));
            // random digits, point and exponent
            let r = next();
            let nd = 1 + (r % 22) as usize;
            let mut s = String::new();
            if r & (1 << 10) != 0 {
                s.push('-');
            }
            let digits = next();
            for j in 0..nd {
                s.push((b'0' + ((digits >> (2 * j)) % 10) as u8) as char);
            }
            let p = ((r >> 12) % (nd as u64 + 1)) as usize;
            if r & (1 << 20) != 0 {
                s.insert(s.len() - p, '.');
            }
            if r & (1 << 21) != 0 {
                let e = ((r >> 24) % 80) as i32 - 40;
                s.push_str(&format!("e{e}"));
            }
            check(&s);
            // exact midpoints between neighbours, (2m + 1) · 2^(e-1) with e - 1 in
            // [-6, 10]: the ties, written exactly (at most 19 digits here or longer)
            let m = (next() >> 11) | (1 << 52);
            let e1 = ((r >> 40) % 17) as i32 - 6;
            let n = u128::from(2 * m + 1);
            let t = if e1 >= 0 {
                format!("{}", n << e1)
            } else {
                let j = (-e1) as u32;
                let digits = format!("{}", n * 5u128.pow(j));
                let (a, b) = digits.split_at(digits.len() - j as usize);
                format!("{a}.{b}")
            };
            check(&t);
            for neg in ["-", ""] {
                check(&format!("{neg}{t}e-3"));
            }
        }
        for t in [
            "0", "-0", "0.0", "-0.0", "1", "1.", ".5", "-.5", "+1", "1e5", "1E5", "1e+5",
            "1e-5", "e5", "1e", "-", "", ".", "1.2.3", "inf", "NaN", "0x10", "1_0",
            "9007199254740993", "9007199254740995", "9007199254740993e0", "4503599627370497.5",
            "2.2250738585072014e-308", "1e-310", "1e308", "1.7976931348623157e308",
            "179769313486231580793728971405303415079934132710037826936173778980444968292764750946649017977587207096330286416692887910946555547851940402630657488671505820681908902000708383676273854845817711531764475730270069855571366959622842914819860834936475292719074168444365510704342711559699508093042208831445",
            "00000000000000000000000000123", "0.00000000000000000000000000123",
            "1234567890123456789", "12345678901234567890", "0.1234567890123456789",
        ] {
            check(t);
        }
        // the common texts take the fast path
        assert!(taken > 7 * n * 99 / 100, "{taken}");
    }
}
