//! Dimensions as rational exponents over the seven SI base dimensions
//! (section 1.11). There is no conversion in version 1: only coherent SI
//! units are accepted.

use crate::ast::{Unit, UnitExpr};
use crate::diagnostics::{suggestions, Diagnostic};
use std::fmt;

/// A rational number `num/den` in lowest terms, `den > 0`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Ratio {
    pub num: i64,
    pub den: i64,
}

fn gcd(a: i64, b: i64) -> i64 {
    if b == 0 {
        a.abs().max(1)
    } else {
        gcd(b, a % b)
    }
}

impl Ratio {
    pub const ZERO: Ratio = Ratio { num: 0, den: 1 };
    pub fn new(num: i64, den: i64) -> Ratio {
        let g = gcd(num, den);
        let s = if den < 0 { -1 } else { 1 };
        Ratio {
            num: s * num / g,
            den: s * den / g,
        }
    }
    pub fn int(n: i64) -> Ratio {
        Ratio { num: n, den: 1 }
    }
    /// A float as a ratio with a small denominator, if it is one.
    pub fn approx(x: f64) -> Option<Ratio> {
        if !x.is_finite() || x.abs() > 1e6 {
            return None;
        }
        for den in 1..=1000i64 {
            let n = (x * den as f64).round();
            if (n / den as f64 - x).abs() <= 1e-12 * x.abs().max(1.0) {
                return Some(Ratio::new(n as i64, den));
            }
        }
        None
    }
    fn plus(self, o: Ratio) -> Ratio {
        Ratio::new(self.num * o.den + o.num * self.den, self.den * o.den)
    }
    fn times(self, o: Ratio) -> Ratio {
        Ratio::new(self.num * o.num, self.den * o.den)
    }
}

const BASE: [&str; 7] = ["kg", "m", "s", "A", "K", "mol", "cd"];

/// A physical dimension: exponents of kg, m, s, A, K, mol, cd.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Dim(pub [Ratio; 7]);

impl Dim {
    pub const NONE: Dim = Dim([Ratio::ZERO; 7]);
    fn base(i: usize) -> Dim {
        let mut d = Dim::NONE;
        d.0[i] = Ratio::int(1);
        d
    }
    fn of(exps: [i64; 7]) -> Dim {
        Dim(exps.map(Ratio::int))
    }
    pub fn is_none(&self) -> bool {
        *self == Dim::NONE
    }
    pub fn times(self, o: Dim) -> Dim {
        let mut r = self;
        for i in 0..7 {
            r.0[i] = self.0[i].plus(o.0[i]);
        }
        r
    }
    pub fn over(self, o: Dim) -> Dim {
        self.times(o.pow(Ratio::int(-1)))
    }
    pub fn pow(self, q: Ratio) -> Dim {
        let mut r = self;
        for i in 0..7 {
            r.0[i] = self.0[i].times(q);
        }
        r
    }
}

fn superscript(r: Ratio) -> String {
    if r.den != 1 {
        return format!("^({}/{})", r.num, r.den);
    }
    let digits = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    let mut s = String::new();
    if r.num < 0 {
        s.push('⁻');
    }
    for c in r.num.abs().to_string().chars() {
        s.push(digits[c.to_digit(10).unwrap_or(0) as usize]);
    }
    s
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_none() {
            return write!(f, "1");
        }
        let mut num = Vec::new();
        let mut den = Vec::new();
        for (i, e) in self.0.iter().enumerate() {
            if e.num == 0 {
                continue;
            }
            let (target, e) = if e.num > 0 {
                (&mut num, *e)
            } else {
                (&mut den, Ratio::new(-e.num, e.den))
            };
            if e == Ratio::int(1) {
                target.push(BASE[i].to_string());
            } else {
                target.push(format!("{}{}", BASE[i], superscript(e)));
            }
        }
        let n = if num.is_empty() {
            "1".to_string()
        } else {
            num.join("·")
        };
        let text = match den.len() {
            0 => n,
            1 => format!("{n}/{}", den[0]),
            _ => format!("{n}/({})", den.join("·")),
        };
        write!(f, "{text}")?;
        if let Some(name) = derived_name(self) {
            write!(f, " (= {name})")?;
        }
        Ok(())
    }
}

fn derived_name(d: &Dim) -> Option<&'static str> {
    [
        ("N", Dim::of([1, 1, -2, 0, 0, 0, 0])),
        ("N·m", Dim::of([1, 2, -2, 0, 0, 0, 0])),
        ("W", Dim::of([1, 2, -3, 0, 0, 0, 0])),
        ("Pa", Dim::of([1, -1, -2, 0, 0, 0, 0])),
    ]
    .into_iter()
    .find(|(_, x)| x == d)
    .map(|(n, _)| n)
}

