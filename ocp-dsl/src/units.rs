//! Dimensions as rational exponents over the seven SI base dimensions
//! (section 1.11), and the factors that convert other units (`deg`, `km`,
//! `ft`, `lbf`, ...) to SI.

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

impl Dim {
    /// The dimension written in SI base units, as a unit annotation would
    /// be (`m/s`, `kg·m²/s²`), without the derived name `Display` adds.
    pub fn si_text(&self) -> String {
        let t = self.to_string();
        match t.find(" (= ") {
            Some(i) => t[..i].to_string(),
            None => t,
        }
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
    "kg", "m", "s", "A", "K", "mol", "cd", "rad", "N", "J", "W", "Pa", "Hz", "deg", "km", "cm",
    "mm", "ft", "mi", "nmi", "ms", "min", "h", "g", "t", "lb", "slug", "kN", "MN", "kgf", "lbf",
    "kJ", "MJ", "kW", "MW", "kPa", "MPa", "bar", "atm", "psi", "rpm", "kn",
];

/// Units converted to SI, with the SI value of one of them (exact where
/// the unit is defined exactly: the international foot and pound, the
/// standard gravity of the kilogram-force and the pound-force).
pub fn scaled_symbol(name: &str) -> Option<(Dim, f64)> {
    let si = |n: &str| unit_symbol(n).unwrap_or(Dim::NONE);
    let (m, s, kg, n) = (si("m"), si("s"), si("kg"), si("N"));
    let lb = 0.453_592_37;
    let g0 = 9.806_65;
    Some(match name {
        "deg" => (Dim::NONE, std::f64::consts::PI / 180.0),
        "km" => (m, 1e3),
        "cm" => (m, 1e-2),
        "mm" => (m, 1e-3),
        "ft" => (m, 0.3048),
        "mi" => (m, 1609.344),
        "nmi" => (m, 1852.0),
        "ms" => (s, 1e-3),
        "min" => (s, 60.0),
        "h" => (s, 3600.0),
        "g" => (kg, 1e-3),
        "t" => (kg, 1e3),
        "lb" => (kg, lb),
        "slug" => (kg, lb * g0 / 0.3048),
        "kN" => (n, 1e3),
        "MN" => (n, 1e6),
        "kgf" => (n, g0),
        "lbf" => (n, lb * g0),
        "kJ" => (si("J"), 1e3),
        "MJ" => (si("J"), 1e6),
        "kW" => (si("W"), 1e3),
        "MW" => (si("W"), 1e6),
        "kPa" => (si("Pa"), 1e3),
        "MPa" => (si("Pa"), 1e6),
        "bar" => (si("Pa"), 1e5),
        "atm" => (si("Pa"), 101_325.0),
        "psi" => (si("Pa"), lb * g0 / (0.0254 * 0.0254)),
        "rpm" => (si("Hz"), 2.0 * std::f64::consts::PI / 60.0),
        "kn" => (m.over(s), 1852.0 / 3600.0),
        _ => return None,
    })
}

/// Units that are neither SI nor converted, with the hint to give.
fn not_converted(name: &str) -> Option<&'static str> {
    Some(match name {
        "degree" | "degrees" => "write deg",
        "hr" => "write h",
        "knot" | "knots" => "write kn",
        "mps" => "write m/s",
        "kph" => "write km/h",
        _ => return None,
    })
}

/// Evaluates a unit annotation to its dimension and the SI value of one of
/// it (1 for coherent SI units); unknown symbols give E074.
pub fn eval_unit_scaled(u: &Unit, diags: &mut Vec<Diagnostic>) -> Option<(Dim, f64)> {
    // no physical unit needs more; a larger power would only overflow the
    // exponents' arithmetic when nested
    const MAX_POWER: u32 = 64;
    fn go(e: &UnitExpr, diags: &mut Vec<Diagnostic>, span: crate::Span) -> Option<(Dim, f64)> {
        match e {
            UnitExpr::One => Some((Dim::NONE, 1.0)),
            UnitExpr::Name(id) => {
                if let Some(d) = unit_symbol(&id.name) {
                    return Some((d, 1.0));
                }
                if let Some(x) = scaled_symbol(&id.name) {
                    return Some(x);
                }
                let mut d =
                    Diagnostic::error("E074", id.span, format!("unknown unit '{}'", id.name));
                if let Some(hint) = not_converted(&id.name) {
                    d.message.push_str(&format!("; {hint}"));
                } else if let Some(s) = suggestions(&id.name, SYMBOLS.iter().copied(), 1).first() {
                    d.message.push_str(&format!("; did you mean '{s}'?"));
                }
                d = d.with_label("unit").with_note(
                    "units are the SI kg m s A K mol cd rad N J W Pa Hz, 1 for dimensionless, and deg km cm mm ft mi nmi ms min h g t lb slug kN MN kgf lbf kJ MJ kW MW kPa MPa bar atm psi rpm kn, converted to SI",
                );
                diags.push(d);
                None
            }
            UnitExpr::Mul(a, b) => {
                let ((da, fa), (db, fb)) = (go(a, diags, span)?, go(b, diags, span)?);
                Some((da.times(db), fa * fb))
            }
            UnitExpr::Div(a, b) => {
                let ((da, fa), (db, fb)) = (go(a, diags, span)?, go(b, diags, span)?);
                Some((da.over(db), fa / fb))
            }
            UnitExpr::Pow(_, n) if n.unsigned_abs() > MAX_POWER => {
                let msg = format!("a unit's power is at most {MAX_POWER}");
                diags.push(Diagnostic::error("E074", span, msg).with_label("unit"));
                None
            }
            UnitExpr::Pow(a, n) => {
                let (d, f) = go(a, diags, span)?;
                Some((d.pow(Ratio::int(i64::from(*n))), f.powi(*n)))
            }
        }
    }
    go(&u.expr, diags, u.span)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_power_beyond_any_unit_is_an_error_even_at_the_integers_end() {
        let name = crate::ast::Ident {
            name: "m".into(),
            span: crate::Span::default(),
        };
        for n in [i32::MIN, -65, 65, i32::MAX] {
            let u = Unit {
                expr: UnitExpr::Pow(Box::new(UnitExpr::Name(name.clone())), n),
                span: crate::Span::default(),
            };
            let mut diags = Vec::new();
            assert!(eval_unit_scaled(&u, &mut diags).is_none(), "{n}");
            assert_eq!(diags[0].code, "E074", "{n}");
        }
        let u = Unit {
            expr: UnitExpr::Pow(Box::new(UnitExpr::Name(name)), -64),
            span: crate::Span::default(),
        };
        assert!(eval_unit_scaled(&u, &mut Vec::new()).is_some());
    }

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
