//! Range checks of configuration values, shared by every section's `validate` (kept apart from `config`,
//! which composes the sections, so that no module and the config import each other).

use crate::error::{Error, Result};

/// Checks `lo <= value <= hi` and finiteness; the error names the dotted key.
pub fn check_range(key: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if !value.is_finite() {
        return Err(Error::config(key, format!("must be a finite number, got {value}")));
    }
    if value < lo || value > hi {
        return Err(Error::config(key, format!("{value} is out of range [{lo}, {hi}]")));
    }
    Ok(())
}

/// Checks that an integer-valued key lies in `[lo, hi]`.
pub fn check_count(key: &str, value: usize, lo: usize, hi: usize) -> Result<()> {
    if value < lo || value > hi {
        return Err(Error::config(key, format!("{value} is out of range [{lo}, {hi}]")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_counts_name_the_key() {
        assert!(check_range("a.b_m", 1.0, 0.0, 2.0).is_ok());
        let e = check_range("a.b_m", 3.0, 0.0, 2.0).unwrap_err().to_string();
        assert!(e.contains("a.b_m") && e.contains("out of range"), "{e}");
        assert!(check_range("a.b_m", f64::NAN, 0.0, 2.0).unwrap_err().to_string().contains("finite"));
        assert!(check_count("a.n_count", 2, 1, 3).is_ok());
        assert!(check_count("a.n_count", 0, 1, 3).unwrap_err().to_string().contains("a.n_count"));
    }
}