/// The coherent SI unit symbols of version 1.
pub fn unit_symbol(name: &str) -> Option<Dim> {
    Some(match name {
        "kg" => Dim::base(0),
        "m" => Dim::base(1),
        "s" => Dim::base(2),
        "A" => Dim::base(3),
        "K" => Dim::base(4),
        "mol" => Dim::base(5),
        "cd" => Dim::base(6),
        "rad" => Dim::NONE,
        "N" => Dim::of([1, 1, -2, 0, 0, 0, 0]),
        "J" => Dim::of([1, 2, -2, 0, 0, 0, 0]),
        "W" => Dim::of([1, 2, -3, 0, 0, 0, 0]),
        "Pa" => Dim::of([1, -1, -2, 0, 0, 0, 0]),
        "Hz" => Dim::of([0, 0, -1, 0, 0, 0, 0]),
        _ => return None,
    })
}

const SYMBOLS: &[&str] = &[
    "kg", "m", "s", "A", "K", "mol", "cd", "rad", "N", "J", "W", "Pa", "Hz",
];

/// Non-coherent units people reach for, with the hint to give.
fn non_coherent(name: &str) -> Option<&'static str> {
    Some(match name {
        "deg" | "degree" | "degrees" => "use rad, e.g. 'theta: rad in [0.01*pi/180, ...]'",
        "km" | "cm" | "mm" | "ft" | "nmi" | "mi" => "use m and write the numbers in metres",
        "h" | "min" | "ms" | "hr" => "use s and write the numbers in seconds",
        "g" | "t" | "lb" => "use kg and write the numbers in kilograms",
        "kN" | "lbf" | "kgf" => "use N and write the numbers in newtons",
        "bar" | "atm" | "psi" | "kPa" => "use Pa",
        "rpm" => "use rad/s",
        "knot" | "knots" | "kn" | "mps" | "kph" => "use m/s",
        _ => return None,
    })
}

/// Evaluates a unit annotation; unknown symbols give E074.
pub fn eval_unit(u: &Unit, diags: &mut Vec<Diagnostic>) -> Option<Dim> {
    fn go(e: &UnitExpr, diags: &mut Vec<Diagnostic>) -> Option<Dim> {
        match e {
            UnitExpr::One => Some(Dim::NONE),
            UnitExpr::Name(id) => match unit_symbol(&id.name) {
                Some(d) => Some(d),
                None => {
                    let mut d = if let Some(hint) = non_coherent(&id.name) {
                        Diagnostic::error(
                            "E074",
                            id.span,
                            format!(
                                "'{}' is not a coherent SI unit; v1 stores values in the declared unit",
                                id.name
                            ),
                        )
                        .with_help(hint)
                    } else {
                        let mut d = Diagnostic::error(
                            "E074",
                            id.span,
                            format!("unknown unit '{}'", id.name),
                        );
                        if id.name == "mps" {
                            d.message.push_str("; did you mean 'm/s'?");
                        } else if let Some(s) =
                            suggestions(&id.name, SYMBOLS.iter().copied(), 1).first()
                        {
                            d.message.push_str(&format!("; did you mean '{s}'?"));
                        }
                        d
                    };
                    d = d.with_label("unit").with_note(
                        "units are: kg m s A K mol cd rad N J W Pa Hz, and 1 for dimensionless",
                    );
                    diags.push(d);
                    None
                }
            },
            UnitExpr::Mul(a, b) => Some(go(a, diags)?.times(go(b, diags)?)),
            UnitExpr::Div(a, b) => Some(go(a, diags)?.over(go(b, diags)?)),
            UnitExpr::Pow(a, n) => Some(go(a, diags)?.pow(Ratio::int(i64::from(*n)))),
        }
    }
    go(&u.expr, diags)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_and_algebra() {
        let n = unit_symbol("N").unwrap();
        let m = unit_symbol("m").unwrap();
        let s = unit_symbol("s").unwrap();
        assert_eq!(
            n,
            unit_symbol("kg")
                .unwrap()
                .times(m)
                .over(s.pow(Ratio::int(2)))
        );
        assert_eq!(n.to_string(), "kg·m/s² (= N)");
        assert_eq!(m.over(s).to_string(), "m/s");
        assert_eq!(m.pow(Ratio::new(1, 2)).pow(Ratio::int(2)), m);
        assert_eq!(Ratio::approx(1.0 / 6.0), Some(Ratio::new(1, 6)));
        assert_eq!(Ratio::approx(0.1234567891), None);
    }
}
