//! Structured mutation of TOML settings files (scenes, materials) for the
//! fuzz targets of `pnm-producer` and `dem-consumer` (needs the `toml`
//! crate, which `protocol` does not have; included with `#[path]` next to
//! `fuzz.rs`). A case is either a byte-level mutation of a shipped file's
//! text ([`super::fuzz::mutate`] with TOML tokens) or 1–3 key/value edits
//! of its table (a value replaced by an extreme or ill-typed one, scaled by
//! a power of ten, an array lengthened or shortened, a key deleted, an
//! unknown key added, a table replaced by a scalar), sometimes both.
#![allow(dead_code)]

use super::fuzz::{self, Rng};

/// TOML tokens worth inserting into the text.
pub const TOML_TOKENS: &[&[u8]] = &[
    b"=",
    b"[",
    b"]",
    b"[[",
    b"]]",
    b"{",
    b"}",
    b",",
    b".",
    b"\"",
    b"'''",
    b"\n",
    b"#",
    b"nan",
    b"inf",
    b"-inf",
    b"1e308",
    b"1e-320",
    b"-1",
    b"0",
    b"18446744073709551616",
    b"true",
    b"1979-05-27T07:32:00Z",
    b"0x7fffffffffffffff",
    b"[a.b]",
    b"x = 1\n",
];

/// A random value: extreme, zero, negative, non-finite or of another type.
pub fn value(rng: &mut Rng) -> toml::Value {
    use toml::Value as V;
    match rng.below(7) {
        0 => V::Integer(*rng.pick(&[
            0,
            1,
            -1,
            2,
            3,
            7,
            4096,
            4097,
            1 << 31,
            (1 << 32) + 1,
            i64::MAX,
            i64::MIN,
        ])),
        1 | 2 => V::Float(*rng.pick(&[
            0.0,
            -0.0,
            0.5,
            1.0,
            2.0,
            -1.0,
            1e-300,
            5e-324,
            1e-30,
            1e-9,
            2.5e-7,
            1e30,
            1e300,
            f64::MAX,
            -f64::MAX,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ])),
        3 => V::String(
            rng.pick(&[
                "", "x", "auto", "frame", "dynamic", "static", "viscous", "immobile", "contact",
                "parallel", "local", "cg", "4MiB", "1e-3", "ü\u{0}",
            ])
            .to_string(),
        ),
        4 => V::Boolean(rng.one_in(2)),
        5 => {
            let n = rng.below(6);
            V::Array((0..n).map(|_| scalar(rng)).collect())
        }
        _ => V::Table(toml::Table::new()),
    }
}

fn scalar(rng: &mut Rng) -> toml::Value {
    loop {
        let v = value(rng);
        if !matches!(v, toml::Value::Array(_) | toml::Value::Table(_)) {
            return v;
        }
    }
}

/// Dotted paths of every leaf (non-table value) of `table`.
pub fn leaves(table: &toml::Table) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    walk(table, &mut Vec::new(), &mut out);
    out
}

fn walk(table: &toml::Table, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    for (k, v) in table {
        prefix.push(k.clone());
        match v {
            toml::Value::Table(t) => {
                out.push(prefix.clone());
                walk(t, prefix, out);
            }
            _ => out.push(prefix.clone()),
        }
        prefix.pop();
    }
}

fn get_mut<'a>(table: &'a mut toml::Table, path: &[String]) -> Option<&'a mut toml::Value> {
    let (last, parents) = path.split_last()?;
    let mut t = table;
    for p in parents {
        t = t.get_mut(p)?.as_table_mut()?;
    }
    t.get_mut(last)
}

fn remove(table: &mut toml::Table, path: &[String]) {
    let Some((last, parents)) = path.split_last() else {
        return;
    };
    let mut t = table;
    for p in parents {
        match t.get_mut(p).and_then(toml::Value::as_table_mut) {
            Some(next) => t = next,
            None => return,
        }
    }
    t.remove(last);
}

/// One key/value edit of `table`; `keys` are the dotted keys of all seeds
/// (a key of one file is tried in another, or at another depth).
pub fn edit(rng: &mut Rng, table: &mut toml::Table, keys: &[Vec<String>]) {
    let paths = leaves(table);
    if paths.is_empty() || rng.one_in(8) {
        let key = if keys.is_empty() || rng.one_in(3) {
            vec![format!("unknown_{}", rng.below(4))]
        } else {
            rng.pick(keys).clone()
        };
        insert(table, &key, value(rng));
        return;
    }
    let path = rng.pick(&paths).clone();
    match rng.below(6) {
        0 => remove(table, &path),
        1 => {
            // Scale a number by a power of ten (and sometimes negate it).
            if let Some(v) = get_mut(table, &path) {
                let k = rng.below(80) as i32 - 40;
                let sign = if rng.one_in(4) { -1.0 } else { 1.0 };
                let scaled = match &*v {
                    toml::Value::Float(x) => toml::Value::Float(*x * 10f64.powi(k) * sign),
                    toml::Value::Integer(x) => {
                        let scale = 10i64.saturating_pow(k.unsigned_abs() % 19);
                        toml::Value::Integer(x.saturating_mul(scale).saturating_mul(sign as i64))
                    }
                    other => other.clone(),
                };
                *v = scaled;
            }
        }
        2 => {
            // Lengthen or shorten an array, or wrap a scalar in one.
            if let Some(v) = get_mut(table, &path) {
                match v {
                    toml::Value::Array(a) if !a.is_empty() && rng.one_in(2) => {
                        a.pop();
                    }
                    toml::Value::Array(a) => a.push(scalar(rng)),
                    other => *other = toml::Value::Array(vec![other.clone()]),
                }
            }
        }
        _ => {
            if let Some(v) = get_mut(table, &path) {
                *v = value(rng);
            }
        }
    }
}

fn insert(table: &mut toml::Table, path: &[String], v: toml::Value) {
    let Some((last, parents)) = path.split_last() else {
        return;
    };
    let mut t = table;
    for p in parents {
        let entry = t
            .entry(p.clone())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        match entry {
            toml::Value::Table(next) => t = next,
            _ => return,
        }
    }
    t.insert(last.clone(), v);
}

/// A mutated settings text: from one of `seeds` (texts of real files),
/// by key/value edits, byte mutations, or both.
pub fn mutate_text(rng: &mut Rng, seeds: &[Vec<u8>], keys: &[Vec<String>]) -> Vec<u8> {
    let structured = !rng.one_in(3);
    let mut text = rng.pick(seeds).clone();
    if structured
        && let Ok(s) = std::str::from_utf8(&text)
        && let Ok(mut table) = s.parse::<toml::Table>()
    {
        for _ in 0..1 + rng.below(3) {
            edit(rng, &mut table, keys);
        }
        if let Ok(out) = toml::to_string(&table) {
            text = out.into_bytes();
        }
    }
    if !structured || rng.one_in(4) {
        text = fuzz::mutate(rng, &[text], TOML_TOKENS);
    }
    text
}

/// Every dotted key of every seed that parses.
pub fn all_keys(seeds: &[Vec<u8>]) -> Vec<Vec<String>> {
    let mut keys: Vec<Vec<String>> = seeds
        .iter()
        .filter_map(|s| std::str::from_utf8(s).ok()?.parse::<toml::Table>().ok())
        .flat_map(|t| leaves(&t))
        .collect();
    keys.sort();
    keys.dedup();
    keys
}
