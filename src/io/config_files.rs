//! Every file a configuration reads, read here and nowhere else: the scenario or fleet file
//! itself and the files it names, relative to it (`[[nfz]] geojson`, `[import] qgc_plan` or
//! `--qgc-plan`, `[bridge] signing_key_file`). A file that cannot be read is a
//! [`ScenarioError::Read`] naming it; the parsers of the files it names (`io::geojson`,
//! `io::qgc`, `SigningKey`) take text.

use std::path::{Path, PathBuf};

use super::geojson::{self, GeoZone};
use super::qgc::{self, QgcPlan};
use super::scenario_file::ScenarioError;
use crate::mavlink::signing::SigningKey;

/// A path written in a configuration file, relative to that file's directory.
pub(crate) fn relative_to(config: &Path, file: &str) -> PathBuf {
    let f = Path::new(file);
    if f.is_absolute() {
        return f.to_owned();
    }
    config
        .parent()
        .map_or_else(|| f.to_owned(), |dir| dir.join(f))
}

/// The text of a configuration file or of a file it names.
pub(crate) fn read_text(path: &Path) -> Result<String, ScenarioError> {
    std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
        path: path.to_owned(),
        source,
    })
}

/// The zones of a GeoJSON file; the reason names the file.
pub(crate) fn geojson_zones(path: &Path) -> Result<Vec<GeoZone>, String> {
    let text = read_text(path).map_err(|e| e.to_string())?;
    geojson::parse_zones(&text, path).map_err(|e| e.to_string())
}

/// A QGroundControl plan; the reason names the file.
pub(crate) fn qgc_plan(path: &Path) -> Result<QgcPlan, String> {
    let text = read_text(path).map_err(|e| e.to_string())?;
    qgc::parse(&text, path).map_err(|e| e.to_string())
}

/// The key of a `signing_key_file`; the reason names the entry and the file.
pub(crate) fn signing_key(path: &Path) -> Result<SigningKey, String> {
    let named = |e: &dyn std::fmt::Display| format!("signing_key_file {}: {e}", path.display());
    let text = read_text(path).map_err(|e| match e {
        ScenarioError::Read { source, .. } => named(&source),
        other => named(&other),
    })?;
    SigningKey::parse(&text).map_err(|e| named(&e))
}
