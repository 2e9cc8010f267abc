//! TSPLIB instance files (the `.tsp` format of the mTSPLib benchmarks: `NAME`, `DIMENSION`,
//! `EDGE_WEIGHT_TYPE: EUC_2D`, `NODE_COORD_SECTION` of `id x y` lines, `EOF`) and the
//! best-known min-max values of `mtsplib_minmax_summary.csv` (see shared/bench-data/README.md).

use std::path::{Path, PathBuf};

/// A Euclidean TSPLIB instance: node coordinates in file order (node 1 first).
#[derive(Debug, Clone, PartialEq)]
pub struct TspInstance {
    pub name: String,
    pub nodes: Vec<(f64, f64)>,
}

/// One best-known value: instance, number of salesmen, best upper bound (the min-max length).
#[derive(Debug, Clone, PartialEq)]
pub struct BestKnown {
    pub instance: String,
    pub salesmen: usize,
    pub value: f64,
    /// The csv's status column, e.g. "optimal (UB meets LB)".
    pub status: String,
}

#[derive(Debug, thiserror::Error)]
pub enum TsplibError {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: line {line}: {reason}")]
    Invalid {
        path: PathBuf,
        line: usize,
        reason: String,
    },
}

/// The text of an instance or of the best-known values.
fn read_text(path: &Path) -> Result<String, TsplibError> {
    std::fs::read_to_string(path).map_err(|source| TsplibError::Read {
        path: path.to_owned(),
        source,
    })
}

pub fn load(path: &Path) -> Result<TspInstance, TsplibError> {
    let text = read_text(path)?;
    parse(&text, path)
}

/// Parses `.tsp` text; `path` is only used in messages.
pub fn parse(text: &str, path: &Path) -> Result<TspInstance, TsplibError> {
    let invalid = |line: usize, reason: String| TsplibError::Invalid {
        path: path.to_owned(),
        line,
        reason,
    };
    let (mut name, mut dimension, mut nodes) = (String::new(), None, Vec::new());
    let mut in_coords = false;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        if line == "EOF" {
            break;
        }
        if in_coords {
            let parts: Vec<&str> = line.split_whitespace().collect();
            let [id, x, y] = parts[..] else {
                return Err(invalid(i + 1, format!("expected `id x y`, got {line:?}")));
            };
            let num = |s: &str| s.parse::<f64>().ok().filter(|v| v.is_finite());
            match (id.parse::<usize>(), num(x), num(y)) {
                (Ok(id), Some(x), Some(y)) if id == nodes.len() + 1 => nodes.push((x, y)),
                (Ok(id), Some(_), Some(_)) => {
                    return Err(invalid(
                        i + 1,
                        format!("node {id} out of order (expected {})", nodes.len() + 1),
                    ))
                }
                _ => return Err(invalid(i + 1, format!("not a node line: {line:?}"))),
            }
            continue;
        }
        if line.starts_with("NODE_COORD_SECTION") {
            in_coords = true;
            continue;
        }
        let Some((key, value)) = line.split_once(':') else {
            return Err(invalid(
                i + 1,
                format!("expected `KEY: value`, got {line:?}"),
            ));
        };
        let value = value.trim();
        match key.trim() {
            "NAME" => name = value.to_owned(),
            "DIMENSION" => {
                dimension =
                    Some(value.parse::<usize>().map_err(|_| {
                        invalid(i + 1, format!("DIMENSION {value:?} is not a count"))
                    })?)
            }
            "EDGE_WEIGHT_TYPE" if value != "EUC_2D" => {
                return Err(invalid(
                    i + 1,
                    format!("only EUC_2D is supported, got {value}"),
                ))
            }
            _ => {}
        }
    }
    match dimension {
        Some(d) if d == nodes.len() && d >= 2 => Ok(TspInstance { name, nodes }),
        Some(d) => Err(invalid(
            0,
            format!("DIMENSION {d} but {} node lines", nodes.len()),
        )),
        None => Err(invalid(0, "no DIMENSION".into())),
    }
}

/// Reads `mtsplib_minmax_summary.csv` (columns named in its header; `instance`, `m`,
/// `best_upper_bound` and `status` are used).
pub fn load_best_known(path: &Path) -> Result<Vec<BestKnown>, TsplibError> {
    let text = read_text(path)?;
    parse_best_known(&text, path)
}

pub fn parse_best_known(text: &str, path: &Path) -> Result<Vec<BestKnown>, TsplibError> {
    let invalid = |line: usize, reason: String| TsplibError::Invalid {
        path: path.to_owned(),
        line,
        reason,
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h.trim() == name)
            .ok_or_else(|| invalid(1, format!("no column `{name}`")))
    };
    let (ci, cm, cv, cs) = (
        col("instance")?,
        col("m")?,
        col("best_upper_bound")?,
        col("status")?,
    );
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let get = |c: usize| f.get(c).map(|s| s.trim()).unwrap_or_default();
        let (Ok(m), Ok(value)) = (get(cm).parse::<usize>(), get(cv).parse::<f64>()) else {
            return Err(invalid(
                i + 2,
                format!("bad m or best_upper_bound in {line:?}"),
            ));
        };
        out.push(BestKnown {
            instance: get(ci).to_owned(),
            salesmen: m,
            value,
            status: get(cs).to_owned(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_coordinates_and_rejects_what_it_cannot_use() {
        let text = "NAME : tiny\nTYPE : TSP\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n1 0 0\n2 3 4\n3 6.5 0\nEOF\n";
        let t = parse(text, Path::new("tiny.tsp")).unwrap();
        assert_eq!(t.name, "tiny");
        assert_eq!(t.nodes, vec![(0.0, 0.0), (3.0, 4.0), (6.5, 0.0)]);
        let e = parse(
            &text.replace("DIMENSION : 3", "DIMENSION : 4"),
            Path::new("t.tsp"),
        );
        assert!(e.unwrap_err().to_string().contains("DIMENSION 4 but 3"));
        let e = parse(&text.replace("EUC_2D", "GEO"), Path::new("t.tsp"));
        assert!(e.unwrap_err().to_string().contains("only EUC_2D"));
        let e = parse(&text.replace("2 3 4", "2 3 x"), Path::new("t.tsp"));
        assert!(e.unwrap_err().to_string().contains("line 7"));
    }

    #[test]
    fn reads_the_best_known_table() {
        let csv = "instance,m,lb,best_upper_bound,status\neil51,2,222.73,222.73,optimal (UB meets LB)\neil51,3,150.70,159.572,open\n";
        let b = parse_best_known(csv, Path::new("s.csv")).unwrap();
        assert_eq!(b.len(), 2);
        assert_eq!(
            (b[1].instance.as_str(), b[1].salesmen, b[1].value),
            ("eil51", 3, 159.572)
        );
        assert!(parse_best_known("instance,m\n", Path::new("s.csv")).is_err());
    }
}
