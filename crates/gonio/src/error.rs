//! One error type for the whole library; every variant names what it is about.

use std::fmt;

#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// A model type that is not registered.
    UnknownModel { name: String, suggestions: Vec<String> },
    /// A parameter name the model does not declare.
    UnknownParameter { model: String, name: String, suggestions: Vec<String> },
    /// A parameter of the wrong kind (a string where a number was expected...).
    ParameterType { model: String, name: String, expected: String, got: String },
    /// A parameter value that is out of range or inconsistent.
    ParameterValue { model: String, name: String, reason: String },
    /// A file that cannot be read or has the wrong contents.
    File { path: String, reason: String },
    /// Anything else, described in full.
    Invalid(String),
    /// Stopped on request (a render's cancel flag was set).
    Cancelled,
}

pub type Result<T> = std::result::Result<T, Error>;

fn suggest(s: &[String]) -> String {
    if s.is_empty() {
        String::new()
    } else {
        format!(" (did you mean {}?)", s.iter().map(|x| format!("'{x}'")).collect::<Vec<_>>().join(" or "))
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::UnknownModel { name, suggestions } => {
                write!(f, "unknown BSDF type '{name}'{}", suggest(suggestions))
            }
            Error::UnknownParameter { model, name, suggestions } => {
                write!(f, "{model}: unknown parameter '{name}'{}", suggest(suggestions))
            }
            Error::ParameterType { model, name, expected, got } => {
                write!(f, "{model}: parameter '{name}' must be {expected}, got {got}")
            }
            Error::ParameterValue { model, name, reason } => write!(f, "{model}: parameter '{name}': {reason}"),
            Error::File { path, reason } => write!(f, "{path}: {reason}"),
            Error::Invalid(s) => write!(f, "{s}"),
            Error::Cancelled => write!(f, "cancelled"),
        }
    }
}

impl std::error::Error for Error {}

impl Error {
    pub fn value(model: &str, name: &str, reason: impl Into<String>) -> Error {
        Error::ParameterValue { model: model.into(), name: name.into(), reason: reason.into() }
    }
    pub fn file(path: impl AsRef<std::path::Path>, reason: impl Into<String>) -> Error {
        Error::File { path: path.as_ref().display().to_string(), reason: reason.into() }
    }
}

/// " (did you mean 'a' or 'b'?)" for the candidates closest to `name`
/// ([`closest_names`]), or "" when none is close: the hint of every error here.
pub fn did_you_mean<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    suggest(&closest_names(name, candidates))
}

/// Names within edit distance 2 (or sharing a prefix), closest first.
pub fn closest_names<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let key = name.to_ascii_lowercase();
    let mut scored: Vec<(usize, &str)> = candidates
        .into_iter()
        .map(|c| (levenshtein(&key, &c.to_ascii_lowercase()), c))
        .filter(|(d, c)| *d <= 2.max(key.len() / 4) || (key.len() >= 3 && c.to_ascii_lowercase().starts_with(&key)))
        .collect();
    scored.sort();
    scored.into_iter().take(3).map(|(_, c)| c.to_string()).collect()
}

fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + (ca != *cb) as usize).min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}
