//! Shared by the numeric-key tests (problem, calibration and subject files;
//! the CLI crate's `subject_numeric_keys.rs` includes this file by path):
//! every numeric leaf of a TOML document, and setting one leaf by its path,
//! so the keys tested come from complete files rather than a list kept by
//! hand.

use toml::Value;

/// Every integer or float leaf of `v` as (path from the root, its key);
/// array elements are named by their index, keeping the array's key.
pub fn numeric_leaves(
    v: &Value,
    path: &mut Vec<String>,
    key: &str,
    out: &mut Vec<(Vec<String>, String)>,
) {
    match v {
        Value::Integer(_) | Value::Float(_) => out.push((path.clone(), key.to_string())),
        Value::Table(t) => {
            for (k, x) in t {
                path.push(k.clone());
                numeric_leaves(x, path, k, out);
                path.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(i.to_string());
                numeric_leaves(x, path, key, out);
                path.pop();
            }
        }
        _ => {}
    }
}

/// Replace the leaf at `path` (as `numeric_leaves` names it) by `to`.
pub fn set(v: &mut Value, path: &[String], to: Value) {
    let mut at = v;
    for p in path {
        at = match at {
            Value::Table(t) => t.get_mut(p).unwrap(),
            Value::Array(a) => &mut a[p.parse::<usize>().unwrap()],
            _ => unreachable!(),
        };
    }
    *at = to;
}
