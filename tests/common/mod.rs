//! Helpers shared by the integration tests.

/// `defaults` (flag, value pairs and words) with `extra` appended, a flag given in `extra`
/// replacing its default.
pub fn with_overrides<'a>(mut defaults: Vec<&'a str>, extra: &[&'a str]) -> Vec<&'a str> {
    for flag in extra.iter().filter(|a| a.starts_with("--")) {
        if let Some(i) = defaults.iter().position(|a| a == flag) {
            defaults.drain(i..i + 2);
        }
    }
    defaults.extend_from_slice(extra);
    defaults
}
