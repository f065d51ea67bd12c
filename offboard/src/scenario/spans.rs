//! Where each key of a scenario's text is, so an error names its line.

use std::ops::Range;

/// Every key of the document with the span of its key and of its value, dotted.
fn spans(text: &str) -> Vec<(String, Range<usize>, Range<usize>)> {
    fn walk(
        prefix: &str,
        table: &dyn toml_edit::TableLike,
        out: &mut Vec<(String, Range<usize>, Range<usize>)>,
    ) {
        for (k, item) in table.iter() {
            // An empty key (`'' = 1`) is legal TOML: name it so a person can see it.
            let name = if k.is_empty() { "\"\"" } else { k };
            let dotted = if prefix.is_empty() {
                name.to_string()
            } else {
                format!("{prefix}.{name}")
            };
            let key_span = table
                .get_key_value(k)
                .and_then(|(key, _)| key.span())
                .unwrap_or(0..0);
            let value_span = item.span().unwrap_or(0..0);
            out.push((dotted.clone(), key_span, value_span));
            if let Some(t) = item.as_table_like() {
                walk(&dotted, t, out);
            }
        }
    }
    let mut out = Vec::new();
    if let Ok(doc) = text.parse::<toml_edit::ImDocument<String>>() {
        walk("", doc.as_table(), &mut out);
    }
    out
}

/// The span of a dotted key in the text (its value, else the key).
pub(super) fn locate(text: &str, key: &str) -> Option<Range<usize>> {
    spans(text)
        .into_iter()
        .find(|(k, _, _)| k == key)
        .map(|(_, ks, vs)| if vs.is_empty() { ks } else { vs })
        .filter(|s| !s.is_empty())
}

/// The deepest key whose key or value covers byte `at`.
pub(super) fn key_at(text: &str, at: usize) -> Option<String> {
    spans(text)
        .into_iter()
        .filter(|(_, ks, vs)| ks.contains(&at) || vs.contains(&at) || ks.start == at)
        .max_by_key(|(k, _, _)| k.matches('.').count())
        .map(|(k, _, _)| k)
}
