//! The limits every request body obeys, in one place, so that a field means the same on
//! every route: names, descriptions and tags are bounded, and no stored number may pass
//! the range the f32 shaders compute in.

use serde::Serialize;

use crate::error::AppError;

/// Longest name, in bytes.
pub const MAX_NAME_BYTES: usize = 200;
/// Longest description, in bytes.
pub const MAX_DESCRIPTION_BYTES: usize = 4096;
/// Longest version note, in bytes.
pub const MAX_NOTE_BYTES: usize = 1000;
/// Most tags on one item.
pub const MAX_TAGS: usize = 32;
/// Longest tag, in bytes.
pub const MAX_TAG_BYTES: usize = 64;
/// The largest magnitude a stored number may have: shaders compute in f32 (up to
/// 3.4e38) and multiply coefficients by powers and by each other.
pub const MAX_NUMBER: f64 = 1e30;

/// `field` (e.g. `name`) must be 1 to [`MAX_NAME_BYTES`] bytes, not only blanks.
pub fn check_name(field: &str, name: &str) -> Result<(), AppError> {
    if name.trim().is_empty() || name.len() > MAX_NAME_BYTES {
        return Err(AppError::BadRequest(format!(
            "{field} must be 1 to {MAX_NAME_BYTES} bytes and not blank (got {} bytes)",
            name.len()
        )));
    }
    Ok(())
}

/// At most [`MAX_DESCRIPTION_BYTES`] bytes.
pub fn check_description(description: &str) -> Result<(), AppError> {
    if description.len() > MAX_DESCRIPTION_BYTES {
        return Err(AppError::BadRequest(format!(
            "description is {} bytes; at most {MAX_DESCRIPTION_BYTES}",
            description.len()
        )));
    }
    Ok(())
}

/// A version note: at most [`MAX_NOTE_BYTES`] bytes, and no control characters but
/// newlines (it is shown in version lists).
pub fn check_note(note: &str) -> Result<(), AppError> {
    if note.len() > MAX_NOTE_BYTES {
        return Err(AppError::BadRequest(format!(
            "note is {} bytes; at most {MAX_NOTE_BYTES}",
            note.len()
        )));
    }
    if let Some((at, c)) = note
        .char_indices()
        .find(|(_, c)| c.is_control() && *c != '\n')
    {
        return Err(AppError::BadRequest(format!(
            "note has the control character {c:?} at byte {at}"
        )));
    }
    Ok(())
}

/// At most [`MAX_TAGS`] tags, each 1 to [`MAX_TAG_BYTES`] bytes and not blank.
pub fn check_tags(tags: &[String]) -> Result<(), AppError> {
    if tags.len() > MAX_TAGS {
        return Err(AppError::BadRequest(format!(
            "{} tags; at most {MAX_TAGS}",
            tags.len()
        )));
    }
    if let Some((i, bad)) = tags
        .iter()
        .enumerate()
        .find(|(_, t)| t.trim().is_empty() || t.len() > MAX_TAG_BYTES)
    {
        return Err(AppError::BadRequest(format!(
            "tags[{i}] = {bad:?} must be 1 to {MAX_TAG_BYTES} bytes and not blank"
        )));
    }
    Ok(())
}

/// Every number of `value` within ±[`MAX_NUMBER`]; the first one beyond is named by its
/// JSON path inside `what` (`document.channels[0].r_curve.numerator[2]`).
pub fn check_numbers(what: &str, value: &impl Serialize) -> Result<(), String> {
    let json = serde_json::to_value(value).map_err(|e| format!("{what}: {e}"))?;
    match number_beyond(&json, MAX_NUMBER, what) {
        Some((path, x)) => Err(format!(
            "{path} = {x:e} is beyond ±{MAX_NUMBER:e}, the range shaders can compute in"
        )),
        None => Ok(()),
    }
}

/// The first number in `value` (depth first) whose magnitude passes `limit`, with its
/// path. (serde writes NaN and ∞ as `null`, which the types' own parsing refuses.)
fn number_beyond(value: &serde_json::Value, limit: f64, path: &str) -> Option<(String, f64)> {
    match value {
        serde_json::Value::Number(n) => n
            .as_f64()
            .filter(|x| x.abs() > limit)
            .map(|x| (path.to_string(), x)),
        serde_json::Value::Array(items) => items
            .iter()
            .enumerate()
            .find_map(|(i, v)| number_beyond(v, limit, &format!("{path}[{i}]"))),
        serde_json::Value::Object(fields) => fields
            .iter()
            .find_map(|(k, v)| number_beyond(v, limit, &format!("{path}.{k}"))),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_number_beyond_the_range_is_named_by_its_path() {
        let v = serde_json::json!({"a": [1.0, {"b": 2e31}], "c": 1e300});
        let e = check_numbers("doc", &v).unwrap_err();
        assert!(e.starts_with("doc.a[1].b = 2e31"), "{e}");
        assert!(check_numbers("doc", &serde_json::json!({"a": [1e29, -1e30]})).is_ok());
    }

    #[test]
    fn tags_and_names_are_bounded() {
        assert!(check_tags(&["a".into(), " ".into()]).is_err());
        assert!(check_tags(&vec!["t".to_string(); MAX_TAGS + 1]).is_err());
        assert!(check_tags(&vec!["t".to_string(); MAX_TAGS]).is_ok());
        assert!(check_name("name", &"x".repeat(MAX_NAME_BYTES + 1)).is_err());
        assert!(check_name("name", "").is_err());
        assert!(check_name("name", "paint").is_ok());
    }
}
