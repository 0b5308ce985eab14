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

/// What a character would hide or fake in a listing, if it is one a name or a tag may
/// not hold: control characters (NUL, BEL, newline, …), the bidirectional marks and
/// overrides that reorder what follows (U+202E shows `txt.exe` as `exe.txt`), and
/// invisible characters. A zero-width joiner or non-joiner is kept between two visible
/// characters (emoji sequences, Persian and Indic words need them) and refused alone.
fn spoofing(text: &str) -> Option<(usize, char, &'static str)> {
    let chars: Vec<(usize, char)> = text.char_indices().collect();
    let visible = |c: char| !c.is_whitespace() && !c.is_control();
    chars.iter().enumerate().find_map(|(k, &(at, c))| {
        let why = match c {
            c if c.is_control() => "a control character",
            '\u{061C}'
            | '\u{200E}'
            | '\u{200F}'
            | '\u{202A}'..='\u{202E}'
            | '\u{2066}'..='\u{2069}' => "a bidirectional mark or override",
            '\u{00AD}'
            | '\u{034F}'
            | '\u{115F}'
            | '\u{1160}'
            | '\u{17B4}'
            | '\u{17B5}'
            | '\u{180B}'..='\u{180F}'
            | '\u{200B}'
            | '\u{2060}'..='\u{2064}'
            | '\u{206A}'..='\u{206F}'
            | '\u{3164}'
            | '\u{FEFF}'
            | '\u{FFA0}'
            | '\u{FFF9}'..='\u{FFFB}' => "an invisible character",
            '\u{200C}' | '\u{200D}' => {
                let before = k.checked_sub(1).and_then(|j| chars.get(j)).map(|p| p.1);
                let after = chars.get(k + 1).map(|p| p.1);
                if before.is_some_and(visible) && after.is_some_and(visible) {
                    return None;
                }
                "a zero-width joiner with no visible character on each side"
            }
            _ => return None,
        };
        Some((at, c, why))
    })
}

/// `field` (e.g. `name`) must be 1 to [`MAX_NAME_BYTES`] bytes, not only blanks, with no
/// character that hides or fakes text ([`spoofing`]).
pub fn check_name(field: &str, name: &str) -> Result<(), AppError> {
    if name.trim().is_empty() || name.len() > MAX_NAME_BYTES {
        return Err(AppError::BadRequest(format!(
            "{field} must be 1 to {MAX_NAME_BYTES} bytes and not blank (got {} bytes)",
            name.len()
        )));
    }
    check_visible(field, name)
}

/// No character of `text` hides or fakes text ([`spoofing`]).
fn check_visible(field: &str, text: &str) -> Result<(), AppError> {
    match spoofing(text) {
        Some((at, c, why)) => Err(AppError::BadRequest(format!(
            "{field} has {why} ({:?}, U+{:04X}) at byte {at}; names and tags hold visible text only",
            c, c as u32
        ))),
        None => Ok(()),
    }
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
    for (i, tag) in tags.iter().enumerate() {
        check_visible(&format!("tags[{i}]"), tag)?;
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

    #[test]
    fn names_and_tags_hold_visible_text_only() {
        for bad in [
            "a\0b",
            "bell\u{7}",
            "two\nlines",
            "gpj.\u{202E}exe",
            "\u{2067}x",
            "zero\u{200B}width",
            "\u{FEFF}bom",
            "lone\u{200D}",
            "\u{200C}x",
            "a \u{200D} b",
        ] {
            let e = check_name("name", bad).expect_err(bad);
            assert!(e.to_string().contains("U+"), "{bad:?}: {e}");
            assert!(check_tags(&["ok".into(), bad.into()]).is_err(), "{bad:?}");
        }
        // Joiners inside words and emoji sequences, and ordinary Unicode, are text.
        for good in [
            "👩\u{200D}🔬 lab",
            "می\u{200C}خواهم",
            "Béton brut",
            "金属 paint",
            "tab-free",
        ] {
            assert!(check_name("name", good).is_ok(), "{good:?}");
            assert!(check_tags(&[good.into()]).is_ok(), "{good:?}");
        }
    }
}
