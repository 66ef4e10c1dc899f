//! Output files: atomic writes, CSV tables and JSON summaries that pandas and any JSON
//! reader open directly.

use std::io::Write;
use std::path::{Path, PathBuf};

/// An output file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {source}", path.display())]
pub struct WriteError {
    /// The file.
    pub path: PathBuf,
    /// The cause (a full disk, a missing permission, ...).
    #[source]
    pub source: std::io::Error,
}

/// Write `bytes` to `path` atomically: to a temporary file in the same directory,
/// flushed to disk, then renamed over `path`. A killed or failed write never leaves a
/// truncated file behind under the final name.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let wrap = |source| WriteError {
        path: path.to_path_buf(),
        source,
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(wrap)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(wrap)
}

/// A CSV table built in memory: a header and rows of already formatted cells.
#[derive(Clone, Debug, Default)]
pub struct Csv {
    text: String,
}

impl Csv {
    /// A table with these column names (each quoted where it holds a comma, as a
    /// windowed observable's name does).
    pub fn new(columns: &[&str]) -> Self {
        let names: Vec<String> = columns.iter().map(|c| quote(c)).collect();
        Self {
            text: names.join(",") + "\n",
        }
    }

    /// Append a row.
    pub fn row(&mut self, cells: &[String]) {
        self.text += &cells.join(",");
        self.text.push('\n');
    }

    /// The CSV text.
    pub fn as_str(&self) -> &str {
        &self.text
    }
}

/// `cell` as one CSV cell: in double quotes, inner quotes doubled (RFC 4180), where it
/// holds a comma, a quote or a line break; as it is otherwise. [`csv_cells`] reads it
/// back.
pub fn quote(cell: &str) -> String {
    if cell.contains([',', '"', '\n']) {
        format!("\"{}\"", cell.replace('"', "\"\""))
    } else {
        cell.to_string()
    }
}

/// The cells of one CSV line, with RFC 4180 quoting (a cell in double quotes may hold
/// commas; `""` inside it is one quote): what [`Csv`] writes for the swept values that
/// are not numbers, e.g. a plugin spec.
pub fn csv_cells(line: &str) -> Vec<String> {
    let mut cells = Vec::new();
    let mut cell = String::new();
    let (mut quoted, mut chars) = (false, line.chars().peekable());
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cell.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => cells.push(std::mem::take(&mut cell)),
            _ => cell.push(c),
        }
    }
    cells.push(cell);
    cells
}

/// Format a number for CSV: shortest round-trip form, `NaN` for not-a-number.
pub fn num(v: f64) -> String {
    if v.is_nan() {
        "NaN".into()
    } else {
        format!("{v}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoted_cells_split_back() {
        assert_eq!(csv_cells("a,1,,x"), ["a", "1", "", "x"]);
        assert_eq!(
            csv_cells("case_001,\"{ type = \"\"lbm_two_level\"\", fine_block = 4.5 }\",done"),
            [
                "case_001",
                "{ type = \"lbm_two_level\", fine_block = 4.5 }",
                "done"
            ]
        );
        assert_eq!(csv_cells("\"failed: x, y\""), ["failed: x, y"]);
        let spec = "{ type = \"lbm_two_level\", fine_block = 4.5 }";
        assert_eq!(csv_cells(&quote(spec)), [spec]);
        assert_eq!(quote("peskin4"), "peskin4");
    }
}
